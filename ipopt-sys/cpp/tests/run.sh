#!/usr/bin/env bash
# Builds ldl_check.cpp with ic_ldl.cpp twice, optimized and under the
# address and undefined-behaviour sanitizers, and runs both: the first is
# what ships, the second catches what a wrong index or an overflow does
# only sometimes. Needs g++, a LAPACK (liblapack.so.3, which
# libopenblas0-serial provides) and SuiteSparse's AMD (libsuitesparse-dev);
# no Ipopt, MUMPS or cargo.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"

out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

# liblapack.so.3 by its full name: the unversioned liblapack.so comes only
# with a -dev package, and the runtime library is all the check needs.
libs=(-l:liblapack.so.3 -lamd)
flags=(-std=c++17 -Wall -Wextra -I/usr/include/suitesparse)
sources=(ldl_check.cpp ../ic_ldl.cpp)

status=0
run() {
    local name="$1"
    shift
    echo "== ldl_check ($name)"
    g++ "${flags[@]}" "$@" "${sources[@]}" -o "$out/ldl_check_$name" "${libs[@]}"
    local started=$SECONDS
    if "$out/ldl_check_$name"; then
        echo "== ldl_check ($name): passed in $((SECONDS - started)) s"
    else
        echo "== ldl_check ($name): FAILED" >&2
        status=1
    fi
}

run optimized -O2
run sanitized -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
exit $status
