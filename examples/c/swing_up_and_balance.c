/*
 * The inertia-cube C API end to end: a strict contact-implicit swing-up
 * (N = 50), then balancing on corner A in the simulator with the MPC, from
 * the upright + 0.1 rad, for 5 s at 1 kHz with a new torque every 20 ms,
 * and the swing-up from lying flat with no precomputed trajectory (the
 * contact-implicit MPC behind ic_controller) that balances there too.
 * Every array is sized from the model's dimensions (ic_model_dims), and the
 * upright comes from the model (ic_balance_start with offset 0).
 *
 * Build (from the repository root, after `cargo build --release -p inertia-cube-capi`):
 *   cc -std=c11 -Icapi/include examples/c/swing_up_and_balance.c \
 *      -Ltarget/release -linertia_cube_c -Wl,-rpath,$PWD/target/release -lm -o swing_up_and_balance
 * or against an installed copy (cargo run --release -p inertia-cube-capi
 * --bin inertia-cube-install -- --prefix PREFIX, then
 * PKG_CONFIG_PATH=PREFIX/lib/pkgconfig):
 *   cc -std=c11 examples/c/swing_up_and_balance.c $(pkg-config --cflags --libs inertia_cube) -lm -o swing_up_and_balance
 * (`pkg-config --static --libs inertia_cube` lists what the static library needs).
 *
 * Exit code 0 only when both parts succeed.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "inertia_cube.h"

/* The upright of the default model, from the model itself. */
static double upright_theta(void) {
    double state[64];
    if (ic_balance_start(NULL, NULL, NULL, 0, 0.0, state) != IC_OK) {
        fprintf(stderr, "ic_balance_start: %s\n", ic_last_error(NULL));
        return NAN;
    }
    return state[2];
}

/* Prints the call's error and fails when status is not IC_OK. */
static int check(ic_status status, const void *handle, const char *what) {
    if (status == IC_OK) {
        return 1;
    }
    fprintf(stderr, "%s: status %d: %s\n", what, (int)status, ic_last_error(handle));
    return 0;
}

static int swing_up(void) {
    ic_trajopt *problem = ic_trajopt_new("swing-up");
    if (problem == NULL) {
        fprintf(stderr, "ic_trajopt_new: %s\n", ic_last_error(NULL));
        return 0;
    }
    int ok = check(ic_trajopt_set_preset(problem, "strict"), problem, "set_preset") &&
             check(ic_trajopt_set_knots(problem, 50), problem, "set_knots");
    ic_dims d;
    ok = ok && check(ic_trajopt_dims(problem, &d), problem, "ic_trajopt_dims");
    size_t n = ic_trajopt_knots(problem);
    double *times = malloc((n + 1) * sizeof *times);
    double *states = malloc((n + 1) * d.nx * sizeof *states);
    double *inputs = malloc(n * d.nu * sizeof *inputs);
    double *forces = malloc(n * d.n_forces * sizeof *forces);
    ic_trajopt_summary summary;
    double upright = upright_theta();
    if (ok && times && states && inputs && forces) {
        ic_status status = ic_trajopt_solve(problem, times, n + 1, states, (n + 1) * d.nx, inputs, n * d.nu,
                                            forces, n * d.n_forces, &summary);
        ok = check(status, problem, "ic_trajopt_solve");
        const double *last = states + n * d.nx;
        const ic_residuals *r = &summary.residuals;
        double worst = fmax(fmax(fmax(r->defect, r->complementarity), fmax(r->friction, r->penetration)),
                            fmax(r->bounds, r->pin));
        double rates = fmax(fmax(fabs(last[4]), fabs(last[5])), fmax(fabs(last[6]), fabs(last[7])));
        printf("swing-up: status %d, success %d, N = %zu, T = %.3f s, %zu iterations, peak |u| = %.2f N m, "
               "worst residual %.1e\n",
               (int)status, (int)summary.success, summary.knots, times[n], summary.iterations,
               summary.peak_input, worst);
        printf("swing-up: final theta = %.9f (upright %.9f), final max |rate| = %.1e\n", last[2], upright,
               rates);
        if (ok && !(fabs(last[2] - upright) < 1e-6 && rates < 1e-6 && worst <= 1e-6)) {
            fprintf(stderr, "swing-up: the final state is not upright at rest\n");
            ok = 0;
        }
    } else if (ok) {
        fprintf(stderr, "out of memory\n");
        ok = 0;
    }
    free(times);
    free(states);
    free(inputs);
    free(forces);
    ic_trajopt_free(problem);
    return ok;
}

