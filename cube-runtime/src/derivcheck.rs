//! Finite-difference checks of generated Jacobians and Hessians.
//!
//! Jacobians are compared with central differences of the function itself;
//! Hessians with central differences of `J^T weights`, the gradient of the
//! weighted sum computed by the (separately checked) Jacobian. Every entry
//! must satisfy `|fd - exact| <= tol * max(1, |exact|)` (default tol 1e-6), and every entry
//! whose difference quotient is clearly nonzero must lie inside the declared
//! sparsity pattern.

use std::fmt;

use crate::function::{EvalError, Evaluator, FunctionKind, FunctionSpec};

#[derive(Clone, Copy, Debug)]
pub struct CheckSettings {
    /// Relative step: `h_j = step * max(step_floor, |x_j|)`.
    pub step: f64,
    /// Keeps steps relative for small arguments such as a time step of 0.01,
    /// where terms like 1/h^3 make an absolute step too coarse.
    pub step_floor: f64,
    /// Bound on `|fd - exact| / max(1, |exact|)`.
    pub tol: f64,
    /// A difference quotient above this must be structurally nonzero.
    pub structural_threshold: f64,
}

impl Default for CheckSettings {
    fn default() -> Self {
        // Central differences: truncation ~ step^2 |f'''|, round-off ~ 1e-16 / step.
        CheckSettings {
            step: 1e-5,
            step_floor: 1e-2,
            tol: 1e-6,
            structural_threshold: 1e-7,
        }
    }
}

/// Largest deviation seen at one point.
#[derive(Clone, Copy, Debug, Default)]
pub struct CheckReport {
    pub entries_checked: usize,
    pub max_scaled_error: f64,
}

#[derive(Clone, Debug)]
pub enum CheckError {
    Eval(EvalError),
    /// The derivative function is not a derivative of `of`.
    NotADerivative {
        function: &'static str,
        of: &'static str,
    },
    Mismatch {
        function: &'static str,
        row: usize,
        col: usize,
        exact: f64,
        finite_difference: f64,
        scaled_error: f64,
    },
    OutsidePattern {
        function: &'static str,
        row: usize,
        col: usize,
        finite_difference: f64,
    },
    NotFinite {
        function: &'static str,
    },
}

impl fmt::Display for CheckError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CheckError::Eval(e) => write!(f, "{e}"),
            CheckError::NotADerivative { function, of } => write!(f, "{function} is not a derivative of {of}"),
            CheckError::Mismatch { function, row, col, exact, finite_difference, scaled_error } => write!(
                f,
                "{function}[{row},{col}] = {exact:e}, finite difference {finite_difference:e} (scaled error {scaled_error:e})"
            ),
            CheckError::OutsidePattern { function, row, col, finite_difference } => write!(
                f,
                "{function}[{row},{col}]: finite difference {finite_difference:e} outside the declared sparsity"
            ),
            CheckError::NotFinite { function } => write!(f, "{function}: non-finite value"),
        }
    }
}

impl std::error::Error for CheckError {}

impl From<EvalError> for CheckError {
    fn from(e: EvalError) -> Self {
        CheckError::Eval(e)
    }
}

/// Positions of the `wrt` variables: (input index, offset within it).
fn wrt_layout(spec: &FunctionSpec, wrt: &[&str]) -> Vec<(usize, usize)> {
    wrt.iter()
        .flat_map(|w| {
            let k = spec.input_index(w).expect("wrt names an input");
            (0..spec.inputs[k].len()).map(move |i| (k, i))
        })
        .collect()
}

fn eval_single(ev: &mut Evaluator, inputs: &[Vec<f64>], out: &mut [f64]) -> Result<(), EvalError> {
    let refs: Vec<&[f64]> = inputs.iter().map(|v| v.as_slice()).collect();
    ev.eval(&refs, &mut [out])
}

