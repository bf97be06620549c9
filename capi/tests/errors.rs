//! Bad input through the C API: every case returns an error code and a
//! message naming the argument, and never crashes.

use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr::{null, null_mut};

use inertia_cube_c::ic_status::{self, *};
use inertia_cube_c::*;

fn message(handle: *const c_void) -> String {
    unsafe { CStr::from_ptr(ic_last_error(handle)) }.to_str().unwrap().to_string()
}

fn thread_message() -> String {
    message(null())
}

fn c(s: &str) -> CString {
    CString::new(s).unwrap()
}

/// `status` is `expected` and the handle's (and the thread's) message contains every `parts`.
#[track_caller]
fn expect(status: ic_status, expected: ic_status, handle: *const c_void, parts: &[&str]) {
    assert_eq!(status, expected, "message: {}", message(handle));
    let m = message(handle);
    for p in parts {
        assert!(m.contains(p), "{p:?} not in {m:?}");
    }
    assert_eq!(m, thread_message(), "the thread's message is the last one too");
}

fn upright() -> [f64; 8] {
    let mut s = [0.0; 8];
    assert_eq!(unsafe { ic_balance_start(null(), null(), null(), 0, 0.0, s.as_mut_ptr()) }, IC_OK);
    s
}

#[test]
fn null_handles_and_null_arguments() {
    unsafe {
        let mut u = 0.0;
        let x = upright();
        expect(ic_trajopt_set_knots(null_mut(), 10), IC_NULL_POINTER, null(), &["ic_trajopt_set_knots", "`ic_trajopt` is NULL"]);
        expect(ic_mpc_step(null_mut(), x.as_ptr(), &mut u, null_mut()), IC_NULL_POINTER, null(), &["ic_mpc_step", "`ic_mpc` is NULL"]);
        expect(ic_sim_step(null_mut(), &0.0, null_mut(), null_mut()), IC_NULL_POINTER, null(), &["`ic_sim` is NULL"]);
        expect(
            ic_trajopt_solve(null_mut(), null_mut(), 0, null_mut(), 0, null_mut(), 0, null_mut(), 0, null_mut()),
            IC_NULL_POINTER,
            null(),
            &["ic_trajopt_solve"],
        );
        assert_eq!(ic_trajopt_knots(null()), 0);
        assert!(ic_sim_time(null()).is_nan());
        assert!(ic_mpc_period(null()).is_nan());
        assert!(ic_trajopt_to_toml(null_mut()).is_null());
        ic_trajopt_free(null_mut());
        ic_mpc_free(null_mut());
        ic_sim_free(null_mut());

        // Constructors: NULL and the thread's message.
        assert!(ic_trajopt_new(null()).is_null());
        assert!(thread_message().contains("ic_trajopt_new: `problem` is NULL"), "{}", thread_message());
        assert!(ic_trajopt_from_toml(null()).is_null());
        assert!(thread_message().contains("`toml` is NULL"));
        let one = [0.1];
        assert!(ic_mpc_new(null(), null(), one.as_ptr(), 1).is_null());
        assert!(thread_message().contains("`param_names` is NULL but n_params = 1"), "{}", thread_message());
        let names = [c("mu")];
        let name_ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
        assert!(ic_sim_new(1e-3, name_ptrs.as_ptr(), null(), 1).is_null());
        assert!(thread_message().contains("`param_values` is NULL"), "{}", thread_message());
        let bad_names = [null::<c_char>()];
        assert!(ic_sim_new(1e-3, bad_names.as_ptr(), one.as_ptr(), 1).is_null());
        assert!(thread_message().contains("`param_names[0]` is NULL"), "{}", thread_message());

        // Required pointers of methods.
        let mpc = ic_mpc_new(null(), null(), null(), 0);
        assert!(!mpc.is_null(), "{}", thread_message());
        let h = mpc as *const c_void;
        expect(ic_mpc_step(mpc, null(), &mut u, null_mut()), IC_NULL_POINTER, h, &["`state` is NULL"]);
        expect(ic_mpc_step(mpc, x.as_ptr(), null_mut(), null_mut()), IC_NULL_POINTER, h, &["`u` is NULL"]);
        assert_eq!(ic_mpc_step(mpc, x.as_ptr(), &mut u, null_mut()), IC_OK, "solve_seconds may be NULL");
        ic_mpc_free(mpc);

        let sim = ic_sim_new(1e-3, null(), null(), 0);
        let h = sim as *const c_void;
        expect(ic_sim_reset(sim, null()), IC_NULL_POINTER, h, &["ic_sim_reset", "`state` is NULL"]);
        expect(ic_sim_get_state(sim, null_mut()), IC_NULL_POINTER, h, &["`state` is NULL"]);
        expect(ic_sim_push(sim, null()), IC_NULL_POINTER, h, &["`impulse` is NULL"]);
        assert_eq!(ic_sim_reset(sim, x.as_ptr()), IC_OK);
        expect(ic_sim_step(sim, null(), null_mut(), null_mut()), IC_NULL_POINTER, h, &["`u` is NULL"]);
        assert_eq!(ic_sim_step(sim, &0.0, null_mut(), null_mut()), IC_OK, "outputs may be NULL");
        ic_sim_free(sim);

        let t = ic_trajopt_new(c("swing-up").as_ptr());
        let h = t as *const c_void;
        expect(ic_trajopt_set_preset(t, null()), IC_NULL_POINTER, h, &["`preset` is NULL"]);
        expect(ic_trajopt_set_param(t, null(), 1.0), IC_NULL_POINTER, h, &["`name` is NULL"]);
        expect(ic_trajopt_merge_toml(t, null()), IC_NULL_POINTER, h, &["`toml` is NULL"]);
        let zeros = [0.0; 16];
        expect(ic_trajopt_set_guess(t, 1, 0.1, zeros.as_ptr(), null(), zeros.as_ptr()), IC_NULL_POINTER, h, &["`inputs` is NULL"]);
        // An output array may be NULL only with length 0.
        expect(
            ic_trajopt_solve(t, null_mut(), 0, null_mut(), 808, null_mut(), 0, null_mut(), 0, null_mut()),
            IC_NULL_POINTER,
            h,
            &["`states` is NULL but states_len = 808"],
        );
        expect(ic_balance_start(null(), null(), null(), 0, 0.0, null_mut()), IC_NULL_POINTER, null(), &["ic_balance_start", "`state` is NULL"]);
        let mut dims = ic_dims::default();
        expect(ic_model_dims(c("no_such_model").as_ptr(), &mut dims), IC_INVALID_ARGUMENT, null(), &["invalid `model`", "cube2d"]);
        expect(ic_model_dims(null(), null_mut()), IC_NULL_POINTER, null(), &["`dims` is NULL"]);
        ic_trajopt_free(t);
    }
}

