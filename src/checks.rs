//! Seeded random evaluation points for any model's generated functions, and
//! a finite-difference check of every generated derivative (used by the
//! tests and by `cube model check`).

use cube_runtime::derivcheck::{check_hessian, check_jacobian, CheckError, CheckSettings};
use cube_runtime::equilibrium::vertical_translation;
use cube_runtime::rng::SplitMix64;
use cube_runtime::{Evaluator, FunctionKind, FunctionSpec, ModelInfo, ParamValues};

/// How a point's contact geometry is chosen.
#[derive(Clone, Copy, Debug)]
pub enum Contact {
    /// Anywhere, usually in the air.
    Free,
    /// The lowest contact point exactly on the ground.
    Touching,
    /// The lowest contact point 5 cm below the ground.
    Penetrating,
}

/// The defaults, or each parameter scaled by a factor in [0.7, 1.3].
pub fn random_params(model: &ModelInfo, rng: &mut SplitMix64, perturb: bool) -> Vec<f64> {
    let p = model.default_params();
    if perturb {
        p.iter().map(|&v| v * rng.uniform(0.7, 1.3)).collect()
    } else {
        p
    }
}

/// Coordinates in [-2, 2], then moved straight up or down (along the
/// model's own vertical translation) so that the lowest contact point is
/// where `contact` asks: 0.2-1.5 m above the ground when free.
pub fn random_q(model: &'static ModelInfo, rng: &mut SplitMix64, params: &[f64], contact: Contact) -> Vec<f64> {
    let nq = model.dims.nq;
    let mut q: Vec<f64> = (0..nq).map(|_| rng.uniform(-2.0, 2.0)).collect();
    let offset = match contact {
        Contact::Free => rng.uniform(0.2, 1.5),
        Contact::Touching => 0.0,
        Contact::Penetrating => -0.05,
    };
    let p = ParamValues::from_slice(model, params).expect("random parameters stay in range");
    let mut gap = model.evaluator("contact_gap").expect("every model has contact_gap");
    let mut phi = vec![0.0; model.dims.n_contacts];
    gap.eval(&[&q, params], &mut [&mut phi]).expect("finite inputs");
    let lowest = phi.iter().cloned().fold(f64::INFINITY, f64::min);
    let up = vertical_translation(&p, &q).expect("every model can be lifted");
    for (qi, ui) in q.iter_mut().zip(&up) {
        *qi += (offset - lowest) * ui;
    }
    q
}

/// One value per input of `spec`, by the input's name.
pub fn random_inputs(model: &'static ModelInfo, spec: &FunctionSpec, rng: &mut SplitMix64, contact: Contact, perturb: bool) -> Vec<Vec<f64>> {
    let nq = model.dims.nq;
    let p = random_params(model, rng, perturb);
    let q = random_q(model, rng, &p, contact);
    let q_next: Vec<f64> = q.iter().map(|&x| x + rng.uniform(-0.05, 0.05)).collect();
    let v: Vec<f64> = (0..nq).map(|_| rng.uniform(-3.0, 3.0)).collect();
    let v_next: Vec<f64> = v.iter().map(|&x| x + rng.uniform(-0.3, 0.3)).collect();
    spec.inputs
        .iter()
        .map(|io| match io.name {
            "q" => q.clone(),
            "q_next" => q_next.clone(),
            "q_ref" => random_q(model, rng, &p, Contact::Touching),
            "v" => v.clone(),
            "s" => [q.clone(), v.clone()].concat(),
            "s_next" => [q_next.clone(), v_next.clone()].concat(),
            "s_ref" => [random_q(model, rng, &p, Contact::Touching), v_next.clone()].concat(),
            "w" => (0..io.len()).map(|_| rng.uniform(0.0, 10.0)).collect(),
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
pub const CASES: [(Contact, bool); 4] = [(Contact::Free, false), (Contact::Touching, false), (Contact::Penetrating, true), (Contact::Free, true)];

/// Result of checking one derivative function at many points.
#[derive(Clone, Debug)]
pub struct DerivativeCheck {
    pub function: &'static str,
    pub points: usize,
    pub max_scaled_error: f64,
}

fn jacobian_of_same_function(model: &ModelInfo, hess: &FunctionSpec) -> Option<&'static FunctionSpec> {
    let FunctionKind::Hessian { of, wrt } = hess.kind else { return None };
    model.functions.iter().copied().find(|f| matches!(f.kind, FunctionKind::Jacobian { of: o, wrt: w } if o == of && w == wrt))
}

/// Check every generated Jacobian and Hessian of `model` at
/// `points_per_case` seeded points of each of [`CASES`]. Stops at the
/// first failure.
pub fn check_all_derivatives(model: &'static ModelInfo, points_per_case: u64, settings: &CheckSettings) -> Result<Vec<DerivativeCheck>, (String, CheckError)> {
    let mut out = Vec::new();
    for spec in model.functions.iter().copied() {
        let mut worst = 0.0f64;
        let mut points = 0;
        for (case, &(contact, perturb)) in CASES.iter().enumerate() {
            for seed in 0..points_per_case {
                let mut rng = SplitMix64::new(1000 * case as u64 + seed);
                let at = |e: CheckError| (format!("{} {contact:?} point, seed {seed}", spec.name), e);
                let report = match spec.kind {
                    FunctionKind::Value => continue,
                    FunctionKind::Jacobian { of, .. } => {
                        let value = model.function(of).expect("manifest was checked");
                        let inputs = random_inputs(model, value, &mut rng, contact, perturb);
                        check_jacobian(value, spec, &inputs, settings).map_err(at)?
                    }
                    FunctionKind::Hessian { .. } => {
                        let jac = jacobian_of_same_function(model, spec).expect("every Hessian has a Jacobian");
                        let mut inputs = random_inputs(model, spec, &mut rng, contact, perturb);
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

/// Evaluate `role` of `model` on seeded inputs (a helper for tests).
pub fn eval_random(model: &'static ModelInfo, role: &str, seed: u64) -> Vec<f64> {
    let spec = model.function(role).expect("known role");
    let mut rng = SplitMix64::new(seed);
    let inputs = random_inputs(model, spec, &mut rng, Contact::Free, false);
    let refs: Vec<&[f64]> = inputs.iter().map(Vec::as_slice).collect();
    let mut out = vec![0.0; spec.outputs[0].len()];
    Evaluator::new(spec).eval(&refs, &mut [&mut out]).expect("evaluates");
    out
}
