// The C interface of ic_ipopt.h: a TNLP over C callbacks, and a linear
// solver handed to Ipopt through AlgorithmBuilder's custom-solver hook, in
// three layers: one that skips factorizations bound to have the wrong
// inertia, one that times what remains, and one that condenses the
// inequalities out of the KKT system and factorizes the rest with
// ic_ldl's multifrontal LDL^T (or MUMPS).
#include "ic_ipopt.h"
#include "ic_ldl.hpp"
#include "ic_structure_cache.hpp"

#include "IpAlgBuilder.hpp"
#include "IpIpoptApplication.hpp"
#include "IpIpoptCalculatedQuantities.hpp"
#include "IpIpoptData.hpp"
#include "IpMumpsSolverInterface.hpp"
#include "IpSolveStatistics.hpp"
#include "IpStdAugSystemSolver.hpp"
#include "IpTNLP.hpp"
#include "IpTNLPAdapter.hpp"
#include "IpTSymLinearSolver.hpp"

#ifndef IPOPT_VERSION
#include "config_ipopt_default.h"
#endif

#include <dlfcn.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <algorithm>
#include <memory>
#include <vector>
#include <new>
#include <string>

using namespace Ipopt;

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// A layer in front of another linear solver: every call goes through to
// it; a layer overrides the calls it adds something to.
class ForwardingSolver : public SparseSymLinearSolverInterface {
public:
    explicit ForwardingSolver(SmartPtr<SparseSymLinearSolverInterface> inner) : inner_(inner) {}

    bool InitializeImpl(const OptionsList& options, const std::string& prefix) override {
        return inner_->Initialize(Jnlst(), IpNLP(), IpData(), IpCq(), options, prefix);
    }
    ESymSolverStatus InitializeStructure(Index dim, Index nonzeros, const Index* ia, const Index* ja) override {
        return inner_->InitializeStructure(dim, nonzeros, ia, ja);
    }
    Number* GetValuesArrayPtr() override { return inner_->GetValuesArrayPtr(); }
    ESymSolverStatus MultiSolve(bool new_matrix, const Index* ia, const Index* ja, Index nrhs, Number* rhs_vals,
                                bool check_NegEVals, Index numberOfNegEVals) override {
        return inner_->MultiSolve(new_matrix, ia, ja, nrhs, rhs_vals, check_NegEVals, numberOfNegEVals);
    }
    Index NumberOfNegEVals() const override { return inner_->NumberOfNegEVals(); }
    bool IncreaseQuality() override { return inner_->IncreaseQuality(); }
    bool ProvidesInertia() const override { return inner_->ProvidesInertia(); }
    EMatrixFormat MatrixFormat() const override { return inner_->MatrixFormat(); }
    bool ProvidesDegeneracyDetection() const override { return inner_->ProvidesDegeneracyDetection(); }
    ESymSolverStatus DetermineDependentRows(const Index* ia, const Index* ja, std::list<Index>& c_deps) override {
        return inner_->DetermineDependentRows(ia, ja, c_deps);
    }

protected:
    SmartPtr<SparseSymLinearSolverInterface> inner_;
};

// Forwards every call to MUMPS and counts and times the ones that
// factorize: the benchmark's profile (factorizations per iteration, time
// per factorization and per back-solve) comes from here. With `check`
// (the option linear_solve_check), it also measures every solution's
// normwise backward error ||K x - b|| / (||K|| ||x|| + ||b||) (infinity
// norms) on the full system Ipopt gave, whatever the layers below did
// with it: a diagnostic, at the cost of a matrix-vector product per
// right-hand side.
class TimedSolver : public ForwardingSolver {
public:
    TimedSolver(SmartPtr<SparseSymLinearSolverInterface> inner, ic_profile* profile, bool check)
        : ForwardingSolver(inner), profile_(profile), check_(check) {}

    ESymSolverStatus InitializeStructure(Index dim, Index nonzeros, const Index* ia, const Index* ja) override {
        auto start = std::chrono::steady_clock::now();
        profile_->factored_rows = dim;
        ESymSolverStatus status = inner_->InitializeStructure(dim, nonzeros, ia, ja);
        profile_->symbolic_seconds += seconds_since(start);
        profile_->kkt_rows = dim;
        dim_ = dim;
        nnz_ = nonzeros;
        if (check_) {
            values_.assign(static_cast<size_t>(nonzeros), 0.0);
            rhs_.assign(static_cast<size_t>(dim), 0.0);
            row_norm_.assign(static_cast<size_t>(dim), 0.0);
            residual_.assign(static_cast<size_t>(dim), 0.0);
        }
        return status;
    }

    ESymSolverStatus MultiSolve(bool new_matrix, const Index* ia, const Index* ja, Index nrhs, Number* rhs_vals,
                                bool check_NegEVals, Index numberOfNegEVals) override {
        if (check_) {
            const Number* values = inner_->GetValuesArrayPtr();
            values_.assign(values, values + nnz_);
            // Grows once, at the first call with more right-hand sides than before.
            rhs_.assign(rhs_vals, rhs_vals + static_cast<size_t>(dim_) * static_cast<size_t>(nrhs));
        }
        auto start = std::chrono::steady_clock::now();
        ESymSolverStatus status =
            inner_->MultiSolve(new_matrix, ia, ja, nrhs, rhs_vals, check_NegEVals, numberOfNegEVals);
        double elapsed = seconds_since(start);
        profile_->right_hand_sides += nrhs;
        if (new_matrix) {
            profile_->factorizations += 1;
            profile_->factorization_seconds += elapsed;
        } else {
            profile_->backsolves += 1;
            profile_->backsolve_seconds += elapsed;
        }
        if (check_ && status == SYMSOLVER_SUCCESS) {
            for (Index r = 0; r < nrhs; ++r) Check(ia, ja, rhs_.data() + r * dim_, rhs_vals + r * dim_);
        }
        return status;
    }

private:
    // One triangle of K in Ipopt's triplets (1-based), as the solver has it.
    void Check(const Index* ia, const Index* ja, const Number* b, const Number* x) {
        std::fill(row_norm_.begin(), row_norm_.end(), 0.0);
        for (Index i = 0; i < dim_; ++i) residual_[i] = -b[i];
        for (Index k = 0; k < nnz_; ++k) {
            const Index i = ia[k] - 1, j = ja[k] - 1;
            const Number v = values_[k];
            residual_[i] += v * x[j];
            row_norm_[i] += std::fabs(v);
            if (i != j) {
                residual_[j] += v * x[i];
                row_norm_[j] += std::fabs(v);
            }
        }
        // A NaN must reach the norms: std::max(m, NaN) would drop it.
        auto grow = [](Number& m, Number v) {
            if (!(v <= m)) m = v;
        };
        Number r = 0.0, k_norm = 0.0, x_norm = 0.0, b_norm = 0.0;
        for (Index i = 0; i < dim_; ++i) {
            grow(r, std::fabs(residual_[i]));
            grow(k_norm, row_norm_[i]);
            grow(x_norm, std::fabs(x[i]));
            grow(b_norm, std::fabs(b[i]));
        }
        const Number scale = k_norm * x_norm + b_norm;
        // A NaN anywhere makes the error NaN: counted as the worst there is.
        const Number error = scale > 0.0 ? r / scale : (r == 0.0 ? 0.0 : INFINITY);
        profile_->checked_right_hand_sides += 1;
        if (!(error <= profile_->worst_backward_error)) profile_->worst_backward_error = std::isnan(error) ? INFINITY : error;
    }