/// The NULL checks the controller functions' and `ic_trajopt_dims`'
/// SAFETY notes rely on ("checked above"), and `ic_controller_stats`
/// writing through a pointer with no particular alignment, as every other
/// output does.
#[test]
fn null_arguments_of_the_controllers_and_unaligned_stats() {
    unsafe {
        let x = upright();
        let mut u = 0.0;
        expect(ic_controller_step(null_mut(), 0.0, x.as_ptr(), &mut u, null_mut()), IC_NULL_POINTER, null(), &["`ic_controller` is NULL"]);
        assert!(ic_controller_period(null()).is_nan());
        ic_controller_free(null_mut());
        let o = ic_mpc_default_options();
        let lqr = ic_controller_new(null(), IC_CONTROLLER_LQR, &o, null(), null(), 0, null(), null(), 0, 0, 0.0, null(), null(), null());
        assert!(!lqr.is_null(), "{}", thread_message());
        let h = lqr as *const c_void;
        expect(ic_controller_step(lqr, 0.0, null(), &mut u, null_mut()), IC_NULL_POINTER, h, &["ic_controller_step", "`state` is NULL"]);
        expect(ic_controller_step(lqr, 0.0, x.as_ptr(), null_mut(), null_mut()), IC_NULL_POINTER, h, &["`u` is NULL"]);
        expect(ic_controller_stats(lqr, null_mut()), IC_NULL_POINTER, h, &["ic_controller_stats", "`stats` is NULL"]);
        assert_eq!(ic_controller_step(lqr, 0.0, x.as_ptr(), &mut u, null_mut()), IC_OK, "{}", message(h));
        // One byte past an aligned buffer: misaligned for the struct's fields.
        let mut buf = vec![0u8; std::mem::size_of::<ic_controller_statistics>() + 8];
        let at = buf.as_mut_ptr().add(1) as *mut ic_controller_statistics;
        assert_eq!(ic_controller_stats(lqr, at), IC_OK, "{}", message(h));
        let stats = at.read_unaligned();
        assert_eq!(stats.steps, 1);
        assert_eq!(stats.period, ic_controller_period(lqr));
        ic_controller_free(lqr);

        let t = ic_trajopt_new(c("roll").as_ptr());
        assert!(!t.is_null(), "{}", thread_message());
        expect(ic_trajopt_dims(t, null_mut()), IC_NULL_POINTER, t as _, &["ic_trajopt_dims", "`dims` is NULL"]);
        expect(ic_trajopt_dims(null(), null_mut()), IC_NULL_POINTER, null(), &["`ic_trajopt` is NULL"]);
        ic_trajopt_free(t);
    }
}

