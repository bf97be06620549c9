//! Linear MPC with Clarabel, condensed.
//!
//! Stage models `x_{k+1} = A_k x_k + B_k u_k + c_k` with stage constraints
//! `G_x,k x_k + G_u,k u_k <= g_k` and input bounds, cost
//! `sum_{k<H} x_k'Q x_k + u_k'R u_k + x_H' P x_H` (x_0's term is constant).
//! The states are eliminated (condensing): the QP has only the `H nu`
//! inputs as variables, a dense Hessian and dense constraint rows. For the
//! few states of a reduced model that is far smaller than the sparse
//! formulation, and Clarabel solves it in a fraction of a millisecond.
//!
//! The solver is set up once with the full dense pattern (structural zeros
//! kept, presolve off), so every later change is a data update: for fixed
//! stage models a step only recomputes `q` and `b` from the measured state,
//! with matrices precomputed at set-up and no allocation.

use std::fmt;
use std::time::Instant;

pub use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use nalgebra::DMatrix;

fn mul_vec(m: &DMatrix<f64>, v: &[f64]) -> Vec<f64> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)] * v[j]).sum()).collect()
}

/// One stage: dynamics and constraints.
#[derive(Clone, Debug)]
pub struct StageModel {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: Vec<f64>,
    pub gx: DMatrix<f64>,
    pub gu: DMatrix<f64>,
    pub g: Vec<f64>,
}

#[derive(Clone, Debug)]
pub struct MpcCost {
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    /// Terminal weight (e.g. from [`crate::control::lti::dare`]).
    pub p: DMatrix<f64>,
}

#[derive(Clone, Debug)]
pub struct MpcSettings {
    pub horizon: usize,
    pub max_iter: u32,
    /// Seconds; a solve that runs out is reported, not used.
    pub time_limit: f64,
    /// Clarabel's gap and feasibility tolerances. Torque commands need far
    /// less than Clarabel's 1e-8 defaults.
    pub tol: f64,
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            horizon: 30,
            max_iter: 100,
            time_limit: 0.05,
            tol: 1e-6,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum MpcError {
    Dimensions(String),
    Setup(String),
    Update(String),
}

impl fmt::Display for MpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MpcError::Dimensions(s) => write!(f, "MPC dimensions: {s}"),
            MpcError::Setup(s) => write!(f, "MPC set-up: {s}"),
            MpcError::Update(s) => write!(f, "MPC data update: {s}"),
        }
    }
}

impl std::error::Error for MpcError {}

/// The result of one control step.
#[derive(Clone, Copy, Debug)]
pub struct MpcStep {
    /// Whether Clarabel solved (or almost solved) the QP in time.
    pub solved: bool,
    pub status: SolverStatus,
    pub iterations: u32,
    /// Wall time of the whole step (data update + solve).
    pub seconds: f64,
}

pub struct CondensedMpc {
    nx: usize,
    nu: usize,
    ng: usize,
    horizon: usize,
    /// q = fq * x0 + qc ; b = bc - fb * x0 (column-major buffers).
    fq: Vec<f64>,
    qc: Vec<f64>,
    fb: Vec<f64>,
    bc: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    solver: DefaultSolver<f64>,
    u0: Vec<f64>,
}

/// Condensed QP data for given stages (allocates; set-up time only).
struct Condensed {
    p_upper: Vec<f64>,
    a_dense: Vec<f64>,
    fq: Vec<f64>,
    qc: Vec<f64>,
    fb: Vec<f64>,
    bc: Vec<f64>,
}

