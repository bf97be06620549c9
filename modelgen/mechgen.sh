#!/usr/bin/env bash
# `mechgen` from this checkout, for the models of a crate of one's own:
#
#   modelgen/mechgen.sh generate path/to/models/NAME.py --out path/to/generated
#
# The same as `pip install modelgen && mechgen ...`, with the pinned CasADi
# environment regenerate.sh keeps (modelgen/.venv, or $MODELGEN_VENV).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="${MODELGEN_VENV:-$here/.venv}"
python="${PYTHON:-python3}"

if [ ! -x "$venv/bin/python" ] || ! cmp -s "$here/requirements.txt" "$venv/.requirements.txt"; then
    echo "modelgen: creating $venv from requirements.txt" >&2
    "$python" -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
    cp "$here/requirements.txt" "$venv/.requirements.txt"
fi

PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}" exec "$venv/bin/python" -m mechgen "$@"
