// Checks ic::MultifrontalLdl (ic_ldl.cpp) against LAPACK, without Ipopt or
// MUMPS: the inertia it reports against dsyev's eigenvalues, its solves by
// their backward error, and the statuses it promises (Singular for a
// rank-deficient KKT matrix, NonFinite for a NaN or an infinity).
//
// Every matrix comes from std::mt19937 with a fixed seed (its output the
// standard fixes), mapped to numbers here rather than by
// std::uniform_*_distribution (whose mapping each standard library
// chooses), and no expression draws twice (the order in which operands are
// evaluated is the compiler's): the cases are the same from one build and
// machine to the next, but for a draw whose acceptance (Separated) turns
// on the last bits of LAPACK's eigenvalues, which depend on its kernels.
//
// One line per test group; the exit status is nonzero if any check failed.
#include "../ic_ldl.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

extern "C" void dsyev_(const char* jobz, const char* uplo, const int* n, double* a, const int* lda, double* w,
                       double* work, const int* lwork, int* info, size_t jobz_len, size_t uplo_len);

namespace {

using Ldl = ic::MultifrontalLdl;
using Status = Ldl::Status;

// The inertia is defined beyond rounding, and Status::Ok may be demanded,
// only when no eigenvalue is this close to zero (relative to the largest).
constexpr double kSeparation = 1e-8;
// What a backward-stable solve achieves on these sizes with room to spare
// (the threshold test bounds the growth that would spoil it).
constexpr double kBackwardError = 1e-10;
// The pivot threshold the solver starts from, as Ipopt gives it (MUMPS's
// pivtol default).
constexpr double kThreshold = 1e-6;

class Rng {
public:
    explicit Rng(uint32_t seed) : gen_(seed) {}
    uint32_t Bits() { return static_cast<uint32_t>(gen_()); }
    // [0, 1) with 53 random bits.
    double Unit() {
        const uint64_t hi = Bits() >> 5;
        const uint64_t lo = Bits() >> 6;
        return (static_cast<double>(hi) * 67108864.0 + static_cast<double>(lo)) / 9007199254740992.0;
    }
    double Range(double a, double b) { return a + (b - a) * Unit(); }
    // An integer in [lo, hi] by multiply-shift: a bias of at most 2^-32 per
    // value, and no rejection loop.
    int Int(int lo, int hi) {
        const uint64_t span = static_cast<uint64_t>(hi - lo + 1);
        return lo + static_cast<int>((static_cast<uint64_t>(Bits()) * span) >> 32);
    }
    bool Chance(double p) { return Unit() < p; }
    double Sign() { return Chance(0.5) ? 1.0 : -1.0; }
    // A random sign times a magnitude in [lo, hi].
    double Signed(double lo, double hi) {
        const double sign = Sign();
        return sign * Range(lo, hi);
    }
    // A random sign times 10^x, x uniform in [lo, hi].
    double SignedLog(double lo, double hi) {
        const double sign = Sign();
        return sign * std::pow(10.0, Range(lo, hi));
    }
    double Log(double lo, double hi) { return std::pow(10.0, Range(lo, hi)); }
    template <class T>
    void Shuffle(std::vector<T>& v) {
        for (int i = static_cast<int>(v.size()) - 1; i > 0; --i) std::swap(v[i], v[Int(0, i)]);
    }

private:
    std::mt19937 gen_;
};

std::string Format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string Format(const char* fmt, ...) {
    char buffer[512];
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(buffer, sizeof buffer, fmt, args);
    va_end(args);
    return buffer;
}

// A matrix as the solver receives it: 1-based triplets, either triangle,
// duplicates adding up.
struct Matrix {
    int n = 0, n_primal = 0;
    std::vector<int> rows, cols;
    std::vector<double> values;
    int Nnz() const { return static_cast<int>(values.size()); }
};

// Collects a symmetric matrix's entries (an entry may be a structural zero:
// Ipopt passes its pattern whatever the values) and writes them out.
class Builder {
public:
    Builder(int n, int n_primal) : n_(n), n_primal_(n_primal) {}
    void Add(int i, int j, double v) {
        if (i < j) std::swap(i, j);
        entries_[{i, j}] += v;
    }
    // With `scatter`, each entry lands in a random triangle, some are split
    // into two that add up, and the order is shuffled: the solver must not
    // care. Without it, the lower triangle in order with each value exact
    // (for a matrix whose exact values matter, like a duplicated row).
    Matrix Emit(Rng* scatter) const {
        Matrix m;
        m.n = n_;
        m.n_primal = n_primal_;
        for (const auto& e : entries_) {
            int i = e.first.first, j = e.first.second;
            double v = e.second;
            if (scatter != nullptr && i != j && scatter->Chance(0.5)) std::swap(i, j);
            if (scatter != nullptr && scatter->Chance(0.1)) {
                const double part = v * scatter->Range(-1.0, 2.0);
                m.rows.push_back(i + 1);
                m.cols.push_back(j + 1);
                m.values.push_back(part);
                v -= part;
                if (scatter->Chance(0.5)) std::swap(i, j);
            }
            m.rows.push_back(i + 1);
            m.cols.push_back(j + 1);
            m.values.push_back(v);
        }
        if (scatter != nullptr) {
            std::vector<int> perm(m.values.size());
            for (size_t k = 0; k < perm.size(); ++k) perm[k] = static_cast<int>(k);
            scatter->Shuffle(perm);
            Matrix shuffled = m;
            for (size_t k = 0; k < perm.size(); ++k) {
                shuffled.rows[k] = m.rows[perm[k]];
                shuffled.cols[k] = m.cols[perm[k]];
                shuffled.values[k] = m.values[perm[k]];
            }
            m = shuffled;
        }
        return m;
    }

private:
    int n_, n_primal_;
    std::map<std::pair<int, int>, double> entries_;  // (row >= col), ordered so the output is reproducible
};

std::vector<double> Dense(const Matrix& a) {
    std::vector<double> d(static_cast<size_t>(a.n) * a.n, 0.0);
    for (int k = 0; k < a.Nnz(); ++k) {
        const int i = a.rows[k] - 1, j = a.cols[k] - 1;
        d[i + static_cast<size_t>(j) * a.n] += a.values[k];
        if (i != j) d[j + static_cast<size_t>(i) * a.n] += a.values[k];
    }
    return d;
}

struct Spectrum {
    int negatives = 0;
    double min_abs = 0.0, max_abs = 0.0;
    double Ratio() const { return min_abs / max_abs; }
    bool Separated(double relative) const { return min_abs > relative * max_abs; }
};

// The eigenvalues of D A D, D diagonal, the kind of equilibration the
// solver makes (Ruiz's, every row's largest entry towards 1), each scale a
// power of two so that D A D is exact: it has A's inertia (a congruence),
// and its spectrum says whether that inertia is well defined at the scale
// the solver works at, where a barrier term of 1e8 beside entries of 1 no
// longer makes every other eigenvalue look like zero.
Spectrum Eigen(const Matrix& a) {
    std::vector<double> d = Dense(a);
    const int n = a.n;
    std::vector<double> scale(static_cast<size_t>(n), 1.0);
    for (int pass = 0; pass < 10; ++pass) {
        std::vector<double> row_max(static_cast<size_t>(n), 0.0);
        for (int j = 0; j < n; ++j) {
            for (int i = 0; i < n; ++i) {
                row_max[i] = std::max(row_max[i], std::fabs(d[i + static_cast<size_t>(j) * n]) * scale[i] * scale[j]);
            }
        }
        for (int i = 0; i < n; ++i) {
            if (row_max[i] > 0.0) scale[i] /= std::sqrt(row_max[i]);
        }
    }
    for (double& s : scale) {
        int exponent = 0;
        std::frexp(s, &exponent);
        s = std::ldexp(1.0, exponent);
    }
    for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) d[i + static_cast<size_t>(j) * n] *= scale[i] * scale[j];
    }
    std::vector<double> w(static_cast<size_t>(n));
    int nn = n, info = 0, lwork = -1;
    double query = 0.0;
    dsyev_("N", "L", &nn, d.data(), &nn, w.data(), &query, &lwork, &info, 1, 1);
    lwork = static_cast<int>(query);
    std::vector<double> work(static_cast<size_t>(lwork));
    dsyev_("N", "L", &nn, d.data(), &nn, w.data(), work.data(), &lwork, &info, 1, 1);
    if (info != 0) {
        std::fprintf(stderr, "ldl_check: dsyev failed (info %d)\n", info);
        std::exit(2);
    }
    Spectrum s;
    s.min_abs = INFINITY;
    for (double x : w) {
        s.negatives += x < 0.0;
        s.min_abs = std::min(s.min_abs, std::fabs(x));
        s.max_abs = std::max(s.max_abs, std::fabs(x));
    }
    return s;
}

