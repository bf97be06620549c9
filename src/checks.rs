//! Seeded random evaluation points for the cube's generated functions, and
//! a finite-difference check of every generated derivative (used by the
//! tests and by `cube model check`).

use cube_runtime::derivcheck::{check_hessian, check_jacobian, CheckError, CheckSettings};
use cube_runtime::rng::SplitMix64;
use cube_runtime::{Evaluator, FunctionKind, FunctionSpec};

use crate::model::{self, Params, FUNCTIONS, MODEL_INFO};

/// How a point's contact geometry is chosen.
#[derive(Clone, Copy, Debug)]
pub enum Contact {
    /// Anywhere, usually in the air.
    Free,
    /// The lowest corner exactly on the ground.
    Touching,
    /// The lowest corner 5 cm below the ground.
    Penetrating,
}

pub fn random_params(rng: &mut SplitMix64, perturb: bool) -> Vec<f64> {
    let p = Params::default().to_array();
    if perturb {
        p.iter().map(|&v| v * rng.uniform(0.7, 1.3)).collect()
    } else {
        p.to_vec()
    }
}

pub fn random_q(rng: &mut SplitMix64, params: &[f64], contact: Contact) -> Vec<f64> {
    let mut q = vec![
        rng.uniform(-2.0, 2.0),
        rng.uniform(0.2, 1.5),
        rng.uniform(-3.2, 3.2),
        rng.uniform(-10.0, 10.0),
    ];
    let offset = match contact {
        Contact::Free => return q,
        Contact::Touching => 0.0,
        Contact::Penetrating => -0.05,
    };
    let mut gap = Evaluator::new(&model::contact_gap::SPEC);
    let mut phi = [0.0; model::N_CONTACTS];
    gap.eval(&[&q, params], &mut [&mut phi]).unwrap();
    let lowest = phi.iter().cloned().fold(f64::INFINITY, f64::min);
    q[1] += offset - lowest;
    q
}

/// One value per input of `spec`, by the input's name.
pub fn random_inputs(spec: &FunctionSpec, rng: &mut SplitMix64, contact: Contact, perturb: bool) -> Vec<Vec<f64>> {
    let p = random_params(rng, perturb);
    let q = random_q(rng, &p, contact);
    let q_next: Vec<f64> = q.iter().map(|&x| x + rng.uniform(-0.05, 0.05)).collect();
    let v: Vec<f64> = (0..model::NQ).map(|_| rng.uniform(-3.0, 3.0)).collect();
    let v_next: Vec<f64> = v.iter().map(|&x| x + rng.uniform(-0.3, 0.3)).collect();
    spec.inputs
        .iter()
        .map(|io| match io.name {
            "q" => q.clone(),
            "q_next" => q_next.clone(),
            "q_ref" => random_q(rng, &p, Contact::Touching),
            "v" => v.clone(),
            "s" => [q.clone(), v.clone()].concat(),
            "s_next" => [q_next.clone(), v_next.clone()].concat(),
            "u" => (0..io.len()).map(|_| rng.uniform(-10.0, 10.0)).collect(),
            "lam" => (0..io.len()).map(|_| rng.uniform(-2.0, 10.0)).collect(),
            "slack" => (0..io.len()).map(|_| rng.uniform(0.0, 2.0)).collect(),
            "h" => vec![rng.uniform(0.01, 0.1)],
            "n_intervals" => vec![rng.uniform(10.0, 200.0).round()],
            "p" => p.clone(),
            "weights" => (0..io.len()).map(|_| rng.normal()).collect(),
            other => panic!("no generator for input {other} of {}", spec.name),
        })
        .collect()
}

/// The point families every derivative is checked on.
pub const CASES: [(Contact, bool); 4] =
    [(Contact::Free, false), (Contact::Touching, false), (Contact::Penetrating, true), (Contact::Free, true)];

/// Result of checking one derivative function at many points.
#[derive(Clone, Debug)]
pub struct DerivativeCheck {
    pub function: &'static str,
    pub points: usize,
    pub max_scaled_error: f64,
}

fn jacobian_of_same_function(hess: &FunctionSpec) -> Option<&'static FunctionSpec> {
    let FunctionKind::Hessian { of, wrt } = hess.kind else { return None };
    FUNCTIONS
        .iter()
        .copied()
        .find(|f| matches!(f.kind, FunctionKind::Jacobian { of: o, wrt: w } if o == of && w == wrt))
}

/// Check every generated Jacobian and Hessian at `points_per_case` seeded
/// points of each of [`CASES`]. Stops at the first failure.
pub fn check_all_derivatives(points_per_case: u64, settings: &CheckSettings) -> Result<Vec<DerivativeCheck>, (String, CheckError)> {
    let mut out = Vec::new();
    for spec in FUNCTIONS.iter().copied() {
        let mut worst = 0.0f64;
        let mut points = 0;
        for (case, &(contact, perturb)) in CASES.iter().enumerate() {
            for seed in 0..points_per_case {
                let mut rng = SplitMix64::new(1000 * case as u64 + seed);
                let at = |e: CheckError| (format!("{contact:?} point, seed {seed}"), e);
                let report = match spec.kind {
                    FunctionKind::Value => continue,
                    FunctionKind::Jacobian { of, .. } => {
                        let value = MODEL_INFO.function(of).expect("manifest was checked");
                        let inputs = random_inputs(value, &mut rng, contact, perturb);
                        check_jacobian(value, spec, &inputs, settings).map_err(at)?
                    }
                    FunctionKind::Hessian { .. } => {
                        let jac = jacobian_of_same_function(spec).expect("every Hessian has a Jacobian");
                        let mut inputs = random_inputs(spec, &mut rng, contact, perturb);
                        let weights = inputs.pop().expect("weights input");
                        check_hessian(jac, spec, &inputs, &weights, settings).map_err(at)?
                    }
                };
                worst = worst.max(report.max_scaled_error);
                points += 1;
            }
        }
        if points > 0 {
            out.push(DerivativeCheck { function: spec.name, points, max_scaled_error: worst });
        }
    }
    Ok(out)
}