#[test]
fn wrong_lengths_are_refused_before_solving() {
    unsafe {
        let t = ic_trajopt_new(c("swing-up").as_ptr());
        assert_eq!(ic_trajopt_set_knots(t, 50), IC_OK);
        assert_eq!(ic_trajopt_knots(t), 50);
        let h = t as *const c_void;
        let mut times = vec![0.0; 51];
        let mut states = vec![0.0; 50 * 8];
        let mut inputs = vec![0.0; 50];
        let mut forces = vec![0.0; 50 * 8];
        let start = std::time::Instant::now();
        let status = ic_trajopt_solve(
            t,
            times.as_mut_ptr(),
            times.len(),
            states.as_mut_ptr(),
            states.len(),
            inputs.as_mut_ptr(),
            inputs.len(),
            forces.as_mut_ptr(),
            forces.len(),
            null_mut(),
        );
        expect(
            status,
            IC_INVALID_ARGUMENT,
            h,
            &["invalid `states_len`: 400 is outside the allowed range [408, inf)", "(N + 1) * 8", "N = 50"],
        );
        let status = ic_trajopt_solve(t, times.as_mut_ptr(), 50, null_mut(), 0, null_mut(), 0, null_mut(), 0, null_mut());
        expect(status, IC_INVALID_ARGUMENT, h, &["invalid `times_len`: 50 is outside the allowed range [51, inf)"]);
        let status = ic_trajopt_solve(t, null_mut(), 0, null_mut(), 0, inputs.as_mut_ptr(), 49, null_mut(), 0, null_mut());
        expect(status, IC_INVALID_ARGUMENT, h, &["`inputs_len`: 49", "[50, inf)"]);
        let status = ic_trajopt_solve(t, null_mut(), 0, null_mut(), 0, null_mut(), 0, forces.as_mut_ptr(), 399, null_mut());
        expect(status, IC_INVALID_ARGUMENT, h, &["`forces_len`: 399", "[400, inf)", "N * 8"]);
        assert!(start.elapsed().as_secs_f64() < 1.0, "lengths are checked before the solve");
        assert!(times.iter().all(|&v| v == 0.0), "nothing written on a refused call");
        // Parameter lists: a count beyond the allowed one.
        let one = [c("mu")];
        let ptrs: Vec<*const c_char> = one.iter().map(|n| n.as_ptr()).collect();
        let vals = [0.1];
        assert!(ic_sim_new(1e-3, ptrs.as_ptr(), vals.as_ptr(), 5000).is_null());
        assert!(thread_message().contains("invalid `n_params`: 5000 is outside the allowed range [0, 1024]"), "{}", thread_message());
        ic_trajopt_free(t);
    }
}

