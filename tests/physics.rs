//! The generated models' physics. Tests named `default_cube_*` check the
//! default cube against the closed forms of FORMULATION.md, section 1 (an
//! edit of `cube2d.py` may fail them, as it should); the others derive their
//! expectations from each model's own functions and run on every model.

use std::f64::consts::{FRAC_PI_4, SQRT_2};

use inertia_cube::model::{
    self, ContactGap, Energy, ForwardDynamics, MassMatrix, Params, StepSie, Tau, NX,
};
use inertia_cube::checks::random_params;
use inertia_cube::runtime::rng::SplitMix64;
use inertia_cube::runtime::Evaluator;

fn params_array(p: &Params) -> [f64; model::N_PARAMS] {
    p.to_array()
}

#[test]
fn default_cube_mass_matrix_and_tau_equal_the_closed_forms() {
    let mut mass = MassMatrix::new();
    let mut tau = Tau::new();
    for seed in 0..50 {
        let mut rng = SplitMix64::new(seed);
        let pv = random_params(&model::MODEL_INFO, &mut rng, true);
        let p = Params::from_slice(&pv).unwrap();
        let q = [rng.uniform(-1.0, 1.0), rng.uniform(0.0, 2.0), rng.uniform(-3.0, 3.0), rng.uniform(-9.0, 9.0)];
        let v = [rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)];
        let u = [rng.uniform(-10.0, 10.0)];
        let pa = params_array(&p);

        let mut m_nz = [0.0; model::mass_matrix::OUTPUT_NNZ];
        mass.eval(&q, &pa, &mut m_nz).unwrap();
        let mut m = [0.0; 16];
        model::mass_matrix::OUTPUT_SPARSITY.to_dense_column_major(&m_nz, &mut m);
        let mt = p.m_c + p.m_w;
        let expected = [
            [mt, 0.0, 0.0, 0.0],
            [0.0, mt, 0.0, 0.0],
            [0.0, 0.0, p.I_c + p.I_w, p.I_w],
            [0.0, 0.0, p.I_w, p.I_w],
        ];
        for i in 0..4 {
            for j in 0..4 {
                assert!((m[i + 4 * j] - expected[i][j]).abs() < 1e-14, "M[{i},{j}]");
            }
        }

        let mut t = [0.0; 4];
        tau.eval(&q, &v, &u, &pa, &mut t).unwrap();
        let expected = [0.0, -mt * p.g, -p.b_c * v[2], u[0] - p.b_w * v[3]];
        for i in 0..4 {
            assert!((t[i] - expected[i]).abs() < 1e-12, "tau[{i}] = {} vs {}", t[i], expected[i]);
        }
    }
}

fn upright(x_a: f64, alpha: f64) -> [f64; NX] {
    [x_a, SQRT_2 / 2.0, FRAC_PI_4, alpha, 0.0, 0.0, 0.0, 0.0]
}

#[test]
fn default_cube_upright_on_corner_a_is_an_equilibrium() {
    let p = Params::default();
    let pa = p.to_array();
    let s = upright(-0.5, 0.3);
    let mut gap = ContactGap::new();
    let mut phi = [0.0; 4];
    gap.eval(&[s[0], s[1], s[2], s[3]], &pa, &mut phi).unwrap();
    assert!(phi[0].abs() < 1e-15, "corner A on the ground: {}", phi[0]);
    assert!(phi[1..].iter().all(|&g| g > 0.1), "other corners in the air: {phi:?}");

    let mut lam = [0.0; model::N_FORCES];
    lam[1] = (p.m_c + p.m_w) * p.g; // ln_A
    let mut fd = ForwardDynamics::new();
    let mut vdot = [0.0; 4];
    fd.eval(&[s[0], s[1], s[2], s[3]], &[0.0; 4], &[0.0], &lam, &pa, &mut vdot).unwrap();
    assert!(vdot.iter().all(|a| a.abs() < 1e-12), "accelerations {vdot:?}");

    let mut step = StepSie::new();
    let mut next = [0.0; NX];
    step.eval(&s, &[0.0], &lam, &[0.01], &pa, &mut next).unwrap();
    for i in 0..NX {
        assert!((next[i] - s[i]).abs() < 1e-14, "state {i} moved");
    }
    // Slightly off the upright it is not an equilibrium: gravity tips it.
    let tipped = [s[0], s[1], s[2] + 0.01, s[3]];
    fd.eval(&tipped, &[0.0; 4], &[0.0], &lam, &pa, &mut vdot).unwrap();
    assert!(vdot[2].abs() > 1e-3);
}