// Draws from `draw` until a matrix is well separated from singular, and
// counts the draws rejected: a generator that rejects most of them tests
// something else than it says.
template <class Draw>
Matrix Separated(Rng& rng, Draw draw, Spectrum& spectrum, int& rejected, double separation = kSeparation) {
    for (int attempt = 0; attempt < 1000; ++attempt) {
        Matrix a = draw(rng);
        spectrum = Eigen(a);
        if (spectrum.Separated(separation)) return a;
        ++rejected;
    }
    std::fprintf(stderr, "ldl_check: a generator drew 1000 matrices too close to singular\n");
    std::exit(2);
}

std::vector<double> Multiply(const Matrix& a, const std::vector<double>& x) {
    std::vector<double> y(static_cast<size_t>(a.n), 0.0);
    for (int k = 0; k < a.Nnz(); ++k) {
        const int i = a.rows[k] - 1, j = a.cols[k] - 1;
        y[i] += a.values[k] * x[j];
        if (i != j) y[j] += a.values[k] * x[i];
    }
    return y;
}

// NaN if any entry is: std::max would drop it and let a failed solve pass.
double InfNorm(const std::vector<double>& x) {
    double m = 0.0;
    for (double v : x) {
        if (std::isnan(v)) return NAN;
        m = std::max(m, std::fabs(v));
    }
    return m;
}

double MatrixInfNorm(const Matrix& a) {
    std::vector<double> row(static_cast<size_t>(a.n), 0.0);
    const std::vector<double> d = Dense(a);
    for (int j = 0; j < a.n; ++j) {
        for (int i = 0; i < a.n; ++i) row[i] += std::fabs(d[i + static_cast<size_t>(j) * a.n]);
    }
    return InfNorm(row);
}

// ||A x - b|| / (||A|| ||x|| + ||b||) of the solver's solve, the worst over
// right-hand sides of three kinds: random, the product of a random
// solution, and a unit vector (one column of A^-1: a sparse solve can get
// one row wrong where a random right-hand side averages it out).
double WorstBackwardError(Ldl& ldl, const Matrix& a, Rng& rng) {
    const double norm_a = MatrixInfNorm(a);
    double worst = 0.0;
    for (int kind = 0; kind < 3; ++kind) {
        std::vector<double> b(static_cast<size_t>(a.n), 0.0);
        if (kind == 0) {
            for (double& v : b) v = rng.Range(-1.0, 1.0);
        } else if (kind == 1) {
            std::vector<double> x(static_cast<size_t>(a.n));
            for (double& v : x) v = rng.Range(-1.0, 1.0);
            b = Multiply(a, x);
        } else {
            b[rng.Int(0, a.n - 1)] = 1.0;
        }
        std::vector<double> x = b;
        ldl.Solve(x.data());
        std::vector<double> r = Multiply(a, x);
        for (int i = 0; i < a.n; ++i) r[i] -= b[i];
        const double e = InfNorm(r) / (norm_a * InfNorm(x) + InfNorm(b));
        if (std::isnan(e)) return INFINITY;
        worst = std::max(worst, e);
    }
    return worst;
}

// RelaxedPivots() where the solver has it (the pivots it took below its
// threshold u), else -1: the check builds against the solver with or
// without that accessor.
template <class T>
auto RelaxedPivots(const T& ldl, int) -> decltype(ldl.RelaxedPivots()) {
    return ldl.RelaxedPivots();
}
template <class T>
int RelaxedPivots(const T&, long) {
    return -1;
}

// Likewise Threshold(), or NaN.
template <class T>
auto ThresholdOf(const T& ldl, int) -> decltype(ldl.Threshold()) {
    return ldl.Threshold();
}
template <class T>
double ThresholdOf(const T&, long) {
    return NAN;
}

// By value, not a switch: the solver may gain statuses this check does not
// know (it names them by number).
std::string StatusName(Status s) {
    if (s == Status::Ok) return "Ok";
    if (s == Status::Singular) return "Singular";
    if (s == Status::NonFinite) return "NonFinite";
    return Format("status %d", static_cast<int>(s));
}

// One test group's counts, and its first few failures spelled out (all of
// them with LDL_CHECK_VERBOSE set).
class Group {
public:
    explicit Group(std::string name) : name_(std::move(name)), verbose_(std::getenv("LDL_CHECK_VERBOSE") != nullptr) {}
    void Case() { ++cases_; }
    void Fail(const std::string& what) {
        ++failed_;
        if (failed_ <= 6 || verbose_) messages_.push_back(what);
    }
    void Note(const std::string& extra) { extra_ = extra; }
    int Failed() const { return failed_; }
    void Print() const {
        std::printf("%s: %d cases, %d failed%s%s\n", name_.c_str(), cases_, failed_, extra_.empty() ? "" : "; ",
                    extra_.c_str());
        for (const std::string& m : messages_) std::printf("    FAIL %s\n", m.c_str());
        if (failed_ > static_cast<int>(messages_.size())) {
            std::printf("    (and %d more)\n", failed_ - static_cast<int>(messages_.size()));
        }
        std::fflush(stdout);
    }

private:
    std::string name_;
    bool verbose_;
    int cases_ = 0, failed_ = 0;
    std::vector<std::string> messages_;
    std::string extra_;
};

