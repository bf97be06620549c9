//! Every model through the whole pipeline: the two worked edits of the cube
//! (`cube2d_offset`, `cube2d_rect`) and a second robot (`hopper2d`) solve
//! their problems, balance on the simulator and refuse what is ill-posed,
//! with every pose computed from the model. Expected values come from each
//! model's closed form where there is one (README, "Edit the model").

use inertia_cube::control::runs::{self, MpcConfig, Resolve};
use inertia_cube::runtime::trajopt::Residuals;
use inertia_cube::trajopt::{self, RawConfig};

fn solve(model: &str, problem: &str, knots: usize) -> (trajopt::Transcription, trajopt::SolveOutcome) {
    let cfg = trajopt::resolve(RawConfig { model: Some(model.into()), problem: Some(problem.into()), knots: Some(knots), ..RawConfig::default() }).unwrap();
    let mut t = trajopt::build(&cfg).unwrap();
    let out = trajopt::solve(&mut t, None, None);
    (t, out)
}

fn assert_strict(t: &trajopt::Transcription, out: &trajopt::SolveOutcome) {
    assert!(out.success, "{} {}: {} {:?}", t.config.model, t.config.problem, out.status, out.stages);
    let r = Residuals::compute(t, &out.trajectory).unwrap();
    for (name, v) in [("defect", r.defect), ("complementarity", r.complementarity), ("friction", r.friction), ("penetration", r.penetration), ("bounds", r.bounds), ("pin", r.pin)] {
        assert!(v <= 1e-6, "{} {}: {name} residual {v:e}", t.config.model, t.config.problem);
    }
}

fn balance(model: &str, offset: f64) -> inertia_cube::control::Metrics {
    runs::balance(&MpcConfig { model: model.into(), offset, ..MpcConfig::default() }).unwrap().metrics
}

#[test]
fn the_off_centre_wheel_swings_up_to_its_own_upright_and_balances_there() {
    // The wheel at (0, e) in the body: the upright has the centre of mass,
    // not the body's centre, above A: theta* = atan(a / (a + m_w e / m)).
    let (t, out) = solve("cube2d_offset", "swing-up", 50);
    assert_strict(&t, &out);
    let p = &t.params;
    let (a, e, m_w, m) = (p.get("L").unwrap() / 2.0, p.get("e").unwrap(), p.get("m_w").unwrap(), p.get("m_c").unwrap() + p.get("m_w").unwrap());
    let theta_star = (a / (a + m_w * e / m)).atan();
    let last = out.trajectory.states.last().unwrap();
    assert!((last[2] - theta_star).abs() < 1e-6, "ends at {} instead of {theta_star}", last[2]);
    let m = balance("cube2d_offset", 0.1);
    assert!(m.success, "{m:?}");
    assert!((m.final_state[2] - theta_star).abs() < 0.01);
    // One face of rolling does not repeat the start: said so, not solved.
    let cfg = trajopt::resolve(RawConfig { model: Some("cube2d_offset".into()), problem: Some("roll".into()), ..RawConfig::default() }).unwrap();
    let e = trajopt::build(&cfg).err().unwrap();
    assert!(e.contains("ill-posed") && e.contains("centre of mass"), "{e}");
}

#[test]
fn the_rectangle_swings_up_to_its_diagonal_and_refuses_a_one_face_roll() {
    let (t, out) = solve("cube2d_rect", "swing-up", 50);
    assert_strict(&t, &out);
    let p = &t.params;
    let theta_star = (p.get("W").unwrap() / p.get("H").unwrap()).atan();
    let first = &out.trajectory.states[0];
    assert!((first[1] - p.get("H").unwrap() / 2.0).abs() < 1e-12, "lying on face AB: the centre at H/2");
    assert!((out.trajectory.states.last().unwrap()[2] - theta_star).abs() < 1e-6);
    assert!(balance("cube2d_rect", 0.1).success);
    let cfg = trajopt::resolve(RawConfig { model: Some("cube2d_rect".into()), problem: Some("roll".into()), ..RawConfig::default() }).unwrap();
    let e = trajopt::build(&cfg).err().unwrap();
    assert!(e.contains("faces differ"), "{e}");
}