#[test]
fn default_cube_free_fall_accelerates_at_g() {
    let mut fd = ForwardDynamics::new();
    for g in [9.81, 1.62] {
        let mut p = Params::default();
        p.g = g;
        let mut vdot = [0.0; 4];
        fd.eval(&[0.3, 2.0, 0.7, 1.0], &[1.0, -2.0, 0.0, 0.0], &[0.0], &[0.0; 8], &p.to_array(), &mut vdot).unwrap();
        assert!((vdot[0]).abs() < 1e-14 && (vdot[1] + g).abs() < 1e-12, "{vdot:?}");
    }
}

#[test]
fn default_cube_undamped_flight_conserves_angular_momentum_and_bounds_energy() {
    let mut p = Params::default();
    p.b_c = 0.0;
    p.b_w = 0.0;
    let pa = p.to_array();
    let h = 1e-3;
    let mut step = StepSie::new();
    let mut energy = Energy::new();
    let momentum = |s: &[f64; NX]| (p.I_c + p.I_w) * s[6] + p.I_w * s[7];
    let total_energy = |energy: &mut Energy, s: &[f64; NX]| {
        let mut e = [0.0; 2];
        energy.eval(&[s[0], s[1], s[2], s[3]], &[s[4], s[5], s[6], s[7]], &pa, &mut e).unwrap();
        e[0] + e[1]
    };

    // Any torque: the motor is internal, so angular momentum is conserved.
    let mut rng = SplitMix64::new(42);
    let mut s = [0.0, 3.0, 0.2, 0.0, 0.5, 1.0, 1.5, -2.0];
    let l0 = momentum(&s);
    for _ in 0..10_000 {
        let u = [rng.uniform(-10.0, 10.0)];
        let mut next = [0.0; NX];
        step.eval(&s, &u, &[0.0; 8], &[h], &pa, &mut next).unwrap();
        s = next;
    }
    assert!((momentum(&s) - l0).abs() < 1e-9 * l0.abs().max(1.0), "{} vs {l0}", momentum(&s));

    // No torque: semi-implicit Euler under constant gravity loses exactly
    // m g^2 h^2 / 2 per step, so energy stays within O(h) of its start.
    let mut s = [0.0, 3.0, 0.2, 0.0, 0.5, 1.0, 1.5, -2.0];
    let e0 = total_energy(&mut energy, &s);
    let m = p.m_c + p.m_w;
    let mut worst = 0.0f64;
    for n in 1..=10_000 {
        let mut next = [0.0; NX];
        step.eval(&s, &[0.0], &[0.0; 8], &[h], &pa, &mut next).unwrap();
        s = next;
        let drift = total_energy(&mut energy, &s) - e0;
        let predicted = -(n as f64) * m * p.g * p.g * h * h / 2.0;
        worst = worst.max((drift - predicted).abs());
        assert!(drift.abs() <= m * p.g * p.g * h * (n as f64 * h) / 2.0 + 1e-6);
    }
    assert!(worst < 1e-6, "energy drift differs from the semi-implicit Euler law by {worst:e}");
}

#[test]
fn default_cube_parameters_are_runtime_inputs() {
    // A heavier cube falls at the same g but needs a larger normal force to stand.
    let mut p = Params::default();
    p.m_c = 2.0;
    let pa = p.to_array();
    let s = upright(0.0, 0.0);
    let mut fd = Evaluator::new(&model::forward_dynamics::SPEC);
    let mut lam = [0.0; 8];
    lam[1] = 2.5 * p.g;
    let mut vdot = [0.0; 4];
    fd.eval(&[&s[..4], &[0.0; 4], &[0.0], &lam, &pa], &mut [&mut vdot]).unwrap();
    assert!(vdot.iter().all(|a| a.abs() < 1e-12));
}