#[test]
fn non_finite_states_and_inputs() {
    unsafe {
        let mut x = upright();
        x[2] = f64::NAN;
        let mpc = ic_mpc_new(null(), null(), null(), 0);
        let mut u = 123.0;
        expect(ic_mpc_step(mpc, x.as_ptr(), &mut u, null_mut()), IC_INVALID_ARGUMENT, mpc as _, &["invalid `state[2]`: NaN is not finite"]);
        assert_eq!(u, 123.0, "no output on error");
        x[2] = 0.7;
        x[6] = f64::INFINITY;
        expect(ic_mpc_step(mpc, x.as_ptr(), &mut u, null_mut()), IC_INVALID_ARGUMENT, mpc as _, &["`state[6]`: inf is not finite"]);
        ic_mpc_free(mpc);

        let sim = ic_sim_new(1e-3, null(), null(), 0);
        expect(ic_sim_reset(sim, x.as_ptr()), IC_INVALID_ARGUMENT, sim as _, &["ic_sim_reset", "`state[6]`"]);
        let good = upright();
        assert_eq!(ic_sim_reset(sim, good.as_ptr()), IC_OK);
        expect(ic_sim_step(sim, &f64::NAN, null_mut(), null_mut()), IC_INVALID_ARGUMENT, sim as _, &["invalid `u[0]`: NaN is not finite"]);
        let push = [0.0, 0.0, f64::NAN, 0.0];
        expect(ic_sim_push(sim, push.as_ptr()), IC_INVALID_ARGUMENT, sim as _, &["`impulse[2]`"]);
        let mut s = [0.0; 8];
        assert_eq!(ic_sim_get_state(sim, s.as_mut_ptr()), IC_OK);
        assert_eq!(s, good, "the state is unchanged by the refused calls");
        ic_sim_free(sim);

        let mut s = [0.0; 8];
        expect(ic_balance_start(null(), null(), null(), 0, f64::NAN, s.as_mut_ptr()), IC_INVALID_ARGUMENT, null(), &["invalid `offset`: NaN"]);
        let l = [c("L")];
        let l_ptrs: Vec<*const c_char> = l.iter().map(|n| n.as_ptr()).collect();
        expect(
            ic_balance_start(null(), l_ptrs.as_ptr(), [-1.0].as_ptr(), 1, 0.5, s.as_mut_ptr()),
            IC_INVALID_ARGUMENT,
            null(),
            &["invalid `param_names[0]`", "L = -1", "(0, inf)"],
        );

        let t = ic_trajopt_new(c("swing-up").as_ptr());
        expect(
            ic_trajopt_set_u_max(t, f64::NAN),
            IC_INVALID_ARGUMENT,
            t as _,
            &["invalid `u_max`: NaN is outside the allowed range (0, inf)"],
        );
        let states = [f64::NAN; 16];
        let zeros = [0.0; 8];
        expect(
            ic_trajopt_set_guess(t, 1, 0.1, states.as_ptr(), zeros.as_ptr(), zeros.as_ptr()),
            IC_INVALID_ARGUMENT,
            t as _,
            &["`states[0][0]`: NaN"],
        );
        ic_trajopt_free(t);
    }
}