    ic_profile* profile_;
    bool check_;
    Index dim_ = 0;
    Index nnz_ = 0;
    std::vector<Number> values_, rhs_, row_norm_, residual_;
};

// MUMPS's analysis orders with SCOTCH for larger systems (here from about
// n = 10,000), and SCOTCH draws on one process-wide random generator: the
// same matrix got different orderings from one solve to the next, hence
// different round-off and, on the degenerate complementarity problems,
// different iterates. The generator is reset before every analysis, and
// the analysis runs under this lock so that no other solve draws from the
// generator between the reset and the ordering. (Ipopt 3.14 serializes
// each MUMPS call itself, mumps_call_mutex in IpMumpsSolverInterface.cpp,
// but not the reset with the call.) It is the only lock a solve takes: the
// multifrontal factorization and everything else run in parallel.
std::mutex mumps_lock;

// SCOTCH_randomSeed and SCOTCH_randomReset, when the MUMPS this process
// links was built with SCOTCH. SCOTCH_Num is 32 or 64 bits by build; a
// small seed passed as 64 bits reads the same either way.
struct ScotchRandom {
    void (*seed)(int64_t) = nullptr;
    void (*reset)() = nullptr;
};

const ScotchRandom& Scotch() {
    static const ScotchRandom scotch = [] {
        ScotchRandom found;
        void* seed = dlsym(RTLD_DEFAULT, "SCOTCH_randomSeed");
        void* reset = dlsym(RTLD_DEFAULT, "SCOTCH_randomReset");
        if (seed != nullptr && reset != nullptr) {
            found.seed = reinterpret_cast<void (*)(int64_t)>(seed);
            found.reset = reinterpret_cast<void (*)()>(reset);
        }
        return found;
    }();
    return scotch;
}

// Holds mumps_lock around every call into MUMPS (its wait is counted), and
// resets SCOTCH's generator before the call that analyzes a new structure.
class SerializedMumps : public ForwardingSolver {
public:
    SerializedMumps(SmartPtr<SparseSymLinearSolverInterface> mumps, ic_profile* profile)
        : ForwardingSolver(mumps), profile_(profile) {}

    ESymSolverStatus InitializeStructure(Index dim, Index nonzeros, const Index* ia, const Index* ja) override {
        std::unique_lock<std::mutex> lock = Lock();
        analyzed_ = false;
        return inner_->InitializeStructure(dim, nonzeros, ia, ja);
    }

    ESymSolverStatus MultiSolve(bool new_matrix, const Index* ia, const Index* ja, Index nrhs, Number* rhs_vals,
                                bool check_NegEVals, Index numberOfNegEVals) override {
        std::unique_lock<std::mutex> lock = Lock();
        if (!analyzed_) {
            const ScotchRandom& scotch = Scotch();
            if (scotch.seed != nullptr) {
                scotch.seed(1);
                scotch.reset();
            }
            analyzed_ = true;
        }
        return inner_->MultiSolve(new_matrix, ia, ja, nrhs, rhs_vals, check_NegEVals, numberOfNegEVals);
    }

private:
    std::unique_lock<std::mutex> Lock() {
        auto start = std::chrono::steady_clock::now();
        std::unique_lock<std::mutex> lock(mumps_lock);
        profile_->mumps_wait_seconds += seconds_since(start);
        return lock;
    }

    ic_profile* profile_;
    bool analyzed_ = false;  // MUMPS analyzes in the first MultiSolve after InitializeStructure
};

// What CondensedSolver's Classify learns from a KKT structure: which
// entries form which block, and the reduced pattern with its scatter maps.
struct Classification {
    struct Product {
        Index row;    // the inequality
        Index left;   // its J_d entries
        Index right;
        Index to;     // the condensed W entry
        bool twice;
    };
    Index dim = 0, nx = 0, mc = 0, md = 0;
    std::vector<Index> ia, ja;  // the key: the full structure
    std::vector<std::vector<Index>> s_diag, d_diag, coupling;
    // The rows of J_d, (x column, entry), laid end to end for the
    // back-solves: row i is jd_flat[jd_start[i] .. jd_start[i + 1]).
    std::vector<std::pair<Index, Index>> jd_flat;
    std::vector<Index> jd_start;
    // Per inequality: its place among the dense ones, kept uncondensed
    // (see kDenseInequality), or -1.
    std::vector<Index> dense_pos;
    Index n_dense = 0;
    std::vector<Index> kept_from, kept_to;
    std::vector<Product> products;
    std::vector<Index> red_row, red_col;
};

ic::StructureCache<Classification>& Classifications() {
    thread_local ic::StructureCache<Classification> cache(ic::kStructureCacheCapacity);
    return cache;
}

// Eliminates the inequality slacks and their multipliers from Ipopt's
// augmented system before MUMPS sees it, and recovers them after.
//
// StdAugSystemSolver orders the system x, s, y_c, y_d. The s block and the
// y_d block are diagonal and couple only through -I, so each inequality i
// gives two 1x1 pivots with known signs: a_i = (Sigma_s + delta_s)_i > 0 and
// e_i = -delta_d - 1 / a_i < 0. What remains is
//     [ W + J_d^T diag(-1/e) J_d   J_c^T  ] [ x   ]
//     [ J_c                       -delta_c] [ y_c ]
// of size n_x + m_c, about half of the full system on a contact transcription
// (every complementarity product, friction cone and gap row is an inequality).
// By Sylvester's law the full inertia is the reduced one plus m_d negatives.
// An inequality with a dense row of J_d (more entries than the
// factorization's dense-row bound) is not condensed: its slack joins x and
// its multiplier y_c, and the factorization treats its row as the dense
// row it is.
// An active inequality (large Sigma_s) puts a large term into W, as in the
// reduced Newton systems of many interior-point codes; Ipopt's iterative
// refinement on the full system recovers the accuracy that may cost.
class CondensedSolver : public ForwardingSolver {
public:
    // With `multifrontal`, the reduced system is factorized by ic_ldl's
    // solver instead of `inner` (which still takes a layout this layer does
    // not recognise).
    CondensedSolver(SmartPtr<SparseSymLinearSolverInterface> inner, ic_profile* profile, bool multifrontal,
                    double pivot_threshold, bool shadow)
        : ForwardingSolver(inner), profile_(profile), multifrontal_(multifrontal), shadow_(shadow) {
        ldl_.SetThreshold(pivot_threshold);
    }

