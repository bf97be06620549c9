#!/usr/bin/env bash
# Packages every publishable crate of the workspace as `cargo publish`
# would, and builds each from its unpacked package alone (cargo's
# verification: the workspace's own crates come from a local registry of
# their packages, the rest from crates.io). Then checks that inertia-cube's
# package carries the generated model code, so a consumer needs neither
# Python nor CasADi. Takes a few minutes (a full build per package).
#
#   bench/package-check.sh            # package and verify
#   bench/package-check.sh --no-verify  # package and list only
#
# The verification builds the workspace's crates from a local registry of
# their packages under their unchanged version, and cargo treats a
# registry crate of a known version as immutable: after a change, a rerun
# in the same target folder can link the earlier build of a crate (seen as
# a `cube-gen` without a new manifest field). Run it in a scratch folder,
# e.g. CARGO_TARGET_DIR=/tmp/package-check bench/package-check.sh.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cargo package --workspace --allow-dirty "$@"
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)
crate="${CARGO_TARGET_DIR:-target}/package/inertia-cube-$version.crate"
listed=$(tar tzf "$crate")
for model in generated/*/; do
    model=$(basename "$model")
    for file in "$model.c" "$model.h" manifest.json; do
        if ! grep -qx "inertia-cube-$version/generated/$model/$file" <<<"$listed"; then
            echo "package-check: $crate lacks generated/$model/$file" >&2
            exit 1
        fi
    done
done
echo "package-check: every crate packaged; $crate carries the generated code of $(ls -d generated/*/ | wc -l) models"