#[test]
fn out_of_range_options_leave_the_settings_unchanged() {
    unsafe {
        let t = ic_trajopt_new(c("swing-up").as_ptr());
        let h = t as *const c_void;
        expect(ic_trajopt_set_knots(t, 0), IC_INVALID_ARGUMENT, h, &["invalid `knots`: 0 is outside the allowed range [1, 100000]"]);
        assert_eq!(ic_trajopt_knots(t), 100, "a refused setting changes nothing");
        expect(ic_trajopt_set_u_max(t, -1.0), IC_INVALID_ARGUMENT, h, &["invalid `u_max`: -1 is outside the allowed range (0, inf)"]);
        expect(ic_trajopt_set_time_bounds(t, 5.0, 1.0), IC_INVALID_ARGUMENT, h, &["`t_min`", "above t_max"]);
        expect(
            ic_trajopt_set_time_bounds(t, 0.0, 1.0),
            IC_INVALID_ARGUMENT,
            h,
            &["invalid `t_min`: 0 is outside the allowed range (0, inf)"],
        );
        assert_eq!(ic_trajopt_set_time_bounds(t, 1.0, 10.0), IC_OK);
        expect(
            ic_trajopt_set_preset(t, c("fancy").as_ptr()),
            IC_INVALID_ARGUMENT,
            h,
            &["invalid `preset`: \"fancy\" is not one of strict, paper"],
        );
        expect(ic_trajopt_set_problem(t, c("backflip").as_ptr()), IC_INVALID_ARGUMENT, h, &["\"backflip\" is not a problem of model cube2d; it has swing-up, roll"]);
        expect(ic_trajopt_set_friction(t, c("sticky").as_ptr()), IC_INVALID_ARGUMENT, h, &["`friction`", "cone, coulomb"]);
        expect(
            ic_trajopt_set_objective(t, c("speed").as_ptr()),
            IC_INVALID_ARGUMENT,
            h,
            &["invalid `objective`: speed is not defined for problem swing-up; it has none, effort, time"],
        );
        expect(ic_trajopt_set_max_iter(t, 0), IC_INVALID_ARGUMENT, h, &["`ipopt.max_iter`", "[1, 2147483647]"]);
        // Finding 12: limits that Ipopt's 32-bit integers cannot hold are refused when set.
        for too_many in [usize::MAX, 1 << 31] {
            expect(ic_trajopt_set_max_iter(t, too_many), IC_INVALID_ARGUMENT, h, &["`ipopt.max_iter`", "[1, 2147483647]"]);
        }
        assert!(!ic_trajopt_to_toml(t).is_null(), "the handle stays usable");
        expect(ic_trajopt_merge_toml(t, c("knots = 30\nwobble = 1").as_ptr()), IC_INVALID_ARGUMENT, h, &["wobble"]);
        assert_eq!(ic_trajopt_knots(t), 100, "a refused TOML fragment changes nothing");
        assert_eq!(ic_trajopt_merge_toml(t, c("knots = 30\nfriction = \"coulomb\"").as_ptr()), IC_OK);
        assert_eq!(ic_trajopt_knots(t), 30);
        let toml = CStr::from_ptr(ic_trajopt_to_toml(t)).to_str().unwrap().to_string();
        assert!(
            toml.contains("problem = \"swing-up\"") && toml.contains("friction = \"coulomb\"") && toml.contains("t_max = 10.0"),
            "{toml}"
        );
        ic_trajopt_free(t);
        assert!(ic_trajopt_from_toml(c("problem = \"roll\"\nknots = -3").as_ptr()).is_null());
        assert!(thread_message().contains("ic_trajopt_from_toml"), "{}", thread_message());
        assert!(ic_trajopt_from_toml(c("knots = 3").as_ptr()).is_null());
        assert!(thread_message().contains("invalid `problem`: missing"), "{}", thread_message());
        // Ipopt judges the [ipopt] settings when they are set.
        let t = ic_trajopt_new(c("roll").as_ptr());
        let h = t as *const c_void;
        for (fragment, part) in [
            ("[ipopt.options]\nbogus_option = 1", "invalid `ipopt.bogus_option`: 1 is refused by Ipopt"),
            ("[ipopt]\nprint_level = 99", "invalid `ipopt.print_level`: 99 is outside the allowed range [0, 12]"),
            ("[ipopt]\nlinear_solver = \"no-such-solver\"", "is not a linear solver this Ipopt has"),
            ("[ipopt]\ntol = 2.0", "invalid `ipopt.tol`: 2 is outside the allowed range (0, 1]"),
        ] {
            expect(ic_trajopt_merge_toml(t, c(fragment).as_ptr()), IC_INVALID_ARGUMENT, h, &[part]);
        }
        assert!(ic_trajopt_from_toml(c("problem = \"roll\"\n[ipopt.options]\nbogus_option = 1").as_ptr()).is_null());
        assert!(thread_message().contains("invalid `ipopt.bogus_option`"), "{}", thread_message());
        assert_eq!(ic_trajopt_merge_toml(t, c("knots = 10\n[ipopt.options]\nmumps_pivot_order = 5").as_ptr()), IC_OK, "{}", message(h));
        let status = ic_trajopt_solve(t, null_mut(), 0, null_mut(), 0, null_mut(), 0, null_mut(), 0, null_mut());
        assert_eq!(status, IC_OK, "the handle still solves after refused settings: {}", message(h));
        ic_trajopt_free(t);
        let t = ic_trajopt_from_toml(c("problem = \"roll\"\nknots = 40").as_ptr());
        assert!(!t.is_null());
        assert_eq!(ic_trajopt_knots(t), 40);
        ic_trajopt_free(t);

        let base = ic_mpc_default_options();
        assert_eq!((base.horizon, base.dt, base.u_max, base.formulation), (30, 0.02, 10.0, IC_FORMULATION_SPARSE));
        for (o, part) in [
            (ic_mpc_options { horizon: 0, ..base }, "invalid `horizon`: 0 is outside the allowed range [1, 500]"),
            (ic_mpc_options { dt: 1e-4, ..base }, "invalid `dt`: 0.0001 is outside the allowed range [0.001, 1]"),
            (ic_mpc_options { dt: f64::NAN, ..base }, "invalid `dt`: NaN"),
            (ic_mpc_options { u_max: 0.0, ..base }, "invalid `u_max`"),
            (ic_mpc_options { friction_margin: 2.0, ..base }, "invalid `friction_margin`: 2 is outside the allowed range [0, 1]"),
            (ic_mpc_options { qp_time_limit: 0.0, ..base }, "invalid `qp_time_limit`"),
            (ic_mpc_options { min_normal_fraction: -1.0, ..base }, "invalid `min_normal_fraction`"),
            (ic_mpc_options { size: 3, ..base }, "invalid `options.size`: 3"),
            (ic_mpc_options { formulation: 7, ..base }, "invalid `formulation`: 7"),
        ] {
            assert!(ic_mpc_new(&o, null(), null(), 0).is_null(), "{part}");
            assert!(thread_message().contains(part), "{part:?} not in {:?}", thread_message());
        }
        for (dt, part) in
            [(0.0, "invalid `dt`: 0 is outside the allowed range [1e-6, 0.1]"), (f64::NAN, "invalid `dt`: NaN"), (1.0, "`dt`: 1 ")]
        {
            assert!(ic_sim_new(dt, null(), null(), 0).is_null());
            assert!(thread_message().contains(part), "{part:?} not in {:?}", thread_message());
        }
        let condensed = ic_mpc_new(&ic_mpc_options { formulation: IC_FORMULATION_CONDENSED, horizon: 10, ..base }, null(), null(), 0);
        assert!(!condensed.is_null(), "{}", thread_message());
        ic_mpc_free(condensed);
    }
}

