//! Another model through the C API: the hopper's sizes, its hop, and its
//! balance on the simulator with weights by name; the errors that name a
//! model, a problem or a weight it does not have.

use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr::null;

use inertia_cube_c::ic_status::*;
use inertia_cube_c::*;

fn message(handle: *const c_void) -> String {
    unsafe { CStr::from_ptr(ic_last_error(handle)) }.to_str().unwrap().to_string()
}

fn c(s: &str) -> CString {
    CString::new(s).unwrap()
}

fn dims(model: &str) -> ic_dims {
    let mut d = ic_dims::default();
    assert_eq!(unsafe { ic_model_dims(c(model).as_ptr(), &mut d) }, IC_OK, "{}", message(null()));
    d
}

#[test]
fn the_hopper_hops_through_the_c_api() {
    let d = dims("hopper2d");
    assert_eq!((d.nq, d.nx, d.nu, d.n_contacts, d.n_forces, d.n_params), (5, 10, 2, 1, 2, 9));
    unsafe {
        let t = ic_trajopt_new_model(c("hopper2d").as_ptr(), c("hop").as_ptr());
        assert!(!t.is_null(), "{}", message(null()));
        assert_eq!(ic_trajopt_set_knots(t, 40), IC_OK);
        let mut td = ic_dims::default();
        assert_eq!(ic_trajopt_dims(t, &mut td), IC_OK);
        assert_eq!(td.nx, 10);
        let n = ic_trajopt_knots(t);
        let (mut times, mut states) = (vec![0.0; n + 1], vec![0.0; (n + 1) * d.nx]);
        let (mut inputs, mut forces) = (vec![0.0; n * d.nu], vec![0.0; n * d.n_forces]);
        let mut s = ic_trajopt_summary::default();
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
            &mut s,
        );
        assert_eq!(status, IC_OK, "{}", message(t as *const c_void));
        let r = s.residuals;
        for v in [r.defect, r.complementarity, r.friction, r.penetration, r.bounds, r.pin] {
            assert!(v <= 1e-6, "{r:?}");
        }
        // Standing at rest 0.5 m further on, with a flight phase: intervals
        // with no foot force.
        let last = &states[n * d.nx..];
        assert!((last[0] - 0.5).abs() < 1e-9 && last[d.nq..].iter().all(|v| v.abs() < 1e-9), "{last:?}");
        // The relaxed complementarity allows eps / height in flight: "no
        // force" is below 1e-3 N (the hopper weighs tens of N).
        let airborne = forces.chunks(2).filter(|f| f[1].abs() < 1e-3).count();
        assert!(airborne >= 3, "{airborne} intervals without foot force");
        // Arrays sized for the cube are refused before the solve.
        let short = ic_trajopt_solve(t, times.as_mut_ptr(), times.len(), states.as_mut_ptr(), (n + 1) * 8, null::<f64>() as *mut f64, 0, null::<f64>() as *mut f64, 0, &mut s);
        assert_eq!(short, IC_INVALID_ARGUMENT);
        assert!(message(t as *const c_void).contains("states"), "{}", message(t as *const c_void));
        ic_trajopt_free(t);
    }
}