fn condense(stages: &[StageModel], cost: &MpcCost, u_min: &[f64], u_max: &[f64]) -> Condensed {
    let h = stages.len();
    let nx = stages[0].a.nrows();
    let nu = stages[0].b.ncols();
    let ng = stages[0].g.len();
    let n = h * nu;
    // x_k = phi_k x0 + gam_k U + psi_k, k = 0..=H.
    let mut phi = vec![DMatrix::identity(nx, nx)];
    let mut gam = vec![DMatrix::zeros(nx, n)];
    let mut psi = vec![vec![0.0; nx]];
    for (k, st) in stages.iter().enumerate() {
        let next_phi = &st.a * &phi[k];
        let mut next_gam = &st.a * &gam[k];
        for i in 0..nx {
            for j in 0..nu {
                next_gam[(i, k * nu + j)] += st.b[(i, j)];
            }
        }
        let ap = mul_vec(&st.a, &psi[k]);
        let next_psi: Vec<f64> = ap.iter().zip(&st.c).map(|(x, c)| x + c).collect();
        phi.push(next_phi);
        gam.push(next_gam);
        psi.push(next_psi);
    }
    // Hessian H = sum_k gam_k' W_k gam_k + Rbar, gradient map.
    let mut hess = DMatrix::zeros(n, n);
    let mut fq = DMatrix::zeros(n, nx);
    let mut qc = vec![0.0; n];
    for k in 1..=h {
        let w = if k == h { &cost.p } else { &cost.q };
        let gtw = &gam[k].transpose() * w;
        hess += &gtw * &gam[k];
        fq += &gtw * &phi[k];
        let v = mul_vec(&gtw, &psi[k]);
        for i in 0..n {
            qc[i] += v[i];
        }
    }
    for k in 0..h {
        for i in 0..nu {
            for j in 0..nu {
                hess[(k * nu + i, k * nu + j)] += cost.r[(i, j)];
            }
        }
    }
    // Clarabel's cost is 1/2 U'PU + q'U: P = 2H, q = 2 (fq x0 + qc).
    let mut p_upper = Vec::with_capacity(n * (n + 1) / 2);
    for j in 0..n {
        for i in 0..=j {
            p_upper.push(hess[(i, j)] + hess[(j, i)]);
        }
    }
    let fq_cm: Vec<f64> = (0..nx)
        .flat_map(|j| (0..n).map(move |i| (i, j)))
        .map(|(i, j)| 2.0 * fq[(i, j)])
        .collect();
    let qc: Vec<f64> = qc.iter().map(|v| 2.0 * v).collect();
    // Rows: stage constraints, then u <= u_max, then -u <= -u_min.
    let m = h * ng + 2 * n;
    let mut a = DMatrix::zeros(m, n);
    let mut fb = DMatrix::zeros(m, nx);
    let mut bc = vec![0.0; m];
    for (k, st) in stages.iter().enumerate() {
        let rows = &st.gx * &gam[k];
        let fx = &st.gx * &phi[k];
        let off = mul_vec(&st.gx, &psi[k]);
        for r in 0..ng {
            let row = k * ng + r;
            for j in 0..n {
                a[(row, j)] = rows[(r, j)];
            }
            for j in 0..nu {
                a[(row, k * nu + j)] += st.gu[(r, j)];
            }
            for j in 0..nx {
                fb[(row, j)] = fx[(r, j)];
            }
            bc[row] = st.g[r] - off[r];
        }
    }
    for k in 0..h {
        for j in 0..nu {
            let col = k * nu + j;
            // Bounds are per input, or per stage and input.
            let at = if u_max.len() == n { col } else { j };
            a[(h * ng + col, col)] = 1.0;
            bc[h * ng + col] = u_max[at];
            a[(h * ng + n + col, col)] = -1.0;
            bc[h * ng + n + col] = -u_min[at];
        }
    }
    let a_dense: Vec<f64> = (0..n)
        .flat_map(|j| (0..m).map(move |i| (i, j)))
        .map(|(i, j)| a[(i, j)])
        .collect();
    let fb_cm: Vec<f64> = (0..nx)
        .flat_map(|j| (0..m).map(move |i| (i, j)))
        .map(|(i, j)| fb[(i, j)])
        .collect();
    Condensed {
        p_upper,
        a_dense,
        fq: fq_cm,
        qc,
        fb: fb_cm,
        bc,
    }
}

/// Clarabel set up for data updates: presolve off and structural zeros
/// kept, so every later change keeps the pattern.
fn clarabel_settings(settings: &MpcSettings) -> Result<DefaultSettings<f64>, MpcError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(settings.max_iter)
        .time_limit(settings.time_limit)
        .tol_gap_abs(settings.tol)
        .tol_gap_rel(settings.tol)
        .tol_feas(settings.tol)
        .build()
        .map_err(|e| MpcError::Setup(format!("{e:?}")))
}

fn check_state(x0: &[f64], nx: usize) -> Result<(), MpcError> {
    if x0.len() != nx || x0.iter().any(|v| !v.is_finite()) {
        return Err(MpcError::Dimensions(format!("state must have {nx} finite entries")));
    }
    Ok(())
}