    ESymSolverStatus InitializeStructure(Index dim, Index nonzeros, const Index* ia, const Index* ja) override {
        // The restoration phase hands this solver its own NLP, whose x has
        // the constraint slacks too; its c and d are the original ones, and
        // the matrix is the original problem's size. So n_x follows from dim.
        SmartPtr<const VectorSpace> x_space, c_space, d_space, x_l_space, x_u_space, d_l_space, d_u_space;
        SmartPtr<const MatrixSpace> px_l_space, px_u_space, pd_l_space, pd_u_space, jac_c_space, jac_d_space;
        SmartPtr<const SymMatrixSpace> h_space;
        IpNLP().GetSpaces(x_space, c_space, d_space, x_l_space, px_l_space, x_u_space, px_u_space, d_l_space,
                          pd_l_space, d_u_space, pd_u_space, jac_c_space, jac_d_space, h_space);
        mc_ = c_space->Dim();
        md_ = d_space->Dim();
        nx_ = dim - mc_ - 2 * md_;
        dim_ = dim;
        nnz_ = nonzeros;
        values_.assign(static_cast<size_t>(nonzeros), 0.0);
        if (!Recall(ia, ja) && !Classify(ia, ja)) {
            // Not the layout this solver knows: hand MUMPS the whole system.
            passthrough_ = true;
            return inner_->InitializeStructure(dim, nonzeros, ia, ja);
        }
        passthrough_ = false;
        a_.assign(md_, 0.0);
        g_.assign(md_, 0.0);
        d_.assign(md_, 0.0);
        det_.assign(md_, 0.0);
        t_.assign(2 * static_cast<size_t>(md_), 0.0);
        reduced_rhs_.assign(static_cast<size_t>(Reduced()), 0.0);
        profile_->factored_rows = Reduced();
        DumpPattern();
        mumps_has_structure_ = false;
        factor_in_mumps_ = false;
        if (multifrontal_) {
            ldl_.Analyze(Reduced(), nx_ + c_->n_dense, static_cast<Index>(c_->red_row.size()), c_->red_row.data(), c_->red_col.data());
            reduced_values_.assign(c_->red_row.size(), 0.0);
            return SYMSOLVER_SUCCESS;
        }
        return inner_->InitializeStructure(Reduced(), static_cast<Index>(c_->red_row.size()), c_->red_row.data(),
                                           c_->red_col.data());
    }

    Number* GetValuesArrayPtr() override { return passthrough_ ? inner_->GetValuesArrayPtr() : values_.data(); }

    ESymSolverStatus MultiSolve(bool new_matrix, const Index* ia, const Index* ja, Index nrhs, Number* rhs_vals,
                                bool check_NegEVals, Index numberOfNegEVals) override {
        if (passthrough_) {
            return inner_->MultiSolve(new_matrix, ia, ja, nrhs, rhs_vals, check_NegEVals, numberOfNegEVals);
        }
        // After IncreaseQuality the caller solves again with the matrix it
        // gave before; the better factorization needs its values again,
        // which the caller hands over when asked to call again (as
        // MumpsSolverInterface asks after its own IncreaseQuality).
        if (!new_matrix && quality_raised_) {
            quality_raised_ = false;
            refactorize_ = true;
            return SYMSOLVER_CALL_AGAIN;
        }
        if (new_matrix || refactorize_) {
            refactorize_ = false;
            ESymSolverStatus status = Factorize(check_NegEVals, numberOfNegEVals);
            if (status != SYMSOLVER_SUCCESS) {
                return status;
            }
        }
        const Index nred = Reduced();
        if (static_cast<Index>(reduced_rhs_.size()) < nred * nrhs) {
            reduced_rhs_.resize(static_cast<size_t>(nred * nrhs));
            t_.resize(2 * static_cast<size_t>(md_ * nrhs));
        }
        for (Index r = 0; r < nrhs; ++r) {
            ReduceRhs(rhs_vals + r * dim_, reduced_rhs_.data() + r * nred, t_.data() + 2 * r * md_);
        }
        if (multifrontal_ && !factor_in_mumps_) {
            for (Index r = 0; r < nrhs; ++r) {
                ldl_.Solve(reduced_rhs_.data() + r * nred);
            }
        } else {
            // The factorization is MUMPS's (condensed_factorization mumps,
            // or a fallback below): it was made by the Factorize above.
            ESymSolverStatus status = inner_->MultiSolve(!multifrontal_ && new_matrix, c_->red_row.data(),
                                                         c_->red_col.data(), nrhs, reduced_rhs_.data(),
                                                         check_NegEVals, numberOfNegEVals - eliminated_negatives_);
            if (status != SYMSOLVER_SUCCESS) {
                return status;
            }
        }
        for (Index r = 0; r < nrhs; ++r) {
            Recover(reduced_rhs_.data() + r * nred, t_.data() + 2 * r * md_, rhs_vals + r * dim_);
        }
        return SYMSOLVER_SUCCESS;
    }

    Index NumberOfNegEVals() const override {
        if (passthrough_) return inner_->NumberOfNegEVals();
        const bool mumps = !multifrontal_ || factor_in_mumps_;
        return (mumps ? inner_->NumberOfNegEVals() : ldl_.NegativeEigenvalues()) + eliminated_negatives_;
    }
    // Raises the multifrontal factorization's threshold; once it is at its
    // maximum, MUMPS factorizes every later matrix of this solve, and its
    // own pivot tolerance is raised from then on.
    bool IncreaseQuality() override {
        if (passthrough_ || !multifrontal_ || factor_in_mumps_) {
            return inner_->IncreaseQuality();
        }
        if (!ldl_.IncreaseQuality()) {
            if (mumps_only_) return false;
            mumps_only_ = true;
        }
        quality_raised_ = true;
        return true;
    }
    bool ProvidesInertia() const override { return true; }
    EMatrixFormat MatrixFormat() const override { return Triplet_Format; }
    bool ProvidesDegeneracyDetection() const override { return false; }
    ESymSolverStatus DetermineDependentRows(const Index*, const Index*, std::list<Index>&) override {
        return SYMSOLVER_FATAL_ERROR;
    }

private:
    // The condensed system: x, the dense inequalities' slacks, y_c, their
    // multipliers (constraint rows from nx + n_dense on).
    Index Reduced() const { return nx_ + mc_ + 2 * c_->n_dense; }

    enum Block { X, S, C, D };
    Block BlockOf(Index i) const {
        if (i < nx_) return X;
        if (i < nx_ + md_) return S;
        if (i < nx_ + md_ + mc_) return C;
        return D;
    }

