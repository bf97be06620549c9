//! Every generated Jacobian and Hessian against central finite differences,
//! at seeded random points: in the air, with a corner touching the ground,
//! with a corner below it, at default and at perturbed parameters.
//!
//! Bound: |fd - exact| <= 1e-6 * max(1, |exact|) per entry (relative step
//! 1e-5), and every clearly nonzero difference quotient (> 1e-7) must lie in
//! the declared sparsity pattern. Hessians are differenced through their
//! (separately checked) Jacobians.

use inertia_cube::checks::check_all_derivatives;
use inertia_cube::model::{self, MODEL_INFO};
use inertia_cube::runtime::derivcheck::CheckSettings;
use inertia_cube::runtime::FunctionKind;

#[test]
fn every_jacobian_and_hessian_of_every_model_matches_finite_differences() {
    let settings = CheckSettings::default();
    assert_eq!(settings.tol, 1e-6);
    for m in inertia_cube::models::ALL {
        let results = check_all_derivatives(m, 12, &settings).unwrap_or_else(|(at, e)| panic!("{}: {at}: {e}", m.name));
        for r in &results {
            eprintln!("{:32} {:3} points, max scaled error {:.2e}", r.function, r.points, r.max_scaled_error);
            assert_eq!(r.points, 48);
        }
        let derivatives = m.functions.iter().filter(|f| f.kind != FunctionKind::Value).count();
        assert_eq!(results.len(), derivatives, "{}: every derivative function is checked", m.name);
        assert!(derivatives >= 22);
    }
}

#[test]
fn every_nlp_function_has_exact_derivatives() {
    for role in ["defect_sie", "defect_ee", "contact_normal", "friction_cone", "coulomb", "contact_points", "effort", "inverse_duration"] {
        for suffix in ["_jac", "_hess"] {
            MODEL_INFO.function(&format!("{role}{suffix}")).unwrap();
        }
    }
    // The contact Jacobian is a generated derivative too, and checked above.
    assert!(matches!(model::contact_jacobian::SPEC.kind, FunctionKind::Jacobian { of: "cube2d_contact_points", .. }));
}
