//! Closed loop on the exact-contact simulator (FORMULATION.md section 3):
//! the controller chooses only the torque. Targets come from the model (its
//! resting pose on corner A), so these tests hold for edited models too.

use std::f64::consts::FRAC_PI_4;

use inertia_cube::control::runs::{self, ControllerKind, MpcConfig, Resolve, RunError};

fn balance(controller: ControllerKind, offset: f64) -> inertia_cube::control::Metrics {
    runs::balance(&MpcConfig { controller, offset, ..MpcConfig::default() }).unwrap().metrics
}

/// The body's angle at rest on corner A, from the model.
fn upright_theta() -> f64 {
    let setup = MpcConfig::default().setup().unwrap();
    setup.rest.q[setup.coords.independent[0]]
}

#[test]
fn the_default_cubes_upright_is_a_quarter_turn() {
    // The closed form of FORMULATION.md for the default cube only.
    assert!((upright_theta() - FRAC_PI_4).abs() < 1e-12);
}

#[test]
fn mpc_balances_from_every_offset_up_to_0_2_rad() {
    let theta = upright_theta();
    for k in -4..=4 {
        let d = k as f64 * 0.05;
        let m = balance(ControllerKind::Mpc, d);
        assert!(m.success, "offset {d}: {m:?}");
        assert!(m.settle_time.unwrap() <= 5.0);
        assert!(m.contact_lift <= 1e-3 && m.contact_slip <= 1e-2, "offset {d}: {m:?}");
        assert!(m.max_abs_u <= 10.0 + 1e-12);
        assert_eq!(m.fallbacks, 0, "offset {d}");
        assert!((m.final_state[2] - theta).abs() < 0.01);
    }
}

#[test]
fn friction_cone_is_the_mpc_advantage_at_0_3_rad() {
    let mpc = balance(ControllerKind::Mpc, 0.3);
    assert!(mpc.success, "{mpc:?}");
    // The unconstrained LQR with the same weights saturates and slides the pivot.
    let lqr = balance(ControllerKind::Lqr, 0.3);
    assert!(!lqr.success && lqr.contact_slip > 1e-2, "{lqr:?}");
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
    let cfg = MpcConfig::default();
    let reference = runs::tracking_reference(&cfg).unwrap();
    assert!(reference.inputs.iter().all(|u| u[0].abs() <= 8.0 + 1e-9));
    let (r, handover) = runs::tracking(&cfg, &reference).unwrap();
    let m = &r.metrics;
    assert!(m.success, "{m:?}");
    assert!(m.settle_time.unwrap() <= 10.0);
    assert!(m.contact_slip <= 1e-2 && m.max_abs_u <= 10.0 + 1e-12, "{m:?}");
    assert!(handover.is_some());
    let last = r.records.last().unwrap();
    assert!((last.state[2] - upright_theta()).abs() < 0.01 && last.state[6].abs() < 0.05);
    // A reference that is not a swing-up is refused (finding 18 of the adversarial pass).
    let roll = inertia_cube::trajopt::resolve(inertia_cube::trajopt::RawConfig { problem: Some("roll".into()), knots: Some(20), ..Default::default() }).unwrap();
    // The roll's guess is enough: the check reads the trajectory's ends.
    let rolled = inertia_cube::trajopt::initial_guess(&inertia_cube::trajopt::build(&roll).unwrap()).unwrap();
    let e = runs::tracking(&cfg, &rolled).err().unwrap();
    assert!(matches!(e, RunError::Reference(_)), "{e:?}");
    let e = e.to_string();
    assert!(e.contains("does not end at the resting pose") || e.contains("does not start"), "{e}");
}

#[test]
fn bad_settings_are_named() {
    let field = |c: &MpcConfig| match runs::balance(c).err().unwrap() {
        RunError::Invalid { field, reason } => (field, reason),
        e => panic!("not a field's error: {e:?}"),
    };
    let (name, reason) = field(&MpcConfig { horizon: 0, ..MpcConfig::default() });
    assert_eq!(name, "horizon");
    assert!(reason.contains("[1, 500]"), "{reason}");
    assert_eq!(field(&MpcConfig { offset: f64::NAN, ..MpcConfig::default() }).0, "offset");
    let mut c = MpcConfig::default();
    c.plant_params.insert("mu".into(), -1.0);
    assert_eq!(field(&c).0, "plant_params.mu");
    assert_eq!(field(&MpcConfig { model: "hexbot".into(), ..MpcConfig::default() }).0, "model");
    // The message names the field and its range, as before.
    assert_eq!(
        runs::balance(&MpcConfig { horizon: 0, ..MpcConfig::default() }).err().unwrap().to_string(),
        "invalid `horizon`: 0 is outside the allowed range [1, 500]"
    );
    // What a model's task lacks is its own variant, naming what it has.
    match runs::tracking_reference(&MpcConfig { model: "hopper2d".into(), ..MpcConfig::default() }).err().unwrap() {
        RunError::NotOffered { model, offers, .. } => assert!(model == "hopper2d" && offers.contains("mpc balance"), "{offers}"),
        e => panic!("{e:?}"),
    }
}