    // Takes the classification of this exact structure from the cache.
    bool Recall(const Index* ia, const Index* ja) {
        if (MatrixFormatMismatch()) return false;
        c_ = Classifications().Find([&](const Classification& k) {
            return k.dim == dim_ && k.nx == nx_ && k.mc == mc_ && k.md == md_ && static_cast<Index>(k.ia.size()) == nnz_ &&
                   std::equal(ia, ia + nnz_, k.ia.begin()) && std::equal(ja, ja + nnz_, k.ja.begin());
        });
        return c_ != nullptr;
    }

    // Sorts the entries of the triplet (1-based, either triangle) into the
    // blocks above and builds the reduced pattern with its scatter maps.
    bool Classify(const Index* ia, const Index* ja) {
        if (md_ == 0 || nx_ <= 0 || MatrixFormatMismatch()) {
            return false;
        }
        auto built = std::make_shared<Classification>();
        Classification& cls = *built;
        cls.dim = dim_;
        cls.nx = nx_;
        cls.mc = mc_;
        cls.md = md_;
        cls.ia.assign(ia, ia + nnz_);
        cls.ja.assign(ja, ja + nnz_);
        cls.s_diag.assign(md_, {});
        cls.d_diag.assign(md_, {});
        cls.coupling.assign(md_, {});
        // An inequality whose row of J_d has more entries than this stays in
        // the system with its slack and multiplier: condensed, every pair of
        // its entries would meet in W (k^2 / 2 of them, a dense block of the
        // factorization). The bound is the one the factorization sets for a
        // dense row.
        const double dense_limit = std::max(16.0, 10.0 * std::sqrt(static_cast<double>(nx_)));
        {
            std::vector<Index> length(static_cast<size_t>(md_), 0);
            for (Index k = 0; k < nnz_; ++k) {
                Index r = ia[k] - 1, c = ja[k] - 1;
                if (r > c) std::swap(r, c);
                if (BlockOf(r) == X && BlockOf(c) == D) length[c - nx_ - md_ - mc_] += 1;
            }
            cls.dense_pos.assign(static_cast<size_t>(md_), -1);
            cls.n_dense = 0;
            size_t products = 0;
            for (Index i = 0; i < md_; ++i) {
                if (static_cast<double>(length[i]) > dense_limit) {
                    cls.dense_pos[i] = cls.n_dense++;
                } else {
                    products += static_cast<size_t>(length[i]) * (static_cast<size_t>(length[i]) + 1) / 2;
                }
            }
            // The condensed entries are numbered by Index (int): a system
            // beyond it goes to MUMPS whole.
            if (products + static_cast<size_t>(nnz_) > static_cast<size_t>(std::numeric_limits<Index>::max() / 2)) {
                return false;
            }
        }
        const Index n_dense = cls.n_dense;
        std::vector<std::vector<std::pair<Index, Index>>> jd_rows(static_cast<size_t>(md_));  // (x column, entry)
        // The reduced entries, (row, col) 0-based with row <= col, numbered
        // in the order they first occur: every occurrence is listed first,
        // then grouped by row to find each distinct pair's first one.
        std::vector<Index> occurrence_row, occurrence_col;
        auto entry = [&](Index r, Index c) {
            if (r > c) std::swap(r, c);
            occurrence_row.push_back(r);
            occurrence_col.push_back(c);
            return static_cast<Index>(occurrence_row.size() - 1);
        };
        cls.kept_from.clear();
        cls.kept_to.clear();
        for (Index k = 0; k < nnz_; ++k) {
            Index r = ia[k] - 1, c = ja[k] - 1;
            if (r > c) std::swap(r, c);
            Block br = BlockOf(r), bc = BlockOf(c);
            // x, the dense slacks, y_c, the dense multipliers.
            auto reduced_index = [&](Index i) -> Index {
                switch (BlockOf(i)) {
                    case X: return i;
                    case S: return nx_ + cls.dense_pos[i - nx_];
                    case C: return n_dense + i - md_;
                    case D: return nx_ + n_dense + mc_ + cls.dense_pos[i - nx_ - md_ - mc_];
                }
                return -1;
            };
            auto dense = [&](Index i, Block b) {
                return (b == S && cls.dense_pos[i - nx_] >= 0) || (b == D && cls.dense_pos[i - nx_ - md_ - mc_] >= 0);
            };
            const bool kept = (br == X || br == C || dense(r, br)) && (bc == X || bc == C || dense(c, bc));
            if (kept) {
                // Of a dense inequality's rows, only its diagonals, the
                // slack's coupling to its own multiplier and J_d's row are
                // entries of Ipopt's layout.
                const bool sd = br == S || br == D || bc == S || bc == D;
                const bool layout = !sd || ((br == S || br == D) && br == bc && r == c) ||
                                    (br == S && bc == D && r - nx_ == c - nx_ - md_ - mc_) || (br == X && bc == D);
                if (!layout) return false;
                cls.kept_from.push_back(k);
                cls.kept_to.push_back(entry(reduced_index(r), reduced_index(c)));
            } else if (br == S && bc == S) {
                if (r != c) return false;
                cls.s_diag[r - nx_].push_back(k);
            } else if (br == D && bc == D) {
                if (r != c) return false;
                cls.d_diag[r - nx_ - md_ - mc_].push_back(k);
            } else if (br == S && bc == D) {
                if (r - nx_ != c - nx_ - md_ - mc_) return false;
                cls.coupling[r - nx_].push_back(k);
            } else if (br == X && bc == D) {
                jd_rows[c - nx_ - md_ - mc_].push_back({r, k});
            } else {
                return false;
            }
        }
        // Every pair of x entries in one row of J_d meets in the condensed W.
        cls.products.clear();
        for (Index i = 0; i < md_; ++i) {
            if (cls.dense_pos[i] >= 0) continue;
            auto& row = jd_rows[i];
            for (size_t a = 0; a < row.size(); ++a) {
                for (size_t b = a; b < row.size(); ++b) {
                    cls.products.push_back({i, row[a].second, row[b].second, entry(row[a].first, row[b].first),
                                         row[a].first == row[b].first && a != b});
                }
            }
        }
        // Until here cls.kept_to and cls.products hold occurrences; now entries.
        const Index nred = nx_ + mc_ + 2 * n_dense;
        const size_t count = occurrence_row.size();
        std::vector<Index> row_start(static_cast<size_t>(nred) + 1, 0);  // occurrences by row, in order
        for (Index r : occurrence_row) row_start[r + 1] += 1;
        for (Index r = 0; r < nred; ++r) row_start[r + 1] += row_start[r];
        std::vector<Index> by_row(count);
        {
            std::vector<Index> next(row_start.begin(), row_start.end() - 1);
            for (size_t k = 0; k < count; ++k) by_row[next[occurrence_row[k]]++] = static_cast<Index>(k);
        }
        std::vector<Index> first_of(count);       // occurrence -> the pair's first occurrence
        std::vector<char> is_first(count, 0);
        std::vector<Index> first_in_row(static_cast<size_t>(nred), -1);  // column -> first occurrence, this row
        for (Index r = 0; r < nred; ++r) {
            for (Index t = row_start[r]; t < row_start[r + 1]; ++t) {
                const Index k = by_row[t];
                Index& first = first_in_row[occurrence_col[k]];
                if (first < 0) {
                    first = k;
                    is_first[k] = 1;
                }
                first_of[k] = first;
            }
            for (Index t = row_start[r]; t < row_start[r + 1]; ++t) first_in_row[occurrence_col[by_row[t]]] = -1;
        }
        std::vector<Index> number(count, -1);  // first occurrence -> entry
        Index entries = 0;
        for (size_t k = 0; k < count; ++k) {
            if (is_first[k]) number[k] = entries++;
        }
        cls.red_row.assign(static_cast<size_t>(entries), 0);
        cls.red_col.assign(static_cast<size_t>(entries), 0);
        for (size_t k = 0; k < count; ++k) {
            if (!is_first[k]) continue;
            cls.red_row[number[k]] = occurrence_row[k] + 1;
            cls.red_col[number[k]] = occurrence_col[k] + 1;
        }
        for (Index& to : cls.kept_to) to = number[first_of[to]];
        for (Classification::Product& p : cls.products) p.to = number[first_of[p.to]];
        cls.jd_start.assign(1, 0);
        cls.jd_flat.clear();
        for (const auto& row : jd_rows) {
            cls.jd_flat.insert(cls.jd_flat.end(), row.begin(), row.end());
            cls.jd_start.push_back(static_cast<Index>(cls.jd_flat.size()));
        }
        c_ = built;
        Classifications().Insert(c_);
        return true;
    }

