#!/usr/bin/env python3
"""The inertia-cube C API from Python (ctypes, standard library only).

A strict contact-implicit swing-up (N = 50), then balancing on corner A in
the simulator with the MPC, from the upright + 0.1 rad, for 5 s at 1 kHz with
a new torque every 20 ms. Array lengths come from the model's dimensions
(ic_model_dims) and the upright from the model (ic_balance_start with offset
0); then the swing-up from lying flat with no precomputed trajectory (the
contact-implicit MPC behind ic_controller), which balances there too.
Exit code 0 only when every part succeeds.

    cargo build --release -p inertia-cube-capi
    python3 examples/python/swing_up_and_balance.py [path/to/libinertia_cube_c.so]

The library is the first argument, else $INERTIA_CUBE_LIB, else
target/release/libinertia_cube_c.so of this repository.
"""

import ctypes
import os
import sys
from ctypes import POINTER, Structure, byref, c_bool, c_char_p, c_double, c_int, c_int32, c_size_t, c_void_p

IC_OK, IC_NULL_POINTER, IC_INVALID_ARGUMENT, IC_SOLVE_FAILED, IC_INTERNAL = range(5)


class Dims(Structure):
    _fields_ = [(name, c_size_t) for name in ("nq", "nx", "nu", "n_contacts", "n_forces", "n_params")]


class Residuals(Structure):
    _fields_ = [(name, c_double) for name in
                ("defect", "complementarity", "friction", "penetration", "bounds", "pin", "periodicity")]


class TrajoptSummary(Structure):
    _fields_ = [
        ("success", c_bool),
        ("ipopt_status", c_int32),
        ("iterations", c_size_t),
        ("stages", c_size_t),
        ("knots", c_size_t),
        ("h", c_double),
        ("duration", c_double),
        ("objective", c_double),
        ("peak_input", c_double),
        ("solve_seconds", c_double),
        ("residuals", Residuals),
    ]


class MpcOptions(Structure):
    _fields_ = [
        ("size", c_size_t),
        ("horizon", c_size_t),
        ("dt", c_double),
        ("u_max", c_double),
        ("friction_margin", c_double),
        ("min_normal_fraction", c_double),
        ("qp_time_limit", c_double),
        ("formulation", c_int32),
    ]


class ControllerStatistics(Structure):
    _fields_ = [
        ("steps", c_size_t),
        ("fallbacks", c_size_t),
        ("late", c_size_t),
        ("iterations", c_size_t),
        ("last_iterations", c_size_t),
        ("last_solve_seconds", c_double),
        ("max_solve_seconds", c_double),
        ("period", c_double),
    ]


def load(path):
    lib = ctypes.CDLL(path)
    dp, sz = POINTER(c_double), c_size_t
    names = POINTER(c_char_p)
    signatures = {
        "ic_version": (c_char_p, []),
        "ic_last_error": (c_char_p, [c_void_p]),
        "ic_model_dims": (c_int, [c_char_p, POINTER(Dims)]),
        "ic_balance_start": (c_int, [c_char_p, names, dp, sz, c_double, dp]),
        "ic_trajopt_new": (c_void_p, [c_char_p]),
        "ic_trajopt_free": (None, [c_void_p]),
        "ic_trajopt_set_preset": (c_int, [c_void_p, c_char_p]),
        "ic_trajopt_set_knots": (c_int, [c_void_p, sz]),
        "ic_trajopt_knots": (sz, [c_void_p]),
        "ic_trajopt_solve": (c_int, [c_void_p, dp, sz, dp, sz, dp, sz, dp, sz, POINTER(TrajoptSummary)]),
        "ic_mpc_default_options": (MpcOptions, []),
        "ic_mpc_new": (c_void_p, [POINTER(MpcOptions), names, dp, sz]),
        "ic_mpc_free": (None, [c_void_p]),
        "ic_mpc_step": (c_int, [c_void_p, dp, dp, dp]),
        "ic_mpc_period": (c_double, [c_void_p]),
        "ic_mpc_fallbacks": (sz, [c_void_p]),
        "ic_sim_new": (c_void_p, [c_double, names, dp, sz]),
        "ic_sim_free": (None, [c_void_p]),
        "ic_sim_reset": (c_int, [c_void_p, dp]),
        "ic_sim_step": (c_int, [c_void_p, dp, dp, dp]),
        "ic_sim_time": (c_double, [c_void_p]),
        "ic_controller_new": (c_void_p, [c_char_p, c_int, POINTER(MpcOptions), names, dp, sz, names, dp, sz, sz, c_double, dp, dp, dp]),
        "ic_controller_free": (None, [c_void_p]),
        "ic_controller_step": (c_int, [c_void_p, c_double, dp, dp, dp]),
        "ic_controller_period": (c_double, [c_void_p]),
        "ic_controller_stats": (c_int, [c_void_p, POINTER(ControllerStatistics)]),
    }
    for name, (restype, argtypes) in signatures.items():
        f = getattr(lib, name)
        f.restype, f.argtypes = restype, argtypes
    return lib