#[test]
fn unknown_and_out_of_range_parameters() {
    unsafe {
        let t = ic_trajopt_new(c("roll").as_ptr());
        let h = t as *const c_void;
        expect(
            ic_trajopt_set_param(t, c("nope").as_ptr(), 1.0),
            IC_INVALID_ARGUMENT,
            h,
            &["invalid `params.nope`", "has no parameter \"nope\"", "its parameters are m_c, m_w"],
        );
        expect(
            ic_trajopt_set_param(t, c("mu").as_ptr(), -0.5),
            IC_INVALID_ARGUMENT,
            h,
            &["`params.mu`", "mu = -0.5 is outside the allowed range"],
        );
        assert_eq!(ic_trajopt_set_param(t, c("mu").as_ptr(), 0.3), IC_OK);
        ic_trajopt_free(t);

        let names = [c("mu"), c("nope")];
        let ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
        let values = [0.2, 1.0];
        assert!(ic_mpc_new(null(), ptrs.as_ptr(), values.as_ptr(), 2).is_null());
        assert!(thread_message().contains("invalid `param_names[1]`: model cube2d (modelgen/models/cube2d.py) has no parameter \"nope\""), "{}", thread_message());
        assert!(ic_sim_new(1e-3, ptrs.as_ptr(), values.as_ptr(), 2).is_null());
        assert!(thread_message().contains("ic_sim_new: invalid `param_names[1]`"), "{}", thread_message());
        let names = [c("m_c")];
        let ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
        assert!(ic_sim_new(1e-3, ptrs.as_ptr(), [-1.0].as_ptr(), 1).is_null());
        assert!(thread_message().contains("m_c = -1 is outside the allowed range (0, inf)"), "{}", thread_message());
        let invalid_utf8 = [0xffu8, 0xfe, 0];
        let bad = [invalid_utf8.as_ptr() as *const c_char];
        assert!(ic_sim_new(1e-3, bad.as_ptr(), [1.0].as_ptr(), 1).is_null());
        assert!(thread_message().contains("`param_names[0]`: is not valid UTF-8"), "{}", thread_message());
        // Known names work: the simulator with a heavier cube.
        let sim = ic_sim_new(1e-3, ptrs.as_ptr(), [0.8].as_ptr(), 1);
        assert!(!sim.is_null(), "{}", thread_message());
        ic_sim_free(sim);
    }
}

