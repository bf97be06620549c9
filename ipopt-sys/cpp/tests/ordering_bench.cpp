// Compares the fill-reducing order of ic::MultifrontalLdl::Analyze
// (ic_ldl.cpp: minimum degree on the explicit elimination graph over
// pairs, a constraint row with a primal variable, dense rows last) with
// SuiteSparse's AMD and, when built with -DIC_WITH_METIS, METIS's nested
// dissection (METIS_NodeND), on sparsity patterns dumped from real solves.
// Built and run by ordering.sh.
//
// Input: files with a header line "n n_primal nnz" and then nnz lines
// "row col" (1-based, one triangle); a file may repeat the structure, and
// only the first one is read.
//
// Every order's fill is counted by the same routine (Symbolic: elimination
// tree, then each row's subtree, exact), so the figures compare like with
// like. The project's order is read from the analysis itself: ic_ldl.hpp
// keeps it in private members, so this translation unit, and only it,
// includes the header with `private` defined as `public` (a benchmark's
// shortcut: the layout is the same, and nothing else is linked against
// it), and compiles ic_ldl.cpp in (ordering.sh may hand it an instrumented
// copy through IC_LDL_SOURCE, with IC_PHASE marks between the phases of
// AnalyzeAnew, for the per-phase times).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <iterator>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <suitesparse/amd.h>
#ifdef IC_WITH_METIS
#include <metis.h>
#endif

namespace bench {
using Clock = std::chrono::steady_clock;
struct Mark {
    const char* name;
    Clock::time_point at;
};
std::vector<Mark> marks;  // the phases of the last Analyze (IC_PHASE)
}  // namespace bench
#define IC_PHASE(name) bench::marks.push_back({name, bench::Clock::now()})

// The benchmark's shortcut (see the top): the analysis's members readable.
#define private public
#include "../ic_ldl.hpp"
#undef private
#ifndef IC_LDL_SOURCE
#define IC_LDL_SOURCE "../ic_ldl.cpp"
#endif
#include IC_LDL_SOURCE