/// Solve and keep the first input of a usable plan in `u0`.
fn solve_and_read(solver: &mut DefaultSolver<f64>, u0: &mut [f64], start: Instant) -> MpcStep {
    solver.solve();
    let sol = &solver.solution;
    let solved = matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved) && sol.x.iter().all(|v| v.is_finite());
    if solved {
        u0.copy_from_slice(&sol.x[..u0.len()]);
    }
    MpcStep { solved, status: sol.status, iterations: sol.iterations, seconds: start.elapsed().as_secs_f64() }
}

fn check_bounds(u_min: &[f64], u_max: &[f64], nu: usize, h: usize) -> Result<(), MpcError> {
    let len_ok = u_min.len() == u_max.len() && (u_min.len() == nu || u_min.len() == nu * h);
    if !len_ok || u_min.iter().zip(u_max).any(|(l, u)| l.is_nan() || u.is_nan() || l > u) {
        return Err(MpcError::Dimensions(
            "input bounds: need u_min <= u_max, one per input or per stage and input".into(),
        ));
    }
    Ok(())
}

fn dense_upper_pattern(n: usize, values: Vec<f64>) -> CscMatrix<f64> {
    let mut colptr = vec![0];
    let mut rowval = vec![];
    for j in 0..n {
        rowval.extend(0..=j);
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, values)
}

fn dense_pattern(m: usize, n: usize, values: Vec<f64>) -> CscMatrix<f64> {
    let colptr = (0..=n).map(|j| j * m).collect();
    let rowval = (0..n).flat_map(|_| 0..m).collect();
    CscMatrix::new(m, n, colptr, rowval, values)
}

impl CondensedMpc {
    pub fn new(
        stages: Vec<StageModel>,
        cost: MpcCost,
        u_min: Vec<f64>,
        u_max: Vec<f64>,
        settings: &MpcSettings,
    ) -> Result<Self, MpcError> {
        let h = stages.len();
        if h == 0 || h != settings.horizon {
            return Err(MpcError::Dimensions(format!(
                "{h} stages for horizon {}",
                settings.horizon
            )));
        }
        let (nx, nu, ng) = check_stages(&stages)?;
        check_bounds(&u_min, &u_max, nu, h)?;
        let cd = condense(&stages, &cost, &u_min, &u_max);
        let n = h * nu;
        let m = cd.bc.len();
        let p = dense_upper_pattern(n, cd.p_upper);
        let a = dense_pattern(m, n, cd.a_dense);
        let settings_cl = clarabel_settings(settings)?;
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let solver = DefaultSolver::new(&p, &cd.qc, &a, &cd.bc, &cones, settings_cl)
            .map_err(|e| MpcError::Setup(format!("{e:?}")))?;
        Ok(CondensedMpc {
            nx,
            nu,
            ng,
            horizon: h,
            fq: cd.fq,
            qc: cd.qc.clone(),
            fb: cd.fb,
            bc: cd.bc.clone(),
            q: cd.qc,
            b: cd.bc,
            solver,
            u0: vec![0.0; nu],
        })
    }

    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Replace the stage models (time-varying MPC): recondenses and updates
    /// Clarabel's P and A in place (same dense pattern). Allocates.
    pub fn update_stages(
        &mut self,
        stages: &[StageModel],
        cost: &MpcCost,
        u_min: &[f64],
        u_max: &[f64],
    ) -> Result<(), MpcError> {
        if stages.len() != self.horizon
            || stages
                .iter()
                .any(|s| s.a.nrows() != self.nx || s.b.ncols() != self.nu || s.g.len() != self.ng)
        {
            return Err(MpcError::Dimensions(
                "stages do not match the set-up".into(),
            ));
        }
        check_bounds(u_min, u_max, self.nu, self.horizon)?;
        let cd = condense(stages, cost, u_min, u_max);
        self.solver
            .update_P(&cd.p_upper)
            .map_err(|e| MpcError::Update(format!("{e:?}")))?;
        self.solver
            .update_A(&cd.a_dense)
            .map_err(|e| MpcError::Update(format!("{e:?}")))?;
        self.fq = cd.fq;
        self.qc = cd.qc;
        self.fb = cd.fb;
        self.bc = cd.bc;
        Ok(())
    }

