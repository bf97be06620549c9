//! Tests of the Ipopt layer against known problems (HS071 and friends).
//!
//! (Over 800 lines for a reason: 33 tests share the test problems defined
//! at the top, about 450 lines of them; one binary links Ipopt once.)

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread;
use std::time::{Duration, Instant};

use cube_runtime::ipopt::{
    forget_factorization_analyses, AlgorithmMode, ApplicationStatus, BoundKind, EvalError, IpoptError, IpoptSettings,
    IpoptSolver, MuStrategy, NlpProblem, SolveResult, WarmStart,
};

// ---------------------------------------------------------------------------
// Problems
// ---------------------------------------------------------------------------

/// HS071: min x1 x4 (x1 + x2 + x3) + x3
/// s.t. x1 x2 x3 x4 >= 25, x1² + x2² + x3² + x4² = 40, 1 <= x <= 5.
/// Fault injection counts calls so a test can break a specific one.
#[derive(Default)]
struct Hs071 {
    /// Panic in the n-th (1-based) `constraints` call.
    panic_in_constraints_call: Option<usize>,
    /// Return `Err` from every `gradient` call from the n-th (1-based) on.
    gradient_error_from_call: Option<usize>,
    /// Bounds vector of the wrong length, copied with `copy_from_slice`.
    bad_bounds_length: bool,
    /// Burn CPU in `objective`, so that a CPU-time limit is surely exceeded
    /// even where Ipopt's CPU clock ticks coarsely.
    spin_in_objective: bool,
    constraints_calls: usize,
    gradient_calls: usize,
}

const HS071_START: [f64; 4] = [1.0, 5.0, 5.0, 1.0];

fn hs071_g(x: &[f64]) -> [f64; 2] {
    [
        x[0] * x[1] * x[2] * x[3],
        x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3],
    ]
}

impl NlpProblem for Hs071 {
    fn num_variables(&self) -> usize {
        4
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        let lower: &[f64] = if self.bad_bounds_length {
            &[1.0; 3]
        } else {
            &[1.0; 4]
        };
        x_l.copy_from_slice(lower);
        x_u.fill(5.0);
        g_l.copy_from_slice(&[25.0, 40.0]);
        g_u.copy_from_slice(&[f64::INFINITY, 40.0]);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&HS071_START);
    }
    fn jacobian_nnz(&self) -> usize {
        8
    }
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        for k in 0..8 {
            rows[k] = (k / 4) as i32;
            cols[k] = (k % 4) as i32;
        }
    }
    fn hessian_nnz(&self) -> usize {
        10
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        let mut k = 0;
        for r in 0..4 {
            for c in 0..=r {
                rows[k] = r;
                cols[k] = c;
                k += 1;
            }
        }
    }
    fn objective(&mut self, x: &[f64], _new_x: bool) -> Result<f64, EvalError> {
        if self.spin_in_objective {
            let start = std::time::Instant::now();
            let mut acc = 0.0f64;
            while start.elapsed() < std::time::Duration::from_millis(50) {
                acc = std::hint::black_box(acc + 1.0);
            }
        }
        Ok(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
    }
    fn gradient(&mut self, x: &[f64], _new_x: bool, grad: &mut [f64]) -> Result<(), EvalError> {
        self.gradient_calls += 1;
        if self
            .gradient_error_from_call
            .is_some_and(|k| self.gradient_calls >= k)
        {
            return Err(EvalError::new("gradient deliberately unavailable"));
        }
        grad[0] = x[0] * x[3] + x[3] * (x[0] + x[1] + x[2]);
        grad[1] = x[0] * x[3];
        grad[2] = x[0] * x[3] + 1.0;
        grad[3] = x[0] * (x[0] + x[1] + x[2]);
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        self.constraints_calls += 1;
        if self.panic_in_constraints_call == Some(self.constraints_calls) {
            panic!("constraints exploded on call {}", self.constraints_calls);
        }
        g.copy_from_slice(&hs071_g(x));
        Ok(())
    }
    fn jacobian_values(
        &mut self,
        x: &[f64],
        _new_x: bool,
        values: &mut [f64],
    ) -> Result<(), EvalError> {
        values.copy_from_slice(&[
            x[1] * x[2] * x[3],
            x[0] * x[2] * x[3],
            x[0] * x[1] * x[3],
            x[0] * x[1] * x[2],
            2.0 * x[0],
            2.0 * x[1],
            2.0 * x[2],
            2.0 * x[3],
        ]);
        Ok(())
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        _new_x: bool,
        obj_factor: f64,
        lambda: &[f64],
        _new_lambda: bool,
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        let (s, l0, l1) = (obj_factor, lambda[0], lambda[1]);
        v[0] = s * 2.0 * x[3] + l1 * 2.0; // (0,0)
        v[1] = s * x[3] + l0 * x[2] * x[3]; // (1,0)
        v[2] = l1 * 2.0; // (1,1)
        v[3] = s * x[3] + l0 * x[1] * x[3]; // (2,0)
        v[4] = l0 * x[0] * x[3]; // (2,1)
        v[5] = l1 * 2.0; // (2,2)
        v[6] = s * (2.0 * x[0] + x[1] + x[2]) + l0 * x[1] * x[2]; // (3,0)
        v[7] = s * x[0] + l0 * x[0] * x[2]; // (3,1)
        v[8] = s * x[0] + l0 * x[0] * x[1]; // (3,2)
        v[9] = l1 * 2.0; // (3,3)
        Ok(())
    }
}

/// min f(x, y) s.t. x² + y² <= radius², from `start`: the objective with
/// its gradient and its Hessian's lower triangle (0,0), (1,0), (1,1).
#[derive(Clone, Copy)]
struct InDisk {
    radius_sq: f64,
    start: [f64; 2],
    f: fn(&[f64]) -> f64,
    gradient: fn(&[f64]) -> [f64; 2],
    hessian: fn(&[f64]) -> [f64; 3],
}

/// Rosenbrock inside a disk: min (1 - x)² + 100 (y - x²)² s.t. x² + y² <= 1.5,
/// the constraint active at the solution.
const ROSENBROCK_DISK: InDisk = InDisk {
    radius_sq: 1.5,
    start: [-1.2, 1.0],
    f: |x| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2),
    gradient: |x| {
        let r = x[1] - x[0] * x[0];
        [-2.0 * (1.0 - x[0]) - 400.0 * x[0] * r, 200.0 * r]
    },
    hessian: |x| [2.0 - 400.0 * (x[1] - 3.0 * x[0] * x[0]), -400.0 * x[0], 200.0],
};

/// max (x - 0.3)² + y² inside the unit disk, from near its centre: the
/// Lagrangian's Hessian (2 lambda - 2) I is negative definite until the
/// multiplier passes 1, so Ipopt corrects the inertia on consecutive
/// iterations. The solution is (-1, 0) with lambda = 1.3.
const CONCAVE_IN_DISK: InDisk = InDisk {
    radius_sq: 1.0,
    start: [0.2, 0.1],
    f: |x| -(x[0] - 0.3).powi(2) - x[1] * x[1],
    gradient: |x| [-2.0 * (x[0] - 0.3), -2.0 * x[1]],
    hessian: |_| [-2.0, 0.0, -2.0],
};

impl NlpProblem for InDisk {
    fn num_variables(&self) -> usize {
        2
    }
    fn num_constraints(&self) -> usize {
        1
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        x_l.fill(f64::NEG_INFINITY);
        x_u.fill(f64::INFINITY);
        g_l[0] = f64::NEG_INFINITY;
        g_u[0] = self.radius_sq;
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.start);
    }
    fn jacobian_nnz(&self) -> usize {
        2
    }
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows.copy_from_slice(&[0, 0]);
        cols.copy_from_slice(&[0, 1]);
    }
    fn hessian_nnz(&self) -> usize {
        3
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows.copy_from_slice(&[0, 1, 1]);
        cols.copy_from_slice(&[0, 0, 1]);
    }
    fn objective(&mut self, x: &[f64], _: bool) -> Result<f64, EvalError> {
        Ok((self.f)(x))
    }
    fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Result<(), EvalError> {
        g.copy_from_slice(&(self.gradient)(x));
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Result<(), EvalError> {
        g[0] = x[0] * x[0] + x[1] * x[1];
        Ok(())
    }
    fn jacobian_values(&mut self, x: &[f64], _: bool, v: &mut [f64]) -> Result<(), EvalError> {
        v[0] = 2.0 * x[0];
        v[1] = 2.0 * x[1];
        Ok(())
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        _: bool,
        s: f64,
        lambda: &[f64],
        _: bool,
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        let h = (self.hessian)(x);
        v[0] = s * h[0] + 2.0 * lambda[0];
        v[1] = s * h[1];
        v[2] = s * h[2] + 2.0 * lambda[0];
        Ok(())
    }
}

/// x in [0, 1] but the constraint wants x >= 2: infeasible.
struct Infeasible;

impl NlpProblem for Infeasible {
    fn num_variables(&self) -> usize {
        1
    }
    fn num_constraints(&self) -> usize {
        1
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        x_l[0] = 0.0;
        x_u[0] = 1.0;
        g_l[0] = 2.0;
        g_u[0] = f64::INFINITY;
    }
    fn initial_point(&self, x: &mut [f64]) {
        x[0] = 0.5;
    }
    fn jacobian_nnz(&self) -> usize {
        1
    }
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows[0] = 0;
        cols[0] = 0;
    }
    fn hessian_nnz(&self) -> usize {
        1
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows[0] = 0;
        cols[0] = 0;
    }
    fn objective(&mut self, x: &[f64], _: bool) -> Result<f64, EvalError> {
        Ok(x[0] * x[0])
    }
    fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Result<(), EvalError> {
        g[0] = 2.0 * x[0];
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Result<(), EvalError> {
        g[0] = x[0];
        Ok(())
    }
    fn jacobian_values(&mut self, _: &[f64], _: bool, v: &mut [f64]) -> Result<(), EvalError> {
        v[0] = 1.0;
        Ok(())
    }
    fn hessian_values(
        &mut self,
        _: &[f64],
        _: bool,
        s: f64,
        _: &[f64],
        _: bool,
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        v[0] = 2.0 * s;
        Ok(())
    }
}