namespace {

using bench::Clock;

double Ms(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

struct Pattern {
    int n = 0, n_primal = 0, nnz = 0;
    std::vector<int> rows, cols;  // 1-based, as in the file
};

bool ReadInt(FILE* f, int& value) {
    int c = getc_unlocked(f);
    while (c == ' ' || c == '\n' || c == '\r' || c == '\t') c = getc_unlocked(f);
    if (c == EOF) return false;
    bool negative = c == '-';
    if (negative) c = getc_unlocked(f);
    if (c < '0' || c > '9') return false;
    long v = 0;
    while (c >= '0' && c <= '9') {
        v = v * 10 + (c - '0');
        c = getc_unlocked(f);
    }
    value = static_cast<int>(negative ? -v : v);
    return true;
}

bool ReadPattern(const char* path, Pattern& p) {
    FILE* f = std::fopen(path, "r");
    if (!f) return false;
    bool ok = ReadInt(f, p.n) && ReadInt(f, p.n_primal) && ReadInt(f, p.nnz) && p.n > 0 && p.nnz >= 0 &&
              p.n_primal >= 0 && p.n_primal <= p.n;
    if (ok) {
        p.rows.resize(static_cast<size_t>(p.nnz));
        p.cols.resize(static_cast<size_t>(p.nnz));
        for (int k = 0; k < p.nnz && ok; ++k) {
            ok = ReadInt(f, p.rows[k]) && ReadInt(f, p.cols[k]) && p.rows[k] >= 1 && p.rows[k] <= p.n &&
                 p.cols[k] >= 1 && p.cols[k] <= p.n;
        }
    }
    std::fclose(f);
    return ok;
}

// A symmetric pattern without its diagonal, each list sorted, no
// duplicates: the graph every ordering sees.
struct Graph {
    int n = 0;
    std::vector<int> ptr, adj;
    int Degree(int v) const { return ptr[v + 1] - ptr[v]; }
};

Graph Symmetrize(int n, const std::vector<int>& rows, const std::vector<int>& cols) {
    Graph g;
    g.n = n;
    std::vector<int> count(static_cast<size_t>(n) + 1, 0);
    for (size_t k = 0; k < rows.size(); ++k) {
        const int i = rows[k], j = cols[k];
        if (i == j) continue;
        ++count[i + 1];
        ++count[j + 1];
    }
    for (int v = 0; v < n; ++v) count[v + 1] += count[v];
    std::vector<int> raw(static_cast<size_t>(count[n]));
    std::vector<int> at(count.begin(), count.end() - 1);
    for (size_t k = 0; k < rows.size(); ++k) {
        const int i = rows[k], j = cols[k];
        if (i == j) continue;
        raw[at[i]++] = j;
        raw[at[j]++] = i;
    }
    g.ptr.assign(static_cast<size_t>(n) + 1, 0);
    g.adj.reserve(raw.size());
    for (int v = 0; v < n; ++v) {
        auto first = raw.begin() + count[v], last = raw.begin() + count[v + 1];
        std::sort(first, last);
        last = std::unique(first, last);
        g.adj.insert(g.adj.end(), first, last);
        g.ptr[v + 1] = static_cast<int>(g.adj.size());
    }
    return g;
}

bool IsPermutation(const std::vector<int>& perm, int n) {
    if (static_cast<int>(perm.size()) != n) return false;
    std::vector<char> seen(static_cast<size_t>(n), 0);
    for (int v : perm) {
        if (v < 0 || v >= n || seen[v]) return false;
        seen[v] = 1;
    }
    return true;
}

// Most columns of L a supernode takes: a column joins the supernode of the
// one before it in the order when it is that column's parent and adds at
// most this many explicit zeros per column (ic_ldl.cpp's kRelaxedZeros).
constexpr int kRelaxedZeros = 4;

struct Fill {
    long long nnz_l = 0;          // with the diagonal
    double flops = 0;             // sum over columns of (column count)^2, off the diagonal
    long long supernodes = 0;     // by ic_ldl.cpp's merge rule, in this order
    double front_entries = 0;     // sum over those supernodes of m (m + 1) / 2
    int max_front = 0;
};

// The exact symbolic Cholesky fill of g in the order perm (perm[k] is the
// vertex eliminated k-th): Liu's elimination tree, then each row's subtree
// walked from its entries (O(nnz(L))).
Fill Symbolic(const Graph& g, const std::vector<int>& perm) {
    const int n = g.n;
    std::vector<int> pinv(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) pinv[perm[k]] = k;
    std::vector<int> parent(static_cast<size_t>(n), -1), ancestor(static_cast<size_t>(n), -1);
    for (int k = 0; k < n; ++k) {
        const int v = perm[k];
        for (int e = g.ptr[v]; e < g.ptr[v + 1]; ++e) {
            int i = pinv[g.adj[e]];
            while (i != -1 && i < k) {
                const int next = ancestor[i];
                ancestor[i] = k;
                if (next == -1) parent[i] = k;
                i = next;
            }
        }
    }
    std::vector<int> count(static_cast<size_t>(n), 0), mark(static_cast<size_t>(n), -1);
    for (int k = 0; k < n; ++k) {
        const int v = perm[k];
        mark[k] = k;
        for (int e = g.ptr[v]; e < g.ptr[v + 1]; ++e) {
            int i = pinv[g.adj[e]];
            if (i > k) continue;
            while (mark[i] != k) {  // L(k, i) is nonzero
                mark[i] = k;
                ++count[i];
                i = parent[i];
            }
        }
    }
    Fill fill;
    fill.nnz_l = n;
    for (int k = 0; k < n; ++k) {
        fill.nnz_l += count[k];
        fill.flops += static_cast<double>(count[k]) * count[k];
    }
    int first = 0;
    for (int k = 1; k <= n; ++k) {
        if (k < n && parent[k - 1] == k && count[k] + 1 - count[k - 1] <= kRelaxedZeros) continue;
        const long long m = (k - first) + count[k - 1];
        ++fill.supernodes;
        fill.front_entries += static_cast<double>(m) * (m + 1) / 2;
        fill.max_front = std::max(fill.max_front, static_cast<int>(m));
        first = k;
    }
    return fill;
}

// The fastest of a few runs (the machine may be busy): at least three, more
// while they take under a second in all, at most ten.
template <class Run>
double FastestMs(Run run) {
    double best = 1e300, total = 0;
    for (int r = 0; r < 10 && (r < 3 || total < 1000.0); ++r) {
        const double ms = run();
        best = std::min(best, ms);
        total += ms;
    }
    return best;
}

// Pairs of the project's order: a primal variable followed at once, in the
// same supernode, by a constraint row that is its parent in the elimination
// tree, which is how Analyze eliminates a pair (primal first). The list
// maps each vertex to its node; nodes are numbered in vertex order.
struct Pairs {
    int count = 0;
    std::vector<int> node_of;                   // per vertex
    std::vector<std::pair<int, int>> members;   // per node: (primal or single, constraint row or -1)
};

Pairs PairsOf(const ic::MultifrontalLdl& ldl, int n, int n_primal) {
    std::vector<int> partner(static_cast<size_t>(n), -1);
    for (const auto& s : ldl.supernodes_) {
        for (int c = 0; c + 1 < s.num_cols; ++c) {
            const int v = ldl.cols_[s.first_col + c], w = ldl.cols_[s.first_col + c + 1];
            if (v < n_primal && w >= n_primal && partner[v] < 0 && partner[w] < 0) {
                partner[v] = w;
                partner[w] = v;
                ++c;
            }
        }
    }
    Pairs pairs;
    pairs.node_of.assign(static_cast<size_t>(n), -1);
    for (int v = 0; v < n; ++v) {
        if (pairs.node_of[v] >= 0) continue;
        const int id = static_cast<int>(pairs.members.size());
        pairs.node_of[v] = id;
        if (partner[v] >= 0) {
            pairs.node_of[partner[v]] = id;
            pairs.members.push_back({std::min(v, partner[v]), std::max(v, partner[v])});
            ++pairs.count;
        } else {
            pairs.members.push_back({v, -1});
        }
    }
    return pairs;
}

// The graph of the pairs' nodes (a node adjacent to another when a member
// of one is adjacent to a member of the other).
Graph PairGraph(const Graph& g, const Pairs& pairs) {
    std::vector<int> rows, cols;
    for (int v = 0; v < g.n; ++v) {
        for (int e = g.ptr[v]; e < g.ptr[v + 1]; ++e) {
            const int a = pairs.node_of[v], b = pairs.node_of[g.adj[e]];
            if (a < b) {
                rows.push_back(a);
                cols.push_back(b);
            }
        }
    }
    return Symmetrize(static_cast<int>(pairs.members.size()), rows, cols);
}

std::vector<int> Expand(const std::vector<int>& node_perm, const Pairs& pairs) {
    std::vector<int> perm;
    for (int a : node_perm) {
        perm.push_back(pairs.members[a].first);
        if (pairs.members[a].second >= 0) perm.push_back(pairs.members[a].second);
    }
    return perm;
}

struct Timed {
    double ms = -1;
    Fill fill;
    bool ok = false;
};

Timed RunAmd(const Graph& g, std::vector<int>* perm_out, double* amd_lnz) {
    Timed t;
    std::vector<int> perm(static_cast<size_t>(g.n));
    double control[AMD_CONTROL], info[AMD_INFO];
    amd_defaults(control);
    int status = AMD_OK;
    t.ms = FastestMs([&] {
        const auto t0 = Clock::now();
        status = amd_order(g.n, g.ptr.data(), g.adj.data(), perm.data(), control, info);
        return Ms(t0, Clock::now());
    });
    if (status != AMD_OK && status != AMD_OK_BUT_JUMBLED) return t;
    if (!IsPermutation(perm, g.n)) return t;
    if (amd_lnz) *amd_lnz = info[AMD_LNZ];
    if (perm_out) *perm_out = perm;
    t.ok = true;
    return t;
}

#ifdef IC_WITH_METIS
Timed RunMetis(const Graph& g, const std::vector<int>* weights, std::vector<int>* perm_out) {
    Timed t;
    idx_t nv = g.n;
    std::vector<idx_t> xadj(g.ptr.begin(), g.ptr.end()), adjncy(g.adj.begin(), g.adj.end());
    if (adjncy.empty()) adjncy.push_back(0);  // METIS wants a pointer even for no edges
    std::vector<idx_t> vwgt;
    if (weights) vwgt.assign(weights->begin(), weights->end());
    std::vector<idx_t> perm(static_cast<size_t>(g.n)), iperm(static_cast<size_t>(g.n));
    idx_t options[METIS_NOPTIONS];
    METIS_SetDefaultOptions(options);
    options[METIS_OPTION_NUMBERING] = 0;
    int status = METIS_OK;
    t.ms = FastestMs([&] {
        const auto t0 = Clock::now();
        status = METIS_NodeND(&nv, xadj.data(), adjncy.data(), weights ? vwgt.data() : nullptr, options,
                              perm.data(), iperm.data());
        return Ms(t0, Clock::now());
    });
    if (status != METIS_OK) return t;
    // perm[k] is the vertex placed k-th (A' = A(perm, perm)), as AMD's P.
    std::vector<int> order(perm.begin(), perm.end());
    if (!IsPermutation(order, g.n)) return t;
    *perm_out = order;
    t.ok = true;
    return t;
}
#endif

struct PhaseTime {
    std::string name;
    double ms;
};

struct Result {
    std::string name;
    int n = 0, n_primal = 0, nnz = 0;
    long long sym_nnz = 0;  // off-diagonal entries of the symmetric graph, one triangle
    int dense = 0;          // AMD's dense rows
    Timed ours, amd, metis, amd_pairs, metis_pairs;
    long long ours_supernodes = 0;
    double ours_front_entries = 0;
    int ours_max_front = 0;
    long long ours_stored_l = 0;  // L as its supernodes store it (with the relaxed zeros)
    int pairs = 0;
    std::vector<PhaseTime> phases;
    double phases_total = 0;
};

std::string Short(const char* path) {
    std::string s(path);
    const size_t slash = s.find_last_of('/');
    if (slash != std::string::npos) s = s.substr(slash + 1);
    if (s.size() > 4 && s.compare(s.size() - 4, 4, ".txt") == 0) s.resize(s.size() - 4);
    return s;
}

bool Bench(const char* path, Result& r) {
    Pattern p;
    if (!ReadPattern(path, p)) {
        std::fprintf(stderr, "%s: cannot read a pattern\n", path);
        return false;
    }
    r.name = Short(path);
    r.n = p.n;
    r.n_primal = p.n_primal;
    r.nnz = p.nnz;
    std::vector<int> rows0(p.rows), cols0(p.cols);
    for (auto& v : rows0) --v;
    for (auto& v : cols0) --v;
    const Graph g = Symmetrize(p.n, rows0, cols0);
    r.sym_nnz = static_cast<long long>(g.adj.size()) / 2;

    // Ours: Analyze on a fresh object with the cache emptied, every run.
    std::unique_ptr<ic::MultifrontalLdl> ldl;
    std::vector<bench::Mark> best_marks;
    Clock::time_point best_start{};
    double best = 1e300;
    r.ours.ms = FastestMs([&] {
        ic::MultifrontalLdl::ForgetAnalyses();
        ldl.reset(new ic::MultifrontalLdl());
        bench::marks.clear();
        bench::marks.reserve(32);
        const auto t0 = Clock::now();
        ldl->Analyze(p.n, p.n_primal, p.nnz, p.rows.data(), p.cols.data());
        const double ms = Ms(t0, Clock::now());
        if (ms < best) {
            best = ms;
            best_marks = bench::marks;
            best_start = t0;
        }
        return ms;
    });
    ic::MultifrontalLdl::ForgetAnalyses();
    {
        Clock::time_point prev = best_start;
        const char* prev_name = "before AnalyzeAnew";
        for (const auto& m : best_marks) {
            r.phases.push_back({prev_name, Ms(prev, m.at)});
            prev = m.at;
            prev_name = m.name;
        }
        if (!best_marks.empty()) r.phases_total = Ms(best_start, best_marks.back().at);
    }
    // The pivot order before delays: the supernodes' columns, in postorder.
    std::vector<int> ours_perm;
    for (const auto& s : ldl->supernodes_) {
        ours_perm.insert(ours_perm.end(), ldl->cols_.begin() + s.first_col, ldl->cols_.begin() + s.first_col + s.num_cols);
        const long long m = s.num_cols + s.num_rows;
        ++r.ours_supernodes;
        r.ours_front_entries += static_cast<double>(m) * (m + 1) / 2;
        r.ours_max_front = std::max(r.ours_max_front, static_cast<int>(m));
        r.ours_stored_l += static_cast<long long>(s.num_cols) * (s.num_cols + 1) / 2 +
                           static_cast<long long>(s.num_cols) * s.num_rows;
    }
    if (!IsPermutation(ours_perm, p.n)) {
        std::fprintf(stderr, "%s: the analysis's columns are not a permutation\n", path);
        return false;
    }
    r.ours.fill = Symbolic(g, ours_perm);
    r.ours.ok = true;

    // AMD on the same pattern (symmetric, no diagonal).
    std::vector<int> amd_perm;
    double amd_lnz = -1;
    r.amd = RunAmd(g, &amd_perm, &amd_lnz);
    if (r.amd.ok) {
        r.amd.fill = Symbolic(g, amd_perm);
        // AMD's own estimate, a check on Symbolic (exact when AMD found no
        // dense rows and so on; otherwise an upper bound of sorts).
        std::fprintf(stderr, "  %s: AMD's Info[AMD_LNZ] + n = %.0f, Symbolic's = %lld\n", r.name.c_str(),
                     amd_lnz + p.n, r.amd.fill.nnz_l);
    }

    // AMD and METIS on the pairs' graph (each pair a node, its members
    // eliminated together as Analyze does): the like-for-like comparison
    // for a factorization that needs a partner for each constraint row.
    const Pairs pairs = PairsOf(*ldl, p.n, p.n_primal);
    r.pairs = pairs.count;
    const Graph pg = PairGraph(g, pairs);
    std::vector<int> node_perm;
    r.amd_pairs = RunAmd(pg, &node_perm, nullptr);
    if (r.amd_pairs.ok) r.amd_pairs.fill = Symbolic(g, Expand(node_perm, pairs));

#ifdef IC_WITH_METIS
    std::vector<int> metis_perm;
    r.metis = RunMetis(g, nullptr, &metis_perm);
    if (r.metis.ok) r.metis.fill = Symbolic(g, metis_perm);
    std::vector<int> weights(pairs.members.size());
    for (size_t a = 0; a < weights.size(); ++a) weights[a] = pairs.members[a].second >= 0 ? 2 : 1;
    r.metis_pairs = RunMetis(pg, &weights, &node_perm);
    if (r.metis_pairs.ok) r.metis_pairs.fill = Symbolic(g, Expand(node_perm, pairs));
#endif
    return true;
}

std::string Cell(const Timed& t, bool fill) {
    if (!t.ok) return "–";
    char buf[64];
    if (fill) {
        std::snprintf(buf, sizeof buf, "%lld", t.fill.nnz_l);
    } else {
        std::snprintf(buf, sizeof buf, "%.1f", t.ms);
    }
    return buf;
}

std::string Ratio(double a, double b) {
    if (!(a > 0) || !(b > 0)) return "–";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", a / b);
    return buf;
}

std::string Mega(double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f M", x / 1e6);
    return buf;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s PATTERN_FILE...\n", argv[0]);
        return 2;
    }
    std::vector<Result> results;
    for (int a = 1; a < argc; ++a) {
        Result r;
        std::fprintf(stderr, "== %s\n", argv[a]);
        if (!Bench(argv[a], r)) return 1;
        results.push_back(std::move(r));
    }
#ifdef IC_WITH_METIS
    const bool metis = true;
#else
    const bool metis = false;
#endif

    std::printf(
        "Fill-reducing orders on KKT patterns. Times: the fastest of 3 to 10 runs (wall clock): ours is\n"
        "MultifrontalLdl::Analyze on a fresh object with its cache emptied (the whole analysis: order,\n"
        "supernodes, entry maps); AMD and METIS the ordering call only, on the symmetric pattern without\n"
        "its diagonal, default controls. nnz(L): the exact symbolic Cholesky fill of each order, with the\n"
        "diagonal, by one routine for all. Caveat: ours pairs each constraint row (zero diagonal) with a\n"
        "primal variable for 2x2 pivots and eliminates the two together; plain AMD and METIS do not, and\n"
        "a constraint row they order alone would be delayed in the numeric factorization: their fill is\n"
        "that of the order as given. AMD/METIS on pairs: the same on the graph of the pairs (a pair one\n"
        "node, its members consecutive), which respects that constraint.\n\n");
    std::printf("| matrix | n | nnz | ours ms | ours nnz(L) | AMD ms | AMD nnz(L) | AMD fill / ours | ours time / AMD |%s\n",
                metis ? " METIS ms | METIS nnz(L) | METIS fill / ours |" : " METIS |");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|%s\n", metis ? "---:|---:|---:|" : "---|");
    for (const auto& r : results) {
        std::printf("| %s | %d | %d | %s | %s | %s | %s | %s | %s |", r.name.c_str(), r.n, r.nnz,
                    Cell(r.ours, false).c_str(), Cell(r.ours, true).c_str(), Cell(r.amd, false).c_str(),
                    Cell(r.amd, true).c_str(),
                    Ratio(static_cast<double>(r.amd.fill.nnz_l), static_cast<double>(r.ours.fill.nnz_l)).c_str(),
                    Ratio(r.ours.ms, r.amd.ms).c_str());
        if (metis) {
            std::printf(" %s | %s | %s |\n", Cell(r.metis, false).c_str(), Cell(r.metis, true).c_str(),
                        Ratio(static_cast<double>(r.metis.fill.nnz_l), static_cast<double>(r.ours.fill.nnz_l)).c_str());
        } else {
            std::printf(" not built |\n");
        }
    }

    std::printf(
        "\nOn pairs, and fronts. Pairs: constraint rows eliminated with a primal partner in ours. Front\n"
        "entries: the sum over supernodes of m (m + 1) / 2, m the front's rows (its columns and the rows\n"
        "below them, no delays), what the numeric factorization assembles and factorizes; ours from its\n"
        "own supernodes (and, for comparison, by the rule), the others by the same merge rule (a column\n"
        "joins the one before it, its child, when it adds at most %d zeros per column) applied to their\n"
        "order. Stored L: L's entries as our supernodes store them, explicit zeros too. flops: the sum\n"
        "over columns of L of (column count)^2, off the diagonal, exact (no explicit zeros).\n\n",
        kRelaxedZeros);
    std::printf("| matrix | pairs | ours supernodes, rule | ours front entries | ours front entries, rule | ours max front | ours flops | ours stored L |"
                " AMD front entries | AMD flops | AMD-pairs ms | AMD-pairs nnz(L) | AMD-pairs fill / ours | AMD-pairs front entries |"
                " AMD-pairs flops |%s\n",
                metis ? " METIS front entries | METIS-pairs ms | METIS-pairs nnz(L) | METIS-pairs front entries |" : "");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|%s\n", metis ? "---:|---:|---:|---:|" : "");
    for (const auto& r : results) {
        std::printf("| %s | %d | %lld, %lld | %s | %s | %d | %s | %lld | %s | %s | %s | %s | %s | %s | %s |", r.name.c_str(),
                    r.pairs, r.ours_supernodes, r.ours.fill.supernodes, Mega(r.ours_front_entries).c_str(),
                    Mega(r.ours.fill.front_entries).c_str(), r.ours_max_front, Mega(r.ours.fill.flops).c_str(),
                    r.ours_stored_l, Mega(r.amd.fill.front_entries).c_str(), Mega(r.amd.fill.flops).c_str(),
                    Cell(r.amd_pairs, false).c_str(), Cell(r.amd_pairs, true).c_str(),
                    Ratio(static_cast<double>(r.amd_pairs.fill.nnz_l), static_cast<double>(r.ours.fill.nnz_l)).c_str(),
                    Mega(r.amd_pairs.fill.front_entries).c_str(), Mega(r.amd_pairs.fill.flops).c_str());
        if (metis) {
            std::printf(" %s | %s | %s | %s |\n", Mega(r.metis.fill.front_entries).c_str(), Cell(r.metis_pairs, false).c_str(),
                        Cell(r.metis_pairs, true).c_str(), Mega(r.metis_pairs.fill.front_entries).c_str());
        } else {
            std::printf("\n");
        }
    }

    if (!results.empty() && !results[0].phases.empty()) {
        std::printf(
            "\nWhere Analyze's time goes (ms, the fastest run; phases marked in a copy of ic_ldl.cpp by\n"
            "ordering.sh; a phase runs from its mark to the next; \"free locals\" is AnalyzeAnew's return,\n"
            "its temporaries destroyed; \"cache copy\" is Analyze storing the analysis in its cache).\n\n");
        std::printf("| matrix |");
        for (const auto& ph : results[0].phases) std::printf(" %s |", ph.name.c_str());
        std::printf(" total |\n|---|");
        for (size_t i = 0; i < results[0].phases.size(); ++i) std::printf("---:|");
        std::printf("---:|\n");
        for (const auto& r : results) {
            std::printf("| %s |", r.name.c_str());
            for (const auto& ph : r.phases) std::printf(" %.1f |", ph.ms);
            std::printf(" %.1f |\n", r.phases_total);
        }
    }

    // The growth of Analyze's time with n over the files of one model (by
    // name, up to the last '-'), as the slope of log time on log n.
    std::printf("\nGrowth of time with n (least-squares exponent of time ~ n^k, per model):\n\n");
    std::vector<std::string> models;
    for (const auto& r : results) {
        const std::string model = r.name.substr(0, r.name.find_last_of('-'));
        if (std::find(models.begin(), models.end(), model) == models.end()) models.push_back(model);
    }
    for (const auto& model : models) {
        struct Series {
            const char* what;
            std::function<double(const Result&)> ms;
        };
        const Series series[] = {
            {"ours", [](const Result& r) { return r.ours.ms; }},
            {"AMD", [](const Result& r) { return r.amd.ms; }},
            {"METIS", [](const Result& r) { return r.metis.ok ? r.metis.ms : -1.0; }},
        };
        for (const auto& s : series) {
            double sx = 0, sy = 0, sxx = 0, sxy = 0;
            int count = 0;
            for (const auto& r : results) {
                if (r.name.substr(0, r.name.find_last_of('-')) != model || !(s.ms(r) > 0)) continue;
                const double x = std::log(static_cast<double>(r.n)), y = std::log(s.ms(r));
                sx += x;
                sy += y;
                sxx += x * x;
                sxy += x * y;
                ++count;
            }
            if (count < 2) continue;
            const double k = (count * sxy - sx * sy) / (count * sxx - sx * sx);
            std::printf("- %s, %s: k = %.2f over %d sizes\n", model.c_str(), s.what, k, count);
        }
    }
    return 0;
}
