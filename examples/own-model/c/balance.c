/* The C API over this crate's registry: the triangle balanced on a corner
   through libtribot (src/lib.rs exports inertia-cube's C API with the
   crate's own registry, inertia_cube_capi::c_api_over!). The same calls
   as examples/c/swing_up_and_balance.c, with the model named.

     cc c/balance.c -I INERTIA_CUBE/capi/include -L TARGET/release -ltribot -lm -o balance
     LD_LIBRARY_PATH=TARGET/release ./balance                                        */
#include <math.h>
#include <stdio.h>

#include "inertia_cube.h"

int main(void) {
    const char *model = "tribot";
    const double sim_dt = 0.001, duration = 5.0, offset = 0.1;
    ic_dims d;
    if (ic_model_dims(model, &d) != IC_OK || d.nx > 16 || d.nu != 1) {
        fprintf(stderr, "ic_model_dims(%s): %s\n", model, ic_last_error(NULL));
        return 1;
    }
    double state[16], rest[16];
    if (ic_balance_start(model, NULL, NULL, 0, 0.0, rest) != IC_OK || ic_balance_start(model, NULL, NULL, 0, offset, state) != IC_OK) {
        fprintf(stderr, "ic_balance_start: %s\n", ic_last_error(NULL));
        return 1;
    }
    ic_mpc_options options = ic_mpc_default_options();
    ic_controller *mpc = ic_controller_new(model, IC_CONTROLLER_BALANCE_MPC, &options, NULL, NULL, 0, NULL, NULL, 0, 0, 0.0, NULL, NULL, NULL);
    ic_sim *sim = ic_sim_new_model(model, sim_dt, NULL, NULL, 0);
    if (mpc == NULL || sim == NULL || ic_sim_reset(sim, state) != IC_OK) {
        fprintf(stderr, "ic_controller_new / ic_sim_new_model: %s\n", ic_last_error(NULL));
        return 1;
    }
    int steps = (int)lround(duration / sim_dt), next_control = 0, ok = 1;
    double u = 0.0;
    const int theta = 2, thetad = 2 + (int)d.nq;
    for (int k = 0; ok && k < steps; k++) {
        if (k == next_control) {
            ok = ic_controller_step(mpc, k * sim_dt, state, &u, NULL) == IC_OK;
            long per_control = lround(ic_controller_period(mpc) / sim_dt);
            next_control = k + (per_control > 0 ? (int)per_control : 1);
        }
        ok = ok && ic_sim_step(sim, &u, state, NULL) == IC_OK;
    }
    if (!ok) {
        fprintf(stderr, "the loop stopped: %s\n", ic_last_error(NULL));
        return 1;
    }
    double error = fabs(state[theta] - rest[theta]);
    printf("%s from %+.2f rad: final |theta - rest| = %.3e, thetad = %.3e\n", model, offset, error, state[thetad]);
    ic_controller_free(mpc);
    ic_sim_free(sim);
    if (!(error < 0.01 && fabs(state[thetad]) < 0.05)) {
        fprintf(stderr, "%s: not balanced at the end\n", model);
        return 1;
    }
    printf("c api over the crate's registry: OK\n");
    return 0;
}