/// Wraps HS071 but reports a broken setup, one defect at a time.
struct BrokenSetup {
    crossed_bound_at: Option<usize>,
    hessian_above_diagonal: bool,
}

impl NlpProblem for BrokenSetup {
    fn num_variables(&self) -> usize {
        4
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        Hs071::default().bounds(x_l, x_u, g_l, g_u);
        if let Some(i) = self.crossed_bound_at {
            x_l[i] = 6.0;
        }
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&HS071_START);
    }
    fn jacobian_nnz(&self) -> usize {
        8
    }
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        Hs071::default().jacobian_structure(rows, cols);
    }
    fn hessian_nnz(&self) -> usize {
        10
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        Hs071::default().hessian_structure(rows, cols);
        if self.hessian_above_diagonal {
            rows[4] = 1;
            cols[4] = 2;
        }
    }
    fn objective(&mut self, x: &[f64], new_x: bool) -> Result<f64, EvalError> {
        Hs071::default().objective(x, new_x)
    }
    fn gradient(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        Hs071::default().gradient(x, new_x, g)
    }
    fn constraints(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        Hs071::default().constraints(x, new_x, g)
    }
    fn jacobian_values(&mut self, x: &[f64], new_x: bool, v: &mut [f64]) -> Result<(), EvalError> {
        Hs071::default().jacobian_values(x, new_x, v)
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        new_x: bool,
        s: f64,
        l: &[f64],
        new_l: bool,
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        Hs071::default().hessian_values(x, new_x, s, l, new_l, v)
    }
}

/// Delegates to `inner`, remembering when the first and last evaluation of
/// the solve happened (that a solve on a thread reaches its evaluations).
struct Traced<P> {
    inner: P,
    span: Option<(Instant, Instant)>,
}

impl<P> Traced<P> {
    fn new(inner: P) -> Self {
        Self { inner, span: None }
    }
    fn stamp(&mut self) {
        let now = Instant::now();
        self.span = Some(self.span.map_or((now, now), |(first, _)| (first, now)));
    }
}

impl<P: NlpProblem> NlpProblem for Traced<P> {
    fn num_variables(&self) -> usize {
        self.inner.num_variables()
    }
    fn num_constraints(&self) -> usize {
        self.inner.num_constraints()
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        self.inner.bounds(x_l, x_u, g_l, g_u)
    }
    fn initial_point(&self, x: &mut [f64]) {
        self.inner.initial_point(x)
    }
    fn jacobian_nnz(&self) -> usize {
        self.inner.jacobian_nnz()
    }
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        self.inner.jacobian_structure(rows, cols)
    }
    fn hessian_nnz(&self) -> usize {
        self.inner.hessian_nnz()
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        self.inner.hessian_structure(rows, cols)
    }
    fn objective(&mut self, x: &[f64], new_x: bool) -> Result<f64, EvalError> {
        self.stamp();
        self.inner.objective(x, new_x)
    }
    fn gradient(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        self.stamp();
        self.inner.gradient(x, new_x, g)
    }
    fn constraints(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        self.stamp();
        self.inner.constraints(x, new_x, g)
    }
    fn jacobian_values(&mut self, x: &[f64], new_x: bool, v: &mut [f64]) -> Result<(), EvalError> {
        self.stamp();
        self.inner.jacobian_values(x, new_x, v)
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        new_x: bool,
        s: f64,
        l: &[f64],
        new_l: bool,
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        self.stamp();
        self.inner.hessian_values(x, new_x, s, l, new_l, v)
    }
}

// ---------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------

fn solve_hs071(settings: IpoptSettings) -> SolveResult {
    IpoptSolver::new(settings)
        .solve(&mut Hs071::default(), None)
        .expect("HS071 is a valid problem")
}

fn assert_close(actual: f64, expected: f64, tol: f64, what: &str) {
    assert!(
        (actual - expected).abs() <= tol,
        "{what}: {actual} differs from {expected} by more than {tol}"
    );
}

/// Every number of a result that must be reproducible, as bits.
fn fingerprint(r: &SolveResult) -> (ApplicationStatus, usize, Vec<u64>) {
    let bits = std::iter::once(r.objective)
        .chain(r.x.iter().copied())
        .chain(r.g.iter().copied())
        .chain(r.mult_g.iter().copied())
        .chain(r.mult_x_l.iter().copied())
        .chain(r.mult_x_u.iter().copied())
        .chain([r.inf_pr, r.inf_du])
        .map(f64::to_bits)
        .collect();
    (r.status, r.iterations, bits)
}

// ---------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------

#[test]
fn hs071_converges_to_the_known_solution() {
    let r = solve_hs071(IpoptSettings::default().tol(1e-8));

    assert_eq!(r.status, ApplicationStatus::SolveSucceeded, "{r:?}");
    assert!(r.is_success());
    assert!(r.point_reported);
    assert_close(r.objective, 17.014_017_3, 1e-6, "objective");
    for (i, expected) in [1.0, 4.743, 3.821_15, 1.379_41].into_iter().enumerate() {
        assert_close(r.x[i], expected, 1e-5, &format!("x[{i}]"));
    }

    // Constraints recomputed from x, not just Ipopt's word for it.
    let g = hs071_g(&r.x);
    assert!(g[0] >= 25.0 - 1e-7, "product constraint violated: {}", g[0]);
    assert_close(g[1], 40.0, 1e-7, "sum of squares");
    for (i, &xi) in r.x.iter().enumerate() {
        assert!(
            (1.0 - 1e-7..=5.0 + 1e-7).contains(&xi),
            "x[{i}] = {xi} outside [1, 5]"
        );
    }
    // Ipopt's g belongs to its own point, before the projection into the
    // original bounds (bound_relax_factor = 1e-8): exactly there, and near x.
    assert!(r.values_reported);
    let g_own = hs071_g(&r.x_unprojected);
    for (i, (&reported, &recomputed)) in r.g.iter().zip(&g).enumerate() {
        assert_close(reported, recomputed, 1e-6, &format!("g[{i}]"));
        assert_close(reported, g_own[i], 1e-12, &format!("g[{i}] at Ipopt's point"));
    }
    assert!(r.x.iter().all(|&xi| (1.0..=5.0).contains(&xi)), "x is inside the original bounds");
    assert!(r.x.iter().zip(&r.x_unprojected).all(|(a, b)| (a - b).abs() <= 1e-7));

    // Multipliers (values from Ipopt's own HS071 example).
    assert_eq!(
        (r.mult_g.len(), r.mult_x_l.len(), r.mult_x_u.len()),
        (2, 4, 4)
    );
    assert_close(r.mult_g[0], -0.552_293_6, 1e-5, "mult_g[0]");
    assert_close(r.mult_g[1], 0.161_468_5, 1e-5, "mult_g[1]");
    assert_close(r.mult_x_l[0], 1.087_872, 1e-5, "mult_x_l[0]");
    for i in 1..4 {
        assert!(r.mult_x_l[i].abs() < 1e-6, "inactive bound multiplier {i}");
    }
    assert!(r.mult_x_u.iter().all(|z| z.abs() < 1e-6));

    // Iteration report and bookkeeping.
    assert!(r.iterations > 0);
    assert!(
        r.inf_pr <= 1e-8 && r.inf_du <= 1e-8,
        "{} {}",
        r.inf_pr,
        r.inf_du
    );
    let last = r.last_iteration.expect("iterations were reported");
    assert_eq!(last.iter, r.iterations);
    assert_eq!(last.mode, AlgorithmMode::Regular);
    assert_eq!(r.counts.intermediate, r.iterations + 1);
    assert!(r.counts.objective > 0 && r.counts.gradient > 0 && r.counts.constraints > 0);
    assert!(r.counts.jacobian > 0 && r.counts.hessian > 0);
    assert_eq!(r.eval_error, None);
    assert_eq!(r.eval_error_count, 0);
    assert!(!r.cancelled);

    assert!(r.solve_seconds > 0.0);
    assert!(r.eval_seconds >= 0.0 && r.ipopt_seconds >= 0.0 && r.lock_wait_seconds >= 0.0);
    assert!(r.eval_seconds <= r.solve_seconds);
    assert_close(
        r.ipopt_seconds + r.eval_seconds,
        r.solve_seconds,
        1e-9,
        "time split",
    );
}

#[test]
fn adaptive_mu_and_pass_through_options_work() {
    // Limited-memory Hessian through the pass-through: no Hessian evaluations.
    let r = solve_hs071(
        IpoptSettings::default()
            .mu_strategy(MuStrategy::Adaptive)
            .linear_solver("mumps")
            .option("hessian_approximation", "limited-memory")
            .option("limited_memory_max_history", 6),
    );
    assert!(r.is_success(), "{r:?}");
    assert_close(r.objective, 17.014_017_3, 1e-6, "objective");
    assert_eq!(r.counts.hessian, 0);
}