class IcError(RuntimeError):
    pass


def check(lib, status, handle, what):
    if status != IC_OK:
        raise IcError(f"{what}: status {status}: {lib.ic_last_error(handle).decode()}")


def dims(lib):
    d = Dims()
    check(lib, lib.ic_model_dims(None, byref(d)), None, "ic_model_dims")
    return d


def upright(lib):
    """The default model's upright state, computed by the model itself."""
    d = dims(lib)
    state = (c_double * d.nx)()
    check(lib, lib.ic_balance_start(None, None, None, 0, 0.0, state), None, "ic_balance_start")
    return state[2]


def swing_up(lib):
    problem = lib.ic_trajopt_new(b"swing-up")
    if not problem:
        raise IcError("ic_trajopt_new: " + lib.ic_last_error(None).decode())
    try:
        check(lib, lib.ic_trajopt_set_preset(problem, b"strict"), problem, "set_preset")
        check(lib, lib.ic_trajopt_set_knots(problem, 50), problem, "set_knots")
        n = lib.ic_trajopt_knots(problem)
        d = dims(lib)
        times = (c_double * (n + 1))()
        states = (c_double * ((n + 1) * d.nx))()
        inputs = (c_double * (n * d.nu))()
        forces = (c_double * (n * d.n_forces))()
        summary = TrajoptSummary()
        status = lib.ic_trajopt_solve(problem, times, len(times), states, len(states), inputs, len(inputs),
                                      forces, len(forces), byref(summary))
        last = states[n * d.nx:(n + 1) * d.nx]
        theta_up = upright(lib)
        r = summary.residuals
        worst = max(r.defect, r.complementarity, r.friction, r.penetration, r.bounds, r.pin)
        rates = max(abs(v) for v in last[4:])
        print(f"swing-up: status {status}, success {int(summary.success)}, N = {summary.knots}, "
              f"T = {times[n]:.3f} s, {summary.iterations} iterations, peak |u| = {summary.peak_input:.2f} N m, "
              f"worst residual {worst:.1e}")
        print(f"swing-up: final theta = {last[2]:.9f} (upright {theta_up:.9f}), final max |rate| = {rates:.1e}")
        check(lib, status, problem, "ic_trajopt_solve")
        if not (abs(last[2] - theta_up) < 1e-6 and rates < 1e-6 and worst <= 1e-6):
            raise IcError("swing-up: the final state is not upright at rest")
    finally:
        lib.ic_trajopt_free(problem)


