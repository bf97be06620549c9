// A multifrontal LDL^T with threshold pivoting for the condensed KKT
// systems of ic_ipopt.cpp, an alternative to MUMPS for them.
//
// The systems are small (one to ten thousand rows) and their fronts are a
// few dozen rows, so MUMPS spends most of a factorization on per-front and
// per-call bookkeeping rather than arithmetic. This solver does what MUMPS
// does for a symmetric indefinite matrix, with less around it:
// - a minimum-degree order, with dense rows (a transcription's shared time
//   step) put last;
// - supernodes, fronts and every index map built once per structure;
// - in each front, 1x1 and 2x2 pivots chosen by the usual threshold test
//   (a pivot's multipliers bounded by 1/u), and the pivots that fail it
//   delayed to the parent front, as MUMPS and MA57 do;
// - the inertia counted from D.
#ifndef IC_LDL_HPP
#define IC_LDL_HPP

#include <vector>

namespace ic {

class MultifrontalLdl {
public:
    // The pattern: `nnz` entries (rows[k], cols[k]), 1-based, either
    // triangle, duplicates allowed (they add up). Rows from n_primal on are
    // constraint rows (of a KKT system); n_primal = n when there are none.
    void Analyze(int n, int n_primal, int nnz, const int* rows, const int* cols);

    // Singular: what was left to factorize is zero to working precision
    // (every entry below the pivot cut-off), as a rank-deficient J_c with
    // delta_c = 0 leaves it: the matrix is singular.
    // Unstable: pivots were left above the cut-off, but none passed even
    // the last-resort threshold: this factorization cannot tell.
    // NonFinite: a value of the matrix is NaN or infinite; a factor made
    // from it would vouch for nothing, so it is refused before any work.
    enum class Status { Ok, Singular, Unstable, NonFinite };

    // Factorizes the matrix with these values, one per entry of the pattern.
    Status Factorize(const double* values);

    // After an Ok factorization: the number of negative eigenvalues.
    int NegativeEigenvalues() const { return negatives_; }

    // Solves A x = b in place.
    void Solve(double* b);

    // The pivot threshold u: a pivot's multipliers are at most 1/u.
    void SetThreshold(double u) { threshold_ = u; }

    // Raises the pivot threshold (as Ipopt does MUMPS's pivtol); false when
    // it is at its maximum already.
    bool IncreaseQuality();

    // Pivots delayed to a parent front in the last factorization.
    int DelayedPivots() const { return delayed_; }

    // Pivots of the last factorization taken below the threshold u: at the
    // relaxed one (a row delayed twice, or a root front that found none at
    // u), whose multipliers stay below 100/u; and of those, the weak ones,
    // the root's last resort, whose multipliers may reach 1e8/u: a factor
    // with a weak pivot is not vouched for.
    int RelaxedPivots() const { return relaxed_; }
    int WeakPivots() const { return weak_; }

    // The threshold now (SetThreshold, raised by IncreaseQuality).
    double Threshold() const { return threshold_; }

    // Empties the process-wide cache of analyses (see Analyze), so the next
    // factorization of each structure orders it anew: for benchmarks that
    // repeat a solve and must count what its first run costs.
    static void ForgetAnalyses();

    struct Analysis;

private:
    struct Supernode {
        int first_col;     // into cols_
        int num_cols;
        int first_row;     // into rows_: the rows below the columns
        int num_rows;
        int first_entry;   // into entry_list_: the entries of A assembled here
        int num_entries;
        int num_children;  // the child contributions on the stack when this one starts
    };
    struct Front {
        int first_index;   // into front_index_: global ids, in pivot order
        int size;
        int eliminated;
        int first_value;   // into factor_: the size x eliminated panel of L, column-major
        int first_pivot;   // into pivot_size_ / dinv_: one per eliminated column
    };

    void AnalyzeAnew(int n, int n_primal, int nnz, const int* rows, const int* cols);
    bool PartialFactorize(double* f, int* index, int m, int p, bool root, int& eliminated);
    void EliminateOne(double* f, int m, int e);
    void EliminateTwo(double* f, int m, int e);

    int n_ = 0;
    int nnz_ = 0;
    double threshold_ = 1e-6;
    std::vector<int> entry_row_, entry_col_;  // 0-based, row >= col in elimination order
    std::vector<int> repeat_of_;              // per entry: the first entry at the same place, or -1
    std::vector<Supernode> supernodes_;       // in postorder
    std::vector<int> cols_, rows_, entry_list_;

    // Numeric state, grown as needed and then reused.
    std::vector<int> local_;  // global -> position in the current front, or -1
    std::vector<double> front_;
    std::vector<int> front_ids_;
    std::vector<double> stack_values_;
    std::vector<int> stack_index_;
    struct Contribution {
        int first_value;
        int first_index;
        int size;
        int delayed;  // its first `delayed` rows are fully summed pivots passed on
    };
    std::vector<Contribution> stack_;
    std::vector<Front> fronts_;
    std::vector<int> front_index_;
    std::vector<double> factor_;
    std::vector<int> pivot_size_;     // per pivot: 1 or 2 (the second of a 2x2 is 0)
    std::vector<double> dinv_;        // per pivot: 3 entries of D^-1 (a, b, c) of a 1x1 or 2x2
    std::vector<double> work_;
    std::vector<double> summed_, scale_, scaled_, row_max_;
    std::vector<int> times_delayed_;
    std::vector<int> child_map_;  // a child contribution's rows in the current front
    int negatives_ = 0;
    int delayed_ = 0;
    int relaxed_ = 0;
    int weak_ = 0;
    bool unstable_ = false;
};

}  // namespace ic

#endif