#[test]
fn panic_in_a_callback_is_contained() {
    let mut problem = Hs071 {
        panic_in_constraints_call: Some(3),
        ..Hs071::default()
    };
    let r = IpoptSolver::default()
        .solve(&mut problem, None)
        .expect("the solve itself starts fine");

    assert!(!r.is_success(), "status {}", r.status);
    // What Ipopt makes of evaluations failing for good.
    assert_eq!(r.status, ApplicationStatus::InvalidNumberDetected);
    let message = r.eval_error.as_deref().expect("the panic is reported");
    assert!(message.contains("constraints"), "{message}");
    assert!(message.contains("panicked"), "{message}");
    assert!(
        message.contains("constraints exploded on call 3"),
        "{message}"
    );
    // Once it panicked the problem is never called again.
    assert_eq!(problem.constraints_calls, 3);
    // Ipopt hands back x but only placeholders for the rest.
    assert!(r.point_reported && !r.values_reported);
    assert_eq!(r.x.len(), 4);
    assert!(r.x.iter().all(|v| v.is_finite()));
    assert!(r.objective.is_nan() && r.g.iter().all(|v| v.is_nan()));

    // The process (and Ipopt) are still usable.
    let again = solve_hs071(IpoptSettings::default());
    assert_eq!(again.status, ApplicationStatus::SolveSucceeded);
}

#[test]
fn panic_in_the_intermediate_callback_is_contained() {
    let mut solver = IpoptSolver::default().with_intermediate_callback(|info| {
        if info.iter == 2 {
            panic!("observer broke");
        }
        true
    });
    let r = solver.solve(&mut Hs071::default(), None).unwrap();
    assert_eq!(r.status, ApplicationStatus::UserRequestedStop);
    assert_eq!(r.iterations, 2);
    let message = r.eval_error.unwrap();
    assert!(message.contains("observer broke"), "{message}");
}

#[test]
fn gradient_error_becomes_a_failure_status_with_message() {
    let mut problem = Hs071 {
        gradient_error_from_call: Some(2),
        ..Hs071::default()
    };
    let r = IpoptSolver::default().solve(&mut problem, None).unwrap();

    assert!(!r.is_success(), "status {}", r.status);
    assert_eq!(r.status, ApplicationStatus::InvalidNumberDetected);
    assert_eq!(
        r.eval_error.as_deref(),
        Some("gradient: gradient deliberately unavailable")
    );
    assert!(r.eval_error_count >= 1);
}

#[test]
fn max_iter_returns_the_last_iterate() {
    let r = solve_hs071(IpoptSettings::default().max_iter(3));

    assert_eq!(r.status, ApplicationStatus::MaximumIterationsExceeded);
    assert!(!r.is_success());
    assert_eq!(r.iterations, 3);
    assert!(r.point_reported);
    assert_eq!(r.x.len(), 4);
    assert_ne!(r.x, HS071_START.to_vec());
    assert!(r.x.iter().all(|v| v.is_finite()));
    // The reported g belongs to the reported x.
    let g = hs071_g(&r.x);
    assert_close(r.g[0], g[0], 1e-9, "g[0]");
    assert_close(r.g[1], g[1], 1e-9, "g[1]");
    // Not converged yet.
    assert!((r.objective - 17.014_017_3).abs() > 1e-6 || r.inf_pr > 1e-8);
}

#[test]
fn intermediate_callback_can_stop_the_solve() {
    let mut seen = Vec::new();
    let (tx, rx) = mpsc::channel();
    let mut solver = IpoptSolver::default().with_intermediate_callback(move |info| {
        tx.send(info.iter).unwrap();
        info.iter < 2
    });
    let r = solver.solve(&mut Hs071::default(), None).unwrap();
    seen.extend(rx.try_iter());

    assert_eq!(r.status, ApplicationStatus::UserRequestedStop);
    assert_eq!(seen, vec![0, 1, 2]);
    assert_eq!(r.iterations, 2);
    assert!(!r.cancelled);
    assert!(r.point_reported && r.values_reported);
    assert_ne!(r.x, HS071_START.to_vec());
    assert!(r.inf_pr.is_finite() && r.inf_du.is_finite());
    let g = hs071_g(&r.x);
    assert_close(r.g[0], g[0], 1e-6, "g[0]");
    assert_close(r.g[1], g[1], 1e-6, "g[1]");
    assert!(r.mult_g.iter().all(|v| v.is_finite() && *v != 0.0));
}

/// The callback's `constr_viol` is Ipopt's `constr_viol_tol` measure, the
/// unscaled violation of the original constraints; `inf_pr` is of the scaled
/// internal formulation. With every gradient scaled to at most 1, HS071's
/// equality row (gradient 10 at the start) is scaled by 1/10.
#[test]
fn the_callback_reports_the_unscaled_violation_of_the_original_constraints() {
    let (tx, rx) = mpsc::channel();
    let settings = IpoptSettings::default().option("nlp_scaling_max_gradient", 1.0);
    let mut solver = IpoptSolver::new(settings).with_intermediate_callback(move |info| {
        tx.send((info.iter, info.inf_pr, info.constr_viol)).unwrap();
        true
    });
    let r = solver.solve(&mut Hs071::default(), None).unwrap();
    assert!(r.is_success(), "{}", r.status);
    let seen: Vec<_> = rx.try_iter().collect();
    let (iter, inf_pr, constr_viol) = seen[0];
    assert_eq!(iter, 0);
    // Ipopt starts from (1, 5, 5, 1) pushed into the bounds [1, 5] by 0.01
    // of the bound or of the range, (1.01, 4.96, 4.96, 1.01): x.x is 51.2434
    // against 40, the product row is met.
    let x_x = 2.0 * 1.01f64.powi(2) + 2.0 * 4.96f64.powi(2);
    assert_close(constr_viol, x_x - 40.0, 1e-6, "constr_viol at the start");
    assert_close(inf_pr / constr_viol, 0.1, 1e-3, "inf_pr / constr_viol at the start");
    // Converged: within Ipopt's default constr_viol_tol.
    let (_, _, last) = *seen.last().unwrap();
    assert!(last <= 1e-4, "constr_viol {last} at the end");
}

#[test]
fn cancellation_token_set_before_the_solve_stops_it_at_once() {
    let token = Arc::new(AtomicBool::new(true));
    let mut solver = IpoptSolver::default().with_cancel_token(Arc::clone(&token));
    let r = solver.solve(&mut Hs071::default(), None).unwrap();
    assert_eq!(r.status, ApplicationStatus::UserRequestedStop);
    assert!(r.cancelled);
    assert_eq!(r.iterations, 0);

    // Clearing the token re-arms the solver.
    token.store(false, Ordering::SeqCst);
    let r = solver.solve(&mut Hs071::default(), None).unwrap();
    assert_eq!(r.status, ApplicationStatus::SolveSucceeded);
    assert!(!r.cancelled);
}

#[test]
fn cancellation_token_set_from_another_thread_stops_the_solve() {
    let mut solver = IpoptSolver::default();
    let token = solver.cancel_token();
    let observed = solver.cancel_token();
    let (reached_iteration_1, wait) = mpsc::channel();
    solver.set_intermediate_callback(move |info| {
        if info.iter == 1 {
            reached_iteration_1.send(()).unwrap();
            // Hold the iteration until the other thread has acted, so the
            // test does not depend on scheduling.
            let start = Instant::now();
            while !observed.load(Ordering::SeqCst) && start.elapsed() < Duration::from_secs(10) {
                thread::sleep(Duration::from_millis(1));
            }
        }
        true
    });
    let canceller = thread::spawn(move || {
        wait.recv().unwrap();
        token.store(true, Ordering::SeqCst);
    });

    let r = solver.solve(&mut Hs071::default(), None).unwrap();
    canceller.join().unwrap();

    assert_eq!(r.status, ApplicationStatus::UserRequestedStop);
    assert!(r.cancelled);
    assert_eq!(r.iterations, 1);
}

#[test]
fn unavailable_linear_solver_returns_the_starting_point() {
    // Accepted as an option value, but there is no custom solver to load, so
    // Ipopt stops before its first iterate.
    let r = solve_hs071(IpoptSettings::default().linear_solver("custom"));
    assert_eq!(r.status, ApplicationStatus::InvalidOption);
    assert!(!r.point_reported && !r.values_reported);
    assert_eq!(r.x, HS071_START.to_vec());
    assert!(r.objective.is_nan() && r.g.iter().all(|v| v.is_nan()));
    assert_eq!(r.mult_g, vec![0.0; 2]);
    assert_eq!(r.iterations, 0);
    assert_eq!(r.last_iteration, None);
    assert!(r.inf_pr.is_nan());
    // A warm start from it carries no multipliers.
    assert!(!r.warm_start().has_duals());
}

#[test]
fn cpu_time_limit_reports_the_point_without_values() {
    let mut problem = Hs071 {
        spin_in_objective: true,
        ..Hs071::default()
    };
    let r = IpoptSolver::new(IpoptSettings::default().max_cpu_time(1e-9))
        .solve(&mut problem, None)
        .expect("valid problem");
    assert_eq!(r.status, ApplicationStatus::MaximumCpuTimeExceeded);
    assert!(r.point_reported && !r.values_reported);
    assert_eq!(r.x.len(), 4);
    assert!(r.objective.is_nan());
}

#[test]
fn infeasible_problem_is_detected() {
    let r = IpoptSolver::default().solve(&mut Infeasible, None).unwrap();
    assert!(!r.is_success(), "status {}", r.status);
    assert_eq!(r.status, ApplicationStatus::InfeasibleProblemDetected);
    // The returned point is as close to feasible as the bounds allow.
    assert_close(r.x[0], 1.0, 1e-6, "x");
    assert_close(r.g[0], 1.0, 1e-6, "g");
    assert!(r.inf_pr > 0.5);
}

#[test]
fn unknown_option_is_an_error_naming_it() {
    let err = IpoptSolver::new(IpoptSettings::default().option("no_such_option", 1.0))
        .solve(&mut Hs071::default(), None)
        .unwrap_err();
    match &err {
        IpoptError::InvalidOption { name, .. } => assert_eq!(name, "no_such_option"),
        other => panic!("unexpected error {other:?}"),
    }
    assert!(err.to_string().contains("no_such_option"));
}