// What a group reports besides its failures.
struct Tally {
    int factorizations = 0, rejected = 0, delayed = 0, with_delays = 0, with_relaxed = 0, raised = 0;
    double worst_berr = 0.0;
    std::string Summary() const {
        std::string s = Format("%d factorizations, worst backward error %.1e, delays in %d (%d in all)",
                               factorizations, worst_berr, with_delays, delayed);
        if (with_relaxed >= 0) s += Format(", relaxed pivots in %d", with_relaxed);
        if (raised > 0) s += Format(", %d accurate only at the maximum threshold", raised);
        if (rejected > 0) s += Format(", %d draws too close to singular redrawn", rejected);
        return s;
    }
};

// Without LDL_CHECK_STRICT, a solve whose backward error misses the bound
// may meet it after IncreaseQuality, as Ipopt asks when a solve is not
// accurate: a threshold of 1e-6 lets a pivot grow the entries by 1e6,
// which a few of these matrices do, with every pivot passing the test.
bool Strict() {
    static const bool strict = std::getenv("LDL_CHECK_STRICT") != nullptr;
    return strict;
}

// Factorizes `a` with `ldl` (analysed already, its threshold `threshold`)
// and checks the status, the inertia against `spectrum` (when that is
// separated by `separation`) and the solves. Returns the empty string or
// what went wrong.
std::string Check(Ldl& ldl, double threshold, const Matrix& a, const Spectrum& spectrum, Rng& rng, Tally& tally,
                  double separation = kSeparation) {
    // The right-hand sides from a generator of their own, seeded by one draw
    // whatever the outcome, so that the matrices after this one do not
    // depend on how the solver fared on it (a case number names the same
    // matrix in every version of the solver).
    Rng rhs(rng.Bits());
    const Status status = ldl.Factorize(a.values.data());
    ++tally.factorizations;
    if (status != Status::Ok) {
        return Format("status %s (min |eig| / max %.1e)", StatusName(status).c_str(), spectrum.Ratio());
    }
    const int relaxed = RelaxedPivots(ldl, 0);
    tally.delayed += ldl.DelayedPivots();
    tally.with_delays += ldl.DelayedPivots() > 0;
    if (relaxed < 0) {
        tally.with_relaxed = -1;
    } else if (tally.with_relaxed >= 0) {
        tally.with_relaxed += relaxed > 0;
    }
    const std::string pivots = Format("%d delayed, %d relaxed pivots", ldl.DelayedPivots(), relaxed);
    if (spectrum.Separated(separation) && ldl.NegativeEigenvalues() != spectrum.negatives) {
        return Format("inertia: %d negative pivots, %d negative eigenvalues (min |eig| / max %.1e; %s)",
                      ldl.NegativeEigenvalues(), spectrum.negatives, spectrum.Ratio(), pivots.c_str());
    }
    const double berr = WorstBackwardError(ldl, a, rhs);
    tally.worst_berr = std::max(tally.worst_berr, berr);
    if (berr < kBackwardError) return "";
    const std::string inaccurate = Format("backward error %.1e (%s)", berr, pivots.c_str());
    Ldl better;
    better.SetThreshold(threshold);
    int steps = 0;
    while (steps < 100 && better.IncreaseQuality()) ++steps;
    if (Strict() || steps == 0) return inaccurate;
    better.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
    const Status retried = better.Factorize(a.values.data());
    if (retried != Status::Ok) return inaccurate + ", at the maximum threshold " + StatusName(retried);
    if (spectrum.Separated(separation) && better.NegativeEigenvalues() != spectrum.negatives) {
        return inaccurate + Format(", at the maximum threshold %d negative pivots for %d negative eigenvalues",
                                   better.NegativeEigenvalues(), spectrum.negatives);
    }
    const double raised = WorstBackwardError(better, a, rhs);
    if (!(raised < kBackwardError)) {
        return inaccurate + Format(", at the maximum threshold %.1e (%d delayed, %d relaxed pivots)", raised,
                                   better.DelayedPivots(), RelaxedPivots(better, 0));
    }
    ++tally.raised;
    return "";
}

// Analyzes and checks `a` with a fresh solver at `threshold`; the delayed
// pivots through `delayed`.
std::string CheckFresh(const Matrix& a, const Spectrum& spectrum, double threshold, Rng& rng, Tally& tally,
                       int* delayed = nullptr, double separation = kSeparation) {
    Ldl ldl;
    ldl.SetThreshold(threshold);
    ldl.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
    const std::string why = Check(ldl, threshold, a, spectrum, rng, tally, separation);
    if (delayed != nullptr) *delayed = ldl.DelayedPivots();
    return why;
}

// ---------------------------------------------------------------------
// Generators.

struct KktOptions {
    double delta_c = 0.0;
    // The primal diagonal's mix: mostly O(1) of either sign, some a barrier
    // term's 1e4..1e8, and, on rows with off-diagonal entries, some zero and
    // some tiny (pivots to be delayed or paired).
    double zero_diagonal = 0.1, tiny_diagonal = 0.1, barrier_diagonal = 0.05;
};

// [H J^T; J -delta_c I] with H sparse symmetric indefinite and J sparse of
// full row rank (each row has a column of its own, of size O(1), which
// makes the rows independent for all but a null set of the other values).
Builder RandomKkt(Rng& rng, int n, const KktOptions& o) {
    const int m = rng.Int(1, n / 2);
    const int np = n - m;
    Builder b(n, np);
    // Off-diagonal entries first, so that only a row with some gets a zero
    // or tiny diagonal (a row with neither is singular, not a test).
    std::vector<char> coupled(static_cast<size_t>(np), 0);
    for (int i = 0; i < np; ++i) {
        const int extra = rng.Int(0, 3);
        for (int t = 0; t < extra; ++t) {
            const int j = rng.Int(0, np - 1);
            const double v = rng.Range(-1.0, 1.0);
            if (j == i) continue;
            b.Add(i, j, v);
            coupled[i] = coupled[j] = 1;
        }
    }
    std::vector<int> own(static_cast<size_t>(np));
    for (int i = 0; i < np; ++i) own[i] = i;
    rng.Shuffle(own);
    for (int c = 0; c < m; ++c) {
        const int row = np + c;
        b.Add(row, own[c], rng.Signed(0.5, 2.0));
        coupled[own[c]] = 1;
        const int extra = rng.Int(0, 4);
        for (int t = 0; t < extra; ++t) {
            const int j = rng.Int(0, np - 1);
            const double v = rng.Range(-1.0, 1.0);
            b.Add(row, j, v);
            coupled[j] = 1;
        }
        b.Add(row, row, -o.delta_c);
    }
    for (int i = 0; i < np; ++i) {
        const double r = rng.Unit();
        double d;
        if (r < o.barrier_diagonal) {
            d = rng.Log(4, 8);
        } else if (coupled[i] && r < o.barrier_diagonal + o.zero_diagonal) {
            d = 0.0;
        } else if (coupled[i] && r < o.barrier_diagonal + o.zero_diagonal + o.tiny_diagonal) {
            d = rng.SignedLog(-12, -8);
        } else {
            d = rng.Range(-3.0, 3.0);
        }
        b.Add(i, i, d);
    }
    return b;
}