#[test]
fn invalid_parameters_are_rejected_by_name() {
    let mut p = Params::default();
    p.m_c = -1.0;
    let err = p.validate().unwrap_err().to_string();
    assert!(err.contains("m_c") && err.contains("(0, inf)"), "{err}");
    let mut p = Params::default();
    assert!(p.set("mu", f64::NAN).unwrap_err().to_string().contains("mu"));
    let e = p.set("nope", 1.0).unwrap_err().to_string();
    assert!(e.contains("has no parameter \"nope\"") && e.contains("modelgen/models/cube2d.py"), "{e}");
    p.set("b_c", 0.0).unwrap();
    assert_eq!(p.b_c, 0.0);
}

/// Every model with a balance task: its resting pose, computed from the
/// model, is an equilibrium of its own forward dynamics under the contact
/// force it reports, and a small tilt makes it accelerate.
#[test]
fn every_models_resting_pose_is_an_equilibrium_of_its_own_dynamics() {
    use inertia_cube::runtime::ParamValues;
    for m in inertia_cube::models::ALL {
        let Ok(task) = inertia_cube::problems::balancing(m) else { continue };
        let p = ParamValues::defaults(m);
        let rest = task.rest(&p).unwrap_or_else(|e| panic!("{}: {e}", m.name));
        let d = m.dims;
        let mut lam = vec![0.0; d.n_forces];
        lam[2 * rest.contact] = rest.force[0];
        lam[2 * rest.contact + 1] = rest.force[1];
        let mut fd = m.evaluator("forward_dynamics").unwrap();
        let mut vdot = vec![0.0; d.nq];
        let v0 = vec![0.0; d.nq];
        fd.eval(&[&rest.q, &v0, &rest.u, &lam, p.as_slice()], &mut [&mut vdot]).unwrap();
        assert!(vdot.iter().all(|a| a.abs() < 1e-10), "{}: {vdot:?}", m.name);
        let coords = task.coordinates(m).unwrap();
        let mut tipped = rest.q.clone();
        tipped[coords.independent[0]] += 0.01;
        fd.eval(&[&tipped, &v0, &rest.u, &lam, p.as_slice()], &mut [&mut vdot]).unwrap();
        assert!(vdot.iter().any(|a| a.abs() > 1e-4), "{}: a tilt is not an equilibrium", m.name);
        // The contact is on the ground and no other is below it.
        let mut gap = m.evaluator("contact_gap").unwrap();
        let mut phi = vec![0.0; d.n_contacts];
        gap.eval(&[&rest.q, p.as_slice()], &mut [&mut phi]).unwrap();
        assert!(phi[rest.contact].abs() < 1e-12 && phi.iter().all(|g| *g > -1e-12), "{}: {phi:?}", m.name);
    }
}

/// Every model in free fall from rest: every contact point accelerates
/// straight down at g (a uniform field moves a body at rest as a whole).
#[test]
fn every_model_falls_at_g_from_rest() {
    use inertia_cube::runtime::ParamValues;
    for m in inertia_cube::models::ALL {
        let p = ParamValues::defaults(m);
        let g = p.get("g").unwrap();
        let d = m.dims;
        let q: Vec<f64> = (0..d.nq).map(|i| 0.3 + 0.1 * i as f64).collect();
        let s: Vec<f64> = q.iter().copied().chain(std::iter::repeat_n(0.0, d.nq)).collect();
        let mut step = m.evaluator("step_sie").unwrap();
        let mut next = vec![0.0; d.nx];
        let h = 1e-4;
        step.eval(&[&s, &vec![0.0; d.nu], &vec![0.0; d.n_forces], &[h], p.as_slice()], &mut [&mut next]).unwrap();
        let mut cv = m.evaluator("contact_velocities").unwrap();
        let mut vel = vec![0.0; 2 * d.n_contacts];
        cv.eval(&[&next[..d.nq], &next[d.nq..], p.as_slice()], &mut [&mut vel]).unwrap();
        for c in 0..d.n_contacts {
            assert!(vel[2 * c].abs() < 1e-9 && (vel[2 * c + 1] + g * h).abs() < 1e-9, "{} contact {c}: {:?}", m.name, &vel[2 * c..2 * c + 2]);
        }
    }
}