#[test]
fn missing_hsl_solvers_fail_as_options_and_keep_the_process_alive() {
    // This Ipopt has MUMPS only: an HSL solver is an option error (Ipopt
    // 3.11 used to exit the process when MA97's library could not be
    // loaded). If this test binary dies, it failed.
    for solver in ["ma27", "ma57", "ma77", "ma86", "ma97"] {
        match IpoptSolver::new(IpoptSettings::default().linear_solver(solver))
            .solve(&mut Hs071::default(), None)
        {
            Err(IpoptError::InvalidOption { name, value, .. }) => {
                assert_eq!((name.as_str(), value.as_str()), ("linear_solver", solver));
            }
            Ok(r) if r.status == ApplicationStatus::InvalidOption => {}
            // A machine with HSL installed solves HS071.
            Ok(r) => assert!(r.status.is_success(), "{solver}: {:?}", r.status),
            Err(other) => panic!("{solver}: unexpected error {other:?}"),
        }
    }
}

#[test]
fn mistyped_or_out_of_range_options_are_errors() {
    // `tol` is numeric: an integer is taken as that number (Ipopt's int
    // setter alone would refuse it), a string is refused.
    let r = IpoptSolver::new(IpoptSettings::default().option("bound_relax_factor", 0))
        .solve(&mut Hs071::default(), None)
        .unwrap();
    assert!(r.is_success(), "{r:?}");
    assert_eq!(r.x, r.x_unprojected, "no relaxation, nothing to project");
    let err = IpoptSolver::new(IpoptSettings::default().option("tol", "small"))
        .solve(&mut Hs071::default(), None)
        .unwrap_err();
    assert!(
        matches!(&err, IpoptError::InvalidOption { name, .. } if name == "tol"),
        "{err:?}"
    );

    // A negative tolerance is out of range.
    let err = IpoptSolver::new(IpoptSettings::default().tol(-1.0))
        .solve(&mut Hs071::default(), None)
        .unwrap_err();
    assert!(
        matches!(&err, IpoptError::InvalidOption { name, .. } if name == "tol"),
        "{err:?}"
    );

    // An invalid string setting.
    let err = IpoptSolver::new(IpoptSettings::default().linear_solver("no-such-solver"))
        .solve(&mut Hs071::default(), None)
        .unwrap_err();
    assert!(
        matches!(&err, IpoptError::InvalidOption { name, value, .. }
            if name == "linear_solver" && value == "no-such-solver"),
        "{err:?}"
    );

    // An option Ipopt does not know.
    let err = IpoptSolver::new(IpoptSettings::default().option("max_wal_time", 1.0))
        .solve(&mut Hs071::default(), None)
        .unwrap_err();
    assert!(matches!(&err, IpoptError::InvalidOption { name, .. } if name == "max_wal_time"));

    // Too large for Ipopt's int, caught before Ipopt sees it.
    let err = IpoptSolver::new(IpoptSettings::default().max_iter(usize::MAX))
        .solve(&mut Hs071::default(), None)
        .unwrap_err();
    assert!(matches!(&err, IpoptError::InvalidOption { name, .. } if name == "max_iter"));
}

#[test]
fn bad_bounds_length_is_an_error() {
    let mut problem = Hs071 {
        bad_bounds_length: true,
        ..Hs071::default()
    };
    let err = IpoptSolver::default()
        .solve(&mut problem, None)
        .unwrap_err();
    match &err {
        IpoptError::ProblemPanicked { method, message } => {
            assert_eq!(*method, "bounds");
            assert!(message.contains("length"), "{message}");
        }
        other => panic!("unexpected error {other:?}"),
    }
}

#[test]
fn crossed_bounds_are_an_error_naming_the_index() {
    let mut problem = BrokenSetup {
        crossed_bound_at: Some(2),
        hessian_above_diagonal: false,
    };
    let err = IpoptSolver::default()
        .solve(&mut problem, None)
        .unwrap_err();
    assert_eq!(
        err,
        IpoptError::InvalidBounds {
            kind: BoundKind::Variable,
            index: 2,
            lower: 6.0,
            upper: 5.0
        }
    );
    assert!(err.to_string().contains("index 2"), "{err}");
}

#[test]
fn hessian_entry_above_the_diagonal_is_an_error() {
    let mut problem = BrokenSetup {
        crossed_bound_at: None,
        hessian_above_diagonal: true,
    };
    let err = IpoptSolver::default()
        .solve(&mut problem, None)
        .unwrap_err();
    assert_eq!(
        err,
        IpoptError::InvalidStructure {
            matrix: "hessian",
            entry: 4,
            row: 1,
            col: 2
        }
    );
}

#[test]
fn warm_start_of_the_wrong_length_is_an_error() {
    let warm = WarmStart {
        x: HS071_START.to_vec(),
        mult_g: Some(vec![0.0; 3]),
        ..WarmStart::default()
    };
    let err = IpoptSolver::default()
        .solve(&mut Hs071::default(), Some(&warm))
        .unwrap_err();
    assert_eq!(
        err,
        IpoptError::DimensionMismatch {
            what: "warm_start.mult_g",
            expected: 2,
            actual: 3
        }
    );
}

#[test]
fn concurrent_solves_are_reproducible() {
    let solo_hs071 = fingerprint(&solve_hs071(IpoptSettings::default()));
    let solo_rosenbrock = fingerprint(
        &IpoptSolver::default()
            .solve(&mut { ROSENBROCK_DISK }, None)
            .unwrap(),
    );
    assert_eq!(solo_hs071.0, ApplicationStatus::SolveSucceeded);
    assert_eq!(solo_rosenbrock.0, ApplicationStatus::SolveSucceeded);

    let start = Arc::new(std::sync::Barrier::new(4));
    let workers: Vec<_> = (0..4)
        .map(|_| {
            let start = Arc::clone(&start);
            thread::spawn(move || {
                let mut solver = IpoptSolver::default();
                let mut out = Vec::new();
                let mut spans = Vec::new();
                start.wait();
                for _ in 0..5 {
                    let mut hs071 = Traced::new(Hs071::default());
                    let a = solver.solve(&mut hs071, None).unwrap();
                    let mut rosenbrock = Traced::new(ROSENBROCK_DISK);
                    let b = solver.solve(&mut rosenbrock, None).unwrap();
                    out.push((fingerprint(&a), fingerprint(&b)));
                    spans.extend([hs071.span.unwrap(), rosenbrock.span.unwrap()]);
                }
                (out, spans)
            })
        })
        .collect();
    let mut spans = Vec::new();
    for worker in workers {
        let (results, worker_spans) = worker.join().expect("worker thread survived");
        assert_eq!(results.len(), 5);
        for (a, b) in results {
            assert_eq!(a, solo_hs071);
            assert_eq!(b, solo_rosenbrock);
        }
        spans.extend(worker_spans);
    }
    assert_eq!(spans.len(), 40);
}

/// Nothing serializes whole solves: two solves on two threads are inside
/// Ipopt at once. Each waits in its first iteration's callback until the
/// other has entered its own; with a lock around solves the second could
/// never enter, and the wait would time out. (Whether short solves overlap
/// by chance depends on the scheduler of a loaded machine; this does not.)
#[test]
fn two_solves_are_inside_ipopt_at_the_same_time() {
    let inside = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let workers: Vec<_> = (0..2)
        .map(|_| {
            let inside = Arc::clone(&inside);
            thread::spawn(move || {
                let mut entered = false;
                let mut met = false;
                let mut solver = IpoptSolver::default().with_intermediate_callback(move |_: &cube_runtime::ipopt::IterationInfo| {
                    if !entered {
                        entered = true;
                        inside.fetch_add(1, Ordering::SeqCst);
                        let start = Instant::now();
                        while inside.load(Ordering::SeqCst) < 2 && start.elapsed() < Duration::from_secs(20) {
                            thread::sleep(Duration::from_millis(1));
                        }
                        met = inside.load(Ordering::SeqCst) >= 2;
                        return met;
                    }
                    met
                });
                let r = solver.solve(&mut Hs071::default(), None).unwrap();
                r.status
            })
        })
        .collect();
    for worker in workers {
        let status = worker.join().expect("worker thread survived");
        assert_eq!(status, ApplicationStatus::SolveSucceeded, "a solve waited in vain for the other: solves are serialized");
    }
}

#[test]
fn warm_start_from_the_solution_needs_fewer_iterations() {
    let settings = IpoptSettings::default().tol(1e-8);
    let cold = solve_hs071(settings.clone());
    assert_eq!(cold.status, ApplicationStatus::SolveSucceeded);

    let warm_settings = settings.tight_warm_start(1e-9).mu_init(1e-9);
    let warm = IpoptSolver::new(warm_settings)
        .solve(&mut Hs071::default(), Some(&cold.warm_start()))
        .unwrap();

    assert_eq!(warm.status, ApplicationStatus::SolveSucceeded);
    assert!(
        warm.iterations < cold.iterations,
        "warm {} vs cold {} iterations",
        warm.iterations,
        cold.iterations
    );
    assert_close(warm.objective, 17.014_017_3, 1e-6, "objective");
    for i in 0..4 {
        assert_close(warm.x[i], cold.x[i], 1e-6, &format!("x[{i}]"));
    }
}

#[test]
fn primal_only_warm_start_replaces_the_initial_point() {
    let start = vec![1.0, 4.7, 3.8, 1.4];
    let mut solver = IpoptSolver::new(IpoptSettings::default().max_iter(0));
    let r = solver
        .solve(
            &mut Hs071::default(),
            Some(&WarmStart::primal(start.clone())),
        )
        .unwrap();
    assert_eq!(r.status, ApplicationStatus::MaximumIterationsExceeded);
    assert_eq!(r.iterations, 0);
    // Ipopt only pushes the point off its bounds slightly (bound_push 1e-2).
    for (i, (&xi, &si)) in r.x.iter().zip(&start).enumerate() {
        assert_close(xi, si, 2e-2, &format!("x[{i}]"));
    }
}