double RandomDeltaC(Rng& rng) { return rng.Chance(0.5) ? 0.0 : rng.Log(-8, -2); }

// The same pattern with other values (zeros stay zero), as the next
// iteration of an interior-point method brings.
Matrix Revalue(const Matrix& a, Rng& rng) {
    Matrix b = a;
    for (double& v : b.values) v *= rng.Range(0.5, 1.5);
    return b;
}

// A trajectory transcription: knots 0..K of nx states and nu controls,
// x_{k+1} = f(x_k, u_k, p) as nx rows per stage, an initial condition, and
// `shared` parameters p (a time step) in every dynamics row and, through
// the Lagrangian's Hessian, coupled to every knot's variables. Optionally a
// constraint on all controls together (an energy budget): a long
// constraint row, with no diagonal of its own when delta_c = 0.
Builder Trajectory(Rng& rng, int knots, int nx, int nu, int shared, bool budget, double delta_c) {
    const int per = nx + nu;
    const int np = (knots + 1) * per + shared;
    const int m = nx + knots * nx + (budget ? 1 : 0);
    Builder b(np + m, np);
    auto x = [&](int k, int i) { return k * per + i; };
    auto u = [&](int k, int i) { return k * per + nx + i; };
    auto p = [&](int s) { return (knots + 1) * per + s; };
    for (int k = 0; k <= knots; ++k) {
        for (int i = 0; i < per; ++i) {
            b.Add(k * per + i, k * per + i, rng.Range(-2.0, 4.0));
            for (int j = 0; j < i; ++j) b.Add(k * per + i, k * per + j, rng.Range(-1.0, 1.0));
            for (int s = 0; s < shared; ++s) b.Add(p(s), k * per + i, rng.Range(-0.5, 0.5));
        }
    }
    for (int s = 0; s < shared; ++s) {
        b.Add(p(s), p(s), rng.Range(0.1, 2.0));
        for (int t = 0; t < s; ++t) b.Add(p(s), p(t), rng.Range(-0.5, 0.5));
    }
    int row = np;
    for (int i = 0; i < nx; ++i, ++row) {
        b.Add(row, x(0, i), 1.0);
        b.Add(row, row, -delta_c);
    }
    for (int k = 0; k < knots; ++k) {
        for (int i = 0; i < nx; ++i, ++row) {
            b.Add(row, x(k + 1, i), -1.0);
            for (int j = 0; j < nx; ++j) b.Add(row, x(k, j), (i == j ? 1.0 : 0.0) + rng.Range(-0.5, 0.5));
            for (int j = 0; j < nu; ++j) b.Add(row, u(k, j), rng.Range(-1.0, 1.0));
            for (int s = 0; s < shared; ++s) b.Add(row, p(s), rng.Range(-1.0, 1.0));
            b.Add(row, row, -delta_c);
        }
    }
    if (budget) {
        for (int k = 0; k <= knots; ++k) {
            for (int j = 0; j < nu; ++j) b.Add(row, u(k, j), rng.Range(0.5, 1.0));
        }
        b.Add(row, p(0), rng.Range(-1.0, 1.0));
        b.Add(row, row, -delta_c);
    }
    return b;
}

// The number of distinct other rows each row touches.
std::vector<int> Degrees(const Matrix& a) {
    std::vector<std::vector<int>> adj(static_cast<size_t>(a.n));
    for (int k = 0; k < a.Nnz(); ++k) {
        const int i = a.rows[k] - 1, j = a.cols[k] - 1;
        if (i == j) continue;
        adj[i].push_back(j);
        adj[j].push_back(i);
    }
    std::vector<int> d(static_cast<size_t>(a.n));
    for (int i = 0; i < a.n; ++i) {
        std::sort(adj[i].begin(), adj[i].end());
        d[i] = static_cast<int>(std::unique(adj[i].begin(), adj[i].end()) - adj[i].begin());
    }
    return d;
}

// The solver's rule for a dense row (its analysis, in ic_ldl.cpp).
double DenseLimit(int n) { return std::max(16.0, 10.0 * std::sqrt(static_cast<double>(n))); }

// A chain of `blocks` dense blocks of size `bs`, each coupled densely to the
// next, every row strongly diagonally dominant (so it passes any threshold
// up to 1, before and after the eliminations around it) except one row s:
// diagonal `eps`, structural zeros with a row of the first block and of the
// last, and an entry of 1 with a row w coupled weakly to every row. w is a
// dense row by the solver's rule, so it is eliminated last, in the root
// front, whatever the order of the rest; s is not (its degree is 3). So s
// has no partner for a 2x2 pivot in its own front nor in the chain's
// fronts it is passed through on its way to the root (its entries there
// are zero): it is passed on at least twice, until w is fully summed, or,
// with eps != 0, until the solver's relaxed threshold for a row delayed
// twice takes it. ChainBlocks draws sizes for which w is dense.
Builder DelayChain(Rng& rng, int blocks, int bs, double eps) {
    const int n = 2 + blocks * bs;
    if (!(n - 1 > DenseLimit(n))) {
        std::fprintf(stderr, "DelayChain: %d blocks of %d leave w sparse\n", blocks, bs);
        std::abort();
    }
    Builder b(n, n);
    const int s = 0, w = n - 1;
    auto v = [&](int block, int i) { return 1 + block * bs + i; };
    for (int k = 0; k < blocks; ++k) {
        for (int i = 0; i < bs; ++i) {
            b.Add(v(k, i), v(k, i), rng.Signed(10.0, 12.0));
            for (int j = 0; j < i; ++j) b.Add(v(k, i), v(k, j), rng.Range(-0.5, 0.5));
            if (k + 1 < blocks) {
                for (int j = 0; j < bs; ++j) b.Add(v(k, i), v(k + 1, j), rng.Range(-0.3, 0.3));
            }
            b.Add(w, v(k, i), rng.Range(-0.01, 0.01));
        }
    }
    b.Add(w, w, rng.Signed(10.0, 12.0));
    b.Add(s, s, eps);
    b.Add(s, v(0, rng.Int(0, bs - 1)), 0.0);
    b.Add(s, v(blocks - 1, rng.Int(0, bs - 1)), 0.0);
    b.Add(s, w, rng.Sign());
    return b;
}

// Sizes of a DelayChain: at least 110 rows, so w's n - 1 entries are above
// the dense limit 10 sqrt(n).
std::pair<int, int> ChainBlocks(Rng& rng) { return {rng.Int(10, 14), rng.Int(11, 13)}; }

