// The C interface of ic_ipopt.h: a TNLP over C callbacks, MUMPS handed to
// Ipopt through AlgorithmBuilder's custom-solver hook, and a timing layer
// between Ipopt and MUMPS.
#include "ic_ipopt.h"

#include "IpAlgBuilder.hpp"
#include "IpIpoptApplication.hpp"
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

#include <chrono>
#include <cstring>
#include <new>
#include <string>

using namespace Ipopt;

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Forwards every call to MUMPS and counts and times the ones that
// factorize: the benchmark's profile (factorizations per iteration, time
// per factorization and per back-solve) comes from here.
class TimedSolver : public SparseSymLinearSolverInterface {
public:
    TimedSolver(SmartPtr<SparseSymLinearSolverInterface> inner, ic_profile* profile)
        : inner_(inner), profile_(profile) {}

    bool InitializeImpl(const OptionsList& options, const std::string& prefix) override {
        return inner_->Initialize(Jnlst(), IpNLP(), IpData(), IpCq(), options, prefix);
    }

    ESymSolverStatus InitializeStructure(Index dim, Index nonzeros, const Index* ia, const Index* ja) override {
        auto start = std::chrono::steady_clock::now();
        ESymSolverStatus status = inner_->InitializeStructure(dim, nonzeros, ia, ja);
        profile_->symbolic_seconds += seconds_since(start);
        return status;
    }

    Number* GetValuesArrayPtr() override { return inner_->GetValuesArrayPtr(); }

    ESymSolverStatus MultiSolve(bool new_matrix, const Index* ia, const Index* ja, Index nrhs, Number* rhs_vals,
                                bool check_NegEVals, Index numberOfNegEVals) override {
        auto start = std::chrono::steady_clock::now();
        ESymSolverStatus status =
            inner_->MultiSolve(new_matrix, ia, ja, nrhs, rhs_vals, check_NegEVals, numberOfNegEVals);
        double elapsed = seconds_since(start);
        if (new_matrix) {
            profile_->factorizations += 1;
            profile_->factorization_seconds += elapsed;
        } else {
            profile_->backsolves += 1;
            profile_->backsolve_seconds += elapsed;
        }
        return status;
    }

    Index NumberOfNegEVals() const override { return inner_->NumberOfNegEVals(); }
    bool IncreaseQuality() override { return inner_->IncreaseQuality(); }
    bool ProvidesInertia() const override { return inner_->ProvidesInertia(); }
    EMatrixFormat MatrixFormat() const override { return inner_->MatrixFormat(); }
    bool ProvidesDegeneracyDetection() const override { return inner_->ProvidesDegeneracyDetection(); }
    ESymSolverStatus DetermineDependentRows(const Index* ia, const Index* ja, std::list<Index>& c_deps) override {
        return inner_->DetermineDependentRows(ia, ja, c_deps);
    }

private:
    SmartPtr<SparseSymLinearSolverInterface> inner_;
    ic_profile* profile_;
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
                               IpoptCalculatedQuantities*) override {
        if (cb_.intermediate == nullptr) {
            return true;
        }
        return cb_.intermediate(static_cast<ic_index>(mode), iter, obj_value, inf_pr, inf_du, mu, d_norm,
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

struct ic_problem {
    SmartPtr<IpoptApplication> app;
    bool mumps = true;
};

extern "C" {

ic_problem* ic_problem_new(void) {
    try {
        ic_problem* problem = new ic_problem;
        problem->app = new IpoptApplication();
        SmartPtr<RegisteredOptions> registered = problem->app->RegOptions();
        registered->SetRegisteringCategory("Mumps Linear Solver");
        MumpsSolverInterface::RegisterOptions(registered);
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
            SmartPtr<SparseSymLinearSolverInterface> timed = new TimedSolver(new MumpsSolverInterface(), stats);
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

}  // extern "C"
