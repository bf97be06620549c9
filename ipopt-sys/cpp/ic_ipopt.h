/* A small C interface to Ipopt 3.14 (compiled from the ipopt-src crate)
 * with MUMPS as its linear solver, for inertia-cube's Rust layer; the
 * inequalities are condensed out of the KKT system before MUMPS sees it,
 * and factorizations that would only confirm a wrong inertia are skipped.
 *
 * Why not Ipopt's own IpStdCInterface: it cannot hand Ipopt a linear
 * solver (this Ipopt is built without one and gets MUMPS through the
 * `custom` hook), it reports no last iterate of a failed solve, and it has
 * no way to count and time the KKT factorizations. */
#ifndef IC_IPOPT_H
#define IC_IPOPT_H

#ifdef __cplusplus
extern "C" {
#endif

typedef double ic_number;
typedef int ic_index;
typedef int ic_bool;
typedef void* ic_user_data;

typedef ic_bool (*ic_sizes_cb)(ic_index* n, ic_index* m, ic_index* nnz_jac_g, ic_index* nnz_h_lag,
                               ic_user_data user_data);
typedef ic_bool (*ic_init_cb)(ic_index n, ic_bool init_x, ic_number* x, ic_bool init_z, ic_number* z_l,
                              ic_number* z_u, ic_index m, ic_bool init_lambda, ic_number* lambda,
                              ic_user_data user_data);
typedef ic_bool (*ic_bounds_cb)(ic_index n, ic_number* x_l, ic_number* x_u, ic_index m, ic_number* g_l,
                                ic_number* g_u, ic_user_data user_data);
typedef ic_bool (*ic_eval_f_cb)(ic_index n, const ic_number* x, ic_bool new_x, ic_number* obj_value,
                                ic_user_data user_data);
typedef ic_bool (*ic_eval_grad_f_cb)(ic_index n, const ic_number* x, ic_bool new_x, ic_number* grad_f,
                                     ic_user_data user_data);
typedef ic_bool (*ic_eval_g_cb)(ic_index n, const ic_number* x, ic_bool new_x, ic_index m, ic_number* g,
                                ic_user_data user_data);
typedef ic_bool (*ic_eval_jac_g_cb)(ic_index n, const ic_number* x, ic_bool new_x, ic_index m,
                                    ic_index nele_jac, ic_index* i_row, ic_index* j_col, ic_number* values,
                                    ic_user_data user_data);
typedef ic_bool (*ic_eval_h_cb)(ic_index n, const ic_number* x, ic_bool new_x, ic_number obj_factor,
                                ic_index m, const ic_number* lambda, ic_bool new_lambda, ic_index nele_hess,
                                ic_index* i_row, ic_index* j_col, ic_number* values, ic_user_data user_data);
/* `inf_pr` is Ipopt's own argument: the violation of its internal, scaled
 * formulation (slacks included). `constr_viol` is the unscaled violation of
 * the original constraints, the quantity Ipopt's `constr_viol_tol` test
 * judges; in the restoration phase, where Ipopt does not compute it for the
 * original problem, it repeats `inf_pr`. */
typedef ic_bool (*ic_intermediate_cb)(ic_index alg_mod, ic_index iter_count, ic_number obj_value,
                                      ic_number inf_pr, ic_number constr_viol, ic_number inf_du, ic_number mu,
                                      ic_number d_norm,
                                      ic_number regularization_size, ic_number alpha_du, ic_number alpha_pr,
                                      ic_index ls_trials, ic_user_data user_data);

typedef struct {
    ic_sizes_cb sizes;
    ic_init_cb init;
    ic_bounds_cb bounds;
    ic_eval_f_cb eval_f;
    ic_eval_grad_f_cb eval_grad_f;
    ic_eval_g_cb eval_g;
    ic_eval_jac_g_cb eval_jac_g;
    ic_eval_h_cb eval_h;
    ic_intermediate_cb intermediate; /* may be NULL */
} ic_callbacks;

/* Where the solve writes its point. The caller owns the buffers (x, z_l,
 * z_u: n values; g, lambda: m values); `finalized` is set to 1 only when
 * Ipopt reported a point (finalize_solution). */
typedef struct {
    ic_number* x;
    ic_number* z_l;
    ic_number* z_u;
    ic_number* g;
    ic_number* lambda;
    ic_number objective;
    ic_bool finalized;
} ic_solution;

/* The linear solver's share of a solve: its calls counted and timed
 * around MUMPS. */
typedef struct {
    long factorizations;       /* calls with a new matrix (inertia corrections included) */
    double factorization_seconds; /* those calls: numeric factorization and its first solve */
    long backsolves;           /* calls with the factorization kept */
    double backsolve_seconds;
    double symbolic_seconds;   /* InitializeStructure: analysis and ordering */
    long kkt_rows;             /* rows of Ipopt's augmented system (the last structure) */
    long factored_rows;        /* rows factorized: fewer once the inequalities are condensed */
    long skipped_attempts;     /* unperturbed first attempts answered "wrong inertia" unfactorized */
    long delayed_pivots;       /* pivots passed to a parent front (condensed_factorization multifrontal) */
    long singular;             /* condensed matrices found singular (Ipopt then regularizes) */
    long relaxed_pivots;       /* pivots the multifrontal factorization took at its relaxed threshold */
    /* Condensed matrices MUMPS factorized in place of the multifrontal
     * factorization, by cause: it found no pivot stable enough; it took a
     * weak pivot (its last resort, far below the threshold); IncreaseQuality
     * had exhausted it. */
    long fallback_unstable;
    long fallback_weak;
    long fallback_quality;
    long shadow_factorizations; /* multifrontal_shadow: matrices MUMPS factorized as well */
    long shadow_mismatches;     /* ... accepted, whose inertia MUMPS counted otherwise (or found singular) */
    long shadow_singular_disputed; /* ... found singular, which MUMPS factorized */
    double mumps_wait_seconds;  /* waiting for the lock around MUMPS (the only one a solve takes) */
    long right_hand_sides;      /* solved, over all calls: more than the calls when Ipopt hands over several
                                 * at once (the low-rank update of its limited-memory Hessian) */
    /* With the option linear_solve_check yes: the solutions checked against the full system, and the worst
     * normwise backward error ||K x - b|| / (||K|| ||x|| + ||b||) among them (infinity norms) */
    long checked_right_hand_sides;
    double worst_backward_error;
} ic_profile;

typedef struct ic_problem ic_problem;

/* NULL only when out of memory. */
ic_problem* ic_problem_new(void);
void ic_problem_free(ic_problem* problem);

/* 1 when Ipopt accepted the option. `linear_solver` takes `mumps` (the
 * default) or any value this Ipopt accepts. Five options are this
 * library's, not Ipopt's:
 * - `inequality_condensing`, `yes` (the default) or `no`: the inequality
 *   slacks and their multipliers are eliminated from the KKT system before
 *   it is factorized (exact algebra, half the rows on a contact
 *   transcription);
 * - `condensed_factorization`, `multifrontal` (the default) or `mumps`:
 *   what factorizes the condensed system, this library's multifrontal
 *   LDL^T (ic_ldl.hpp) or MUMPS; a system of another layout always goes to
 *   MUMPS whole;
 * - `multifrontal_pivtol`, a number in (0, 1), 1e-6 by default: the
 *   multifrontal factorization's pivot threshold, raised by Ipopt when a
 *   solve is not accurate enough;
 * - `multifrontal_shadow`, `yes` or `no` (the default): MUMPS factorizes
 *   every condensed matrix the multifrontal factorization accepted as well,
 *   and the two inertias are compared (ic_profile's shadow_* counts): a
 *   check for tests, at about twice the cost;
 * - `perturbation_memory`, `yes` (the default) or `no`: when an iteration's
 *   unperturbed KKT matrix had the wrong inertia, the next iteration does
 *   not factorize its own before the perturbed one (it is tried again now
 *   and then). */
ic_bool ic_add_str_option(ic_problem* problem, const char* name, const char* value);
ic_bool ic_add_int_option(ic_problem* problem, const char* name, ic_index value);
ic_bool ic_add_num_option(ic_problem* problem, const char* name, ic_number value);

/* Runs one solve and returns Ipopt's ApplicationReturnStatus. Never
 * throws: an exception inside Ipopt is its status. `profile` may be NULL. */
int ic_solve(ic_problem* problem, const ic_callbacks* callbacks, ic_user_data user_data,
             ic_solution* solution, ic_profile* profile);

/* The Ipopt version this library was built from, e.g. "3.14.16". */
const char* ic_ipopt_version(void);

/* The multifrontal LDL^T of `condensed_factorization multifrontal` on its
 * own, for tests and benchmarks: factorizes the symmetric matrix given by
 * `nnz` triplets (1-based, either triangle, duplicates add up; rows from
 * `n_primal` on are constraint rows) with pivot threshold `pivtol`, and
 * overwrites the `nrhs` right-hand sides in `rhs` (n each) with the
 * solutions. 0 on success, with the number of negative eigenvalues in
 * `negatives`; 1 when the matrix is singular (to working precision: a
 * rank-deficient J_c with no regularization); 2 when it found no pivot it
 * could take stably (a matrix it cannot vouch for; the KKT solver hands such
 * a one to MUMPS); -1 on bad input (a value that is NaN or infinite among
 * them). */
int ic_ldl_solve(ic_index n, ic_index n_primal, ic_index nnz, const ic_index* rows, const ic_index* cols,
                 const ic_number* values, ic_number pivtol, ic_index nrhs, ic_number* rhs, ic_index* negatives);

/* Forgets what the linear solver keeps about the last few KKT structures
 * the calling thread saw (each thread keeps its own): the condensing's block
 * classification and the multifrontal LDL^T's ordering. The next solve of
 * each structure then pays for its analysis again, as the first solve of a
 * process does. For benchmarks that repeat a solve. */
void ic_ldl_forget_analyses(void);

#ifdef __cplusplus
}
#endif

#endif