/// Check `jac` (a [`FunctionKind::Jacobian`]) against central differences of `of`
/// at the point `inputs` (one vector per input of `of`).
pub fn check_jacobian(
    of: &'static FunctionSpec,
    jac: &'static FunctionSpec,
    inputs: &[Vec<f64>],
    settings: &CheckSettings,
) -> Result<CheckReport, CheckError> {
    let wrt = match jac.kind {
        FunctionKind::Jacobian { of: name, wrt } if name == of.name => wrt,
        _ => {
            return Err(CheckError::NotADerivative {
                function: jac.name,
                of: of.name,
            })
        }
    };
    let layout = wrt_layout(of, wrt);
    let out_sp = of.outputs[0].sparsity;
    let jac_sp = jac.outputs[0].sparsity;
    let mut f_ev = Evaluator::new(of);
    let mut j_ev = Evaluator::new(jac);
    let mut jac_values = vec![0.0; jac_sp.nnz()];
    eval_single(&mut j_ev, inputs, &mut jac_values)?;
    if jac_values.iter().any(|v| !v.is_finite()) {
        return Err(CheckError::NotFinite { function: jac.name });
    }
    let mut exact = vec![0.0; jac_sp.numel()];
    jac_sp.to_dense_column_major(&jac_values, &mut exact);

    let n_out = out_sp.numel();
    let mut plus = vec![0.0; out_sp.nnz()];
    let mut minus = vec![0.0; out_sp.nnz()];
    let (mut dense_plus, mut dense_minus) = (vec![0.0; n_out], vec![0.0; n_out]);
    let mut point = inputs.to_vec();
    let mut report = CheckReport::default();
    for (col, &(k, i)) in layout.iter().enumerate() {
        let x0 = inputs[k][i];
        let h = settings.step * x0.abs().max(settings.step_floor);
        point[k][i] = x0 + h;
        eval_single(&mut f_ev, &point, &mut plus)?;
        point[k][i] = x0 - h;
        eval_single(&mut f_ev, &point, &mut minus)?;
        point[k][i] = x0;
        out_sp.to_dense_column_major(&plus, &mut dense_plus);
        out_sp.to_dense_column_major(&minus, &mut dense_minus);
        for row in 0..n_out {
            let fd = (dense_plus[row] - dense_minus[row]) / (2.0 * h);
            let an = exact[row + col * jac_sp.nrow];
            compare(jac, &jac_sp, row, col, an, fd, settings, &mut report)?;
        }
    }
    Ok(report)
}

/// Check `hess` (a [`FunctionKind::Hessian`]) against central differences of
/// `J^T weights`, with `jac` the Jacobian of the same function and `wrt`.
pub fn check_hessian(
    jac: &'static FunctionSpec,
    hess: &'static FunctionSpec,
    inputs: &[Vec<f64>],
    weights: &[f64],
    settings: &CheckSettings,
) -> Result<CheckReport, CheckError> {
    let (of, wrt) = match (jac.kind, hess.kind) {
        (FunctionKind::Jacobian { of: a, wrt: wa }, FunctionKind::Hessian { of: b, wrt: wb })
            if a == b && wa == wb =>
        {
            (a, wa)
        }
        _ => {
            return Err(CheckError::NotADerivative {
                function: hess.name,
                of: jac.name,
            })
        }
    };
    let _ = of;
    let layout = wrt_layout(jac, wrt);
    let n = layout.len();
    let jac_sp = jac.outputs[0].sparsity;
    let hess_sp = hess.outputs[0].sparsity;
    let mut j_ev = Evaluator::new(jac);
    let mut h_ev = Evaluator::new(hess);

    let mut with_weights = inputs.to_vec();
    with_weights.push(weights.to_vec());
    let mut hess_values = vec![0.0; hess_sp.nnz()];
    eval_single(&mut h_ev, &with_weights, &mut hess_values)?;
    if hess_values.iter().any(|v| !v.is_finite()) {
        return Err(CheckError::NotFinite {
            function: hess.name,
        });
    }
    let mut exact = vec![0.0; hess_sp.numel()];
    hess_sp.to_dense_column_major(&hess_values, &mut exact);

    let mut jvals = vec![0.0; jac_sp.nnz()];
    let mut gradient = |point: &[Vec<f64>], grad: &mut [f64]| -> Result<(), EvalError> {
        eval_single(&mut j_ev, point, &mut jvals)?;
        grad.fill(0.0);
        for (k, (r, c)) in jac_sp.entries().enumerate() {
            grad[c] += weights[r] * jvals[k];
        }
        Ok(())
    };
    let (mut g_plus, mut g_minus) = (vec![0.0; n], vec![0.0; n]);
    let mut point = inputs.to_vec();
    let mut report = CheckReport::default();
    for (col, &(k, i)) in layout.iter().enumerate() {
        let x0 = inputs[k][i];
        let h = settings.step * x0.abs().max(settings.step_floor);
        point[k][i] = x0 + h;
        gradient(&point, &mut g_plus)?;
        point[k][i] = x0 - h;
        gradient(&point, &mut g_minus)?;
        point[k][i] = x0;
        // Lower triangle only: row >= col.
        for row in col..n {
            let fd = (g_plus[row] - g_minus[row]) / (2.0 * h);
            let an = exact[row + col * n];
            compare(hess, &hess_sp, row, col, an, fd, settings, &mut report)?;
        }
    }
    Ok(report)
}