def balance(lib, offset=0.1, duration=5.0, sim_dt=1e-3):
    sim = lib.ic_sim_new(sim_dt, None, None, 0)
    if not sim:
        raise IcError("ic_sim_new: " + lib.ic_last_error(None).decode())
    options = lib.ic_mpc_default_options()
    options.dt = 0.02
    mpc = lib.ic_mpc_new(byref(options), None, None, 0)
    if not mpc:
        lib.ic_sim_free(sim)
        raise IcError("ic_mpc_new: " + lib.ic_last_error(None).decode())
    try:
        d = dims(lib)
        theta_up = upright(lib)
        state = (c_double * d.nx)()
        forces = (c_double * d.n_forces)()
        check(lib, lib.ic_balance_start(None, None, None, 0, offset, state), None, "ic_balance_start")
        check(lib, lib.ic_sim_reset(sim, state), sim, "ic_sim_reset")
        steps = round(duration / sim_dt)
        per_control = round(lib.ic_mpc_period(mpc) / sim_dt)
        u, solve = c_double(0.0), c_double(0.0)
        max_u = max_solve = 0.0
        for k in range(steps):
            if k % per_control == 0:
                check(lib, lib.ic_mpc_step(mpc, state, byref(u), byref(solve)), mpc, "ic_mpc_step")
                max_u, max_solve = max(max_u, abs(u.value)), max(max_solve, solve.value)
            check(lib, lib.ic_sim_step(sim, byref(u), state, forces), sim, "ic_sim_step")
        error = abs(state[2] - theta_up)
        print(f"balance: from the upright + {offset:.2f} rad, t = {lib.ic_sim_time(sim):.3f} s, "
              f"{steps // per_control} MPC steps, {lib.ic_mpc_fallbacks(mpc)} fallbacks, max |u| = {max_u:.3f} N m, "
              f"max MPC solve {1e3 * max_solve:.3f} ms")
        print(f"balance: final |theta - upright| = {error:.3e}, thetad = {state[6]:.3e}")
        if not error < 0.01:
            raise IcError("balance: not upright at the end")
    finally:
        lib.ic_mpc_free(mpc)
        lib.ic_sim_free(sim)


IC_CONTROLLER_CONTACT_IMPLICIT_MPC = 4


def swing_up_without_reference(lib, duration=8.0, sim_dt=1e-3):
    """From lying flat with no precomputed trajectory: the contact-implicit
    MPC lifts the cube onto corner A, then the balance MPC it hands over to
    balances it there and brings the wheel to rest (its period is then the
    balance MPC's: the loop asks for it after every step)."""
    options = lib.ic_mpc_default_options()
    mpc = lib.ic_controller_new(None, IC_CONTROLLER_CONTACT_IMPLICIT_MPC, byref(options), None, None, 0, None, None, 0,
                                0, 0.0, None, None, None)
    if not mpc:
        raise IcError("ic_controller_new: " + lib.ic_last_error(None).decode())
    sim = lib.ic_sim_new(sim_dt, None, None, 0)
    try:
        theta_up = upright(lib)
        d = dims(lib)
        state = (c_double * d.nx)(0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # lying on face AB at rest
        check(lib, lib.ic_sim_reset(sim, state), sim, "ic_sim_reset")
        u, solve = c_double(0.0), c_double(0.0)
        max_u = 0.0
        next_control = 0
        for k in range(round(duration / sim_dt)):
            if k == next_control:
                check(lib, lib.ic_controller_step(mpc, k * sim_dt, state, byref(u), byref(solve)), mpc, "ic_controller_step")
                max_u = max(max_u, abs(u.value))
                next_control = k + max(1, round(lib.ic_controller_period(mpc) / sim_dt))
            check(lib, lib.ic_sim_step(sim, byref(u), state, None), sim, "ic_sim_step")
        stats = ControllerStatistics()
        check(lib, lib.ic_controller_stats(mpc, byref(stats)), mpc, "ic_controller_stats")
        error = abs(state[2] - theta_up)
        print(f"swing-up without a reference: max |u| = {max_u:.3f} N m, final wheel rate {state[7]:.3f} rad/s, torque {u.value:.3f} N m")
        print(f"swing-up without a reference: {stats.steps} steps, {stats.fallbacks} fallbacks, {stats.iterations} iterations "
              f"(last step {stats.last_iterations}, {1e3 * stats.last_solve_seconds:.2f} ms), max solve {1e3 * stats.max_solve_seconds:.1f} ms, "
              f"period now {1e3 * stats.period:.0f} ms")
        print(f"swing-up without a reference: final |theta - upright| = {error:.3e}, thetad = {state[6]:.3e}")
        if not (error < 0.01 and abs(state[6]) < 0.05):
            raise IcError("swing-up without a reference: not balanced at the end")
    finally:
        lib.ic_controller_free(mpc)
        lib.ic_sim_free(sim)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    default = os.path.join(here, "..", "..", "target", "release", "libinertia_cube_c.so")
    path = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("INERTIA_CUBE_LIB", default)
    lib = load(path)
    print("inertia_cube", lib.ic_version().decode())
    ok = True
    for part in (swing_up, balance, swing_up_without_reference):
        try:
            part(lib)
        except IcError as e:
            print(e, file=sys.stderr)
            ok = False
    print("result: OK" if ok else "result: FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