// A general sparse symmetric matrix (no constraint rows) whose diagonal is
// mostly zero or tiny beside O(1) off-diagonals: 1x1 pivots fail the
// threshold test, and 2x2 pivots or delays must get it through.
Builder ZeroDiagonal(Rng& rng, int n) {
    Builder b(n, n);
    for (int i = 0; i < n; ++i) {
        const double r = rng.Unit();
        const double d = r < 0.6 ? 0.0 : r < 0.9 ? rng.SignedLog(-12, -8) : rng.Range(-1.0, 1.0);
        b.Add(i, i, d);
        // A path through every row keeps the matrix connected; random chords
        // make it generically nonsingular (a zero-diagonal path alone is
        // singular for odd n).
        if (i + 1 < n) b.Add(i, i + 1, rng.Signed(0.5, 1.5));
        const int extra = rng.Int(0, 2);
        for (int t = 0; t < extra; ++t) {
            const int j = rng.Int(0, n - 1);
            const double v = rng.Signed(0.1, 1.0);
            if (j != i) b.Add(i, j, v);
        }
    }
    return b;
}

// ---------------------------------------------------------------------
// The test groups.

void RandomKktGroup(Group& g) {
    Rng rng(20240611u);
    Tally tally;
    // One solver for every pattern in turn (its buffers reused across
    // sizes, each pattern factorized with two sets of values), and a fresh
    // one per pattern, which finds the analysis in the process-wide cache.
    Ldl reused;
    reused.SetThreshold(kThreshold);
    for (int c = 0; c < 300; ++c) {
        const int n = rng.Int(5, 200);
        KktOptions o;
        o.delta_c = RandomDeltaC(rng);
        Spectrum s, s2;
        const Matrix a = Separated(rng, [&](Rng& r) { return RandomKkt(r, n, o).Emit(&r); }, s, tally.rejected);
        const Matrix a2 = Separated(rng, [&](Rng& r) { return Revalue(a, r); }, s2, tally.rejected);
        g.Case();
        reused.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
        std::string why = Check(reused, kThreshold, a, s, rng, tally);
        if (why.empty()) why = Check(reused, kThreshold, a2, s2, rng, tally);
        if (why.empty()) why = CheckFresh(a2, s2, kThreshold, rng, tally);
        // The matrix times 2^-60 or 2^60: the equilibration must make the
        // solver blind to the scale (its pivot tests and cut-off are
        // relative to an equilibrated matrix); the inertia is the same.
        if (why.empty()) {
            Matrix scaled = a2;
            for (double& v : scaled.values) v = std::ldexp(v, c % 2 == 0 ? -60 : 60);
            why = Check(reused, kThreshold, scaled, s2, rng, tally);
            if (!why.empty()) why = Format("times 2^%d: ", c % 2 == 0 ? -60 : 60) + why;
        }
        if (!why.empty()) {
            g.Fail(Format("case %d (n %d, %d constraints, delta_c %.0e): %s", c, a.n, a.n - a.n_primal, o.delta_c,
                          why.c_str()));
        }
    }
    g.Note(tally.Summary());
}

void BlockChainGroup(Group& g) {
    Rng rng(777u);
    Tally tally;
    int dense_rows = 0;
    for (int c = 0; c < 30; ++c) {
        const int knots = rng.Int(30, 60), nx = rng.Int(2, 4), nu = rng.Int(1, 2), shared = rng.Int(1, 2);
        const bool budget = rng.Chance(0.5);
        const double delta_c = RandomDeltaC(rng);
        Spectrum s;
        const Matrix a = Separated(
            rng, [&](Rng& r) { return Trajectory(r, knots, nx, nu, shared, budget, delta_c).Emit(&r); }, s,
            tally.rejected);
        g.Case();
        // The case is what it claims only if the shared parameters' rows are
        // dense by the solver's rule.
        const std::vector<int> degree = Degrees(a);
        bool dense = true;
        for (int p = a.n_primal - shared; p < a.n_primal; ++p) dense = dense && degree[p] > DenseLimit(a.n);
        if (!dense) {
            g.Fail(Format("trajectory %d: a shared row's degree %d is not above the dense limit %.0f", c,
                          degree[a.n_primal - 1], DenseLimit(a.n)));
            continue;
        }
        for (int d : degree) dense_rows += d > DenseLimit(a.n);
        const std::string why = CheckFresh(a, s, kThreshold, rng, tally);
        if (!why.empty()) {
            g.Fail(Format("trajectory %d (n %d, %d knots, nx %d, nu %d, %d shared%s, delta_c %.0e): %s", c, a.n,
                          knots, nx, nu, shared, budget ? ", budget row" : "", delta_c, why.c_str()));
        }
    }
    // More dense rows than the solver sets apart (64): J dense, so every
    // constraint row is dense by the rule, and those beyond 64 are ordered
    // with the rest.
    for (int c = 0; c < 3; ++c) {
        const int np = rng.Int(180, 220), m = rng.Int(66, 80);
        const double delta_c = c == 0 ? 0.0 : 1e-6;
        auto draw = [&](Rng& r) {
            Builder b(np + m, np);
            for (int i = 0; i < np; ++i) {
                b.Add(i, i, r.Range(-2.0, 4.0));
                if (i > 0) b.Add(i, i - 1, r.Range(-1.0, 1.0));
            }
            for (int row = np; row < np + m; ++row) {
                for (int j = 0; j < np; ++j) b.Add(row, j, r.Range(-1.0, 1.0));
                b.Add(row, row, -delta_c);
            }
            return b.Emit(&r);
        };
        Spectrum s;
        const Matrix a = Separated(rng, draw, s, tally.rejected);
        g.Case();
        if (!(Degrees(a)[np] > DenseLimit(a.n))) {
            g.Fail(Format("dense J %d: a constraint row's degree is not above the dense limit", c));
            continue;
        }
        for (int d : Degrees(a)) dense_rows += d > DenseLimit(a.n);
        const std::string why = CheckFresh(a, s, kThreshold, rng, tally);
        if (!why.empty()) g.Fail(Format("dense J %d (n %d, %d dense constraint rows): %s", c, a.n, m, why.c_str()));
    }
    g.Note(Format("%d rows above the dense limit; ", dense_rows) + tally.Summary());
}

