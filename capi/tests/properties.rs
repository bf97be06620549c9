//! A property test per C API surface: values at the extremes (+-1e308,
//! 1e-300, NaN, infinities, integer bounds) into the simulator, the
//! controllers, the MPC options and the trajectory-optimization setters
//! give a status, never IC_INTERNAL (a caught panic), and the handle keeps
//! working afterwards.

use std::ffi::{c_void, CStr, CString};
use std::ptr::{null, null_mut};

use inertia_cube_c::ic_status::*;
use inertia_cube_c::*;
use proptest::prelude::*;

fn extreme() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(1e308),
        Just(-1e308),
        Just(1e-300),
        Just(-1e-300),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        -10.0..10.0f64,
        any::<f64>(),
    ]
}

fn size() -> impl Strategy<Value = usize> {
    prop_oneof![Just(0usize), Just(1), Just(usize::MAX), Just(i32::MAX as usize + 1), Just(u32::MAX as usize), 0..1000usize]
}

fn message(handle: *const c_void) -> String {
    unsafe { CStr::from_ptr(ic_last_error(handle)) }.to_string_lossy().into_owned()
}

fn upright() -> [f64; 8] {
    let mut s = [0.0; 8];
    assert_eq!(unsafe { ic_balance_start(null(), null(), null(), 0, 0.0, s.as_mut_ptr()) }, IC_OK);
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    /// The simulator: any state and input is stepped or refused.
    #[test]
    fn the_simulator_refuses_or_steps_any_values(i in 0..8usize, v in extreme(), u in extreme()) {
        unsafe {
            let sim = ic_sim_new(1e-3, null(), null(), 0);
            let mut s = upright();
            s[i] = v;
            let reset = ic_sim_reset(sim, s.as_ptr());
            prop_assert!(reset == IC_OK || reset == IC_INVALID_ARGUMENT, "{reset:?} {}", message(sim as _));
            let step = ic_sim_step(sim, &u, s.as_mut_ptr(), null_mut());
            prop_assert!(step != IC_INTERNAL, "{}", message(sim as _));
            // Still usable.
            let good = upright();
            prop_assert_eq!(ic_sim_reset(sim, good.as_ptr()), IC_OK);
            prop_assert_eq!(ic_sim_step(sim, &0.0, s.as_mut_ptr(), null_mut()), IC_OK);
            ic_sim_free(sim);
        }
    }

    /// The balance controllers: any measured state gives inputs or an error.
    #[test]
    fn the_controllers_refuse_or_answer_any_state(kind in 0..3i32, i in 0..8usize, v in extreme(), t in extreme()) {
        unsafe {
            let c = ic_controller_new(null(), kind, null(), null(), null(), 0, null(), null(), 0, 0, 0.0, null(), null(), null());
            prop_assert!(!c.is_null(), "{}", message(null()));
            let mut s = upright();
            s[i] = v;
            let mut u = 0.0;
            let status = ic_controller_step(c, t, s.as_ptr(), &mut u, null_mut());
            prop_assert!(status == IC_OK || status == IC_INVALID_ARGUMENT, "{status:?} {}", message(c as _));
            if status == IC_OK {
                prop_assert!(u.is_finite());
            }
            let good = upright();
            prop_assert_eq!(ic_controller_step(c, 0.0, good.as_ptr(), &mut u, null_mut()), IC_OK);
            ic_controller_free(c);
        }
    }

    /// The options: any field values make a controller or a clear error.
    #[test]
    fn any_options_make_a_controller_or_an_error(horizon in size(), dt in extreme(), u_max in extreme(), margin in extreme(), limit in extreme(), formulation in any::<i32>()) {
        unsafe {
            let mut o = ic_mpc_default_options();
            o.horizon = horizon.min(600);
            o.dt = dt;
            o.u_max = u_max;
            o.friction_margin = margin;
            o.qp_time_limit = limit;
            o.formulation = formulation;
            let c = ic_controller_new(null(), IC_CONTROLLER_BALANCE_MPC, &o, null(), null(), 0, null(), null(), 0, 0, 0.0, null(), null(), null());
            if c.is_null() {
                let m = message(null());
                prop_assert!(m.contains("invalid") || m.contains("no balance MPC") || m.contains("outside"), "{m}");
                prop_assert!(!m.contains("internal error"), "{m}");
            } else {
                ic_controller_free(c);
            }
        }
    }

    /// The trajectory optimizer's setters: a status for any value, and the
    /// problem still writes its TOML afterwards.
    #[test]
    fn the_trajopt_setters_refuse_or_take_any_value(knots in size(), max_iter in size(), u_max in extreme(), t0 in extreme(), t1 in extreme(), p in extreme()) {
        unsafe {
            let problem = CString::new("roll").unwrap();
            let h = ic_trajopt_new(problem.as_ptr());
            prop_assert!(!h.is_null());
            let mu = CString::new("mu").unwrap();
            for status in [
                ic_trajopt_set_knots(h, knots),
                ic_trajopt_set_max_iter(h, max_iter),
                ic_trajopt_set_u_max(h, u_max),
                ic_trajopt_set_time_bounds(h, t0, t1),
                ic_trajopt_set_param(h, mu.as_ptr(), p),
            ] {
                prop_assert!(status == IC_OK || status == IC_INVALID_ARGUMENT, "{status:?} {}", message(h as _));
            }
            prop_assert!(!ic_trajopt_to_toml(h).is_null(), "{}", message(h as _));
            ic_trajopt_free(h);
        }
    }
}
