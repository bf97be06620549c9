//! The jump-up by braking (model `cube2d_brake`): the brake in the model
//! changes nothing while released, the strict jump-up converges with a
//! motor too weak to tip the cube, the swing-up without a brake is
//! refused as infeasible, and the plan is caught by the balance MPC on the
//! simulator.

use inertia_cube::control::runs::{self, MpcConfig, Resolve};
use inertia_cube::problems::cube::{instant_brake_bound, jump_metrics, JUMP_U_MAX};
use inertia_cube::runtime::trajopt::Residuals;
use inertia_cube::runtime::ParamValues;
use inertia_cube::trajopt::{self, RawConfig};

fn solve(raw: RawConfig) -> (trajopt::Transcription, trajopt::SolveOutcome) {
    let cfg = trajopt::resolve(raw).unwrap();
    let mut t = trajopt::build(&cfg).unwrap();
    let out = trajopt::solve(&mut t, None, None);
    (t, out)
}

fn raw(model: &str, problem: &str, knots: usize) -> RawConfig {
    RawConfig { model: Some(model.into()), problem: Some(problem.into()), knots: Some(knots), ..RawConfig::default() }
}

/// cube2d's parameters on the braked cube (whose mu is a jump's 1.0).
fn as_cube2d(mut r: RawConfig) -> RawConfig {
    r.params.insert("mu".into(), 0.1);
    r
}

#[test]
fn released_brakes_change_no_trajectory_and_no_closed_loop() {
    for (problem, knots) in [("swing-up", 50), ("roll", 50)] {
        let (_, plain) = solve(raw("cube2d", problem, knots));
        let (t, braked) = solve(as_cube2d(raw("cube2d_brake", problem, knots)));
        assert!(plain.success && braked.success, "{problem}: {} / {}", plain.status, braked.status);
        // The brake is fixed at 0, so Ipopt sees the same NLP.
        assert_eq!(plain.iterations, braked.iterations, "{problem}");
        assert!(t.spec.input_bounds[1] == (0.0, 0.0));
        let (a, b) = (&plain.trajectory, &braked.trajectory);
        assert!((a.h - b.h).abs() < 1e-9);
        for (sa, sb) in a.states.iter().zip(&b.states) {
            assert!(sa.iter().zip(sb).all(|(x, y)| (x - y).abs() < 1e-7), "{problem}: {sa:?} vs {sb:?}");
        }
        for (ua, ub) in a.inputs.iter().zip(&b.inputs) {
            assert!((ua[0] - ub[0]).abs() < 1e-6 && ub[1] == 0.0);
        }
    }
    // The balance MPC and the LQR: the brake's columns are zero, so it stays
    // released and the runs match.
    for controller in ["mpc", "lqr"] {
        let cfg = |model: &str| {
            let mut c = MpcConfig { model: model.into(), offset: 0.1, controller: controller.parse().unwrap(), ..MpcConfig::default() };
            if model == "cube2d_brake" {
                c.params.insert("mu".into(), 0.1);
            }
            c
        };
        let (a, b) = (runs::balance(&cfg("cube2d")).unwrap(), runs::balance(&cfg("cube2d_brake")).unwrap());
        // (The LQR slips past FORMULATION's 1 cm at 0.1 rad on both.)
        assert_eq!(a.metrics.success, b.metrics.success, "{controller}");
        assert!((a.metrics.contact_slip - b.metrics.contact_slip).abs() < 1e-6, "{controller}");
        assert_eq!(b.metrics.max_brake, 0.0);
        // The MPC's QP has one more (idle) variable, so its interior-point
        // path differs within its tolerances (1e-5 rad over the run); the
        // LQR is the same law.
        let tol = if controller == "mpc" { 1e-4 } else { 1e-12 };
        let worst = a.records.iter().zip(&b.records).flat_map(|(ra, rb)| ra.state.iter().zip(&rb.state).map(|(x, y)| (x - y).abs())).fold(0.0, f64::max);
        assert!(worst < tol, "{controller}: states differ by {worst:e}");
        assert!((a.metrics.settle_time.unwrap() - b.metrics.settle_time.unwrap()).abs() < 1e-2, "{controller}");
    }
    // The MPC swing-up: its reference and the tracking MPC.
    let swing = |model: &str| {
        let mut c = MpcConfig { model: model.into(), ..MpcConfig::default() };
        if model == "cube2d_brake" {
            c.params.insert("mu".into(), 0.1);
        }
        let reference = runs::tracking_reference(&c).unwrap();
        (runs::tracking(&c, &reference).unwrap().0, reference)
    };
    let ((a, ra), (b, rb)) = (swing("cube2d"), swing("cube2d_brake"));
    assert!(a.metrics.success && b.metrics.success && rb.inputs.iter().all(|u| u[1] == 0.0));
    assert!((ra.duration() - rb.duration()).abs() < 1e-9);
    assert!((a.metrics.settle_time.unwrap() - b.metrics.settle_time.unwrap()).abs() < 1e-2 && b.metrics.max_brake == 0.0);
}

