#!/usr/bin/env bash
# Regenerate the committed model code: generated/<model>/{<model>.c,<model>.h,manifest.json}.
#
#   modelgen/regenerate.sh                          # every model into generated/
#   modelgen/regenerate.sh --out-root DIR           # every model into DIR/<model> (CI compares it with generated/)
#   modelgen/regenerate.sh --model cube2d [--out DIR]
#
# Creates the pinned CasADi environment on first use (modelgen/.venv, or
# $MODELGEN_VENV), from modelgen/requirements.txt.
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

exec "$venv/bin/python" "$here/generate.py" "$@"