#[test]
fn solver_and_results_can_move_between_threads() {
    fn assert_send<T: Send>() {}
    assert_send::<IpoptSolver>();
    assert_send::<SolveResult>();
    assert_send::<IpoptError>();
}

#[test]
fn status_codes_round_trip_and_classify() {
    for status in ApplicationStatus::ALL {
        assert_eq!(ApplicationStatus::from_code(status.code()), status);
    }
    let successes: Vec<_> = ApplicationStatus::ALL
        .into_iter()
        .filter(|s| s.is_success())
        .collect();
    assert_eq!(
        successes,
        vec![
            ApplicationStatus::SolveSucceeded,
            ApplicationStatus::SolvedToAcceptableLevel,
            ApplicationStatus::FeasiblePointFound
        ]
    );
    assert_eq!(ApplicationStatus::SolveSucceeded.code(), 0);
    assert_eq!(ApplicationStatus::MaximumIterationsExceeded.code(), -1);
    assert_eq!(ApplicationStatus::InternalError.code(), -199);
    assert_eq!(
        ApplicationStatus::from_code(12345),
        ApplicationStatus::InternalError
    );
    assert_eq!(
        ApplicationStatus::MaximumCpuTimeExceeded.to_string(),
        "Maximum_CpuTime_Exceeded"
    );
}

#[test]
fn the_linear_solver_profile_counts_every_factorization() {
    // HS071 with Ipopt 3.14 + MUMPS: one factorization per iteration at
    // least (the first at the starting point), inside the solve's time.
    let r = solve_hs071(IpoptSettings::default());
    assert!(r.is_success());
    let p = r.linear_solver;
    assert!(p.factorizations > r.iterations, "{p:?} for {} iterations", r.iterations);
    assert!(p.backsolves > 0, "{p:?}");
    assert!(p.seconds() > 0.0 && p.seconds() <= r.solve_seconds, "{p:?} in {} s", r.solve_seconds);
    // A solve that never starts counts nothing.
    let refused = solve_hs071(IpoptSettings::default().linear_solver("custom"));
    assert_eq!(refused.linear_solver.factorizations, 0);
}

/// Condensing the inequalities out of the KKT system before it is
/// factorized (the default) is exact algebra, so a solve ends where it ends
/// with the whole system given to MUMPS, to round-off: the same status and
/// solution (not asserted: the same iterations, which round-off in the
/// last bits may move by one), through inertia corrections (the nonconvex Rosenbrock)
/// and the restoration phase (the infeasible problem), and fewer rows are
/// factorized.
#[test]
fn condensed_kkt_solves_follow_the_full_system() {
    fn both<P: NlpProblem>(mut make: impl FnMut() -> P) -> [SolveResult; 2] {
        ["yes", "no"].map(|condense| {
            IpoptSolver::new(IpoptSettings::default().tol(1e-10).option("inequality_condensing", condense))
                .solve(&mut make(), None)
                .expect("a valid problem")
        })
    }
    let cases: [(&str, [SolveResult; 2], usize); 3] = [
        ("HS071", both(Hs071::default), 1),
        ("Rosenbrock in a disk", both(|| ROSENBROCK_DISK), 1),
        ("infeasible", both(|| Infeasible), 1),
    ];
    for (name, [condensed, full], inequalities) in &cases {
        assert_eq!(condensed.status, full.status, "{name}");
        for (a, b) in condensed.x.iter().zip(&full.x) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{name}: x {a} against {b}");
        }
        let (c, f) = (&condensed.linear_solver, &full.linear_solver);
        assert!(c.factorizations > 0 && f.factorizations > 0, "{name}");
        assert_eq!(f.factored_rows, f.kkt_rows, "{name}: the full system");
        assert_eq!(c.kkt_rows, f.kkt_rows, "{name}");
        assert_eq!(c.factored_rows, c.kkt_rows - 2 * inequalities, "{name}: slack and multiplier eliminated");
    }
    assert!(cases[1].1[0].is_success() && cases[0].1[0].is_success());
    assert_eq!(cases[2].1[0].status, ApplicationStatus::InfeasibleProblemDetected);
}

#[test]
fn the_linear_solver_layers_options_take_yes_or_no() {
    for name in ["inequality_condensing", "perturbation_memory"] {
        let err = IpoptSolver::new(IpoptSettings::default().option(name, "maybe"))
            .solve(&mut Hs071::default(), None)
            .unwrap_err();
        assert!(err.to_string().contains(name), "{err}");
    }
}

/// `perturbation_memory` (the default) only skips factorizations whose
/// inertia Ipopt would have had to correct: a concave objective in a disk
/// and the nonconvex Rosenbrock still reach their solutions, with fewer
/// factorizations on the first, and HS071 its known one.
#[test]
fn perturbation_memory_saves_factorizations_and_keeps_the_solution() {
    fn solve<P: NlpProblem>(mut problem: P, memory: &str) -> SolveResult {
        IpoptSolver::new(IpoptSettings::default().tol(1e-10).option("perturbation_memory", memory))
            .solve(&mut problem, None)
            .expect("a valid problem")
    }
    let with = solve(CONCAVE_IN_DISK, "yes");
    let without = solve(CONCAVE_IN_DISK, "no");
    assert!(with.is_success() && without.is_success(), "{} / {}", with.status, without.status);
    for (r, what) in [(&with, "with"), (&without, "without")] {
        assert_close(r.x[0], -1.0, 1e-7, what);
        assert_close(r.x[1], 0.0, 1e-7, what);
        assert_close(r.mult_g[0], 1.3, 1e-6, what);
    }
    let rosenbrock = solve(ROSENBROCK_DISK, "yes");
    let reference = solve(ROSENBROCK_DISK, "no");
    assert!(rosenbrock.is_success());
    for (a, b) in rosenbrock.x.iter().zip(&reference.x) {
        assert!((a - b).abs() <= 1e-7, "Rosenbrock: x {a} against {b}");
    }
    assert_eq!(without.linear_solver.skipped_attempts, 0);
    assert!(with.linear_solver.skipped_attempts > 0, "{:?}", with.linear_solver);
    assert!(
        with.linear_solver.factorizations < without.linear_solver.factorizations,
        "{:?} / {:?}",
        with.linear_solver,
        without.linear_solver
    );

    let hs071 = solve_hs071(IpoptSettings::default().tol(1e-8).option("perturbation_memory", "yes"));
    assert!(hs071.is_success());
    assert_close(hs071.objective, 17.014_017_3, 1e-6, "objective");
}

/// `condensed_factorization multifrontal` factorizes the condensed system
/// with this library's own LDL^T instead of MUMPS: another pivot order and
/// other round-off, but the same systems, so the small problems take MUMPS's
/// path: the same status and solution, through inertia corrections, the
/// restoration phase and a concave objective.
#[test]
fn the_multifrontal_factorization_follows_mumps() {
    fn with<P: NlpProblem>(make: &mut impl FnMut() -> P, factorization: &str) -> SolveResult {
        IpoptSolver::new(IpoptSettings::default().tol(1e-10).option("condensed_factorization", factorization))
            .solve(&mut make(), None)
            .expect("a valid problem")
    }
    fn compare<P: NlpProblem>(name: &str, mut make: impl FnMut() -> P) {
        let ours = with(&mut make, "multifrontal");
        let mumps = with(&mut make, "mumps");
        assert_eq!(ours.status, mumps.status, "{name}");
        for (a, b) in ours.x.iter().zip(&mumps.x) {
            assert!((a - b).abs() <= 1e-7 * (1.0 + b.abs()), "{name}: x {a} against {b}");
        }
        assert!(ours.linear_solver.factorizations > 0, "{name}");
        assert_eq!(ours.linear_solver.factored_rows, mumps.linear_solver.factored_rows, "{name}");
    }
    compare("HS071", Hs071::default);
    compare("Rosenbrock in a disk", || ROSENBROCK_DISK);
    compare("concave in a disk", || CONCAVE_IN_DISK);
    compare("infeasible", || Infeasible);
}

#[test]
fn the_multifrontal_options_are_checked() {
    let err = IpoptSolver::new(IpoptSettings::default().option("condensed_factorization", "ma57"))
        .solve(&mut Hs071::default(), None)
        .unwrap_err();
    assert!(err.to_string().contains("condensed_factorization"), "{err}");
    for bad in [0.0, 1.0, -1e-8] {
        let err = IpoptSolver::new(IpoptSettings::default().option("multifrontal_pivtol", bad))
            .solve(&mut Hs071::default(), None)
            .unwrap_err();
        assert!(err.to_string().contains("multifrontal_pivtol"), "{err}");
    }
}