#[test]
fn the_strict_jump_up_converges_with_a_motor_that_cannot_tip_the_cube() {
    let (t, out) = solve(raw("cube2d_brake", "jump-up", 50));
    assert!(out.success, "{} {:?}", out.status, out.stages);
    let r = Residuals::compute(&t, &out.trajectory).unwrap();
    for (name, v) in [("defect", r.defect), ("complementarity", r.complementarity), ("friction", r.friction), ("penetration", r.penetration), ("bounds", r.bounds), ("pin", r.pin), ("brake", r.brake)] {
        assert!(v <= 1e-6, "{name} residual {v:e}");
    }
    let p = &t.params;
    let (m, g, a) = (p.get("m_c").unwrap() + p.get("m_w").unwrap(), p.get("g").unwrap(), p.get("L").unwrap() / 2.0);
    let tipping = m * g * a;
    let traj = &out.trajectory;
    let motor_peak = traj.inputs.iter().fold(0.0f64, |x, u| x.max(u[0].abs()));
    assert!(motor_peak <= JUMP_U_MAX + 1e-6 && JUMP_U_MAX < tipping, "motor {motor_peak} against the tipping torque {tipping}");
    // The brake only dissipates, recomputed from the states: u_b * alphad_next <= 0.
    for (k, u) in traj.inputs.iter().enumerate() {
        assert!(u[1] * traj.states[k + 1][7] <= 1e-6, "interval {k}: brake power {}", u[1] * traj.states[k + 1][7]);
        assert!(u[1].abs() <= p.get("B_max").unwrap() + 1e-6);
    }
    // It brakes hard, after a spin-up; corner B leaves the ground.
    let jm = jump_metrics(p, traj).unwrap();
    assert!(jm.spin_up_time > 0.3 && jm.wheel_speed_at_brake > 2.0 && jm.peak_brake_torque > 2.0 * tipping, "{jm}");
    // The problem reports the same figures, which the commands print and
    // write without knowing the cube.
    let jump_up = inertia_cube::problems::find(p.model(), "jump-up").unwrap();
    let report = jump_up.report(p, traj).expect("the jump-up reports its figures");
    assert_eq!((report.label, report.text.as_str()), ("jump", jm.to_string().as_str()));
    assert_eq!(report.fields["wheel_speed_at_brake"].as_f64(), Some(jm.wheel_speed_at_brake));
    assert!(inertia_cube::problems::find(p.model(), "swing-up").unwrap().report(p, traj).is_none(), "the swing-up has no figures of its own");
    let b_gap = inertia_cube::problems::cube::contact_gaps(p, &traj.states.last().unwrap()[..4]).unwrap()[1];
    assert!(b_gap > 0.1, "B ends {b_gap} m above the ground");
}

#[test]
fn the_instant_brake_bound_is_the_closed_form() {
    // I_A = I_c + I_w + m 2 a^2; h_w = I_w w >= sqrt(2 I_A m g a (sqrt 2 - 1)).
    let model = inertia_cube::models::by_name("cube2d_brake").unwrap();
    let p = ParamValues::defaults(model);
    let b = instant_brake_bound(&p).unwrap();
    let (m, g, a, ic, iw) = (1.0, 9.81, 0.5, 0.5, 0.5);
    let i_a = ic + iw + m * 2.0 * a * a;
    assert!((b.inertia_about_a - i_a).abs() < 1e-12 && (b.wheel_coupling - iw).abs() < 1e-12);
    let w = (2.0 * i_a * m * g * a * (2f64.sqrt() - 1.0)).sqrt() / iw;
    assert!((b.wheel_speed - w).abs() < 1e-9 && (w - 4.938).abs() < 1e-3, "{} against {w}", b.wheel_speed);
}

#[test]
fn a_swing_up_with_a_motor_below_the_tipping_torque_is_reported_infeasible() {
    let mut r = raw("cube2d", "swing-up", 50);
    r.u_max = Some(3.0);
    let (t, out) = solve(r);
    assert!(!out.success, "{}", out.status);
    assert!(out.status.to_string().contains("Infeasible"), "{} {:?}", out.status, out.stages);
    // The last iterate comes back with its residuals, which say why.
    let res = Residuals::compute(&t, &out.trajectory).unwrap();
    assert!(res.defect > 1e-3 || res.pin > 1e-3, "{res:?}");
    // The jump-up refuses a model without a brake by name.
    let e = trajopt::resolve(raw("cube2d", "jump-up", 50)).err().unwrap();
    assert!(e.contains("no brake"), "{e}");
}

#[test]
fn the_jump_is_caught_by_the_balance_mpc_on_the_simulator() {
    let cfg = MpcConfig { model: "cube2d_brake".into(), u_max: JUMP_U_MAX, ..MpcConfig::default() };
    let setup = cfg.setup().unwrap();
    let plan = runs::jump_plan(&cfg).unwrap();
    let (r, handover) = runs::jump_up_in(&cfg, &setup, &plan, None, &mut |_, _| {}, None).unwrap();
    assert!(r.metrics.success, "{:?}", r.metrics);
    assert!(r.metrics.settle_time.unwrap() < 10.0 && handover.is_some());
    assert!(r.metrics.max_abs_u <= JUMP_U_MAX + 1e-9 && r.metrics.max_brake > 10.0, "{:?}", r.metrics);
    // Triggered by the wheel's speed instead of the clock, a brake at 30 %
    // above the plan's speed throws the cube over the upright.
    let (over, _) = runs::jump_up_in(&cfg, &setup, &plan, Some(1.5), &mut |_, _| {}, None).unwrap();
    assert!(!over.metrics.success);
}
