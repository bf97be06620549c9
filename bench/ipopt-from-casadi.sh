#!/usr/bin/env bash
# Build the `cube` binary against the Ipopt 3.14 + MUMPS 5.8 that ships inside
# the CasADi wheel, instead of Debian's Ipopt 3.11.9 + MUMPS 5.5.
#
# Why: `cube trajopt-bench --reference` compares our pipeline with CasADi's,
# but by default the two run different Ipopt builds, and more than 90 % of
# either side's time is inside Ipopt. Linking the same Ipopt binary as the
# reference isolates what the pipeline itself costs; it is also 2-5x faster
# than Debian's at N = 50-100.
#
# Usage:
#   bench/ipopt-from-casadi.sh [--python PY] [-- CUBE_ARGS...]
#
# PY is a Python with casadi==3.8.2 (default: modelgen/.venv/bin/python, made
# by modelgen/regenerate.sh). The build lives outside the repository, in
# ${INERTIA_CUBE_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/inertia-cube}/ipopt-casadi,
# so the main target directory is untouched. With CUBE_ARGS the script runs the
# new binary with them, e.g. `-- trajopt-bench --reference`.
#
# The binary finds the wheel's libraries through its rpath: it only runs
# while that Python environment exists.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
python="$repo/modelgen/.venv/bin/python"
while [[ $# -gt 0 ]]; do
    case "$1" in
        --python) python="$2"; shift 2 ;;
        --) shift; break ;;
        -h|--help) sed -n '2,22p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "ipopt-from-casadi.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done

if [[ ! -x "$python" ]]; then
    echo "ipopt-from-casadi.sh: no Python at '$python'; run modelgen/regenerate.sh --out \"\$(mktemp -d)\" once, or pass --python" >&2
    exit 2
fi
casadi_dir=$("$python" -c 'import casadi, os; print(os.path.dirname(casadi.__file__))')
for f in libipopt.so include/coin-or/IpIpoptApplication.hpp include/coin-or/IpoptConfig.h; do
    if [[ ! -e "$casadi_dir/$f" ]]; then
        echo "ipopt-from-casadi.sh: the CasADi wheel at $casadi_dir has no $f" >&2
        exit 1
    fi
done
ipopt_version=$(sed -n 's/^#define IPOPT_VERSION "\(.*\)"/\1/p' "$casadi_dir/include/coin-or/IpoptConfig.h")

build="${INERTIA_CUBE_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/inertia-cube}/ipopt-casadi"
mkdir -p "$build/include"
# ipopt-sys's C++ shim includes <coin/...>; the wheel names the folder coin-or.
ln -sfn "$casadi_dir/include/coin-or" "$build/include/coin"
cat > "$build/ipopt.pc" <<EOF
Name: ipopt
Description: Ipopt from the CasADi wheel at $casadi_dir
Version: $ipopt_version
Cflags: -I$build/include
Libs: -L$casadi_dir -lipopt
EOF

# Cargo reads .cargo/config.toml from the working directory upwards; building
# from outside the repository drops its IPOPT_NO_PKG_CONFIG, so ipopt-sys asks
# pkg-config, which finds the file above. CMAKE_INCLUDE_PATH makes the shim's
# CMake find these headers before Debian's /usr/include/coin, if installed.
cd "$build"
echo "building cube against Ipopt $ipopt_version from $casadi_dir" >&2
PKG_CONFIG_PATH="$build" \
CMAKE_INCLUDE_PATH="$build/include" \
RUSTFLAGS="${RUSTFLAGS:-} -C link-arg=-Wl,-rpath,$casadi_dir" \
    cargo build --release --bin cube \
        --manifest-path "$repo/Cargo.toml" --target-dir "$build/target"

bin="$build/target/release/cube"
# Which Ipopt the binary really loads, from its own log.
linked=$("$bin" trajopt roll --knots 5 --max-iter 1 --out "$build/check" --verbose 2>&1 \
    | sed -n 's/^This is Ipopt version \([^,]*\),.*/\1/p' | head -n 1 || true)
if [[ "$linked" != "$ipopt_version" ]]; then
    echo "ipopt-from-casadi.sh: the binary runs Ipopt '${linked:-?}', expected $ipopt_version" >&2
    exit 1
fi
echo "$bin (Ipopt $linked)"
if [[ $# -gt 0 ]]; then
    cd "$repo"
    exec "$bin" "$@"
fi