void DelayedGroup(Group& g) {
    Rng rng(31337u);
    Tally tally;
    // The chains: only s can be delayed, so two delayed pivots mean s was
    // passed on twice. With eps = 0 it travels to w's (the root) front; a nonzero eps
    // may be taken before, at the relaxed threshold for a row delayed twice.
    int chain_delays = 0;
    for (int c = 0; c < 24; ++c) {
        const auto size = ChainBlocks(rng);
        const int blocks = size.first, bs = size.second;
        const double eps = c % 3 == 0 ? 0.0 : rng.SignedLog(-12, -7);
        Spectrum s;
        const Matrix a = Separated(rng, [&](Rng& r) { return DelayChain(r, blocks, bs, eps).Emit(&r); }, s, tally.rejected);
        g.Case();
        int delayed = 0;
        const std::string why = CheckFresh(a, s, kThreshold, rng, tally, &delayed);
        chain_delays += delayed;
        if (!why.empty()) {
            g.Fail(Format("chain %d (n %d, %d blocks of %d, eps %.1e): %s", c, a.n, blocks, bs, eps, why.c_str()));
        } else if (delayed < 2) {
            g.Fail(Format("chain %d (%d blocks of %d, eps %.1e): %d delayed pivots, not s passed on twice", c, blocks,
                          bs, eps, delayed));
        }
    }
    int zero_diag_delayed = 0;
    for (int c = 0; c < 120; ++c) {
        const int n = rng.Int(6, 150);
        Spectrum s;
        const Matrix a = Separated(rng, [&](Rng& r) { return ZeroDiagonal(r, n).Emit(&r); }, s, tally.rejected);
        g.Case();
        int delayed = 0;
        const std::string why = CheckFresh(a, s, kThreshold, rng, tally, &delayed);
        if (!why.empty()) g.Fail(Format("zero diagonal %d (n %d): %s", c, a.n, why.c_str()));
        zero_diag_delayed += delayed > 0;
    }
    // KKT matrices whose H is almost all zero or tiny.
    int kkt_delayed = 0;
    for (int c = 0; c < 120; ++c) {
        const int n = rng.Int(6, 150);
        KktOptions o;
        o.delta_c = RandomDeltaC(rng);
        o.zero_diagonal = 0.45;
        o.tiny_diagonal = 0.45;
        o.barrier_diagonal = 0.0;
        Spectrum s;
        const Matrix a = Separated(rng, [&](Rng& r) { return RandomKkt(r, n, o).Emit(&r); }, s, tally.rejected);
        g.Case();
        int delayed = 0;
        const std::string why = CheckFresh(a, s, kThreshold, rng, tally, &delayed);
        if (!why.empty()) g.Fail(Format("tiny-H KKT %d (n %d): %s", c, a.n, why.c_str()));
        kkt_delayed += delayed > 0;
    }
    // The random families cannot promise a delay in every matrix, but a
    // family with none would test nothing here.
    if (zero_diag_delayed == 0) g.Fail("no zero-diagonal matrix had a delayed pivot");
    if (kkt_delayed == 0) g.Fail("no tiny-H KKT matrix had a delayed pivot");
    g.Note(Format("chains: %d delayed pivots in 24; delays in %d of 120 zero-diagonal and %d of 120 tiny-H KKT; ",
                  chain_delays, zero_diag_delayed, kkt_delayed) +
           tally.Summary());
}

void IncreaseQualityGroup(Group& g) {
    Rng rng(4242u);
    Tally tally;
    g.Case();
    // The steps IncreaseQuality is documented to take: u^0.75 from 1e-6,
    // capped at 0.1 (where the solver says what its threshold is, each is
    // compared too).
    std::vector<double> steps;
    for (double u = 1e-6; u < 0.1;) {
        u = std::min(0.1, std::pow(u, 0.75));
        steps.push_back(u);
    }
    Ldl ldl;
    ldl.SetThreshold(1e-6);
    int raised = 0;
    while (raised < 100 && ldl.IncreaseQuality()) {
        const double now = ThresholdOf(ldl, 0);
        if (raised < static_cast<int>(steps.size()) && !std::isnan(now) && now != steps[raised]) {
            g.Fail(Format("step %d: threshold %.3g, expected %.3g", raised + 1, now, steps[raised]));
        }
        ++raised;
    }
    if (raised != static_cast<int>(steps.size())) {
        g.Fail(Format("IncreaseQuality returned true %d times, expected %d", raised, static_cast<int>(steps.size())));
    }
    if (ldl.IncreaseQuality()) g.Fail("IncreaseQuality returned true again at the maximum");

    // A pivot of 1e-3 passes at u = 1e-6 and fails at 0.1: the raised
    // threshold must delay what the default one takes.
    {
        g.Case();
        Spectrum s;
        const Matrix a = Separated(rng, [&](Rng& r) { return DelayChain(r, 10, 11, 1e-3).Emit(&r); }, s, tally.rejected);
        ldl.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
        std::string why = Check(ldl, 0.1, a, s, rng, tally);
        const int at_max = ldl.DelayedPivots();
        int at_default = 0;
        if (why.empty()) why = CheckFresh(a, s, kThreshold, rng, tally, &at_default);
        if (!why.empty()) {
            g.Fail("the chain with a pivot of 1e-3: " + why);
        } else if (!(at_default == 0 && at_max > 0)) {
            g.Fail(Format("the chain with a pivot of 1e-3: %d delayed pivots at u = 1e-6 and %d at the maximum, "
                          "expected none and some",
                          at_default, at_max));
        }
    }
    // Matrices from (c), at the maximum.
    for (int c = 0; c < 30; ++c) {
        g.Case();
        Spectrum s;
        Matrix a;
        if (c % 2 == 0) {
            const auto size = ChainBlocks(rng);
            const int blocks = size.first, bs = size.second;
            const double eps = c % 3 == 0 ? 0.0 : rng.SignedLog(-12, -4);
            a = Separated(rng, [&](Rng& r) { return DelayChain(r, blocks, bs, eps).Emit(&r); }, s, tally.rejected);
        } else {
            const int n = rng.Int(6, 120);
            a = Separated(rng, [&](Rng& r) { return ZeroDiagonal(r, n).Emit(&r); }, s, tally.rejected);
        }
        ldl.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
        const std::string why = Check(ldl, 0.1, a, s, rng, tally);
        if (!why.empty()) {
            g.Fail(Format("%s %d at u = 0.1 (n %d): %s", c % 2 == 0 ? "chain" : "zero diagonal", c, a.n, why.c_str()));
        }
    }
    g.Note(Format("true %d times, then false; ", raised) + tally.Summary());
}

// Whether any 1x1 or 2x2 pivot of the fully summed k x k symmetric matrix
// `d` passes the threshold test the solver documents: |a_jj| >= u max_i
// |a_ij|, or the 2x2 with the row r of the column's largest off-diagonal
// when u times |D^-1| times the two columns' largest other entries is <= 1.
bool AnyPivotPasses(const double* d, int k, double u) {
    auto at = [&](int i, int j) { return d[i + static_cast<size_t>(j) * k]; };
    for (int j = 0; j < k; ++j) {
        double colmax = 0.0, rowmax = 0.0;
        int r = -1;
        for (int i = 0; i < k; ++i) {
            if (i == j) continue;
            const double v = std::fabs(at(i, j));
            colmax = std::max(colmax, v);
            if (v > rowmax) {
                rowmax = v;
                r = i;
            }
        }
        if (at(j, j) != 0.0 && std::fabs(at(j, j)) >= u * colmax) return true;
        if (r < 0) continue;
        const double a = at(j, j), b = at(r, j), c = at(r, r), det = a * c - b * b;
        if (det == 0.0) continue;
        double cmj = 0.0, cmr = 0.0;
        for (int i = 0; i < k; ++i) {
            if (i == j || i == r) continue;
            cmj = std::max(cmj, std::fabs(at(i, j)));
            cmr = std::max(cmr, std::fabs(at(i, r)));
        }
        const double i00 = c / det, i01 = -b / det, i11 = a / det;
        if (u * (std::fabs(i00) * cmj + std::fabs(i01) * cmr) <= 1.0 &&
            u * (std::fabs(i01) * cmj + std::fabs(i11) * cmr) <= 1.0) {
            return true;
        }
    }
    return false;
}