    /// Solve for the measured state `x0`; the first input is in [`Self::input`].
    pub fn step(&mut self, x0: &[f64]) -> Result<MpcStep, MpcError> {
        let start = Instant::now();
        check_state(x0, self.nx)?;
        let n = self.q.len();
        let m = self.b.len();
        self.q.copy_from_slice(&self.qc);
        self.b.copy_from_slice(&self.bc);
        for (j, &x) in x0.iter().enumerate() {
            for i in 0..n {
                self.q[i] += self.fq[j * n + i] * x;
            }
            for i in 0..m {
                self.b[i] -= self.fb[j * m + i] * x;
            }
        }
        self.solver
            .update_q(&self.q)
            .map_err(|e| MpcError::Update(format!("{e:?}")))?;
        self.solver
            .update_b(&self.b)
            .map_err(|e| MpcError::Update(format!("{e:?}")))?;
        Ok(solve_and_read(&mut self.solver, &mut self.u0, start))
    }

    /// The first input of the last solved plan.
    pub fn input(&self) -> &[f64] {
        &self.u0
    }

    /// The whole planned input sequence of the last solve.
    pub fn plan(&self) -> &[f64] {
        &self.solver.solution.x
    }
}

/// The sparse (non-condensed) formulation: variables
/// `(u_0, x_1, u_1, x_2, ..., u_{H-1}, x_H)`, dynamics as equality rows. Its
/// KKT system is banded, so Clarabel's sparse LDL costs grow linearly with
/// the horizon, where the condensed QP's dense KKT grows with its cube.
/// Stages may differ (time-varying MPC): [`SparseMpc::update_stages`]
/// rewrites the constraint values in place through index maps made at
/// set-up, so a step allocates nothing even when the model changes.
pub struct SparseMpc {
    nx: usize,
    nu: usize,
    ng: usize,
    horizon: usize,
    /// CSC position of every constraint entry, in generation order.
    a_pos: Vec<usize>,
    a_values: Vec<f64>,
    /// b = b_const + b_x * x0 (column-major b_x).
    b_const: Vec<f64>,
    b_x: Vec<f64>,
    b: Vec<f64>,
    solver: DefaultSolver<f64>,
    u0: Vec<f64>,
}

/// The sparse QP of an MPC, for Clarabel or any other QP solver:
/// `min 1/2 z'Pz  s.t.  A z + s = b(x0)`, the first `m_eq` rows equalities
/// (s = 0), the rest inequalities (s >= 0); `b(x0) = b_const + b_x x0`.
pub struct SparseQp {
    pub n: usize,
    pub m_eq: usize,
    /// Upper triangle.
    pub p: CscMatrix<f64>,
    pub a: CscMatrix<f64>,
    pub b_const: Vec<f64>,
    /// Column-major, `m x nx`.
    pub b_x: Vec<f64>,
}

fn check_stages(stages: &[StageModel]) -> Result<(usize, usize, usize), MpcError> {
    let first = stages.first().ok_or_else(|| MpcError::Dimensions("no stages".into()))?;
    let (nx, nu, ng) = (first.a.nrows(), first.b.ncols(), first.g.len());
    for (k, s) in stages.iter().enumerate() {
        let ok = s.a.nrows() == nx && s.a.ncols() == nx && s.b.nrows() == nx && s.b.ncols() == nu && s.c.len() == nx
            && s.gx.nrows() == ng && s.gx.ncols() == nx && s.gu.nrows() == ng && s.gu.ncols() == nu && s.g.len() == ng;
        if !ok {
            return Err(MpcError::Dimensions(format!("stage {k} has inconsistent matrix sizes")));
        }
    }
    Ok((nx, nu, ng))
}

/// Every entry of A, in a fixed order: `f(row, col, value)`.
fn for_each_a_entry(stages: &[StageModel], mut f: impl FnMut(usize, usize, f64)) {
    let h = stages.len();
    let (nx, nu, ng) = (stages[0].a.nrows(), stages[0].b.ncols(), stages[0].g.len());
    let block = nu + nx;
    let u_at = |k: usize| k * block;
    let x_at = |k: usize| k * block + nu; // x_{k+1}
    let m_eq = h * nx;
    for (k, st) in stages.iter().enumerate() {
        for i in 0..nx {
            let row = k * nx + i;
            f(row, x_at(k) + i, 1.0);
            for j in 0..nu {
                f(row, u_at(k) + j, -st.b[(i, j)]);
            }
            if k > 0 {
                for j in 0..nx {
                    f(row, x_at(k - 1) + j, -st.a[(i, j)]);
                }
            }
        }
        for r in 0..ng {
            let row = m_eq + k * ng + r;
            for j in 0..nu {
                f(row, u_at(k) + j, st.gu[(r, j)]);
            }
            if k > 0 {
                for j in 0..nx {
                    f(row, x_at(k - 1) + j, st.gx[(r, j)]);
                }
            }
        }
        for j in 0..nu {
            let row = m_eq + h * ng + 2 * (k * nu + j);
            f(row, u_at(k) + j, 1.0);
            f(row + 1, u_at(k) + j, -1.0);
        }
    }
}