static int balance(void) {
    const double sim_dt = 0.001, duration = 5.0, offset = 0.1;
    ic_sim *sim = ic_sim_new(sim_dt, NULL, NULL, 0);
    if (sim == NULL) {
        fprintf(stderr, "ic_sim_new: %s\n", ic_last_error(NULL));
        return 0;
    }
    ic_mpc_options options = ic_mpc_default_options();
    options.dt = 0.02;
    ic_mpc *mpc = ic_mpc_new(&options, NULL, NULL, 0);
    if (mpc == NULL) {
        fprintf(stderr, "ic_mpc_new: %s\n", ic_last_error(NULL));
        ic_sim_free(sim);
        return 0;
    }
    ic_dims d;
    double state[64], forces[64], upright = upright_theta();
    int ok = check(ic_model_dims(NULL, &d), NULL, "ic_model_dims") && d.nx <= 64 && d.n_forces <= 64 &&
             check(ic_balance_start(NULL, NULL, NULL, 0, offset, state), NULL, "ic_balance_start") &&
             check(ic_sim_reset(sim, state), sim, "ic_sim_reset");
    int steps = (int)lround(duration / sim_dt), per_control = (int)lround(ic_mpc_period(mpc) / sim_dt);
    double u = 0.0, max_u = 0.0, max_solve = 0.0, min_normal_a = INFINITY;
    for (int k = 0; ok && k < steps; k++) {
        if (k % per_control == 0) {
            double solve_seconds = 0.0;
            ok = check(ic_mpc_step(mpc, state, &u, &solve_seconds), mpc, "ic_mpc_step");
            max_u = fmax(max_u, fabs(u));
            max_solve = fmax(max_solve, solve_seconds);
        }
        ok = ok && check(ic_sim_step(sim, &u, state, forces), sim, "ic_sim_step");
        if (k > 0) {
            min_normal_a = fmin(min_normal_a, forces[1]);
        }
    }
    double error = fabs(state[2] - upright);
    printf("balance: from the upright + %.2f rad, t = %.3f s, %d MPC steps, %zu fallbacks, max |u| = %.3f N m, "
           "max MPC solve %.3f ms, min ln_A = %.3f N\n",
           offset, ic_sim_time(sim), steps / per_control, ic_mpc_fallbacks(mpc), max_u, 1e3 * max_solve,
           min_normal_a);
    printf("balance: final |theta - upright| = %.3e, thetad = %.3e\n", error, state[6]);
    if (ok && !(error < 0.01)) {
        fprintf(stderr, "balance: not upright at the end\n");
        ok = 0;
    }
    ic_mpc_free(mpc);
    ic_sim_free(sim);
    return ok;
}

/* The swing-up from lying flat with no precomputed trajectory: the
   contact-implicit MPC (Ipopt on the full contact model every 40 ms) lifts
   the cube onto corner A, then hands over to the balance MPC, which
   balances it there and brings the wheel to rest, on the simulator. The
   period changes at the handover, so the loop asks for it after every
   step. */
static int swing_up_without_reference(void) {
    const double sim_dt = 0.001, duration = 8.0;
    ic_mpc_options options = ic_mpc_default_options();
    ic_controller *mpc = ic_controller_new(NULL, IC_CONTROLLER_CONTACT_IMPLICIT_MPC, &options, NULL, NULL, 0, NULL, NULL, 0,
                                           0, 0.0, NULL, NULL, NULL);
    ic_sim *sim = ic_sim_new(sim_dt, NULL, NULL, 0);
    if (mpc == NULL || sim == NULL) {
        fprintf(stderr, "ic_controller_new / ic_sim_new: %s\n", ic_last_error(NULL));
        ic_controller_free(mpc);
        ic_sim_free(sim);
        return 0;
    }
    /* Lying on face AB at rest: the centre L/2 above the ground. */
    double state[8] = {0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, upright = upright_theta();
    int ok = check(ic_sim_reset(sim, state), sim, "ic_sim_reset");
    int steps = (int)lround(duration / sim_dt), next_control = 0;
    double u = 0.0, max_u = 0.0, upright_at = -1.0;
    for (int k = 0; ok && k < steps; k++) {
        if (k == next_control) {
            ok = check(ic_controller_step(mpc, k * sim_dt, state, &u, NULL), mpc, "ic_controller_step");
            max_u = fmax(max_u, fabs(u));
            long per_control = lround(ic_controller_period(mpc) / sim_dt);
            next_control = k + (per_control > 0 ? (int)per_control : 1);
        }
        ok = ok && check(ic_sim_step(sim, &u, state, NULL), sim, "ic_sim_step");
        if (upright_at < 0.0 && fabs(state[2] - upright) < 0.01 && fabs(state[6]) < 0.05) {
            upright_at = ic_sim_time(sim);
        }
    }
    ic_controller_statistics stats;
    ok = ok && check(ic_controller_stats(mpc, &stats), mpc, "ic_controller_stats");
    double error = fabs(state[2] - upright);
    printf("swing-up without a reference: first within 0.01 rad at %.2f s, max |u| = %.3f N m, final wheel rate %.3f rad/s, torque %.3f N m\n",
           upright_at, max_u, state[7], u);
    if (ok) {
        printf("swing-up without a reference: %zu steps, %zu fallbacks, %zu iterations (last step %zu, %.2f ms), max solve %.1f ms, period now %.0f ms\n",
               stats.steps, stats.fallbacks, stats.iterations, stats.last_iterations, 1e3 * stats.last_solve_seconds,
               1e3 * stats.max_solve_seconds, 1e3 * stats.period);
    }
    printf("swing-up without a reference: final |theta - upright| = %.3e, thetad = %.3e\n", error, state[6]);
    if (ok && !(error < 0.01 && fabs(state[6]) < 0.05)) {
        fprintf(stderr, "swing-up without a reference: not balanced at the end\n");
        ok = 0;
    }
    ic_controller_free(mpc);
    ic_sim_free(sim);
    return ok;
}

int main(void) {
    printf("inertia_cube %s\n", ic_version());
    int ok = swing_up();
    ok = balance() && ok;
    ok = swing_up_without_reference() && ok;
    printf("%s\n", ok ? "result: OK" : "result: FAILED");
    return ok ? 0 : 1;
}