#[test]
fn an_equilibrium_that_cannot_exist_is_named() {
    // A wheel so far below the centre that the centre of mass cannot be
    // brought above corner A with the body above the ground.
    let mut c = MpcConfig { model: "cube2d_offset".into(), ..MpcConfig::default() };
    c.params.insert("e".into(), -3.0);
    let e = c.setup().err().unwrap().to_string();
    assert!(e.contains("cube2d_offset") && e.contains("modelgen/models/cube2d_offset.py") && e.contains("contact A"), "{e}");
}

#[test]
fn the_hopper_hops_with_a_flight_phase_found_by_the_optimizer() {
    let (t, out) = solve("hopper2d", "hop", 40);
    assert_strict(&t, &out);
    assert!(out.residuals.complementarity <= out.eps + 1e-6);
    let model = t.model();
    let traj = &out.trajectory;
    // The foot's height at each knot, from the model.
    let mut gap = model.evaluator("contact_gap").unwrap();
    let heights: Vec<f64> = traj
        .states
        .iter()
        .map(|s| {
            let mut phi = [0.0];
            gap.eval(&[&s[..model.dims.nq], t.params.as_slice()], &mut [&mut phi]).unwrap();
            phi[0]
        })
        .collect();
    // Interval k's force acts up to knot k + 1. In flight the relaxed
    // complementarity allows a normal force of eps / height (9e-7 / 1e-3
    // m at most): "no force" is below 1e-3 N, against a weight of tens of N.
    let flight = (0..traj.knots()).filter(|&k| traj.forces[k][1] <= 1e-3 && heights[k + 1] > 1e-3).count();
    assert!(flight >= 3, "no flight phase: heights {heights:?}");
    let (start, end) = (&traj.states[0], traj.states.last().unwrap());
    assert!((end[0] - start[0] - inertia_cube::problems::hopper::HOP_DISTANCE).abs() < 1e-9, "0.5 m forward");
    assert!(end[model.dims.nq..].iter().all(|v| v.abs() < 1e-9), "lands at rest");
}

#[test]
fn the_hopper_stands_on_its_foot_and_recovers_from_a_tilt() {
    let m = balance("hopper2d", 0.1);
    assert!(m.success, "{m:?}");
    assert!(m.contact_lift <= 1e-3 && m.contact_slip <= 1e-2 && m.fallbacks == 0, "{m:?}");
    // And from a push along x.
    let setup = MpcConfig { model: "hopper2d".into(), ..MpcConfig::default() }.setup().unwrap();
    let push = setup.task.push_direction(setup.model).iter().map(|d| d * 0.3).collect();
    let cfg = MpcConfig { model: "hopper2d".into(), offset: 0.0, pushes: vec![inertia_cube::control::Push { time: 0.5, impulse: push, duration: 0.1 }], ..MpcConfig::default() };
    let m = runs::balance(&cfg).unwrap().metrics;
    assert!(m.success, "{m:?}");
}


#[test]
fn a_perturbed_hop_is_answered_by_the_point_ipopt_certified() {
    // With the leg on its travel bound, moving Ipopt's point back into the
    // bounds by its 1e-8 relaxation broke a Coulomb product (lm times a
    // sliding velocity over h): 3e-6 against eps = 1e-7, for 9 of 10
    // perturbed guesses. The answer is now a point whose residuals pass.
    let raw = RawConfig { model: Some("hopper2d".into()), problem: Some("hop".into()), knots: Some(40), perturbation_seed: Some(1), ..RawConfig::default() };
    let mut t = trajopt::build(&trajopt::resolve(raw).unwrap()).unwrap();
    let out = trajopt::solve(&mut t, None, None);
    assert_strict(&t, &out);
    // FORMULATION.md's bound on the products (Ipopt 3.11's projected point
    // broke it by 3x; with Ipopt 3.14 it is 4e-7 at eps = 1e-7).
    assert!(out.residuals.complementarity <= 1e-6, "{:?}", out.residuals);
    let violation = t.constraint_violation(&out.trajectory).unwrap();
    assert!(violation <= 1e-6, "the NLP's own rows hold at the answer: {violation:e}");
}