/// The right-hand side: constant part and the map from the measured state.
fn fill_b(stages: &[StageModel], u_min: &[f64], u_max: &[f64], b_const: &mut [f64], b_x: &mut [f64]) {
    let h = stages.len();
    let (nx, nu, ng) = (stages[0].a.nrows(), stages[0].b.ncols(), stages[0].g.len());
    let m_eq = h * nx;
    let m = b_const.len();
    b_x.fill(0.0);
    for (k, st) in stages.iter().enumerate() {
        for i in 0..nx {
            let row = k * nx + i;
            b_const[row] = st.c[i];
            if k == 0 {
                for j in 0..nx {
                    b_x[j * m + row] = st.a[(i, j)];
                }
            }
        }
        for r in 0..ng {
            let row = m_eq + k * ng + r;
            b_const[row] = st.g[r];
            if k == 0 {
                for j in 0..nx {
                    b_x[j * m + row] = -st.gx[(r, j)];
                }
            }
        }
        for j in 0..nu {
            let at = if u_max.len() == nu { j } else { k * nu + j };
            let row = m_eq + h * ng + 2 * (k * nu + j);
            b_const[row] = u_max[at];
            b_const[row + 1] = -u_min[at];
        }
    }
}

fn cost_matrix(h: usize, nx: usize, nu: usize, cost: &MpcCost) -> CscMatrix<f64> {
    let block = nu + nx;
    let n = h * block;
    let mut pt = (vec![], vec![], vec![]);
    let mut push_p = |i: usize, j: usize, v: f64| {
        if i <= j {
            pt.0.push(i);
            pt.1.push(j);
            pt.2.push(2.0 * v);
        }
    };
    for k in 0..h {
        for i in 0..nu {
            for j in 0..nu {
                push_p(k * block + i, k * block + j, cost.r[(i, j)]);
            }
        }
        let w = if k + 1 == h { &cost.p } else { &cost.q };
        for i in 0..nx {
            for j in 0..nx {
                push_p(k * block + nu + i, k * block + nu + j, w[(i, j)]);
            }
        }
    }
    CscMatrix::new_from_triplets(n, n, pt.0, pt.1, pt.2)
}