#[test]
fn the_hopper_balances_on_its_foot_with_weights_by_name() {
    let d = dims("hopper2d");
    unsafe {
        let model = c("hopper2d");
        let sim = ic_sim_new_model(model.as_ptr(), 1e-3, null(), null(), 0);
        assert!(!sim.is_null(), "{}", message(null()));
        let names = [c("phi"), c("tau_hip")];
        let name_ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
        let values = [200.0, 0.02];
        let mpc = ic_mpc_new_model(model.as_ptr(), null(), null(), null(), 0, name_ptrs.as_ptr(), values.as_ptr(), 2);
        assert!(!mpc.is_null(), "{}", message(null()));
        let mut state = vec![0.0; d.nx];
        let mut rest = vec![0.0; d.nx];
        assert_eq!(ic_balance_start(model.as_ptr(), null(), null(), 0, 0.0, rest.as_mut_ptr()), IC_OK);
        assert_eq!(ic_balance_start(model.as_ptr(), null(), null(), 0, 0.1, state.as_mut_ptr()), IC_OK);
        assert!((state[2] - rest[2] - 0.1).abs() < 1e-9, "pitched by the offset");
        assert_eq!(ic_sim_reset(sim, state.as_ptr()), IC_OK);
        let mut u = vec![0.0; d.nu];
        let mut forces = vec![0.0; d.n_forces];
        for k in 0..4000 {
            if k % 20 == 0 {
                assert_eq!(ic_mpc_step(mpc, state.as_ptr(), u.as_mut_ptr(), std::ptr::null_mut()), IC_OK, "{}", message(mpc as *const c_void));
            }
            assert_eq!(ic_sim_step(sim, u.as_ptr(), state.as_mut_ptr(), forces.as_mut_ptr()), IC_OK);
        }
        assert!((state[2] - rest[2]).abs() < 0.01, "pitch {} against {}", state[2], rest[2]);
        assert!(forces[1] > 0.0, "standing on the foot");
        ic_mpc_free(mpc);
        ic_sim_free(sim);
    }
}

#[test]
fn names_a_model_lacks_are_errors() {
    unsafe {
        let mut d = ic_dims::default();
        assert_eq!(ic_model_dims(c("cube3d").as_ptr(), &mut d), IC_INVALID_ARGUMENT);
        assert!(message(null()).contains("cube3d") && message(null()).contains("hopper2d"), "{}", message(null()));
        assert!(ic_trajopt_new_model(c("hopper2d").as_ptr(), c("swing-up").as_ptr()).is_null());
        assert!(message(null()).contains("hop"), "{}", message(null()));
        let w = [c("theta")];
        let ptrs: Vec<*const c_char> = w.iter().map(|n| n.as_ptr()).collect();
        let mpc = ic_mpc_new_model(c("hopper2d").as_ptr(), null(), null(), null(), 0, ptrs.as_ptr(), [1.0].as_ptr(), 1);
        assert!(mpc.is_null());
        assert!(message(null()).contains("theta"), "{}", message(null()));
        let p = [c("L")];
        let pptrs: Vec<*const c_char> = p.iter().map(|n| n.as_ptr()).collect();
        assert!(ic_sim_new_model(c("hopper2d").as_ptr(), 1e-3, pptrs.as_ptr(), [1.0].as_ptr(), 1).is_null());
        assert!(message(null()).contains("hopper2d") && message(null()).contains("\"L\""), "{}", message(null()));
    }
}

#[test]
fn a_brake_input_is_a_capacity_and_a_bad_one_is_an_invalid_argument() {
    let d = dims("cube2d_brake");
    assert_eq!(d.nu, 2);
    unsafe {
        let model = c("cube2d_brake");
        let sim = ic_sim_new_model(model.as_ptr(), 1e-3, null(), null(), 0);
        assert!(!sim.is_null(), "{}", message(null()));
        // Lying on face AB with the wheel spinning; a 2 N m brake stops it.
        let mut state = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 4.0];
        assert_eq!(ic_sim_reset(sim, state.as_ptr()), IC_OK);
        assert_eq!(ic_sim_step(sim, [0.0, -1.0].as_ptr(), state.as_mut_ptr(), std::ptr::null_mut()), IC_INVALID_ARGUMENT);
        let m = message(sim as *const c_void);
        assert!(m.contains("u_b") && m.contains("[0, 100]"), "{m}");
        for _ in 0..100 {
            assert_eq!(ic_sim_step(sim, [0.0, 2.0].as_ptr(), state.as_mut_ptr(), std::ptr::null_mut()), IC_OK);
        }
        assert!(state[7] < 4.0 - 0.3, "the wheel slows under the brake: {}", state[7]);
        ic_sim_free(sim);
    }
}