    bool MatrixFormatMismatch() const { return inner_->MatrixFormat() != Triplet_Format; }

    // IC_DUMP_CONDENSED_PATTERN=FILE appends every condensed structure to
    // FILE ("n n_primal nnz", then the 1-based (row, col) pairs, one line
    // each): the real matrices for the ordering benchmark
    // (ipopt-sys/cpp/tests/ordering.sh).
    void DumpPattern() const {
        const char* path = std::getenv("IC_DUMP_CONDENSED_PATTERN");
        if (path == nullptr || *path == '\0') return;
        std::FILE* out = std::fopen(path, "a");
        if (out == nullptr) return;
        std::fprintf(out, "%d %d %zu\n", static_cast<int>(Reduced()), static_cast<int>(nx_ + c_->n_dense), c_->red_row.size());
        for (size_t k = 0; k < c_->red_row.size(); ++k) std::fprintf(out, "%d %d\n", c_->red_row[k], c_->red_col[k]);
        std::fclose(out);
    }

    static Number Sum(const std::vector<Index>& entries, const std::vector<Number>& values) {
        Number total = 0.0;
        for (Index k : entries) total += values[k];
        return total;
    }

    // Condenses the matrix and factorizes what remains. The multifrontal
    // factorization's answer is taken only when it vouches for it; MUMPS
    // factorizes the same condensed matrix instead (counted by cause) when
    // it found no pivot stable enough (Unstable), when it had to take a weak
    // pivot (the root's last resort, far below its threshold), and for the
    // rest of the solve once IncreaseQuality is exhausted.
    ESymSolverStatus Factorize(bool check_NegEVals, Index numberOfNegEVals) {
        ESymSolverStatus status = Condense();
        if (status != SYMSOLVER_SUCCESS) {
            return status;
        }
        if (check_NegEVals && numberOfNegEVals < eliminated_negatives_) {
            return SYMSOLVER_WRONG_INERTIA;
        }
        if (!multifrontal_) {
            return SYMSOLVER_SUCCESS;  // MUMPS factorizes in the solve that follows
        }
        factor_in_mumps_ = false;
        long* cause = &profile_->fallback_quality;
        if (!mumps_only_) {
            switch (ldl_.Factorize(reduced_values_.data())) {
                case ic::MultifrontalLdl::Status::Ok:
                    profile_->delayed_pivots += ldl_.DelayedPivots();
                    profile_->relaxed_pivots += ldl_.RelaxedPivots();
                    cause = ldl_.WeakPivots() > 0 ? &profile_->fallback_weak : nullptr;
                    break;
                case ic::MultifrontalLdl::Status::Singular:
                    // Zero to working precision: Ipopt perturbs the matrix,
                    // as it should. (MUMPS, which does not look for null
                    // pivots as Ipopt sets it up, takes most such matrices
                    // with a pivot of round-off size and counts its sign:
                    // shadow mode counts those apart.)
                    profile_->singular += 1;
                    if (shadow_) Shadow(true);
                    return SYMSOLVER_SINGULAR;
                case ic::MultifrontalLdl::Status::Unstable:
                    cause = &profile_->fallback_unstable;
                    break;
                case ic::MultifrontalLdl::Status::NonFinite:
                    // Not a matrix a perturbation could mend: Ipopt
                    // stops with an error in the step computation.
                    return SYMSOLVER_FATAL_ERROR;
            }
        }
        if (cause == nullptr) {
            if (shadow_) Shadow(false);
            if (check_NegEVals && ldl_.NegativeEigenvalues() + eliminated_negatives_ != numberOfNegEVals) {
                return SYMSOLVER_WRONG_INERTIA;
            }
            return SYMSOLVER_SUCCESS;
        }
        *cause += 1;
        factor_in_mumps_ = true;
        return FactorizeWithMumps(check_NegEVals, numberOfNegEVals - eliminated_negatives_);
    }

    // MUMPS factorizes the condensed matrix as it stands in reduced_values_
    // (the structure is handed over the first time). MUMPS factorizes in a
    // solve: it gets a zero right-hand side.
    ESymSolverStatus FactorizeWithMumps(bool check_NegEVals, Index numberOfNegEVals) {
        const Index nred = Reduced();
        const Index nnz = static_cast<Index>(c_->red_row.size());
        if (!mumps_has_structure_) {
            ESymSolverStatus status = inner_->InitializeStructure(nred, nnz, c_->red_row.data(), c_->red_col.data());
            if (status != SYMSOLVER_SUCCESS) {
                return status;
            }
            mumps_has_structure_ = true;
        }
        std::memcpy(inner_->GetValuesArrayPtr(), reduced_values_.data(), sizeof(Number) * static_cast<size_t>(nnz));
        zero_rhs_.assign(static_cast<size_t>(nred), 0.0);
        return inner_->MultiSolve(true, c_->red_row.data(), c_->red_col.data(), 1, zero_rhs_.data(), check_NegEVals,
                                  numberOfNegEVals);
    }