/// Constraint matrix in CSC with the CSC position of every generated entry.
fn constraint_matrix(stages: &[StageModel], m: usize, n: usize) -> (CscMatrix<f64>, Vec<usize>) {
    let mut entries = vec![];
    for_each_a_entry(stages, |r, c, v| entries.push((r, c, v)));
    let mut order: Vec<usize> = (0..entries.len()).collect();
    order.sort_by_key(|&t| (entries[t].1, entries[t].0));
    let mut pos = vec![0; entries.len()];
    let mut colptr = vec![0; n + 1];
    let mut rowval = Vec::with_capacity(entries.len());
    let mut nzval = Vec::with_capacity(entries.len());
    for (k, &t) in order.iter().enumerate() {
        let (r, c, v) = entries[t];
        pos[t] = k;
        rowval.push(r);
        nzval.push(v);
        colptr[c + 1] += 1;
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    (CscMatrix::new(m, n, colptr, rowval, nzval), pos)
}

/// The sparse QP of an MPC with these stages (one per horizon step).
pub fn sparse_qp_stages(stages: &[StageModel], cost: &MpcCost, u_min: &[f64], u_max: &[f64]) -> Result<SparseQp, MpcError> {
    let (nx, nu, ng) = check_stages(stages)?;
    let h = stages.len();
    check_bounds(u_min, u_max, nu, h)?;
    let n = h * (nu + nx);
    let m_eq = h * nx;
    let m = m_eq + h * ng + 2 * h * nu;
    let p = cost_matrix(h, nx, nu, cost);
    let (a, _) = constraint_matrix(stages, m, n);
    let mut b_const = vec![0.0; m];
    let mut b_x = vec![0.0; m * nx];
    fill_b(stages, u_min, u_max, &mut b_const, &mut b_x);
    Ok(SparseQp { n, m_eq, p, a, b_const, b_x })
}

/// The sparse QP of a fixed-stage MPC over `horizon` steps.
pub fn sparse_qp(stage: &StageModel, cost: &MpcCost, u_min: &[f64], u_max: &[f64], horizon: usize) -> Result<SparseQp, MpcError> {
    if horizon == 0 {
        return Err(MpcError::Dimensions("horizon 0".into()));
    }
    sparse_qp_stages(&vec![stage.clone(); horizon], cost, u_min, u_max)
}

impl SparseMpc {
    /// Fixed stages.
    pub fn new(stage: StageModel, cost: MpcCost, u_min: Vec<f64>, u_max: Vec<f64>, settings: &MpcSettings) -> Result<Self, MpcError> {
        if settings.horizon == 0 {
            return Err(MpcError::Dimensions("horizon 0".into()));
        }
        Self::new_time_varying(&vec![stage; settings.horizon], cost, &u_min, &u_max, settings)
    }

    /// One stage model per horizon step; change them later with
    /// [`SparseMpc::update_stages`].
    pub fn new_time_varying(stages: &[StageModel], cost: MpcCost, u_min: &[f64], u_max: &[f64], settings: &MpcSettings) -> Result<Self, MpcError> {
        let (nx, nu, ng) = check_stages(stages)?;
        let h = stages.len();
        if h != settings.horizon {
            return Err(MpcError::Dimensions(format!("{h} stages for horizon {}", settings.horizon)));
        }
        check_bounds(u_min, u_max, nu, h)?;
        let n = h * (nu + nx);
        let m_eq = h * nx;
        let m = m_eq + h * ng + 2 * h * nu;
        let p = cost_matrix(h, nx, nu, &cost);
        let (a, a_pos) = constraint_matrix(stages, m, n);
        let mut b_const = vec![0.0; m];
        let mut b_x = vec![0.0; m * nx];
        fill_b(stages, u_min, u_max, &mut b_const, &mut b_x);
        let settings_cl = clarabel_settings(settings)?;
        let cones = [SupportedConeT::ZeroConeT(m_eq), SupportedConeT::NonnegativeConeT(m - m_eq)];
        let q = vec![0.0; n];
        let a_values = a.nzval.clone();
        let solver = DefaultSolver::new(&p, &q, &a, &b_const, &cones, settings_cl).map_err(|e| MpcError::Setup(format!("{e:?}")))?;
        Ok(SparseMpc { nx, nu, ng, horizon: h, a_pos, a_values, b: b_const.clone(), b_const, b_x, solver, u0: vec![0.0; nu] })
    }

    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// New stage models and input bounds (same sizes): values are written in
    /// place into the set-up's pattern, without allocation.
    pub fn update_stages(&mut self, stages: &[StageModel], u_min: &[f64], u_max: &[f64]) -> Result<(), MpcError> {
        let (nx, nu, ng) = check_stages(stages)?;
        if stages.len() != self.horizon || (nx, nu, ng) != (self.nx, self.nu, self.ng) {
            return Err(MpcError::Dimensions("stages do not match the set-up".into()));
        }
        check_bounds(u_min, u_max, nu, self.horizon)?;
        let mut t = 0;
        let (pos, values) = (&self.a_pos, &mut self.a_values);
        for_each_a_entry(stages, |_, _, v| {
            values[pos[t]] = v;
            t += 1;
        });
        fill_b(stages, u_min, u_max, &mut self.b_const, &mut self.b_x);
        self.solver.update_A(&self.a_values).map_err(|e| MpcError::Update(format!("{e:?}")))?;
        Ok(())
    }

    pub fn step(&mut self, x0: &[f64]) -> Result<MpcStep, MpcError> {
        let start = Instant::now();
        check_state(x0, self.nx)?;
        let m = self.b.len();
        self.b.copy_from_slice(&self.b_const);
        for (j, &x) in x0.iter().enumerate() {
            for i in 0..m {
                self.b[i] += self.b_x[j * m + i] * x;
            }
        }
        self.solver.update_b(&self.b).map_err(|e| MpcError::Update(format!("{e:?}")))?;
        Ok(solve_and_read(&mut self.solver, &mut self.u0, start))
    }

    pub fn input(&self) -> &[f64] {
        &self.u0
    }
}