void LastResortGroup(Group& g) {
    Rng rng(99u);
    Tally tally;
    // With every row fully summed, a threshold u <= 1/2 always has an
    // acceptable 1x1 or 2x2 pivot (Bunch and Kaufman's argument: the column
    // of the largest off-diagonal entry gives one), so a root front needs
    // its relaxed threshold only above that (or when what is left is zero
    // to working precision). At u = 0.9 this block has
    // none: 1x1 pivots of 0 and 1/2 beside entries of 1, and every 2x2's
    // D^-1 times the other entries above 1/u. Every row's largest entry is
    // 1, so the equilibration leaves it as it is.
    const double threshold = 0.9;
    const double block[3][3] = {{0.0, 1.0, 1.0}, {1.0, 0.5, 1.0}, {1.0, 1.0, 0.5}};
    for (int c = 0; c < 20; ++c) {
        g.Case();
        // The block's rows at random places, in the signs of a congruence
        // (which keeps every row's largest entry 1), and from the fifth case
        // on with leaves (diagonal 10, entries of 0.01 with the block's rows)
        // eliminated before the root, whose Schur complement must still have
        // no acceptable pivot at u.
        const int leaves = c < 4 ? 0 : rng.Int(1, 40);
        const int n = 3 + leaves;
        std::vector<int> place(static_cast<size_t>(n));
        for (int i = 0; i < n; ++i) place[i] = i;
        rng.Shuffle(place);
        double sign[3];
        for (double& s : sign) s = rng.Sign();
        Builder b(n, n);
        double schur[9];
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) {
                schur[i + 3 * j] = sign[i] * sign[j] * block[i][j];
                if (j <= i) b.Add(place[i], place[j], schur[i + 3 * j]);
            }
        }
        // The leaves are independent: the root's Schur complement is the
        // block minus each leaf's l l^T / 10.
        for (int l = 0; l < leaves; ++l) {
            const int row = place[3 + l];
            b.Add(row, row, 10.0);
            double coupling[3] = {0.0, 0.0, 0.0};
            for (int i = 0; i < 3; ++i) {
                if (!rng.Chance(0.6)) continue;
                coupling[i] = rng.Sign() * 0.01;
                b.Add(row, place[i], coupling[i]);
            }
            for (int i = 0; i < 3; ++i) {
                for (int j = 0; j < 3; ++j) schur[i + 3 * j] -= coupling[i] * coupling[j] / 10.0;
            }
        }
        if (AnyPivotPasses(schur, 3, threshold)) {
            g.Fail(Format("case %d: the root block has a pivot at u = %.1f, so no last resort is needed", c, threshold));
            continue;
        }
        // Not scattered: the solver equilibrates each duplicate by itself,
        // so split entries would change its scaled block.
        const Matrix a = b.Emit(nullptr);
        Ldl ldl;
        ldl.SetThreshold(threshold);
        ldl.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
        const std::string why = Check(ldl, threshold, a, Eigen(a), rng, tally);
        if (!why.empty()) {
            g.Fail(Format("case %d (n %d): %s", c, n, why.c_str()));
        } else if (RelaxedPivots(ldl, 0) == 0) {
            // Where the solver counts its pivots below u, none means the
            // root found one at u after all: the case tested nothing.
            g.Fail(Format("case %d (n %d): no pivot below the threshold", c, n));
        }
    }
    g.Note(Format("u = %.1f; ", threshold) + tally.Summary());
}

// A KKT matrix as in (a), well separated, with delta_c = 0 and a row of J
// with at least two entries repeated: exactly with `perturbation` 0, else
// with the copy's entries scaled by 1 + perturbation and 1 - perturbation
// in turn (a row of one entry, or one scaled as a whole, would stay
// parallel to the original, as singular as an exact copy).
Matrix DuplicatedRow(Rng& rng, const KktOptions& o, double perturbation, int& rejected) {
    for (;;) {
        const int n = rng.Int(5, 80);
        Spectrum s;
        const Matrix base = Separated(rng, [&](Rng& r) { return RandomKkt(r, n, o).Emit(nullptr); }, s, rejected);
        const int np = base.n_primal;
        // Emit(nullptr) writes the lower triangle, each entry once: row c's
        // entries of J are (c, j) with j < np.
        std::vector<std::vector<int>> entries(static_cast<size_t>(base.n - np));
        for (int k = 0; k < base.Nnz(); ++k) {
            if (base.rows[k] - 1 >= np && base.cols[k] - 1 < np) entries[base.rows[k] - 1 - np].push_back(k);
        }
        std::vector<int> candidates;
        for (int c = 0; c < base.n - np; ++c) {
            if (entries[c].size() >= 2) candidates.push_back(c);
        }
        if (candidates.empty()) continue;
        const int copied = candidates[rng.Int(0, static_cast<int>(candidates.size()) - 1)];
        Builder dup(base.n + 1, np);
        for (int k = 0; k < base.Nnz(); ++k) dup.Add(base.rows[k] - 1, base.cols[k] - 1, base.values[k]);
        for (size_t t = 0; t < entries[copied].size(); ++t) {
            const int k = entries[copied][t];
            const double factor = 1.0 + (t % 2 == 0 ? perturbation : -perturbation);
            dup.Add(base.n, base.cols[k] - 1, base.values[k] * factor);
        }
        dup.Add(base.n, base.n, 0.0);
        return dup.Emit(nullptr);
    }
}