/// The factorization on its own, on random sparse KKT matrices of the kind
/// Ipopt hands it: a primal block with entries of very different sizes (the
/// barrier terms), constraint rows with no diagonal, which need 2x2 pivots
/// or a delay, and a dense row (a shared time step). Each solve's residual
/// and its inertia are checked against a dense eigen-decomposition.
#[test]
fn the_multifrontal_ldl_solves_kkt_systems_with_their_inertia() {
    use inertia_ipopt_sys as ffi;
    /// A symmetric matrix as the triplets the factorization takes, and dense.
    struct Kkt {
        rows: Vec<i32>,
        cols: Vec<i32>,
        values: Vec<f64>,
        dense: nalgebra::DMatrix<f64>,
    }
    impl Kkt {
        fn add(&mut self, i: usize, j: usize, v: f64) {
            self.rows.push(i as i32 + 1);
            self.cols.push(j as i32 + 1);
            self.values.push(v);
            self.dense[(i, j)] += v;
            if i != j {
                self.dense[(j, i)] += v;
            }
        }
    }
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let unit = |bits: u64| (bits % 2_000_001) as f64 / 1e6 - 1.0;
    let mut with_constraint_rows = false;
    for trial in 0..300 {
        let n_primal = 4 + (next() % 50) as usize;
        let m = (next() % (n_primal as u64 / 2 + 1)) as usize;
        let n = n_primal + m;
        let mut kkt = Kkt { rows: vec![], cols: vec![], values: vec![], dense: nalgebra::DMatrix::zeros(n, n) };
        for i in 0..n_primal {
            let big = if next() % 4 == 0 { 1e6 } else { 1.0 };
            kkt.add(i, i, big * unit(next()));
            for _ in 0..2 {
                let j = (next() % n_primal as u64) as usize;
                if j != i {
                    kkt.add(i.max(j), i.min(j), unit(next()));
                }
            }
        }
        if n_primal > 20 {
            for i in 0..n_primal {
                if i != 3 && next() % 2 == 0 {
                    kkt.add(i.max(3), i.min(3), unit(next()));
                }
            }
        }
        for c in 0..m {
            let row = n_primal + c;
            kkt.add(row, row, if next() % 2 == 0 { 0.0 } else { -1e-8 });
            for _ in 0..3 {
                let j = (next() % n_primal as u64) as usize;
                kkt.add(row, j, unit(next()));
            }
        }
        let Kkt { rows, cols, values, dense } = kkt;
        let eigen = dense.clone().symmetric_eigen();
        let largest = eigen.eigenvalues.amax();
        if eigen.eigenvalues.iter().any(|e| e.abs() < 1e-9 * largest) {
            continue; // (nearly) singular: the inertia is not well defined
        }
        let negatives = eigen.eigenvalues.iter().filter(|e| **e < 0.0).count();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 + 1.0).sin()).collect();
        let mut x = b.clone();
        let mut found = -1;
        // SAFETY: the arrays have the lengths passed.
        let status = unsafe {
            ffi::ic_ldl_solve(
                n as i32,
                n_primal as i32,
                values.len() as i32,
                rows.as_ptr(),
                cols.as_ptr(),
                values.as_ptr(),
                1e-6,
                1,
                x.as_mut_ptr(),
                &mut found,
            )
        };
        assert_eq!(status, 0, "trial {trial}");
        assert_eq!(found as usize, negatives, "trial {trial}: negative eigenvalues");
        let residual = &dense * nalgebra::DVector::from_column_slice(&x) - nalgebra::DVector::from_column_slice(&b);
        let scale = dense.amax() * x.iter().fold(0.0f64, |a, v| a.max(v.abs())) + 1.0;
        assert!(residual.amax() <= 1e-8 * scale, "trial {trial}: residual {}", residual.amax());
        with_constraint_rows |= m > 0;
    }
    assert!(with_constraint_rows);

    // A constraint row with no entries at all: singular, and said so.
    let (rows, cols, values) = ([1, 2, 2], [1, 1, 2], [2.0, 1.0, 0.0]);
    let mut x = [1.0, 1.0, 1.0];
    let mut found = -1;
    // SAFETY: as above.
    let singular = unsafe {
        ffi::ic_ldl_solve(3, 2, 3, rows.as_ptr(), cols.as_ptr(), values.as_ptr(), 1e-10, 1, x.as_mut_ptr(), &mut found)
    };
    assert_eq!(singular, 1);
    // An entry outside the matrix is refused.
    // SAFETY: as above.
    let refused = unsafe {
        ffi::ic_ldl_solve(2, 2, 3, rows.as_ptr(), [1, 1, 3].as_ptr(), values.as_ptr(), 1e-10, 1, x.as_mut_ptr(), &mut found)
    };
    assert_eq!(refused, -1);
    // A NaN or an infinity among the values is refused before any pivot
    // test could drop it (the matrix is otherwise regular: [[2, 1], [1, 3]]).
    let (rows, cols) = ([1, 2, 2], [1, 1, 2]);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for k in 0..3 {
            let mut values = [2.0, 1.0, 3.0];
            values[k] = bad;
            let mut x = [1.0, 1.0];
            // SAFETY: as above.
            let status = unsafe { ffi::ic_ldl_solve(2, 2, 3, rows.as_ptr(), cols.as_ptr(), values.as_ptr(), 1e-10, 1, x.as_mut_ptr(), &mut found) };
            assert_eq!(status, -1, "{bad} at entry {k}");
        }
    }
    let mut x = [1.0, 1.0];
    // SAFETY: as above.
    let regular = unsafe { ffi::ic_ldl_solve(2, 2, 3, rows.as_ptr(), cols.as_ptr(), [2.0, 1.0, 3.0].as_ptr(), 1e-10, 1, x.as_mut_ptr(), &mut found) };
    assert_eq!((regular, found), (0, 0), "the same matrix with finite values");

    // Duplicates add up before the matrix is scaled: the identity, its
    // first entry given as 1e12 and 1 - 1e12 (scaled apart, the sum kept
    // 1e-4 of its digits; at 1e14 it looked singular).
    for big in [1e12, 1e14] {
        let (rows, cols, values) = ([1, 1, 2], [1, 1, 2], [big, 1.0 - big, 1.0]);
        let mut x = [1.0, 1.0];
        // SAFETY: as above.
        let status = unsafe { ffi::ic_ldl_solve(2, 2, 3, rows.as_ptr(), cols.as_ptr(), values.as_ptr(), 1e-6, 1, x.as_mut_ptr(), &mut found) };
        assert_eq!((status, found), (0, 0), "{big}");
        assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-12), "{big}: {x:?}");
    }
}

#[test]
fn the_linear_solvers_structure_caches_leave_a_solve_unchanged() {
    // The condensing's classification and the factorization's ordering are
    // kept per structure for the next solve; a solve that finds them must
    // be the solve that makes them, bit for bit.
    forget_factorization_analyses();
    let cold = fingerprint(&solve_hs071(IpoptSettings::default()));
    let warm = fingerprint(&solve_hs071(IpoptSettings::default()));
    forget_factorization_analyses();
    let cold_again = fingerprint(&solve_hs071(IpoptSettings::default()));
    assert_eq!(cold.0, ApplicationStatus::SolveSucceeded);
    assert_eq!(cold, warm);
    assert_eq!(cold, cold_again);
}

/// min |x - (1, 2, 3)|^2 s.t. x0 + x1 + x2 = 3 twice (a rank-deficient J_c)
/// and x0 - x2 <= 10 (an inequality, so the KKT system is condensed).
struct DuplicatedConstraint;

impl NlpProblem for DuplicatedConstraint {
    fn num_variables(&self) -> usize {
        3
    }
    fn num_constraints(&self) -> usize {
        3
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        x_l.fill(-1e20);
        x_u.fill(1e20);
        g_l.copy_from_slice(&[3.0, 3.0, -1e20]);
        g_u.copy_from_slice(&[3.0, 3.0, 10.0]);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&[5.0, -4.0, 1.0]);
    }
    fn jacobian_nnz(&self) -> usize {
        8
    }
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows.copy_from_slice(&[0, 0, 0, 1, 1, 1, 2, 2]);
        cols.copy_from_slice(&[0, 1, 2, 0, 1, 2, 0, 2]);
    }
    fn hessian_nnz(&self) -> usize {
        3
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows.copy_from_slice(&[0, 1, 2]);
        cols.copy_from_slice(&[0, 1, 2]);
    }
    fn objective(&mut self, x: &[f64], _new_x: bool) -> Result<f64, EvalError> {
        Ok((x[0] - 1.0).powi(2) + (x[1] - 2.0).powi(2) + (x[2] - 3.0).powi(2))
    }
    fn gradient(&mut self, x: &[f64], _new_x: bool, grad: &mut [f64]) -> Result<(), EvalError> {
        for (i, g) in grad.iter_mut().enumerate() {
            *g = 2.0 * (x[i] - (i as f64 + 1.0));
        }
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        let sum = x[0] + x[1] + x[2];
        g.copy_from_slice(&[sum, sum, x[0] - x[2]]);
        Ok(())
    }
    fn jacobian_values(&mut self, _x: &[f64], _new_x: bool, values: &mut [f64]) -> Result<(), EvalError> {
        values.copy_from_slice(&[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0]);
        Ok(())
    }
    fn hessian_values(&mut self, _x: &[f64], _new_x: bool, obj_factor: f64, _lambda: &[f64], _new_lambda: bool, values: &mut [f64]) -> Result<(), EvalError> {
        values.fill(2.0 * obj_factor);
        Ok(())
    }
}

/// A rank-deficient J_c has a defined outcome (issue 32): the condensed
/// multifrontal factorization reports the KKT matrix singular, not an
/// inertia it does not have; Ipopt regularizes it (delta_c > 0) and
/// converges to the solution. Before the pivot cut-off such a matrix was
/// factorized with the zero eigenvalue counted as one sign or the other.
#[test]
fn a_rank_deficient_jacobian_is_reported_singular_and_ipopt_regularizes_it() {
    let mut solver = IpoptSolver::new(IpoptSettings { print_level: 0, ..IpoptSettings::default() });
    let r = solver.solve(&mut DuplicatedConstraint, None).unwrap();
    assert!(r.is_success(), "{:?}", r.status);
    for (x, want) in r.x.iter().zip([0.0, 1.0, 2.0]) {
        assert!((x - want).abs() < 1e-7, "x = {:?}", r.x);
    }
    let ls = &r.linear_solver;
    assert!(ls.singular > 0, "the singular matrices were not reported: {ls:?}");
    assert_eq!(ls.fallbacks(), 0, "{ls:?}");
    assert!(ls.factored_rows < ls.kkt_rows, "the system was not condensed: {ls:?}");
}

