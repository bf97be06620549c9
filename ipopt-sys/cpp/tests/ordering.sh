#!/usr/bin/env bash
# Builds ordering_bench.cpp (with ic_ldl.cpp compiled in, -O2) against
# SuiteSparse's AMD and, when it links, METIS, and runs it on the pattern
# files given as arguments: the fill and time of MultifrontalLdl::Analyze's
# order against AMD's and METIS's (see ordering_bench.cpp for what is
# measured). Needs g++ and libsuitesparse-dev (suitesparse/amd.h, -lamd);
# libmetis-dev for the METIS columns. No Ipopt, MUMPS or cargo.
#
#   tests/ordering.sh PATTERN_FILE...
#
# A pattern file: "n n_primal nnz", then nnz lines "row col" (1-based).
#
# For the per-phase times of Analyze, the benchmark compiles an
# instrumented copy of ic_ldl.cpp, made here in the temporary directory:
# a mark (IC_PHASE) before each phase's opening comment. When a marker line
# is not found exactly once (ic_ldl.cpp changed), the pristine file is used
# and the phase table left out.
set -euo pipefail

if [ $# -lt 1 ]; then
    echo "usage: $0 PATTERN_FILE..." >&2
    exit 2
fi
files=()
for f in "$@"; do
    if [ ! -r "$f" ]; then
        echo "$0: cannot read $f" >&2
        exit 2
    fi
    files+=("$(cd "$(dirname "$f")" && pwd)/$(basename "$f")")
done
cd "$(dirname "${BASH_SOURCE[0]}")"

out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

# marker (a fixed string, matched at the start of a line after indentation)
# and the phase that starts there.
markers=(
    "// Dense rows would make every front|dense rows"
    "// Each constraint row is paired|pairing"
    "// Nodes: a pair|pair graph"
    "// The order: SuiteSparse|AMD order"
    "// Each column's rows of L in full|column rows, etree"
    "// Supernodes: a column joins|supernodes"
    "// Postorder, so children|postorder"
    "// Each entry of A is assembled|entry map"
    "// Duplicates of an entry are summed|duplicates"
    "supernodes_.clear();|output arrays"
)
source_file=../ic_ldl.cpp
phased="$out/ic_ldl_phased.cpp"
cp ../ic_ldl.cpp "$phased"
instrumented=1
once() { [ "$(grep -cF -- "$1" ../ic_ldl.cpp)" = 1 ]; }
for m in "${markers[@]}"; do
    text="${m%%|*}"
    name="${m#*|}"
    if ! once "$text"; then
        instrumented=0
        break
    fi
    # Before the marker line: the mark, at the line's indentation.
    awk -v text="$text" -v name="$name" '
        index($0, text) { match($0, /^ */); printf "%sIC_PHASE(\"%s\");\n", substr($0, 1, RLENGTH), name }
        { print }' "$phased" >"$phased.new"
    mv "$phased.new" "$phased"
done
# After AnalyzeAnew's opening line, after its last loop (its return, where
# its temporaries are freed), and after Analyze's call of it and its store
# into the cache.
if [ $instrumented = 1 ] && once "void MultifrontalLdl::AnalyzeAnew(int" && once "supernodes_.push_back(node);" &&
    once "    AnalyzeAnew(n, n_primal, nnz, rows, cols);" && once "Analyses().Insert(std::move(made));"; then
    awk '
        /^void MultifrontalLdl::AnalyzeAnew\(int/ { print; print "    IC_PHASE(\"adjacency\");"; next }
        /supernodes_\.push_back\(node\);/ { print; pending = 1; next }
        pending && /^    }$/ { print; print "    IC_PHASE(\"free locals\");"; pending = 0; next }
        /^    AnalyzeAnew\(n, n_primal, nnz, rows, cols\);$/ { print; print "    IC_PHASE(\"cache copy\");"; next }
        /Analyses\(\)\.Insert\(std::move\(made\)\);/ { print; print "    IC_PHASE(\"end\");"; next }
        { print }' "$phased" >"$phased.new"
    mv "$phased.new" "$phased"
    [ "$(grep -c 'IC_PHASE(' "$phased")" = $((${#markers[@]} + 4)) ] || instrumented=0
else
    instrumented=0
fi
if [ $instrumented = 1 ]; then
    source_file="$phased"
else
    echo "== ic_ldl.cpp's phase markers not found: no phase times" >&2
fi

flags=(-std=c++17 -O2 -Wall -Wextra -I.. -I/usr/include/suitesparse "-DIC_LDL_SOURCE=\"$source_file\"")
libs=(-lamd)
cat >"$out/metis_probe.cpp" <<'EOF'
#include <metis.h>
int main() { idx_t options[METIS_NOPTIONS]; METIS_SetDefaultOptions(options); return 0; }
EOF
if g++ "$out/metis_probe.cpp" -o "$out/metis_probe" -lmetis 2>/dev/null; then
    flags+=(-DIC_WITH_METIS)
    libs+=(-lmetis)
else
    echo "== METIS does not link (libmetis-dev): no METIS columns" >&2
fi

echo "== building ordering_bench" >&2
g++ "${flags[@]}" ordering_bench.cpp -o "$out/ordering_bench" "${libs[@]}"
"$out/ordering_bench" "${files[@]}"