    // Shadow mode: MUMPS factorizes every matrix the multifrontal
    // factorization accepted or found singular as well. On the accepted
    // ones the inertias are compared; a singular verdict that MUMPS did not
    // share is counted apart. The multifrontal factor is the one used.
    void Shadow(bool singular) {
        profile_->shadow_factorizations += 1;
        ESymSolverStatus status = FactorizeWithMumps(false, 0);
        if (singular) {
            profile_->shadow_singular_disputed += status != SYMSOLVER_SINGULAR;
        } else if (status != SYMSOLVER_SUCCESS || inner_->NumberOfNegEVals() != ldl_.NegativeEigenvalues()) {
            profile_->shadow_mismatches += 1;
        }
    }

    // Each inequality i contributes the 2x2 block B_i = [a g; g d] in
    // (s_i, y_d,i) (a = Sigma_s + delta_s, g = -1, d = -delta_d), coupled
    // to x through J_d's row. Its Schur complement puts J_d^T (-a / det) J_d
    // into W, and (s, y_d) are recovered through B_i's inverse: dividing by
    // a, as eliminating s first would, loses digits when an inactive
    // inequality's a is tiny (relative error 1e-4 at a = 1e-10), B_i's
    // determinant stays near -1 there.
    ESymSolverStatus Condense() {
        eliminated_negatives_ = 0;
        for (Index i = 0; i < md_; ++i) {
            if (c_->dense_pos[i] >= 0) continue;  // factorized with the rest
            Number a = Sum(c_->s_diag[i], values_);
            Number g = Sum(c_->coupling[i], values_);
            Number d = Sum(c_->d_diag[i], values_);
            Number det = a * d - g * g;
            if (!(det != 0.0) || !std::isfinite(det)) {
                return SYMSOLVER_SINGULAR;
            }
            eliminated_negatives_ += det < 0.0 ? 1 : (a < 0.0 ? 2 : 0);
            a_[i] = a;
            g_[i] = g;
            d_[i] = d;
            det_[i] = det;
        }
        Number* reduced = multifrontal_ ? reduced_values_.data() : inner_->GetValuesArrayPtr();
        std::fill(reduced, reduced + c_->red_row.size(), 0.0);
        for (size_t k = 0; k < c_->kept_from.size(); ++k) {
            reduced[c_->kept_to[k]] += values_[c_->kept_from[k]];
        }
        for (const Classification::Product& p : c_->products) {
            Number v = values_[p.left] * values_[p.right] * (-a_[p.row] / det_[p.row]);
            // A diagonal product counted from two duplicates of one entry is
            // the symmetric pair (a, b) and (b, a): count it twice.
            reduced[p.to] += p.twice ? 2.0 * v : v;
        }
        return SYMSOLVER_SUCCESS;
    }

    // t receives, per inequality, B_i^-1 (r_s, r_d): the (s, y_d) of this
    // right-hand side before J_d x is known.
    void ReduceRhs(const Number* full, Number* reduced, Number* t) {
        const Number* rx = full;
        const Number* rs = full + nx_;
        const Number* rc = full + nx_ + md_;
        const Number* rd = full + nx_ + md_ + mc_;
        const Index n_dense = c_->n_dense;
        std::memcpy(reduced, rx, sizeof(Number) * static_cast<size_t>(nx_));
        std::memcpy(reduced + nx_ + n_dense, rc, sizeof(Number) * static_cast<size_t>(mc_));
        for (Index i = 0; i < md_; ++i) {
            const Index p = c_->dense_pos[i];
            if (p >= 0) {
                reduced[nx_ + p] = rs[i];
                reduced[nx_ + n_dense + mc_ + p] = rd[i];
                continue;
            }
            const Number s0 = (d_[i] * rs[i] - g_[i] * rd[i]) / det_[i];
            const Number y0 = (a_[i] * rd[i] - g_[i] * rs[i]) / det_[i];
            t[2 * i] = s0;
            t[2 * i + 1] = y0;
            for (Index k = c_->jd_start[i]; k < c_->jd_start[i + 1]; ++k) {
                reduced[c_->jd_flat[k].first] -= values_[c_->jd_flat[k].second] * y0;
            }
        }
    }

    // (s, y_d) = B_i^-1 (r_s, r_d - J_d x) = t_i - B_i^-1 (0, J_d x).
    void Recover(const Number* reduced, const Number* t, Number* full) {
        Number* s = full + nx_;
        Number* y_d = full + nx_ + md_ + mc_;
        const Index n_dense = c_->n_dense;
        for (Index i = 0; i < md_; ++i) {
            const Index p = c_->dense_pos[i];
            if (p >= 0) {
                s[i] = reduced[nx_ + p];
                y_d[i] = reduced[nx_ + n_dense + mc_ + p];
                continue;
            }
            Number jx = 0.0;
            for (Index k = c_->jd_start[i]; k < c_->jd_start[i + 1]; ++k) {
                jx += values_[c_->jd_flat[k].second] * reduced[c_->jd_flat[k].first];
            }
            s[i] = t[2 * i] + g_[i] * jx / det_[i];
            y_d[i] = t[2 * i + 1] - a_[i] * jx / det_[i];
        }
        std::memcpy(full, reduced, sizeof(Number) * static_cast<size_t>(nx_));
        std::memcpy(full + nx_ + md_, reduced + nx_ + n_dense, sizeof(Number) * static_cast<size_t>(mc_));
    }

    ic_profile* profile_;
    bool multifrontal_;
    bool shadow_;
    ic::MultifrontalLdl ldl_;
    std::vector<Number> reduced_values_;
    Index nx_ = 0, mc_ = 0, md_ = 0, dim_ = 0, nnz_ = 0;
    bool passthrough_ = true;
    Index eliminated_negatives_ = 0;
    bool mumps_has_structure_ = false;  // MUMPS holds the condensed structure (fallbacks, shadow mode)
    bool factor_in_mumps_ = false;      // the current factorization is MUMPS's
    bool mumps_only_ = false;           // IncreaseQuality is exhausted for the multifrontal one
    bool quality_raised_ = false;       // IncreaseQuality since the last factorization
    bool refactorize_ = false;          // the next call factorizes even without a new matrix
    std::vector<Number> values_;
    std::shared_ptr<const Classification> c_;
    std::vector<Number> a_, g_, d_, det_, t_, reduced_rhs_, zero_rhs_;
};

// Ipopt factorizes every iteration's KKT matrix first without a Hessian
// perturbation, and only after that attempt reports wrong inertia with the
// last iteration's perturbation reduced. On a nonconvex transcription the
// first attempt fails nearly every iteration, so about half the
// factorizations are thrown away. This layer answers "wrong inertia" for
// that first attempt, without factorizing, when the last iteration's first
// attempt failed too. It still tries it for real after kFirstProbe
// iterations, then after twice as many each time that fails again (up to
// kLastProbe), so a convex stretch is noticed. What Ipopt then factorizes
// is a matrix it would have gone on to anyway: the perturbation it picks
// for the second attempt, which gives the right inertia or is raised as
// usual.
class PerturbationMemory : public ForwardingSolver {
public:
    static constexpr int kFirstProbe = 4;
    static constexpr int kLastProbe = 32;