/// The factorization on its own: a KKT matrix [H J^T; J 0] whose J has a
/// duplicated row is singular, and said so (1), whatever H; the same matrix
/// with the duplicate perturbed by 1e-3 is regular, and factorized with the
/// inertia of its eigenvalues. (Perturbed by 1e-6, the KKT matrix's
/// smallest eigenvalue is about sigma_min(J)^2 = 1e-13 of its largest:
/// singular to working precision, and reported so.)
#[test]
fn the_multifrontal_ldl_reports_rank_deficient_kkt_matrices_singular() {
    use inertia_ipopt_sys as ffi;
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % 2_000_001) as f64 / 1e6 - 1.0
    };
    for trial in 0..60 {
        let np = 4 + trial % 12;
        let m = 2 + trial % 3;
        let n = np + m;
        let mut h = nalgebra::DMatrix::<f64>::zeros(np, np);
        for i in 0..np {
            h[(i, i)] = 4.0 * next();
            let j = (i + 1) % np;
            let v = next();
            h[(i, j)] += v;
            h[(j, i)] += v;
        }
        let mut jac = nalgebra::DMatrix::<f64>::zeros(m, np);
        for c in 0..m - 1 {
            for j in 0..np {
                if (c + j + trial) % 3 == 0 {
                    jac[(c, j)] = next();
                }
            }
            jac[(c, (c + trial) % np)] = 1.0 + next().abs();
        }
        let duplicate = jac.row(0).into_owned();
        jac.set_row(m - 1, &duplicate);
        for perturbation in [0.0, 1e-3] {
            let mut j2 = jac.clone();
            j2[(m - 1, (trial + 1) % np)] += perturbation;
            let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
            dense.view_mut((0, 0), (np, np)).copy_from(&h);
            dense.view_mut((np, 0), (m, np)).copy_from(&j2);
            dense.view_mut((0, np), (np, m)).copy_from(&j2.transpose());
            let (mut rows, mut cols, mut values) = (vec![], vec![], vec![]);
            for i in 0..n {
                for k in 0..=i {
                    // Every entry of the pattern, zeros of J included, as
                    // Ipopt gives a Jacobian's structure.
                    if dense[(i, k)] != 0.0 || (i >= np && k < np) || i == k {
                        rows.push(i as i32 + 1);
                        cols.push(k as i32 + 1);
                        values.push(dense[(i, k)]);
                    }
                }
            }
            let mut x: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
            let mut found = -1;
            // SAFETY: the arrays have the lengths passed.
            let status = unsafe {
                ffi::ic_ldl_solve(n as i32, np as i32, values.len() as i32, rows.as_ptr(), cols.as_ptr(), values.as_ptr(), 1e-6, 1, x.as_mut_ptr(), &mut found)
            };
            if perturbation == 0.0 {
                assert_eq!(status, 1, "trial {trial}: a rank-deficient J was not reported singular");
            } else {
                let eigen = dense.clone().symmetric_eigen();
                let negatives = eigen.eigenvalues.iter().filter(|e| **e < 0.0).count();
                assert_eq!(status, 0, "trial {trial}: a regular matrix was refused");
                assert_eq!(found as usize, negatives, "trial {trial}: negative eigenvalues");
            }
        }
    }
}

/// Ipopt's level-1 BLAS is the library's own (ipopt-sys/cpp/ic_blas.cpp),
/// not OpenBLAS's, whose kernels sum in an order of their own by CPU and by
/// the alignment of the vectors: the symbols Ipopt calls resolve into this
/// program, not into a BLAS library. (CI checks the effect: the swing-up is
/// the same to the bit under two OpenBLAS core types.)
#[test]
fn ipopts_level_one_blas_is_the_librarys_own() {
    // A solve first, so that nothing about the link is left to chance.
    assert!(solve_hs071(IpoptSettings::default()).is_success());
    for name in [c"ddot_", c"dasum_", c"idamax_", c"daxpy_", c"dcopy_", c"dscal_"] {
        // SAFETY: dlsym and dladdr on the global scope with NUL-terminated
        // names; `info` is written by dladdr before it is read.
        let file = unsafe {
            let symbol = libc::dlsym(libc::RTLD_DEFAULT, name.as_ptr());
            assert!(!symbol.is_null(), "{name:?} is not linked");
            let mut info: libc::Dl_info = std::mem::zeroed();
            assert_ne!(libc::dladdr(symbol, &mut info), 0, "{name:?}");
            std::ffi::CStr::from_ptr(info.dli_fname).to_string_lossy().into_owned()
        };
        assert!(!file.contains("blas") && !file.contains("lapack"), "{name:?} resolves into {file}");
    }
}

/// min sum (x_i - 1)^2 over 400 variables s.t. sum x_i <= 200 (a dense row
/// of J_d: 400 entries, above the bound max(16, 10 sqrt(400)) = 200) and
/// x_0 - x_1 <= 5 (a sparse one). The solution is x_i = 0.5.
struct DenseInequality;

const DENSE_N: usize = 400;

impl NlpProblem for DenseInequality {
    fn num_variables(&self) -> usize {
        DENSE_N
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        x_l.fill(-1e20);
        x_u.fill(1e20);
        g_l.copy_from_slice(&[-1e20, -1e20]);
        g_u.copy_from_slice(&[DENSE_N as f64 / 2.0, 5.0]);
    }
    fn initial_point(&self, x: &mut [f64]) {
        for (i, v) in x.iter_mut().enumerate() {
            *v = (i % 7) as f64 * 0.1;
        }
    }
    fn jacobian_nnz(&self) -> usize {
        DENSE_N + 2
    }
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        for i in 0..DENSE_N {
            rows[i] = 0;
            cols[i] = i as i32;
        }
        rows[DENSE_N..].copy_from_slice(&[1, 1]);
        cols[DENSE_N..].copy_from_slice(&[0, 1]);
    }
    fn hessian_nnz(&self) -> usize {
        DENSE_N
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        for i in 0..DENSE_N {
            rows[i] = i as i32;
            cols[i] = i as i32;
        }
    }
    fn objective(&mut self, x: &[f64], _new_x: bool) -> Result<f64, EvalError> {
        Ok(x.iter().map(|v| (v - 1.0).powi(2)).sum())
    }
    fn gradient(&mut self, x: &[f64], _new_x: bool, grad: &mut [f64]) -> Result<(), EvalError> {
        for (g, v) in grad.iter_mut().zip(x) {
            *g = 2.0 * (v - 1.0);
        }
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        g[0] = x.iter().sum();
        g[1] = x[0] - x[1];
        Ok(())
    }
    fn jacobian_values(&mut self, _x: &[f64], _new_x: bool, values: &mut [f64]) -> Result<(), EvalError> {
        values[..DENSE_N].fill(1.0);
        values[DENSE_N..].copy_from_slice(&[1.0, -1.0]);
        Ok(())
    }
    fn hessian_values(&mut self, _x: &[f64], _new_x: bool, obj_factor: f64, _lambda: &[f64], _new_lambda: bool, values: &mut [f64]) -> Result<(), EvalError> {
        values.fill(2.0 * obj_factor);
        Ok(())
    }
}

/// A dense inequality row is passed through uncondensed (issue 32): its
/// slack and multiplier stay in the factorized system (2 of its rows,
/// instead of the 400 x 400 block its condensed products would put into
/// W), and the solve converges to the solution, as it does with the
/// condensing off.
#[test]
fn a_dense_inequality_row_is_factorized_uncondensed() {
    for condensing in ["yes", "no"] {
        let settings = IpoptSettings { print_level: 0, ..IpoptSettings::default() }.option("inequality_condensing", condensing);
        let r = IpoptSolver::new(settings).solve(&mut DenseInequality, None).unwrap();
        assert!(r.is_success(), "condensing {condensing}: {:?}", r.status);
        assert!(r.x.iter().all(|v| (v - 0.5).abs() < 1e-7), "condensing {condensing}: x[..3] = {:?}", &r.x[..3]);
        let ls = &r.linear_solver;
        if condensing == "yes" {
            // x, and the dense inequality's slack and multiplier; the
            // sparse one is condensed.
            assert_eq!((ls.kkt_rows, ls.factored_rows), (DENSE_N + 4, DENSE_N + 2), "{ls:?}");
        }
    }
}

/// A random convex QP with equality and inequality rows, in the triplet
/// layout Ipopt takes: min 1/2 x'Qx + c'x s.t. J_c x = b, l <= J_d x <= u,
/// with duplicated entries in J_d's triplets (Ipopt sums them) and, when
/// `dependent`, J_c's last row a copy of its first (Ipopt then regularizes
/// with delta_c = delta_d > 0). Convex, so every linear algebra must reach
/// the same minimizer.
struct RandomQp {
    n: usize,
    mc: usize,
    md: usize,
    q: Vec<(usize, usize, f64)>,
    c: Vec<f64>,
    jac: Vec<(usize, usize, f64)>,
    g_l: Vec<f64>,
    g_u: Vec<f64>,
}

