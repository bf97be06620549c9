//! Closed loop on the exact-contact simulator (FORMULATION.md section 3):
//! the controller chooses only the torque.

use std::f64::consts::FRAC_PI_4;

use inertia_cube::control::runs::{self, ControllerKind, MpcConfig};

fn balance(controller: ControllerKind, offset: f64) -> inertia_cube::control::closed_loop::Metrics {
    runs::balance(&MpcConfig { controller, offset, ..MpcConfig::default() }).unwrap().metrics
}

#[test]
fn mpc_balances_from_every_offset_up_to_0_2_rad() {
    for k in -4..=4 {
        let d = k as f64 * 0.05;
        let m = balance(ControllerKind::Mpc, d);
        assert!(m.success, "offset {d}: {m:?}");
        assert!(m.settle_time.unwrap() <= 5.0);
        assert!(m.corner_lift <= 1e-3 && m.corner_slip <= 1e-2, "offset {d}: {m:?}");
        assert!(m.max_abs_u <= 10.0 + 1e-12);
        assert_eq!(m.fallbacks, 0, "offset {d}");
        assert!((m.final_theta - FRAC_PI_4).abs() < 0.01);
    }
}

#[test]
fn friction_cone_is_the_mpc_advantage_at_0_3_rad() {
    let mpc = balance(ControllerKind::Mpc, 0.3);
    assert!(mpc.success, "{mpc:?}");
    // The unconstrained LQR with the same weights saturates and slides the pivot.
    let lqr = balance(ControllerKind::Lqr, 0.3);
    assert!(!lqr.success && lqr.corner_slip > 1e-2, "{lqr:?}");
}

#[test]
fn pd_baseline_runs_honestly_on_the_simulator() {
    let m = balance(ControllerKind::Pd, 0.1);
    // Measured, not assumed: the paper's gains saturate and slide the pivot.
    assert!(m.error.is_none());
    assert!(m.max_abs_u <= 10.0 + 1e-12);
    assert!(!m.success, "{m:?}");
}

#[test]
fn mpc_swings_up_from_lying_flat_and_holds() {
    let p = inertia_cube::model::Params::default();
    let reference = runs::swing_up_reference(&p).unwrap();
    assert!(reference.inputs.iter().all(|u| u.abs() <= 8.0 + 1e-9));
    let (r, handover) = runs::swing_up(&MpcConfig::default(), &reference).unwrap();
    let m = &r.metrics;
    assert!(m.success, "{m:?}");
    assert!(m.settle_time.unwrap() <= 10.0);
    assert!(m.corner_slip <= 1e-2 && m.max_abs_u <= 10.0 + 1e-12, "{m:?}");
    assert!(handover.is_some());
    let last = r.records.last().unwrap();
    assert!((last.state[2] - FRAC_PI_4).abs() < 0.01 && last.state[6].abs() < 0.05);
}

#[test]
fn bad_settings_are_named() {
    let e = runs::balance(&MpcConfig { horizon: 0, ..MpcConfig::default() }).err().unwrap();
    assert!(e.contains("horizon"), "{e}");
    let e = runs::balance(&MpcConfig { offset: f64::NAN, ..MpcConfig::default() }).err().unwrap();
    assert!(e.contains("offset"), "{e}");
    let mut c = MpcConfig::default();
    c.plant_params.insert("mu".into(), -1.0);
    assert!(runs::balance(&c).err().unwrap().contains("plant_params.mu"));
}
