//! Every controller behind `ic_controller`: each kind runs one closed loop
//! through the C API (its simulator too), and the Rust controller built
//! from the same settings, fed the same measured states at the same times,
//! gives bit for bit the same inputs. The QP's wall-clock limit is raised
//! so that a loaded machine cannot make one side fall back.
//! Bad kinds, references and unwrapped angles are errors.

use std::ffi::{c_void, CStr, CString};
use std::ptr::{null, null_mut};

use cube::control::runs::{self, ControllerKind, MpcConfig, Resolve};
use cube::control::Controller;
use inertia_cube_c::ic_status::*;
use inertia_cube_c::*;

fn message(handle: *const c_void) -> String {
    unsafe { CStr::from_ptr(ic_last_error(handle)) }.to_str().unwrap().to_string()
}

fn options() -> ic_mpc_options {
    let mut o = ic_mpc_default_options();
    o.qp_time_limit = 10.0;
    o
}

fn rust_config() -> MpcConfig {
    MpcConfig { qp_time_limit: 10.0, ..MpcConfig::default() }
}

/// A closed loop of `duration` s through C from `start`; the measured
/// states and times of every control step, the inputs C gave and whether
/// the step fell back or was cut by its wall-clock limit (from
/// `ic_controller_stats`).
fn c_loop(controller: *mut ic_controller, start: &[f64], duration: f64) -> Vec<(f64, Vec<f64>, f64, bool)> {
    unsafe {
        let sim = ic_sim_new(1e-3, null(), null(), 0);
        assert!(!sim.is_null());
        let mut state = start.to_vec();
        assert_eq!(ic_sim_reset(sim, state.as_ptr()), IC_OK);
        let per = (ic_controller_period(controller) / 1e-3).round() as usize;
        let mut u = 0.0;
        let mut out = vec![];
        let mut stats = ic_controller_statistics::default();
        for k in 0..(duration / 1e-3) as usize {
            if k % per == 0 {
                let t = k as f64 * 1e-3;
                let before = stats.fallbacks + stats.late;
                assert_eq!(ic_controller_step(controller, t, state.as_ptr(), &mut u, null_mut()), IC_OK, "{}", message(controller as *const c_void));
                assert_eq!(ic_controller_stats(controller, &mut stats), IC_OK);
                assert_eq!(stats.steps, out.len() + 1);
                out.push((t, state.clone(), u, stats.fallbacks + stats.late > before));
            }
            assert_eq!(ic_sim_step(sim, &u, state.as_mut_ptr(), null_mut()), IC_OK);
        }
        ic_sim_free(sim);
        out
    }
}

/// The same inputs, bit for bit, up to the first step that fell back or
/// was cut by its wall-clock limit on either side: what such a solve
/// returns depends on the machine's load, not on the binding.
fn compare(kind: &str, rust: &mut dyn Controller, run: &[(f64, Vec<f64>, f64, bool)]) {
    let mut u = [0.0];
    for (k, (t, state, c_u, c_fell_back)) in run.iter().enumerate() {
        let out = rust.control(*t, state, &mut u);
        if out.fallback || out.late || *c_fell_back {
            assert!(k > 0, "{kind}: the first step fell back");
            return;
        }
        assert_eq!(u[0].to_bits(), c_u.to_bits(), "{kind}: step {k} at t = {t}: Rust {} against C {c_u}", u[0]);
    }
}

fn new(kind: i32, reference: Option<&cube::runtime::trajectory::Trajectory>) -> *mut ic_controller {
    let o = options();
    let (n, h, states, inputs, forces) = match reference {
        Some(r) => (r.knots(), r.h, r.states.concat(), r.inputs.concat(), r.forces.concat()),
        None => (0, 0.0, vec![], vec![], vec![]),
    };
    let ptr = |v: &Vec<f64>| if v.is_empty() { null() } else { v.as_ptr() };
    let c = unsafe { ic_controller_new(null(), kind, &o, null(), null(), 0, null(), null(), 0, n, h, ptr(&states), ptr(&inputs), ptr(&forces)) };
    assert!(!c.is_null(), "{}", message(null()));
    c
}

#[test]
fn the_balance_controllers_through_c_equal_rust_bit_for_bit() {
    let mut start = [0.0; 8];
    assert_eq!(unsafe { ic_balance_start(null(), null(), null(), 0, 0.2, start.as_mut_ptr()) }, IC_OK);
    for (kind, rust_kind, name) in [(IC_CONTROLLER_BALANCE_MPC, ControllerKind::Mpc, "mpc"), (IC_CONTROLLER_LQR, ControllerKind::Lqr, "lqr"), (IC_CONTROLLER_PD, ControllerKind::Pd, "pd")] {
        let c = new(kind, None);
        let run = c_loop(c, &start, 2.0);
        let cfg = MpcConfig { controller: rust_kind, ..rust_config() };
        let setup = cfg.setup().unwrap();
        compare(name, cfg.controller(&setup).unwrap().as_mut(), &run);
        unsafe { ic_controller_free(c) };
    }
}