void RankDeficientGroups(Group& singular, Group& near) {
    Rng rng(2718u);
    Tally tally;
    int ok = 0, other = 0, rejected = 0;
    double largest_ratio = 0.0;
    for (int c = 0; c < 60; ++c) {
        const Matrix a = DuplicatedRow(rng, KktOptions(), 0.0, rejected);
        singular.Case();
        const Spectrum s = Eigen(a);
        largest_ratio = std::max(largest_ratio, s.Ratio());
        // The generator's promise: an eigenvalue at rounding level.
        if (s.Separated(1e-13)) {
            singular.Fail(Format("case %d: min |eig| / max is %.1e: not singular", c, s.Ratio()));
            continue;
        }
        Ldl ldl;
        ldl.SetThreshold(kThreshold);
        ldl.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
        const Status status = ldl.Factorize(a.values.data());
        if (status == Status::Singular) continue;
        (status == Status::Ok ? ok : other) += 1;
        const std::string got = status == Status::Ok ? Format("Ok with %d negative pivots", ldl.NegativeEigenvalues())
                                                     : StatusName(status);
        singular.Fail(Format("case %d (n %d, %d constraints): %s (eigenvalues: %d negative, one zero)", c, a.n,
                             a.n - a.n_primal, got.c_str(), s.negatives));
    }
    singular.Note(Format("%d Ok, %d other status; min |eig| / max at most %.1e", ok, other, largest_ratio));

    // H of O(1) entries only, so that the smallest eigenvalue is set by the
    // perturbation: about its square times the entries' sizes, 1e-12 to
    // 1e-17 relative, and at the low end as singular to LAPACK as an exact
    // copy. Only draws above 1e-13, a hundred times LAPACK's rounding (n eps
    // at these sizes), have an inertia to compare; the others are redrawn.
    KktOptions plain;
    plain.zero_diagonal = plain.tiny_diagonal = plain.barrier_diagonal = 0.0;
    const double near_separation = 1e-13;
    int redrawn = 0;
    double closest = INFINITY;
    for (int c = 0; c < 60; ++c) {
        Spectrum s;
        const Matrix a = Separated(
            rng, [&](Rng& r) { return DuplicatedRow(r, plain, 1e-6, rejected); }, s, redrawn, near_separation);
        near.Case();
        closest = std::min(closest, s.Ratio());
        Ldl ldl;
        ldl.SetThreshold(kThreshold);
        ldl.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
        const std::string why = Check(ldl, kThreshold, a, s, rng, tally, near_separation);
        if (!why.empty()) near.Fail(Format("case %d (n %d, min |eig| / max %.1e): %s", c, a.n, s.Ratio(), why.c_str()));
    }
    near.Note(Format("min |eig| / max down to %.1e, %d draws below %.0e redrawn; ", closest, redrawn, near_separation) +
              tally.Summary());
}

void NonFiniteGroup(Group& g) {
    Rng rng(1618u);
    Tally tally;
    const double bad[] = {NAN, INFINITY, -INFINITY};
    for (int c = 0; c < 60; ++c) {
        const int n = rng.Int(5, 120);
        KktOptions o;
        o.delta_c = RandomDeltaC(rng);
        Spectrum s;
        const Matrix a = Separated(rng, [&](Rng& r) { return RandomKkt(r, n, o).Emit(&r); }, s, tally.rejected);
        Matrix broken = a;
        const int count = rng.Int(1, 3);
        for (int t = 0; t < count; ++t) {
            const int k = rng.Int(0, a.Nnz() - 1);
            broken.values[k] = bad[rng.Int(0, 2)];
        }
        g.Case();
        Ldl ldl;
        ldl.SetThreshold(kThreshold);
        ldl.Analyze(a.n, a.n_primal, a.Nnz(), a.rows.data(), a.cols.data());
        const Status status = ldl.Factorize(broken.values.data());
        if (status != Status::NonFinite) {
            g.Fail(Format("case %d (n %d): %s", c, a.n, StatusName(status).c_str()));
            continue;
        }
        // A refused matrix leaves nothing behind: the finite one after it
        // factorizes as if it were the first.
        const std::string why = Check(ldl, kThreshold, a, s, rng, tally);
        if (!why.empty()) g.Fail(Format("case %d (n %d), the finite matrix after the refused one: %s", c, a.n, why.c_str()));
    }
    g.Note(tally.Summary());
}

// A 2x2 pivot whose two eigenvalues have one sign counts two negatives or
// none, a case no random family above reaches: in an equilibrated matrix
// such a pivot is taken only where the first row's 1x1 failed and the
// second row's diagonal is large, which only eliminations make. Here
// leaf l2 (diagonal d, entry 1 with r) makes r's diagonal about -1/d, and
// leaf l (diagonal 1 - delta, entry 1 with j) leaves j's about -delta, so
// in the root front {j, r} j's 1x1 fails beside b and (j, r) passes, with
// a determinant delta/d - b^2 > 0; with `sign` -1 the whole matrix is
// negated and the block is positive definite instead. The leaf l makes an
// eigenvalue of about delta/2: the inertia is compared down to 1e-13.
Matrix DefinitePair(Rng& rng, double sign) {
    const double delta = rng.Range(0.5e-9, 1e-9);
    const double d = rng.Range(0.5e-4, 1e-4);
    // 1x1 of j failing: delta < 1e-6 b; det > 0: b^2 < delta / d.
    const double b = rng.Range(1.1e6 * delta, 0.9 * std::sqrt(delta / d));
    Builder m(4, 4);
    const int l = 0, l2 = 1, j = 2, r = 3;  // the order the analysis keeps: leaves first, j before r
    m.Add(l, l, sign * (1.0 - delta));
    m.Add(j, l, sign);
    m.Add(l2, l2, sign * d);
    m.Add(r, l2, sign);
    m.Add(j, j, sign);
    m.Add(r, j, sign * b);
    m.Add(r, r, -sign);
    return m.Emit(nullptr);
}

void DefinitePairGroup(Group& g) {
    Rng rng(8080u);
    Tally tally;
    for (int c = 0; c < 16; ++c) {
        const double sign = c % 2 == 0 ? 1.0 : -1.0;
        const Matrix a = DefinitePair(rng, sign);
        g.Case();
        const std::string why = CheckFresh(a, Eigen(a), kThreshold, rng, tally, nullptr, 1e-13);
        if (!why.empty()) g.Fail(Format("case %d (%s definite pivot): %s", c, sign > 0 ? "negative" : "positive", why.c_str()));
    }
    g.Note(tally.Summary());
}

}  // namespace

int main() {
    Group a("a. random KKT"), b("b. block chain with dense rows"), c("c. delayed pivots"), d("d. IncreaseQuality"),
        e("e. root's last resort"), f1("f. rank-deficient (a row of J duplicated, delta_c = 0) -> Singular"),
        f2("f. near-singular (the duplicate perturbed by 1e-6) -> Ok"), g("g. non-finite values -> NonFinite"),
        h("h. 2x2 pivots of one sign");
    RandomKktGroup(a);
    a.Print();
    BlockChainGroup(b);
    b.Print();
    DelayedGroup(c);
    c.Print();
    IncreaseQualityGroup(d);
    d.Print();
    LastResortGroup(e);
    e.Print();
    RankDeficientGroups(f1, f2);
    f1.Print();
    f2.Print();
    NonFiniteGroup(g);
    g.Print();
    DefinitePairGroup(h);
    h.Print();
    int failed = 0;
    for (const Group* group : {&a, &b, &c, &d, &e, &f1, &f2, &g, &h}) failed += group->Failed();
    std::printf("ldl_check: %s (%d failures)\n", failed == 0 ? "OK" : "FAILED", failed);
    return failed == 0 ? 0 : 1;
}