    PerturbationMemory(SmartPtr<SparseSymLinearSolverInterface> inner, ic_profile* profile)
        : ForwardingSolver(inner), profile_(profile) {}

    bool InitializeImpl(const OptionsList& options, const std::string& prefix) override {
        first_attempt_ = true;
        last_first_failed_ = false;
        since_probe_ = 0;
        probe_every_ = kFirstProbe;
        return ForwardingSolver::InitializeImpl(options, prefix);
    }

    ESymSolverStatus MultiSolve(bool new_matrix, const Index* ia, const Index* ja, Index nrhs, Number* rhs_vals,
                                bool check_NegEVals, Index numberOfNegEVals) override {
        if (!new_matrix || !check_NegEVals) {
            return inner_->MultiSolve(new_matrix, ia, ja, nrhs, rhs_vals, check_NegEVals, numberOfNegEVals);
        }
        const bool first = first_attempt_;
        first_attempt_ = false;
        if (first && last_first_failed_ && since_probe_ + 1 < probe_every_) {
            since_probe_ += 1;
            profile_->skipped_attempts += 1;
            return SYMSOLVER_WRONG_INERTIA;
        }
        ESymSolverStatus status =
            inner_->MultiSolve(new_matrix, ia, ja, nrhs, rhs_vals, check_NegEVals, numberOfNegEVals);
        if (first) {
            since_probe_ = 0;
            bool failed = status == SYMSOLVER_WRONG_INERTIA;
            probe_every_ = failed && last_first_failed_ ? std::min(2 * probe_every_, kLastProbe) : kFirstProbe;
            last_first_failed_ = failed;
        }
        if (status == SYMSOLVER_SUCCESS) {
            first_attempt_ = true;
        }
        return status;
    }

private:
    ic_profile* profile_;
    bool first_attempt_ = true;       // the next factorization is an iteration's first
    bool last_first_failed_ = false;  // the last first attempt had the wrong inertia
    int since_probe_ = 0;             // first attempts skipped since one was made
    int probe_every_ = kFirstProbe;
};

class CallbackTnlp : public TNLP {
public:
    CallbackTnlp(const ic_callbacks& cb, ic_user_data user_data, ic_solution* solution)
        : cb_(cb), user_data_(user_data), solution_(solution) {}

    bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) override {
        style = C_STYLE;
        return cb_.sizes(&n, &m, &nnz_jac_g, &nnz_h_lag, user_data_) != 0;
    }

    bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l, Number* g_u) override {
        return cb_.bounds(n, x_l, x_u, m, g_l, g_u, user_data_) != 0;
    }

    bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* z_l, Number* z_u, Index m,
                            bool init_lambda, Number* lambda) override {
        return cb_.init(n, init_x, x, init_z, z_l, z_u, m, init_lambda, lambda, user_data_) != 0;
    }

    bool eval_f(Index n, const Number* x, bool new_x, Number& obj_value) override {
        return cb_.eval_f(n, x, new_x, &obj_value, user_data_) != 0;
    }

    bool eval_grad_f(Index n, const Number* x, bool new_x, Number* grad_f) override {
        return cb_.eval_grad_f(n, x, new_x, grad_f, user_data_) != 0;
    }

    bool eval_g(Index n, const Number* x, bool new_x, Index m, Number* g) override {
        return cb_.eval_g(n, x, new_x, m, g, user_data_) != 0;
    }

    bool eval_jac_g(Index n, const Number* x, bool new_x, Index m, Index nele_jac, Index* i_row, Index* j_col,
                    Number* values) override {
        return cb_.eval_jac_g(n, x, new_x, m, nele_jac, i_row, j_col, values, user_data_) != 0;
    }

    bool eval_h(Index n, const Number* x, bool new_x, Number obj_factor, Index m, const Number* lambda,
                bool new_lambda, Index nele_hess, Index* i_row, Index* j_col, Number* values) override {
        return cb_.eval_h(n, x, new_x, obj_factor, m, lambda, new_lambda, nele_hess, i_row, j_col, values,
                          user_data_) != 0;
    }

    bool intermediate_callback(AlgorithmMode mode, Index iter, Number obj_value, Number inf_pr, Number inf_du,
                               Number mu, Number d_norm, Number regularization_size, Number alpha_du,
                               Number alpha_pr, Index ls_trials, const IpoptData*,
                               IpoptCalculatedQuantities* ip_cq) override {
        if (cb_.intermediate == nullptr) {
            return true;
        }
        // In the restoration phase ip_cq is the restoration problem's, whose
        // constraints are not the original ones.
        const Number constr_viol = (mode == RegularMode && ip_cq != nullptr)
                                       ? ip_cq->unscaled_curr_nlp_constraint_violation(NORM_MAX)
                                       : inf_pr;
        return cb_.intermediate(static_cast<ic_index>(mode), iter, obj_value, inf_pr, constr_viol, inf_du, mu, d_norm,
                                regularization_size, alpha_du, alpha_pr, ls_trials, user_data_) != 0;
    }

    void finalize_solution(SolverReturn, Index n, const Number* x, const Number* z_l, const Number* z_u, Index m,
                           const Number* g, const Number* lambda, Number obj_value, const IpoptData*,
                           IpoptCalculatedQuantities*) override {
        copy(solution_->x, x, n);
        copy(solution_->z_l, z_l, n);
        copy(solution_->z_u, z_u, n);
        copy(solution_->g, g, m);
        copy(solution_->lambda, lambda, m);
        solution_->objective = obj_value;
        solution_->finalized = 1;
    }

private:
    static void copy(Number* to, const Number* from, Index len) {
        if (to != nullptr && from != nullptr && len > 0) {
            std::memcpy(to, from, sizeof(Number) * static_cast<size_t>(len));
        }
    }

    ic_callbacks cb_;
    ic_user_data user_data_;
    ic_solution* solution_;
};

bool is_mumps(const char* value) {
    return std::strcmp(value, "mumps") == 0;
}

}  // namespace

// ic_blas.cpp's level-1 BLAS must be what Ipopt links: referencing it from
// here loads it with the C interface.
extern "C" int ic_blas_linked;

struct ic_problem {
    SmartPtr<IpoptApplication> app;
    bool mumps = true;
    bool condense = true;
    bool remember_perturbation = true;
    bool multifrontal = true;
    bool shadow = false;
    bool check_solves = false;
    double multifrontal_pivtol = 1e-6;
};