#[test]
fn the_tracking_and_contact_implicit_mpcs_through_c_equal_rust_bit_for_bit() {
    let cfg = rust_config();
    let setup = cfg.setup().unwrap();
    let reference = runs::tracking_reference_in(&setup).unwrap();
    let c = new(IC_CONTROLLER_TRACKING_MPC, Some(&reference));
    let run = c_loop(c, &reference.states[0], 10.0);
    assert!((run.last().unwrap().1[2] - std::f64::consts::FRAC_PI_4).abs() < 0.05, "the tracking run reaches the upright");
    compare("tracking", &mut runs::tracking_controller(&cfg, &setup, &reference).unwrap(), &run);
    unsafe { ic_controller_free(c) };

    let c = new(IC_CONTROLLER_CONTACT_IMPLICIT_MPC, None);
    let (_, start, _) = runs::reference_free_settings(&cfg, &setup).unwrap();
    let run = c_loop(c, &start, 1.0);
    compare("contact-implicit", &mut runs::reference_free_controller(&cfg, &setup, &start, true).unwrap(), &run);
    unsafe { ic_controller_free(c) };
}

#[test]
fn bad_kinds_references_and_unwrapped_angles_are_errors() {
    unsafe {
        let o = options();
        let bad = ic_controller_new(null(), 7, &o, null(), null(), 0, null(), null(), 0, 0, 0.0, null(), null(), null());
        assert!(bad.is_null() && message(null()).contains("invalid `kind`: 7"), "{}", message(null()));
        let no_reference = ic_controller_new(null(), IC_CONTROLLER_TRACKING_MPC, &o, null(), null(), 0, null(), null(), 0, 0, 0.0, null(), null(), null());
        assert!(no_reference.is_null() && message(null()).contains("reference_knots"), "{}", message(null()));
        let model = CString::new("cube2d").unwrap();
        let c = ic_controller_new(model.as_ptr(), IC_CONTROLLER_BALANCE_MPC, &o, null(), null(), 0, null(), null(), 0, 0, 0.0, null(), null(), null());
        assert!(!c.is_null());
        let mut state = [0.0; 8];
        assert_eq!(ic_balance_start(null(), null(), null(), 0, 0.0, state.as_mut_ptr()), IC_OK);
        state[2] += 2.0 * std::f64::consts::PI;
        let mut u = 0.0;
        assert_eq!(ic_controller_step(c, 0.0, state.as_ptr(), &mut u, null_mut()), IC_INVALID_ARGUMENT);
        assert!(message(c as *const c_void).contains("wrap the angle"), "{}", message(c as *const c_void));
        state[2] = f64::NAN;
        assert_eq!(ic_controller_step(c, 0.0, state.as_ptr(), &mut u, null_mut()), IC_INVALID_ARGUMENT);
        // A controller handle is not a simulator handle.
        assert_eq!(ic_sim_step(c as *mut ic_sim, &u, state.as_mut_ptr(), null_mut()), IC_INVALID_ARGUMENT);
        ic_controller_free(c);
        assert_eq!(ic_controller_step(c, 0.0, state.as_ptr(), &mut u, null_mut()), IC_INVALID_ARGUMENT);
    }
}

#[test]
fn only_the_coordinates_the_model_declares_angles_are_checked_for_wrapping() {
    // The hopper's balance keeps its angles phi and psi and its leg length
    // l: 2 pi more on an angle is refused, on the length it is a (wild)
    // state the controller answers.
    let cfg = MpcConfig { model: "hopper2d".into(), ..MpcConfig::default() };
    let setup = cfg.setup().unwrap();
    let kept = setup.coords.kept();
    let model = CString::new("hopper2d").unwrap();
    let nx = setup.model.dims.nx;
    assert!(kept.iter().any(|&i| setup.model.is_angle(i)) && kept.iter().any(|&i| !setup.model.is_angle(i)), "kept {kept:?}");
    for &i in &kept {
        unsafe {
            let o = options();
            let c = ic_controller_new(model.as_ptr(), IC_CONTROLLER_LQR, &o, null(), null(), 0, null(), null(), 0, 0, 0.0, null(), null(), null());
            assert!(!c.is_null(), "{}", message(null()));
            let mut state = vec![0.0; nx];
            assert_eq!(ic_balance_start(model.as_ptr(), null(), null(), 0, 0.0, state.as_mut_ptr()), IC_OK);
            state[i] += 2.0 * std::f64::consts::PI;
            let mut u = vec![0.0; setup.model.dims.nu];
            let status = ic_controller_step(c, 0.0, state.as_ptr(), u.as_mut_ptr(), null_mut());
            let name = setup.model.coordinate_names[i];
            if setup.model.is_angle(i) {
                assert_eq!(status, IC_INVALID_ARGUMENT, "{name}");
                let m = message(c as *const c_void);
                assert!(m.contains("wrap the angle") && m.contains(name), "{m}");
            } else {
                assert_eq!(status, IC_OK, "{name} is no angle: {}", message(c as *const c_void));
            }
            ic_controller_free(c);
        }
    }
}