#[test]
fn the_param_flag_sets_the_controllers_model() {
    // `cube mpc balance --param mu=0.2`: the controller's model, recorded in the config.
    let mut c = MpcConfig::default();
    c.params.insert("mu".into(), 0.2);
    let setup = c.setup().unwrap();
    assert_eq!(setup.params.friction(), 0.2);
    assert_eq!(setup.plant_params.friction(), 0.2, "the plant follows unless --plant-param says otherwise");
    c.plant_params.insert("mu".into(), 0.1);
    assert_eq!(c.setup().unwrap().plant_params.friction(), 0.1);
    assert!(toml::to_string(&c).unwrap().contains("[params]\nmu = 0.2"));
}

/// The swing-up from the ground with the contact-implicit MPC (no offline
/// trajectory), on the exact-contact simulator and on the compliant plant:
/// balanced on corner A within 10 s by FORMULATION.md's criteria, the
/// corner sliding less than 1 cm, and after the handover the wheel at rest
/// with the motor idle. On the compliant plant also from the start it has
/// sunk into (its resting penetration, which the planner lifts out of), and
/// from a perturbed start with a heavier plant on the exact one.
#[test]
fn the_contact_implicit_mpc_swings_up_from_the_ground_on_both_plants() {
    use inertia_cube::control::runs::{self, MpcConfig, Start};
    use inertia_cube::runtime::control::plants::PlantConfig;
    let upright = std::f64::consts::FRAC_PI_4;
    // The control law is under test, not this machine's speed (tests run
    // side by side): a solve may take up to 1 s instead of its 40 ms
    // period. `cube mpc bench` measures the real-time budget.
    let setup = MpcConfig::default().setup().unwrap();
    let mut solve = setup.task.reference_free().unwrap().solve;
    solve.time_limit = 1.0;
    for (plant, start) in [
        (PlantConfig::default(), Start::default()),
        (PlantConfig::compliant(), Start::default()),
        (PlantConfig::compliant(), Start { shift: vec![], settle: 1.0 }),
    ] {
        let cfg = MpcConfig { plant: plant.clone(), horizon_solve: Some(solve.clone()), ..MpcConfig::default() };
        let setup = cfg.setup().unwrap();
        let (r, report) = runs::reference_free_in(&cfg, &setup, &start, true, &mut |_, _| {}, None).unwrap();
        let m = &r.metrics;
        let what = format!("{} from {start:?}", plant.describe());
        assert!(m.success, "{what}: {m:?}");
        assert!(m.settle_time.unwrap() < 10.0 && m.contact_slip < 1e-2 && m.max_abs_u <= 10.0 + 1e-9, "{what}: {m:?}");
        assert!((m.final_state[2] - upright).abs() < 0.01, "{what}: ends at {}", m.final_state[2]);
        assert!(report.upright_time.unwrap() < 3.0 && report.handover_time.is_some(), "{what}: {report:?}");
        assert!(report.final_free_rate.abs() < 0.05 && report.final_input.abs() < 0.05, "{what}: the wheel at {} rad/s, the motor at {} N m", report.final_free_rate, report.final_input);
        if start.settle > 0.0 {
            // It sank by its load over the contacts' stiffness (about 3e-5
            // m), and the planner started from the state lifted out.
            assert!(report.max_start_lift > 1e-6 && report.max_start_lift < 1e-3, "{what}: lifted {}", report.max_start_lift);
        }
    }
    let mut heavy = MpcConfig { horizon_solve: Some(solve), ..MpcConfig::default() };
    heavy.plant_params.insert("m_c".into(), 0.6);
    let s = heavy.setup().unwrap();
    let (r, _) = runs::reference_free_in(&heavy, &s, &Start { shift: vec![("thetad", 0.3)], settle: 0.0 }, true, &mut |_, _| {}, None).unwrap();
    assert!(r.metrics.success, "{:?}", r.metrics);
}