extern "C" {

ic_problem* ic_problem_new(void) {
    if (ic_blas_linked != 1) return nullptr;
    try {
        // Ipopt's registry of its few hundred options is the same for every
        // application; building it is most of what a new one costs (a
        // continuation makes one per stage), so it is built once per
        // thread. Once per thread, not per process: every application
        // holds SmartPtrs into it, and Ipopt's reference counts are plain
        // integers, so two threads sharing one registry would race on them
        // with every option look-up. It lives as long as its thread.
        thread_local SmartPtr<RegisteredOptions> registered = [] {
            SmartPtr<RegisteredOptions> made = new RegisteredOptions();
            IpoptApplication::RegisterAllIpoptOptions(made);
            made->SetRegisteringCategory("Mumps Linear Solver");
            MumpsSolverInterface::RegisterOptions(made);
            return made;
        }();
        // What IpoptApplication's default constructor sets up besides.
        SmartPtr<Journalist> journalist = new Journalist();
        SmartPtr<Journal> console = journalist->AddFileJournal("console", "stdout", J_ITERSUMMARY);
        console->SetPrintLevel(J_DBG, J_NONE);
        SmartPtr<OptionsList> options = new OptionsList(registered, journalist);
        ic_problem* problem = new ic_problem;
        problem->app = new IpoptApplication(registered, options, journalist);
        problem->app->Options()->SetStringValue("linear_solver", "custom");
        return problem;
    } catch (...) {
        return nullptr;
    }
}

void ic_problem_free(ic_problem* problem) {
    delete problem;
}

ic_bool ic_add_str_option(ic_problem* problem, const char* name, const char* value) {
    try {
        // This library's own options, not Ipopt's.
        bool* own = std::strcmp(name, "perturbation_memory") == 0     ? &problem->remember_perturbation
                    : std::strcmp(name, "inequality_condensing") == 0 ? &problem->condense
                    : std::strcmp(name, "multifrontal_shadow") == 0   ? &problem->shadow
                    : std::strcmp(name, "linear_solve_check") == 0    ? &problem->check_solves
                                                                      : nullptr;
        if (std::strcmp(name, "condensed_factorization") == 0) {
            bool multifrontal = std::strcmp(value, "multifrontal") == 0;
            if (!multifrontal && std::strcmp(value, "mumps") != 0) {
                return 0;
            }
            problem->multifrontal = multifrontal;
            return 1;
        }
        if (own != nullptr) {
            bool yes = std::strcmp(value, "yes") == 0;
            if (!yes && std::strcmp(value, "no") != 0) {
                return 0;
            }
            *own = yes;
            return 1;
        }
        // `mumps` is Ipopt's `custom` with MUMPS handed in; `custom` itself
        // has no solver behind it here.
        if (std::strcmp(name, "linear_solver") == 0) {
            problem->mumps = is_mumps(value);
            if (problem->mumps) {
                return problem->app->Options()->SetStringValue(name, "custom");
            }
        }
        return problem->app->Options()->SetStringValue(name, value);
    } catch (...) {
        return 0;
    }
}

ic_bool ic_add_int_option(ic_problem* problem, const char* name, ic_index value) {
    try {
        return problem->app->Options()->SetIntegerValue(name, value);
    } catch (...) {
        return 0;
    }
}

ic_bool ic_add_num_option(ic_problem* problem, const char* name, ic_number value) {
    try {
        if (std::strcmp(name, "multifrontal_pivtol") == 0) {
            if (!(value > 0.0 && value < 1.0)) {
                return 0;
            }
            problem->multifrontal_pivtol = value;
            return 1;
        }
        return problem->app->Options()->SetNumericValue(name, value);
    } catch (...) {
        return 0;
    }
}

int ic_solve(ic_problem* problem, const ic_callbacks* callbacks, ic_user_data user_data, ic_solution* solution,
             ic_profile* profile) {
    ic_profile scratch;
    ic_profile* stats = profile != nullptr ? profile : &scratch;
    std::memset(stats, 0, sizeof(ic_profile));
    solution->finalized = 0;
    int status = static_cast<int>(Internal_Error);
    try {
        // An empty file name: options come from the caller only.
        ApplicationReturnStatus init = problem->app->Initialize(std::string(""));
        if (init != Solve_Succeeded) {
            return static_cast<int>(init);
        }
        SmartPtr<TNLP> tnlp = new CallbackTnlp(*callbacks, user_data, solution);
        SmartPtr<NLP> nlp = new TNLPAdapter(tnlp, ConstPtr(problem->app->Jnlst()));
        SmartPtr<AlgorithmBuilder> builder;
        if (problem->mumps) {
            SmartPtr<SparseSymLinearSolverInterface> mumps = new SerializedMumps(new MumpsSolverInterface(), stats);
            if (problem->condense) {
                mumps = new CondensedSolver(mumps, stats, problem->multifrontal, problem->multifrontal_pivtol,
                                            problem->shadow);
            }
            SmartPtr<SparseSymLinearSolverInterface> timed = new TimedSolver(mumps, stats, problem->check_solves);
            if (problem->remember_perturbation) {
                timed = new PerturbationMemory(timed, stats);
            }
            SmartPtr<SymLinearSolver> linear = new TSymLinearSolver(timed, nullptr);
            SmartPtr<AugSystemSolver> augmented = new StdAugSystemSolver(*linear);
            builder = new AlgorithmBuilder(augmented, "mumps");
        } else {
            builder = new AlgorithmBuilder();
        }
        status = static_cast<int>(problem->app->OptimizeNLP(nlp, builder));
    } catch (const std::bad_alloc&) {
        status = static_cast<int>(Insufficient_Memory);
    } catch (...) {
        status = static_cast<int>(NonIpopt_Exception_Thrown);
    }
    return status;
}

const char* ic_ipopt_version(void) {
    return IPOPT_VERSION;
}

int ic_ldl_solve(ic_index n, ic_index n_primal, ic_index nnz, const ic_index* rows, const ic_index* cols,
                 const ic_number* values, ic_number pivtol, ic_index nrhs, ic_number* rhs, ic_index* negatives) {
    if (n <= 0 || n_primal < 0 || n_primal > n || nnz < 0 || nrhs < 0 || !(pivtol > 0.0 && pivtol < 1.0)) {
        return -1;
    }
    for (ic_index k = 0; k < nnz; ++k) {
        if (rows[k] < 1 || rows[k] > n || cols[k] < 1 || cols[k] > n) return -1;
    }
    try {
        ic::MultifrontalLdl ldl;
        ldl.SetThreshold(pivtol);
        ldl.Analyze(n, n_primal, nnz, rows, cols);
        switch (ldl.Factorize(values)) {
            case ic::MultifrontalLdl::Status::Ok:
                break;
            case ic::MultifrontalLdl::Status::Singular:
                return 1;
            case ic::MultifrontalLdl::Status::Unstable:
                return 2;
            case ic::MultifrontalLdl::Status::NonFinite:
                return -1;
        }
        for (ic_index r = 0; r < nrhs; ++r) ldl.Solve(rhs + static_cast<size_t>(r) * n);
        *negatives = ldl.NegativeEigenvalues();
        return 0;
    } catch (...) {
        return -1;
    }
}

void ic_ldl_forget_analyses(void) {
    ic::MultifrontalLdl::ForgetAnalyses();
    Classifications().Clear();
}

}  // extern "C"