#[allow(clippy::too_many_arguments)]
fn compare(
    spec: &'static FunctionSpec,
    sp: &crate::Sparsity,
    row: usize,
    col: usize,
    exact: f64,
    fd: f64,
    settings: &CheckSettings,
    report: &mut CheckReport,
) -> Result<(), CheckError> {
    if !fd.is_finite() {
        return Err(CheckError::NotFinite {
            function: spec.name,
        });
    }
    let scaled = (fd - exact).abs() / exact.abs().max(1.0);
    report.entries_checked += 1;
    report.max_scaled_error = report.max_scaled_error.max(scaled);
    if sp.position(row, col).is_none() && fd.abs() > settings.structural_threshold {
        return Err(CheckError::OutsidePattern {
            function: spec.name,
            row,
            col,
            finite_difference: fd,
        });
    }
    if scaled > settings.tol {
        return Err(CheckError::Mismatch {
            function: spec.name,
            row,
            col,
            exact,
            finite_difference: fd,
            scaled_error: scaled,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! f(x) = (x0^2 x1, sin x1): a hand-written "generated" function with a
    //! right and a deliberately wrong Jacobian, to prove the check can fail.
    use super::*;
    use crate::function::{CEntryPoints, CasadiInt, IoSpec, WorkSizes};
    use crate::Sparsity;

    const DENSE2: Sparsity = Sparsity {
        nrow: 2,
        ncol: 1,
        colind: &[0, 2],
        row: &[0, 1],
    };
    // d f / d x: [[2 x0 x1, x0^2], [0, cos x1]] -> 3 nonzeros.
    const JAC: Sparsity = Sparsity {
        nrow: 2,
        ncol: 2,
        colind: &[0, 1, 3],
        row: &[0, 0, 1],
    };
    // Same values, pattern missing (1, 1).
    const JAC_TOO_SPARSE: Sparsity = Sparsity {
        nrow: 2,
        ncol: 2,
        colind: &[0, 1, 2],
        row: &[0, 0],
    };

    unsafe extern "C" fn f(
        arg: *const *const f64,
        res: *const *mut f64,
        _: *mut CasadiInt,
        _: *mut f64,
        _: i32,
    ) -> i32 {
        let x = std::slice::from_raw_parts(*arg, 2);
        let y = std::slice::from_raw_parts_mut(*res, 2);
        y[0] = x[0] * x[0] * x[1];
        y[1] = x[1].sin();
        0
    }
    unsafe fn jac_with(arg: *const *const f64, res: *const *mut f64, factor: f64, n: usize) -> i32 {
        let x = std::slice::from_raw_parts(*arg, 2);
        let j = std::slice::from_raw_parts_mut(*res, n);
        j[0] = factor * 2.0 * x[0] * x[1];
        j[1] = x[0] * x[0];
        if n > 2 {
            j[2] = x[1].cos();
        }
        0
    }
    unsafe extern "C" fn jac_right(
        a: *const *const f64,
        r: *const *mut f64,
        _: *mut CasadiInt,
        _: *mut f64,
        _: i32,
    ) -> i32 {
        jac_with(a, r, 1.0, 3)
    }
    unsafe extern "C" fn jac_wrong(
        a: *const *const f64,
        r: *const *mut f64,
        _: *mut CasadiInt,
        _: *mut f64,
        _: i32,
    ) -> i32 {
        jac_with(a, r, 1.001, 3)
    }
    unsafe extern "C" fn jac_sparse(
        a: *const *const f64,
        r: *const *mut f64,
        _: *mut CasadiInt,
        _: *mut f64,
        _: i32,
    ) -> i32 {
        jac_with(a, r, 1.0, 2)
    }
    unsafe extern "C" fn work(
        a: *mut CasadiInt,
        r: *mut CasadiInt,
        iw: *mut CasadiInt,
        w: *mut CasadiInt,
    ) -> i32 {
        *a = 1;
        *r = 1;
        *iw = 0;
        *w = 0;
        0
    }
    unsafe extern "C" fn one() -> CasadiInt {
        1
    }
    unsafe extern "C" fn no_sparsity(_: CasadiInt) -> *const CasadiInt {
        std::ptr::null()
    }

    const fn entry(eval: crate::function::EvalFn) -> CEntryPoints {
        CEntryPoints {
            eval,
            work,
            n_in: one,
            n_out: one,
            sparsity_in: no_sparsity,
            sparsity_out: no_sparsity,
        }
    }
    const INPUTS: &[IoSpec] = &[IoSpec {
        name: "x",
        sparsity: DENSE2,
    }];
    const W: WorkSizes = WorkSizes {
        sz_arg: 1,
        sz_res: 1,
        sz_iw: 0,
        sz_w: 0,
    };
    const KIND: FunctionKind = FunctionKind::Jacobian {
        of: "f",
        wrt: &["x"],
    };
    const fn out(name: &'static str, sparsity: Sparsity) -> [IoSpec; 1] {
        [IoSpec { name, sparsity }]
    }
    const Y: [IoSpec; 1] = out("y", DENSE2);
    const J: [IoSpec; 1] = out("J", JAC);
    const J_SPARSE: [IoSpec; 1] = out("J", JAC_TOO_SPARSE);
    // SAFETY (all four): the test functions above fill exactly these
    // patterns and need no work space beyond `W`.
    static F: FunctionSpec = unsafe { FunctionSpec::new("f", "f", "", FunctionKind::Value, INPUTS, &Y, W, entry(f)) };
    static RIGHT: FunctionSpec = unsafe { FunctionSpec::new("f_jac", "f_jac", "", KIND, INPUTS, &J, W, entry(jac_right)) };
    static WRONG: FunctionSpec = unsafe { FunctionSpec::new("f_bad", "f_bad", "", KIND, INPUTS, &J, W, entry(jac_wrong)) };
    static SPARSE: FunctionSpec = unsafe { FunctionSpec::new("f_sparse", "f_sparse", "", KIND, INPUTS, &J_SPARSE, W, entry(jac_sparse)) };

    #[test]
    fn right_jacobian_passes_wrong_ones_fail() {
        let point = vec![vec![0.7, -1.3]];
        let s = CheckSettings::default();
        let ok = check_jacobian(&F, &RIGHT, &point, &s).unwrap();
        assert_eq!(ok.entries_checked, 4);
        assert!(ok.max_scaled_error < 1e-9);
        assert!(matches!(
            check_jacobian(&F, &WRONG, &point, &s),
            Err(CheckError::Mismatch { row: 0, col: 0, .. })
        ));
        assert!(matches!(
            check_jacobian(&F, &SPARSE, &point, &s),
            Err(CheckError::OutsidePattern { row: 1, col: 1, .. })
        ));
    }
}
