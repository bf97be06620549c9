#include "ic_ldl.hpp"
#include "ic_structure_cache.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <memory>
#include <new>
#include <utility>

#include "amd.h"

namespace ic {

namespace {

// At most this many rows are treated as dense; they go last.
constexpr int kMaxDense = 64;

// A supernode absorbs its child column when that adds at most this many
// explicit zeros per column: tiny fronts cost more in bookkeeping than the
// zeros cost in arithmetic.
constexpr int kRelaxedZeros = 4;

// The pivot threshold is raised (IncreaseQuality) up to this, as Ipopt does
// MUMPS's (mumps_pivtolmax).
constexpr double kMaxThreshold = 0.1;

// A row delayed kMaxDelays times, and a root front that found no pivot at
// the threshold u, take a pivot at the relaxed threshold kRelaxedRatio u:
// on a chain of stages a row that stays small would otherwise travel
// through every later front, growing each. On the benchmark problems
// nearly all such pivots have multipliers of 1e6 to 1e8 (u = 1e-6), just
// beyond the threshold; they are counted (RelaxedPivots). A root front that
// finds none even then takes one at kLastResortRatio u, and such a pivot is
// counted as weak (WeakPivots): its factor is not vouched for, and the
// caller refactorizes with another solver. Both are fractions of u, so
// that IncreaseQuality tightens them too.
constexpr double kRelaxedRatio = 1e-2;
constexpr double kLastResortRatio = 1e-8;
constexpr int kMaxDelays = 2;

// No pivot is taken whose smallest singular value is below this in the
// equilibrated matrix (every row's largest entry about 1): such a pivot is
// zero to working precision, its sign is round-off, and counting it would
// report an inertia the matrix does not have. A rank-deficient matrix is
// reported Singular instead, as Ipopt expects (it then raises delta_c). A
// few hundred times the unit round-off: well below any pivot of a
// nonsingular KKT matrix Ipopt factorizes (those stay above 1e-11 on the
// benchmark problems, see the README's "Factorization" section).
constexpr double kPivotCutoff = 1e-13;

// Passes of the equilibration: each brings every row's largest entry to
// within a square root of 1.
constexpr int kScalingPasses = 3;

}  // namespace

// An analysis, by exact pattern (kept in a StructureCache).
struct MultifrontalLdl::Analysis {
    int n, n_primal;
    std::vector<int> pattern_rows, pattern_cols;  // the key
    std::vector<int> entry_row, entry_col, repeat_of, cols, rows, entry_list;
    std::vector<Supernode> supernodes;
};

namespace {
StructureCache<MultifrontalLdl::Analysis>& Analyses() {
    thread_local StructureCache<MultifrontalLdl::Analysis> cache(kStructureCacheCapacity);
    return cache;
}
}  // namespace

void MultifrontalLdl::ForgetAnalyses() {
    Analyses().Clear();
}

void MultifrontalLdl::Analyze(int n, int n_primal, int nnz, const int* rows, const int* cols) {
    n_ = n;
    nnz_ = nnz;
    local_.assign(static_cast<size_t>(n), -1);
    auto same = [&](const Analysis& a) {
        return a.n == n && a.n_primal == n_primal && static_cast<int>(a.pattern_rows.size()) == nnz &&
               std::equal(rows, rows + nnz, a.pattern_rows.begin()) && std::equal(cols, cols + nnz, a.pattern_cols.begin());
    };
    if (std::shared_ptr<const Analysis> a = Analyses().Find(same)) {
        entry_row_ = a->entry_row;
        entry_col_ = a->entry_col;
        repeat_of_ = a->repeat_of;
        cols_ = a->cols;
        rows_ = a->rows;
        entry_list_ = a->entry_list;
        supernodes_ = a->supernodes;
        return;
    }
    AnalyzeAnew(n, n_primal, nnz, rows, cols);
    auto made = std::make_shared<Analysis>();
    made->n = n;
    made->n_primal = n_primal;
    made->pattern_rows.assign(rows, rows + nnz);
    made->pattern_cols.assign(cols, cols + nnz);
    made->entry_row = entry_row_;
    made->entry_col = entry_col_;
    made->repeat_of = repeat_of_;
    made->cols = cols_;
    made->rows = rows_;
    made->entry_list = entry_list_;
    made->supernodes = supernodes_;
    Analyses().Insert(std::move(made));
}

void MultifrontalLdl::AnalyzeAnew(int n, int n_primal, int nnz, const int* rows, const int* cols) {
    std::vector<std::vector<int>> adj(static_cast<size_t>(n));
    for (int k = 0; k < nnz; ++k) {
        int i = rows[k] - 1, j = cols[k] - 1;
        if (i != j) {
            adj[i].push_back(j);
            adj[j].push_back(i);
        }
    }
    for (auto& list : adj) {
        std::sort(list.begin(), list.end());
        list.erase(std::unique(list.begin(), list.end()), list.end());
    }

    // Dense rows would make every front they touch large if ordered with the
    // rest: they go last, as AMD does, and make one front of their own.
    std::vector<int> dense_bit(static_cast<size_t>(n), -1);
    std::vector<int> dense;
    {
        const double limit = std::max(16.0, 10.0 * std::sqrt(static_cast<double>(n)));
        std::vector<std::pair<int, int>> by_degree;
        for (int v = 0; v < n; ++v) {
            if (static_cast<double>(adj[v].size()) > limit) {
                by_degree.push_back({-static_cast<int>(adj[v].size()), v});
            }
        }
        std::sort(by_degree.begin(), by_degree.end());
        if (static_cast<int>(by_degree.size()) > kMaxDense) by_degree.resize(kMaxDense);
        for (const auto& d : by_degree) dense.push_back(d.second);
        std::sort(dense.begin(), dense.end());
        for (size_t b = 0; b < dense.size(); ++b) dense_bit[dense[b]] = static_cast<int>(b);
    }
    std::vector<uint64_t> mask(static_cast<size_t>(n), 0);
    for (int v = 0; v < n; ++v) {
        auto& list = adj[v];
        if (dense_bit[v] >= 0) {
            list.clear();
            continue;
        }
        size_t out = 0;
        for (int u : list) {
            if (dense_bit[u] >= 0) {
                mask[v] |= uint64_t(1) << dense_bit[u];
            } else {
                list[out++] = u;
            }
        }
        list.resize(out);
    }

    // Each constraint row is paired with a primal variable it constrains,
    // and the pair is eliminated together, so every front that holds a
    // constraint row also holds a partner for a 2x2 pivot. (A constraint
    // row has no diagonal of its own: alone in a front it could only be
    // delayed.) Rows with the fewest candidates choose first; among the
    // candidates, the one with the fewest neighbours, so pairs stay small.
    std::vector<int> partner(static_cast<size_t>(n), -1);
    {
        std::vector<int> rows_by_choice;
        for (int c = n_primal; c < n; ++c) {
            if (dense_bit[c] < 0) rows_by_choice.push_back(c);
        }
        auto candidates = [&](int c) {
            int count = 0;
            for (int u : adj[c]) count += u < n_primal;
            return count;
        };
        std::stable_sort(rows_by_choice.begin(), rows_by_choice.end(),
                         [&](int a, int b) { return candidates(a) < candidates(b); });
        for (int c : rows_by_choice) {
            int best = -1;
            for (int u : adj[c]) {
                if (u >= n_primal || partner[u] >= 0) continue;
                if (best < 0 || adj[u].size() < adj[best].size()) best = u;
            }
            if (best >= 0) {
                partner[best] = c;
                partner[c] = best;
            }
        }
    }
    // Nodes: a pair (primal variable first) or a single row.
    std::vector<int> node_of(static_cast<size_t>(n), -1);
    std::vector<std::pair<int, int>> members;
    for (int v = 0; v < n; ++v) {
        if (node_of[v] >= 0 || dense_bit[v] >= 0) continue;
        int id = static_cast<int>(members.size());
        node_of[v] = id;
        if (partner[v] >= 0) {
            node_of[partner[v]] = id;
            members.push_back({std::min(v, partner[v]), std::max(v, partner[v])});
        } else {
            members.push_back({v, -1});
        }
    }
    const int num_nodes = static_cast<int>(members.size());
    std::vector<std::vector<int>> nadj(static_cast<size_t>(num_nodes));
    for (int a = 0; a < num_nodes; ++a) {
        for (int v : {members[a].first, members[a].second}) {
            if (v < 0) continue;
            for (int u : adj[v]) {
                if (node_of[u] != a) nadj[a].push_back(node_of[u]);
            }
        }
        std::sort(nadj[a].begin(), nadj[a].end());
        nadj[a].erase(std::unique(nadj[a].begin(), nadj[a].end()), nadj[a].end());
    }

    // The order: SuiteSparse's AMD on the graph of the nodes, each node's
    // members together (the primal variable first), the dense rows last.
    // AMD is deterministic (ties by index), and is 10-20x faster than the
    // explicit minimum degree it replaced, at 4-9 % less fill (the
    // README's ordering comparison).
    std::vector<int> order;
    order.reserve(static_cast<size_t>(n));
    {
        std::vector<int> node_ptr(static_cast<size_t>(num_nodes) + 1, 0), node_idx;
        for (int a = 0; a < num_nodes; ++a) node_ptr[a + 1] = node_ptr[a] + static_cast<int>(nadj[a].size());
        node_idx.reserve(static_cast<size_t>(node_ptr[num_nodes]) + 1);
        for (const auto& list : nadj) node_idx.insert(node_idx.end(), list.begin(), list.end());
        node_idx.push_back(0);  // AMD takes a null pointer, which an empty vector may give, as invalid
        std::vector<int> node_order(static_cast<size_t>(num_nodes));
        double control[AMD_CONTROL], info[AMD_INFO];
        amd_defaults(control);
        const int status = num_nodes == 0 ? AMD_OK
                                          : amd_order(num_nodes, node_ptr.data(), node_idx.data(), node_order.data(),
                                                      control, info);
        // The lists are sorted and without duplicates or diagonal, and the
        // pointers not null, so anything but Ok is a failure to allocate.
        if (status != AMD_OK) throw std::bad_alloc();
        for (int a : node_order) {
            order.push_back(members[a].first);
            if (members[a].second >= 0) order.push_back(members[a].second);
        }
    }
    const int sparse_count = static_cast<int>(order.size());
    for (int v : dense) order.push_back(v);
    std::vector<int> position(static_cast<size_t>(n), 0);
    for (int t = 0; t < n; ++t) position[order[t]] = t;

    // Each column's rows of L in full (the dense rows after the sparse ones)
    // and its parent in the elimination tree: a column's rows are its own
    // later neighbours and its children's rows but itself, the children
    // being done first.
    std::vector<std::vector<int>> col_rows(static_cast<size_t>(n));
    std::vector<uint64_t> below_dense(static_cast<size_t>(n), 0);
    std::vector<int> parent(static_cast<size_t>(n), -1);
    {
        std::vector<int> first_child(static_cast<size_t>(n), -1), next_sibling(static_cast<size_t>(n), -1);
        std::vector<int> seen(static_cast<size_t>(n), -1);
        for (int t = 0; t < sparse_count; ++t) {
            const int v = order[t];
            auto& list = col_rows[v];
            seen[v] = t;
            below_dense[v] = mask[v];
            for (int u : adj[v]) {
                if (position[u] > t && seen[u] != t) {
                    seen[u] = t;
                    list.push_back(u);
                }
            }
            for (int c = first_child[v]; c >= 0; c = next_sibling[c]) {
                below_dense[v] |= below_dense[c];
                for (int u : col_rows[c]) {
                    if (seen[u] != t && dense_bit[u] < 0) {
                        seen[u] = t;
                        list.push_back(u);
                    }
                }
            }
            std::sort(list.begin(), list.end(), [&](int a, int b) { return position[a] < position[b]; });
            for (size_t b = 0; b < dense.size(); ++b) {
                if (below_dense[v] >> b & 1) list.push_back(dense[b]);
            }
            if (!list.empty()) {
                parent[v] = list.front();
                if (dense_bit[parent[v]] < 0) {
                    next_sibling[v] = first_child[parent[v]];
                    first_child[parent[v]] = v;
                }
            }
        }
    }
    for (size_t b = 0; b + 1 < dense.size(); ++b) {
        // The dense rows make one front: a chain, each the parent of the last.
        col_rows[dense[b]].assign(dense.begin() + static_cast<long>(b) + 1, dense.end());
        parent[dense[b]] = dense[b + 1];
    }

    // Supernodes: a column joins its child's supernode when it is the next
    // in the order, that child's parent, and adds few zeros.
    std::vector<int> super_of(static_cast<size_t>(n), -1);
    std::vector<std::vector<int>> super_cols;
    for (int t = 0; t < n; ++t) {
        int v = order[t];
        if (t > 0) {
            int w = order[t - 1];
            int zeros = static_cast<int>(col_rows[v].size()) + 1 - static_cast<int>(col_rows[w].size());
            bool dense_chain = dense_bit[v] >= 0 && dense_bit[w] >= 0;
            if (parent[w] == v && (zeros <= kRelaxedZeros || dense_chain)) {
                super_of[v] = super_of[w];
                super_cols[super_of[v]].push_back(v);
                continue;
            }
        }
        super_of[v] = static_cast<int>(super_cols.size());
        super_cols.push_back({v});
    }
    const int num_super = static_cast<int>(super_cols.size());
    // A supernode's rows are its last column's (the earlier columns' rows
    // are among the later columns and their rows).
    std::vector<int> super_parent(static_cast<size_t>(num_super), -1);
    std::vector<std::vector<int>> children(static_cast<size_t>(num_super));
    std::vector<int> roots;
    for (int s = 0; s < num_super; ++s) {
        int last = super_cols[s].back();
        if (parent[last] >= 0) {
            super_parent[s] = super_of[parent[last]];
            children[super_parent[s]].push_back(s);
        } else {
            roots.push_back(s);
        }
    }

    // Postorder, so children's contributions are on top of the stack when
    // their parent starts.
    std::vector<int> post;
    post.reserve(static_cast<size_t>(num_super));
    {
        std::vector<std::pair<int, size_t>> dfs;
        for (int r : roots) {
            dfs.push_back({r, 0});
            while (!dfs.empty()) {
                auto& top = dfs.back();
                if (top.second < children[top.first].size()) {
                    int c = children[top.first][top.second++];
                    dfs.push_back({c, 0});
                } else {
                    post.push_back(top.first);
                    dfs.pop_back();
                }
            }
        }
    }
    std::vector<int> post_index(static_cast<size_t>(num_super), 0);
    for (int i = 0; i < num_super; ++i) post_index[post[i]] = i;

    // Each entry of A is assembled into the front of the supernode of
    // whichever of its row and column comes first.
    entry_row_.resize(static_cast<size_t>(nnz));
    entry_col_.resize(static_cast<size_t>(nnz));
    std::vector<std::vector<int>> entries(static_cast<size_t>(num_super));
    for (int k = 0; k < nnz; ++k) {
        int i = rows[k] - 1, j = cols[k] - 1;
        if (position[i] < position[j]) std::swap(i, j);
        entry_row_[k] = i;
        entry_col_[k] = j;
        entries[post_index[super_of[j]]].push_back(k);
    }
    // Duplicates of an entry are summed before anything else sees them:
    // scaled one by one, 1e12 and 1 - 1e12 would keep 1e-4 of their sum's
    // digits, and the equilibration would measure 1e12 where the matrix
    // holds 1.
    // Found row by row (a counting sort, then a marker per column): a sort
    // of all entries took an eighth of the analysis at n = 270,000.
    repeat_of_.assign(static_cast<size_t>(nnz), -1);
    {
        std::vector<int> start(static_cast<size_t>(n) + 1, 0), by_row(static_cast<size_t>(nnz));
        for (int k = 0; k < nnz; ++k) start[entry_row_[k] + 1] += 1;
        for (int i = 0; i < n; ++i) start[i + 1] += start[i];
        {
            std::vector<int> next(start.begin(), start.end() - 1);
            for (int k = 0; k < nnz; ++k) by_row[next[entry_row_[k]]++] = k;  // ascending k within a row
        }
        std::vector<int> first_in_row(static_cast<size_t>(n), -1);
        for (int i = 0; i < n; ++i) {
            for (int t = start[i]; t < start[i + 1]; ++t) {
                const int k = by_row[t];
                int& first = first_in_row[entry_col_[k]];
                if (first >= 0) {
                    repeat_of_[k] = first;
                } else {
                    first = k;
                }
            }
            for (int t = start[i]; t < start[i + 1]; ++t) first_in_row[entry_col_[by_row[t]]] = -1;
        }
    }

    supernodes_.clear();
    cols_.clear();
    rows_.clear();
    entry_list_.clear();
    for (int i = 0; i < num_super; ++i) {
        int s = post[i];
        Supernode node;
        node.first_col = static_cast<int>(cols_.size());
        node.num_cols = static_cast<int>(super_cols[s].size());
        cols_.insert(cols_.end(), super_cols[s].begin(), super_cols[s].end());
        const auto& below_last = col_rows[super_cols[s].back()];
        node.first_row = static_cast<int>(rows_.size());
        node.num_rows = static_cast<int>(below_last.size());
        rows_.insert(rows_.end(), below_last.begin(), below_last.end());
        node.first_entry = static_cast<int>(entry_list_.size());
        node.num_entries = static_cast<int>(entries[i].size());
        entry_list_.insert(entry_list_.end(), entries[i].begin(), entries[i].end());
        node.num_children = static_cast<int>(children[s].size());
        supernodes_.push_back(node);
    }
}

MultifrontalLdl::Status MultifrontalLdl::Factorize(const double* unscaled) {
    for (int k = 0; k < nnz_; ++k) {
        if (!std::isfinite(unscaled[k])) return Status::NonFinite;
    }
    summed_.assign(unscaled, unscaled + nnz_);
    for (int k = 0; k < nnz_; ++k) {
        if (repeat_of_[k] >= 0) {
            summed_[repeat_of_[k]] += summed_[k];
            summed_[k] = 0.0;
        }
    }
    // A symmetric equilibration (Ruiz's: each row's largest entry towards
    // 1) makes the threshold test compare like with like: barrier terms put
    // entries of 1e10 beside entries of 1 into one row. It changes neither
    // the inertia (a congruence) nor the solution, once Solve scales back.
    scale_.assign(static_cast<size_t>(n_), 1.0);
    for (int pass = 0; pass < kScalingPasses; ++pass) {
        row_max_.assign(static_cast<size_t>(n_), 0.0);
        for (int k = 0; k < nnz_; ++k) {
            const int i = entry_row_[k], j = entry_col_[k];
            const double v = std::fabs(summed_[k]) * scale_[i] * scale_[j];
            row_max_[i] = std::max(row_max_[i], v);
            row_max_[j] = std::max(row_max_[j], v);
        }
        for (int i = 0; i < n_; ++i) {
            if (row_max_[i] > 0.0 && std::isfinite(row_max_[i])) scale_[i] /= std::sqrt(row_max_[i]);
        }
    }
    scaled_.resize(static_cast<size_t>(nnz_));
    for (int k = 0; k < nnz_; ++k) scaled_[k] = summed_[k] * scale_[entry_row_[k]] * scale_[entry_col_[k]];
    const double* values = scaled_.data();
    times_delayed_.assign(static_cast<size_t>(n_), 0);
    negatives_ = 0;
    delayed_ = 0;
    relaxed_ = 0;
    weak_ = 0;
    unstable_ = false;
    fronts_.clear();
    front_index_.clear();
    factor_.clear();
    pivot_size_.clear();
    dinv_.clear();
    stack_.clear();
    stack_values_.clear();
    stack_index_.clear();
    for (const Supernode& node : supernodes_) {
        const int first_child = static_cast<int>(stack_.size()) - node.num_children;
        int delayed_in = 0;
        for (int c = first_child; c < static_cast<int>(stack_.size()); ++c) delayed_in += stack_[c].delayed;
        const int m = node.num_cols + delayed_in + node.num_rows;
        const int p = node.num_cols + delayed_in;
        front_ids_.resize(static_cast<size_t>(m));
        int at = 0;
        for (int c = 0; c < node.num_cols; ++c) front_ids_[at++] = cols_[node.first_col + c];
        for (int c = first_child; c < static_cast<int>(stack_.size()); ++c) {
            for (int d = 0; d < stack_[c].delayed; ++d) front_ids_[at++] = stack_index_[stack_[c].first_index + d];
        }
        for (int r = 0; r < node.num_rows; ++r) front_ids_[at++] = rows_[node.first_row + r];
        for (int i = 0; i < m; ++i) local_[front_ids_[i]] = i;

        // Only the lower triangle is ever read: the upper one keeps whatever
        // an earlier front left there.
        if (front_.size() < static_cast<size_t>(m) * m) front_.resize(static_cast<size_t>(m) * m);
        double* f = front_.data();
        for (int j = 0; j < m; ++j) std::fill(f + static_cast<size_t>(j) * m + j, f + static_cast<size_t>(j + 1) * m, 0.0);
        for (int e = 0; e < node.num_entries; ++e) {
            int k = entry_list_[node.first_entry + e];
            int li = local_[entry_row_[k]], lj = local_[entry_col_[k]];
            if (li < lj) std::swap(li, lj);
            f[li + static_cast<size_t>(lj) * m] += values[k];
        }
        for (int c = first_child; c < static_cast<int>(stack_.size()); ++c) {
            const Contribution& cb = stack_[c];
            const int* index = stack_index_.data() + cb.first_index;
            const double* v = stack_values_.data() + cb.first_value;
            child_map_.resize(static_cast<size_t>(cb.size));
            for (int ii = 0; ii < cb.size; ++ii) child_map_[ii] = local_[index[ii]];
            const int* map = child_map_.data();
            const double* column = v;  // packed lower triangle, column by column
            for (int jj = 0; jj < cb.size; ++jj) {
                const int gj = map[jj];
                for (int ii = jj; ii < cb.size; ++ii) {
                    const int gi = map[ii];
                    const double x = column[ii];
                    if (gi >= gj) {
                        f[gi + static_cast<size_t>(gj) * m] += x;
                    } else {
                        f[gj + static_cast<size_t>(gi) * m] += x;
                    }
                }
                column += cb.size - jj - 1;
            }
        }
        if (node.num_children > 0) {
            stack_values_.resize(static_cast<size_t>(stack_[first_child].first_value));
            stack_index_.resize(static_cast<size_t>(stack_[first_child].first_index));
            stack_.resize(static_cast<size_t>(first_child));
        }

        int eliminated = 0;
        const bool root = node.num_rows == 0;
        bool ok = PartialFactorize(f, front_ids_.data(), m, p, root, eliminated);
        for (int i = 0; i < m; ++i) local_[front_ids_[i]] = -1;
        if (!ok) {
            return unstable_ ? Status::Unstable : Status::Singular;
        }
        Front record;
        record.first_index = static_cast<int>(front_index_.size());
        record.size = m;
        record.eliminated = eliminated;
        record.first_value = static_cast<int>(factor_.size());
        record.first_pivot = static_cast<int>(pivot_size_.size()) - eliminated;
        front_index_.insert(front_index_.end(), front_ids_.begin(), front_ids_.end());
        factor_.insert(factor_.end(), f, f + static_cast<size_t>(m) * eliminated);
        fronts_.push_back(record);
        if (work_.size() < static_cast<size_t>(m)) work_.resize(static_cast<size_t>(m));

        const int rest = m - eliminated;
        delayed_ += p - eliminated;
        for (int i = eliminated; i < p; ++i) times_delayed_[front_ids_[i]] += 1;
        if (rest > 0) {
            Contribution cb;
            cb.first_value = static_cast<int>(stack_values_.size());
            cb.first_index = static_cast<int>(stack_index_.size());
            cb.size = rest;
            cb.delayed = p - eliminated;
            // The lower triangle only, packed: column j from its diagonal.
            for (int j = eliminated; j < m; ++j) {
                const double* column = f + static_cast<size_t>(j) * m;
                stack_values_.insert(stack_values_.end(), column + j, column + m);
            }
            stack_index_.insert(stack_index_.end(), front_ids_.begin() + eliminated, front_ids_.end());
            stack_.push_back(cb);
        }
    }
    return Status::Ok;
}

// Eliminates pivots among the first p (fully summed) rows of the m x m
// front f (lower triangle, column-major), moving each to the next position.
// A 1x1 pivot a_jj is taken when |a_jj| >= u max_i |a_ij|; else a 2x2 with
// the fully summed row of the column's largest entry when D^-1's rows times
// the two columns' largest entries stay below 1/u (MA57's test). Either
// pivot must also be above kPivotCutoff. Rows that pass neither are left
// for the parent front; a root front has no parent, so it lowers u to
// kRelaxedRatio u and then kLastResortRatio u before it gives up
// (Singular).
namespace {

// Swaps rows and columns a and b of the front (lower triangle stored), with
// the rows of L already computed, and their global ids.
void SymmetricSwap(double* f, int* index, int m, int a, int b) {
    if (a == b) return;
    if (a > b) std::swap(a, b);
    for (int j = 0; j < a; ++j) std::swap(f[a + static_cast<size_t>(j) * m], f[b + static_cast<size_t>(j) * m]);
    std::swap(f[a + static_cast<size_t>(a) * m], f[b + static_cast<size_t>(b) * m]);
    for (int i = a + 1; i < b; ++i) std::swap(f[i + static_cast<size_t>(a) * m], f[b + static_cast<size_t>(i) * m]);
    for (int i = b + 1; i < m; ++i) std::swap(f[i + static_cast<size_t>(a) * m], f[i + static_cast<size_t>(b) * m]);
    std::swap(index[a], index[b]);
}

}  // namespace

// The 1x1 pivot at e: column e becomes L's, the trailing matrix its Schur
// complement.
void MultifrontalLdl::EliminateOne(double* f, int m, int e) {
    double* pivot_col = f + static_cast<size_t>(e) * m;
    double d = pivot_col[e];
    double inv = 1.0 / d;
    for (int i = e + 1; i < m; ++i) pivot_col[i] *= inv;
    for (int jj = e + 1; jj < m; ++jj) {
        double c = pivot_col[jj] * d;
        if (c == 0.0) continue;
        double* col = f + static_cast<size_t>(jj) * m;
        for (int i = jj; i < m; ++i) col[i] -= pivot_col[i] * c;
    }
    negatives_ += d < 0.0;
    pivot_size_.push_back(1);
    dinv_.push_back(inv);
    dinv_.push_back(0.0);
    dinv_.push_back(0.0);
}

// The 2x2 pivot at (e, e + 1), likewise; D's off-diagonal is kept in dinv_,
// so L's entry there is zeroed.
void MultifrontalLdl::EliminateTwo(double* f, int m, int e) {
    double* c1 = f + static_cast<size_t>(e) * m;
    double* c2 = f + static_cast<size_t>(e + 1) * m;
    const double a = c1[e], b = c1[e + 1], c = c2[e + 1];
    const double det = a * c - b * b;
    const double i00 = c / det, i01 = -b / det, i11 = a / det;
    for (int i = e + 2; i < m; ++i) {
        double w1 = c1[i], w2 = c2[i];
        c1[i] = w1 * i00 + w2 * i01;
        c2[i] = w1 * i01 + w2 * i11;
    }
    for (int jj = e + 2; jj < m; ++jj) {
        double w1 = c1[jj] * a + c2[jj] * b;
        double w2 = c1[jj] * b + c2[jj] * c;
        if (w1 == 0.0 && w2 == 0.0) continue;
        double* col = f + static_cast<size_t>(jj) * m;
        for (int i = jj; i < m; ++i) col[i] -= c1[i] * w1 + c2[i] * w2;
    }
    c1[e + 1] = 0.0;
    negatives_ += det < 0.0 ? 1 : (a < 0.0 ? 2 : 0);
    pivot_size_.push_back(2);
    pivot_size_.push_back(0);
    dinv_.push_back(i00);
    dinv_.push_back(i01);
    dinv_.push_back(i11);
    dinv_.push_back(0.0);
    dinv_.push_back(0.0);
    dinv_.push_back(0.0);
}

bool MultifrontalLdl::PartialFactorize(double* f, int* index, int m, int p, bool root, int& eliminated) {
    auto at = [f, m](int i, int j) -> double& {
        return i >= j ? f[i + static_cast<size_t>(j) * m] : f[j + static_cast<size_t>(i) * m];
    };
    // The running maximum of |x| that a NaN cannot drop out of
    // (std::max(m, NaN) is m): a NaN made by the elimination (inf - inf)
    // makes the maximum NaN, and every test against it fails.
    auto raise = [](double& running, double v) {
        if (!(v <= running)) running = v;
    };
    const double relaxed = threshold_ * kRelaxedRatio;
    const double last_resort = threshold_ * kLastResortRatio;
    int e = 0;
    double u = threshold_;
    while (e < p) {
        bool progress = false;
        // One pass over the candidates; a row that fails stays where it is
        // and is tried again in the next pass, after the pivots this pass
        // found have changed it.
        for (int j = e; j < p; ++j) {
            double colmax = 0.0, rowmax = 0.0;
            int r = -1;
            for (int i = e; i < m; ++i) {
                if (i == j) continue;
                double v = std::fabs(at(i, j));
                raise(colmax, v);
                if (i < p && v > rowmax) {
                    rowmax = v;
                    r = i;
                }
            }
            double ajj = at(j, j);
            // A row passed on kMaxDelays times is taken with the root's
            // threshold: on a chain of stages a row that stays small would
            // otherwise travel through every later front, growing each.
            const double uj = times_delayed_[index[j]] >= kMaxDelays ? std::min(u, relaxed) : u;
            if (std::fabs(ajj) > kPivotCutoff && std::fabs(ajj) >= uj * colmax) {
                relaxed_ += !(std::fabs(ajj) >= threshold_ * colmax);
                weak_ += !(std::fabs(ajj) >= relaxed * colmax);
                SymmetricSwap(f, index, m, e, j);
                EliminateOne(f, m, e);
                e += 1;
                progress = true;
            } else if (r >= 0) {
                double a = ajj, b = at(r, j), c = at(r, r);
                double det = a * c - b * b;
                // The block's smallest singular value is about |det| over
                // its largest entry (b, the column's largest, or more).
                const double largest = std::max(std::fabs(b), std::max(std::fabs(a), std::fabs(c)));
                if (!(std::fabs(det) > kPivotCutoff * largest) || !std::isfinite(det)) continue;
                double cmj = 0.0, cmr = 0.0;
                for (int i = e; i < m; ++i) {
                    if (i == j || i == r) continue;
                    raise(cmj, std::fabs(at(i, j)));
                    raise(cmr, std::fabs(at(i, r)));
                }
                double i00 = c / det, i01 = -b / det, i11 = a / det;
                const double growth = std::max(std::fabs(i00) * cmj + std::fabs(i01) * cmr,
                                               std::fabs(i01) * cmj + std::fabs(i11) * cmr);
                if (!(u * growth <= 1.0)) continue;
                relaxed_ += !(threshold_ * growth <= 1.0);
                weak_ += !(relaxed * growth <= 1.0);
                SymmetricSwap(f, index, m, e, j);
                if (r == e) r = j;
                SymmetricSwap(f, index, m, e + 1, r);
                // (a, b, c) may now be in the other order: read them again.
                EliminateTwo(f, m, e);
                e += 2;
                progress = true;
                // The two swaps may have moved untried candidates behind j.
                j = e - 1;
            }
        }
        if (!progress) {
            if (!root) break;
            if (u == last_resort) {
                // Zero to working precision, or pivots there but none stable
                // enough to take: the first is the matrix's rank, the second
                // this factorization's limit.
                bool negligible = true;
                for (int j = e; j < p && negligible; ++j) {
                    for (int i = j; i < m; ++i) {
                        if (!(std::fabs(at(i, j)) <= kPivotCutoff)) {
                            negligible = false;
                            break;
                        }
                    }
                }
                unstable_ = !negligible;
                return false;
            }
            u = u == threshold_ ? relaxed : last_resort;
        }
    }
    eliminated = e;
    return true;
}

void MultifrontalLdl::Solve(double* b) {
    for (int i = 0; i < n_; ++i) b[i] *= scale_[i];
    double* x = work_.data();  // sized for the largest front by Factorize
    for (const Front& front : fronts_) {
        const int m = front.size;
        const int* index = front_index_.data() + front.first_index;
        const double* l = factor_.data() + front.first_value;
        const int* size = pivot_size_.data() + front.first_pivot;
        const double* dinv = dinv_.data() + 3 * static_cast<size_t>(front.first_pivot);
        for (int i = 0; i < m; ++i) x[i] = b[index[i]];
        for (int c = 0; c < front.eliminated;) {
            const double* col = l + static_cast<size_t>(c) * m;
            if (size[c] == 1) {
                double xc = x[c];
                if (xc != 0.0) {
                    for (int i = c + 1; i < m; ++i) x[i] -= col[i] * xc;
                }
                x[c] = xc * dinv[3 * c];
                c += 1;
            } else {
                const double* col2 = col + m;
                double x1 = x[c], x2 = x[c + 1];
                for (int i = c + 2; i < m; ++i) x[i] -= col[i] * x1 + col2[i] * x2;
                x[c] = dinv[3 * c] * x1 + dinv[3 * c + 1] * x2;
                x[c + 1] = dinv[3 * c + 1] * x1 + dinv[3 * c + 2] * x2;
                c += 2;
            }
        }
        for (int i = 0; i < m; ++i) b[index[i]] = x[i];
    }
    for (auto it = fronts_.rbegin(); it != fronts_.rend(); ++it) {
        const Front& front = *it;
        const int m = front.size;
        const int* index = front_index_.data() + front.first_index;
        const double* l = factor_.data() + front.first_value;
        const int* size = pivot_size_.data() + front.first_pivot;
        for (int i = 0; i < m; ++i) x[i] = b[index[i]];
        for (int c = front.eliminated - 1; c >= 0; --c) {
            if (size[c] == 0) {
                // The second row of a 2x2 pivot: both rows at once.
                int first = c - 1;
                const double* col = l + static_cast<size_t>(first) * m;
                const double* col2 = col + m;
                double s1 = 0.0, s2 = 0.0;
                for (int i = first + 2; i < m; ++i) {
                    s1 += col[i] * x[i];
                    s2 += col2[i] * x[i];
                }
                x[first] -= s1;
                x[first + 1] -= s2;
                c = first;
            } else {
                const double* col = l + static_cast<size_t>(c) * m;
                double s = 0.0;
                for (int i = c + 1; i < m; ++i) s += col[i] * x[i];
                x[c] -= s;
            }
        }
        for (int i = 0; i < front.eliminated; ++i) b[index[i]] = x[i];
    }
    for (int i = 0; i < n_; ++i) b[i] *= scale_[i];
}

bool MultifrontalLdl::IncreaseQuality() {
    if (threshold_ >= kMaxThreshold) return false;
    threshold_ = std::min(kMaxThreshold, std::pow(threshold_, 0.75));
    return true;
}

}  // namespace ic