impl RandomQp {
    fn new(seed: u64, dependent: bool) -> RandomQp {
        let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut unit = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 2_000_001) as f64 / 1e6 - 1.0
        };
        let n = 20 + (seed as usize * 7) % 40;
        let (mc, md) = (2 + seed as usize % 4, 5 + (seed as usize * 3) % 20);
        let mut q = vec![];
        for i in 0..n {
            q.push((i, i, 2.0 + unit().abs()));
            let j = (i * 5 + 1) % n;
            if j < i {
                q.push((i, j, 0.3 * unit()));
            }
        }
        let c = (0..n).map(|_| 3.0 * unit()).collect();
        let mut jac = vec![];
        for row in 0..mc + md {
            for k in 0..4 {
                let col = (row * 11 + k * 7 + seed as usize) % n;
                jac.push((row, col, unit()));
                if row >= mc && k == 0 {
                    jac.push((row, col, 0.5 * unit())); // a duplicate: Ipopt adds them up
                }
            }
        }
        if dependent {
            let first: Vec<_> = jac.iter().filter(|e| e.0 == 0).map(|&(_, col, v)| (mc - 1, col, v)).collect();
            jac.retain(|e| e.0 != mc - 1);
            jac.extend(first);
        }
        // The rows' bounds around a point, so the problem is feasible: the
        // equalities through it, the inequalities some tight (active at the
        // minimizer), some loose, some one-sided.
        let feasible: Vec<f64> = (0..n).map(|_| unit()).collect();
        let mut qp = RandomQp { n, mc, md, q, c, jac, g_l: vec![0.0; mc + md], g_u: vec![0.0; mc + md] };
        let mut at = vec![0.0; mc + md];
        qp.g(&feasible, &mut at);
        for i in 0..mc + md {
            if i < mc {
                qp.g_l[i] = at[i];
                qp.g_u[i] = at[i];
                continue;
            }
            let width = if i % 3 == 0 { 1e-3 } else { 2.0 * unit().abs() + 0.1 };
            qp.g_l[i] = if i % 4 == 1 { -1e20 } else { at[i] - width };
            qp.g_u[i] = if i % 4 == 2 { 1e20 } else { at[i] + width };
        }
        qp
    }

    /// The same problem without J_c's last row (a copy of the first in a
    /// dependent one): the same feasible set, so the same minimizer.
    /// The constraint rows at `x`, each asserted within its bounds (to 1e-7).
    fn rows_within_bounds(&self, x: &[f64], seed: u64) -> Vec<f64> {
        let mut g = vec![0.0; self.mc + self.md];
        self.g(x, &mut g);
        for (i, gi) in g.iter().enumerate() {
            assert!(*gi >= self.g_l[i] - 1e-7 && *gi <= self.g_u[i] + 1e-7, "seed {seed}: row {i} violated");
        }
        g
    }

    fn without_last_equality(&self) -> RandomQp {
        let last = self.mc - 1;
        let jac = self.jac.iter().filter(|e| e.0 != last).map(|&(r, c, v)| (if r > last { r - 1 } else { r }, c, v)).collect();
        let keep = |b: &[f64]| b.iter().enumerate().filter(|(i, _)| *i != last).map(|(_, v)| *v).collect::<Vec<_>>();
        RandomQp { n: self.n, mc: self.mc - 1, md: self.md, q: self.q.clone(), c: self.c.clone(), jac, g_l: keep(&self.g_l), g_u: keep(&self.g_u) }
    }

    fn g(&self, x: &[f64], g: &mut [f64]) {
        g.fill(0.0);
        for &(r, col, v) in &self.jac {
            g[r] += v * x[col];
        }
    }
}

impl NlpProblem for RandomQp {
    fn num_variables(&self) -> usize {
        self.n
    }
    fn num_constraints(&self) -> usize {
        self.mc + self.md
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        x_l.fill(-1e20);
        x_u.fill(1e20);
        g_l.copy_from_slice(&self.g_l);
        g_u.copy_from_slice(&self.g_u);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.fill(0.1);
    }
    fn jacobian_nnz(&self) -> usize {
        self.jac.len()
    }
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        for (k, &(r, c, _)) in self.jac.iter().enumerate() {
            rows[k] = r as i32;
            cols[k] = c as i32;
        }
    }
    fn hessian_nnz(&self) -> usize {
        self.q.len()
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        for (k, &(r, c, _)) in self.q.iter().enumerate() {
            rows[k] = r as i32;
            cols[k] = c as i32;
        }
    }
    fn objective(&mut self, x: &[f64], _new_x: bool) -> Result<f64, EvalError> {
        let mut f: f64 = self.c.iter().zip(x).map(|(c, x)| c * x).sum();
        for &(r, c, v) in &self.q {
            f += if r == c { 0.5 * v * x[r] * x[r] } else { v * x[r] * x[c] };
        }
        Ok(f)
    }
    fn gradient(&mut self, x: &[f64], _new_x: bool, grad: &mut [f64]) -> Result<(), EvalError> {
        grad.copy_from_slice(&self.c);
        for &(r, c, v) in &self.q {
            grad[r] += v * x[c];
            if r != c {
                grad[c] += v * x[r];
            }
        }
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        self.g(x, g);
        Ok(())
    }
    fn jacobian_values(&mut self, _x: &[f64], _new_x: bool, values: &mut [f64]) -> Result<(), EvalError> {
        for (k, &(_, _, v)) in self.jac.iter().enumerate() {
            values[k] = v;
        }
        Ok(())
    }
    fn hessian_values(&mut self, _x: &[f64], _new_x: bool, obj_factor: f64, _lambda: &[f64], _new_lambda: bool, values: &mut [f64]) -> Result<(), EvalError> {
        for (k, &(_, _, v)) in self.q.iter().enumerate() {
            values[k] = obj_factor * v;
        }
        Ok(())
    }
}

/// The condensing on random problems in Ipopt's own layout (issue 32):
/// duplicates in J_d, active inequalities (huge Sigma_s) beside inactive
/// ones (tiny), one-sided and two-sided rows, and a dependent J_c (delta_c
/// = delta_d > 0). Condensed with the multifrontal factorization, condensed
/// with MUMPS (on the independent ones), and not condensed (the whole
/// system to MUMPS), every solve converges to one minimizer.
#[test]
fn the_condensing_reaches_the_minimizer_of_random_qps() {
    let mut tight_active = 0;
    for seed in 1..=24u64 {
        let dependent = seed % 4 == 0;
        let mut answers = vec![];
        // With a dependent J_c, MUMPS finds no null pivot, so Ipopt does
        // not regularize: on the condensed system the multipliers drift
        // along the null space and grow until Ipopt's scaled dual
        // infeasibility passes short of the minimizer (seed 4: objective
        // -21.63762 against -21.64093), and on the whole system a step
        // fails (seed 12). The multifrontal factorization reports those
        // matrices singular (the reason for its cut-off); its answer is
        // compared with the independent problem's (the copy removed).
        let variants: &[(&str, &str)] = if dependent {
            &[("yes", "multifrontal")]
        } else {
            &[("no", "multifrontal"), ("yes", "multifrontal"), ("yes", "mumps")]
        };
        if dependent {
            let r = IpoptSolver::new(IpoptSettings { print_level: 0, ..IpoptSettings::default() }.tol(1e-10))
                .solve(&mut RandomQp::new(seed, true).without_last_equality(), None)
                .unwrap();
            assert!(r.is_success(), "seed {seed}, the independent problem: {:?}", r.status);
            answers.push(r.x);
        }
        for &(condensing, factorization) in variants {
            let settings = IpoptSettings { print_level: 0, ..IpoptSettings::default() }
                .tol(1e-10)
                .option("inequality_condensing", condensing)
                .option("condensed_factorization", factorization);
            let mut qp = RandomQp::new(seed, dependent);
            let r = IpoptSolver::new(settings).solve(&mut qp, None).unwrap();
            assert!(r.is_success(), "seed {seed} condensing {condensing} {factorization}: {:?}", r.status);
            let g = qp.rows_within_bounds(&r.x, seed);
            if condensing == "yes" {
                assert!(r.linear_solver.factored_rows < r.linear_solver.kkt_rows, "seed {seed}: not condensed");
            }
            tight_active += (qp.mc..qp.mc + qp.md).filter(|&i| i % 3 == 0 && (g[i] - qp.g_l[i]).abs().min((g[i] - qp.g_u[i]).abs()) < 1e-6).count();
            answers.push(r.x);
        }
        for other in &answers[1..] {
            let gap = answers[0].iter().zip(other).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(gap < 1e-6, "seed {seed} (dependent {dependent}): minimizers differ by {gap:e}");
        }
    }
    assert!(tight_active > 0, "no inequality was active at a minimizer: the test would not exercise large Sigma");
}

/// Several right-hand sides in one call (issue 32): Ipopt's limited-memory
/// Hessian solves its low-rank update's columns together, and the
/// condensing reduces and recovers each. On random QPs, condensed
/// (multifrontal) and not condensed, every solution of every call is
/// checked against the full KKT system (`linear_solve_check`): a wrong
/// solution of the second column would only slow Ipopt down, not stop it.
/// Both reach the same minimizer, and the condensed solves did take
/// several right-hand sides at once.
#[test]
fn several_right_hand_sides_at_once_solve_the_full_system() {
    let mut batched = 0;
    let mut worst = 0.0f64;
    for seed in 1..=12u64 {
        if seed % 4 == 0 {
            continue; // the dependent J_c: see the test above
        }
        let mut answers = vec![];
        for condensing in ["yes", "no"] {
            let settings = IpoptSettings { print_level: 0, ..IpoptSettings::default() }
                .tol(1e-9)
                .max_iter(500)
                .option("hessian_approximation", "limited-memory")
                .option("inequality_condensing", condensing)
                .option("condensed_factorization", "multifrontal")
                .option("linear_solve_check", "yes");
            let mut qp = RandomQp::new(seed, false);
            let r = IpoptSolver::new(settings).solve(&mut qp, None).unwrap();
            assert!(r.is_success(), "seed {seed} condensing {condensing}: {:?}", r.status);
            qp.rows_within_bounds(&r.x, seed);
            let ls = &r.linear_solver;
            // (A call that reports wrong inertia returns no solution to check.)
            assert!(ls.checked_right_hand_sides > 0, "seed {seed}: no solution checked");
            assert!(ls.worst_backward_error < 1e-9, "seed {seed} condensing {condensing}: backward error {:e}", ls.worst_backward_error);
            if condensing == "yes" {
                assert!(ls.factored_rows < ls.kkt_rows, "seed {seed}: not condensed");
                batched += usize::from(ls.right_hand_sides > ls.factorizations + ls.backsolves);
                worst = worst.max(ls.worst_backward_error);
            }
            answers.push(r.x);
        }
        let gap = answers[0].iter().zip(&answers[1]).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(gap < 1e-5, "seed {seed}: minimizers differ by {gap:e}");
    }
    assert!(batched > 0, "no condensed solve took several right-hand sides at once: the test exercises nothing");
    eprintln!("condensed, several right-hand sides: worst backward error {worst:.1e}");
}