#[test]
fn wrong_kind_of_handle_is_refused() {
    unsafe {
        let sim = ic_sim_new(1e-3, null(), null(), 0);
        let mut u = 0.0;
        let x = upright();
        let status = ic_mpc_step(sim as *mut ic_mpc, x.as_ptr(), &mut u, null_mut());
        assert_eq!(status, IC_INVALID_ARGUMENT);
        assert!(thread_message().contains("not a live ic_mpc handle"), "{}", thread_message());
        assert_eq!(message(sim as _), "", "the sim's own message is untouched");
        ic_mpc_free(sim as *mut ic_mpc);
        assert!(thread_message().contains("nothing freed"), "{}", thread_message());
        let not_a_handle = [0u64; 8];
        assert_eq!(message(not_a_handle.as_ptr() as _), "ic_last_error: not a live inertia_cube handle");
        ic_sim_free(sim);
    }
}

#[test]
fn tiny_iteration_limit_gives_solve_failed_and_the_last_iterate() {
    unsafe {
        let t = ic_trajopt_new(c("swing-up").as_ptr());
        assert_eq!(ic_trajopt_set_knots(t, 20), IC_OK);
        assert_eq!(ic_trajopt_set_max_iter(t, 2), IC_OK);
        let n = ic_trajopt_knots(t);
        let mut times = vec![f64::NAN; n + 1];
        let mut states = vec![f64::NAN; (n + 1) * 8];
        let mut inputs = vec![f64::NAN; n];
        let mut forces = vec![f64::NAN; n * 8];
        let mut summary = ic_trajopt_summary::default();
        let status = ic_trajopt_solve(
            t,
            times.as_mut_ptr(),
            times.len(),
            states.as_mut_ptr(),
            states.len(),
            inputs.as_mut_ptr(),
            inputs.len(),
            forces.as_mut_ptr(),
            forces.len(),
            &mut summary,
        );
        expect(
            status,
            IC_SOLVE_FAILED,
            t as _,
            &["ic_trajopt_solve: the solve failed", "Maximum_Iterations_Exceeded", "residuals: defect", "last iterate"],
        );
        assert!(!summary.success);
        assert_eq!(summary.knots, 20);
        // The stage and its retry, then both again from the shorter guess
        // (nothing converged from the problem's own).
        assert!(summary.iterations >= 2 && summary.iterations <= 8 && summary.stages == 4, "{summary:?}");
        assert!(times.iter().chain(&states).chain(&inputs).chain(&forces).all(|v| v.is_finite()), "the last iterate is written");
        assert_eq!(times[0], 0.0);
        assert!((times[n] - summary.duration).abs() < 1e-12);
        assert_eq!(&states[..8], &[0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "the fixed start");
        ic_trajopt_free(t);
    }
}

#[test]
fn a_stale_handle_never_reaches_a_newer_one() {
    // Finding 25 of the adversarial pass: a handle is a slot and a
    // generation, not an address, so freeing an old handle again cannot
    // release a new one that got its memory.
    unsafe {
        let old = ic_sim_new(1e-3, null(), null(), 0);
        assert!(!old.is_null());
        ic_sim_free(old);
        let new = ic_sim_new(1e-3, null(), null(), 0);
        assert!(!new.is_null());
        assert_ne!(old, new, "a freed handle's value is never handed out again");
        ic_sim_free(old);
        assert!(thread_message().contains("not a live ic_sim"), "{}", thread_message());
        let state = upright();
        expect(ic_sim_reset(old, state.as_ptr()), IC_INVALID_ARGUMENT, null(), &["not a live ic_sim"]);
        assert_eq!(ic_sim_reset(new, state.as_ptr()), IC_OK, "the new handle is untouched");
        assert!(message(old as *const c_void).contains("not a live"));
        ic_sim_free(new);
        // Values that were never handles are refused without being read.
        expect(ic_sim_reset(0x1234 as *mut ic_sim, state.as_ptr()), IC_INVALID_ARGUMENT, null(), &["not a live ic_sim"]);
    }
}
