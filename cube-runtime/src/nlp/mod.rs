//! Sparse NLPs assembled from generated stage functions.
//!
//! A problem is described by what it means: variable blocks with bounds and
//! a guess, constraints `lower <= f(args) <= upper` where `f` is a generated
//! function and each argument is either a list of decision variables or a
//! constant, linear constraints, and costs. [`NlpBuilder::build`] computes
//! the global triplet structure of the constraint Jacobian and of the
//! Lagrangian's Hessian once, with a slot for every local nonzero; the
//! callbacks then only gather arguments, evaluate into preallocated buffers
//! and scatter into those slots (duplicates are summed by Ipopt).

use crate::function::{Evaluator, FunctionKind, FunctionSpec};
use crate::ipopt::{EvalError, NlpProblem};
use crate::model::ModelInfo;

mod error;

pub use error::BuildError;

/// A contiguous block of decision variables.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VarBlock {
    pub start: usize,
    pub len: usize,
}

impl VarBlock {
    pub fn indices(&self) -> Vec<usize> {
        (self.start..self.start + self.len).collect()
    }

    pub fn index(&self, k: usize) -> usize {
        assert!(k < self.len, "index {k} outside a block of {}", self.len);
        self.start + k
    }

    pub fn range(&self) -> std::ops::Range<usize> {
        self.start..self.start + self.len
    }
}

/// One argument of a function instance.
#[derive(Clone, Debug, PartialEq)]
pub enum Arg {
    /// Decision variables, by global index (need not be contiguous).
    Vars(Vec<usize>),
    /// A fixed value (parameters, a reference point).
    Const(Vec<f64>),
}

impl From<VarBlock> for Arg {
    fn from(b: VarBlock) -> Self {
        Arg::Vars(b.indices())
    }
}

/// Handle of an added constraint: where its kept rows are in `g`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConstraintRows {
    /// Global row of each local output row, `None` for rows left out
    /// because both bounds are infinite.
    pub rows: Vec<Option<usize>>,
}

struct Instance {
    evaluator: usize,
    jac_evaluator: usize,
    hess_evaluator: Option<usize>,
    /// Per input: variable indices or a constant, gathered into `inputs`.
    args: Vec<Arg>,
    /// Concatenated input values (scratch, filled per call).
    inputs: Vec<f64>,
    input_ranges: Vec<std::ops::Range<usize>>,
    /// Global row per local output nonzero (`None` = dropped row).
    row_of: Vec<Option<usize>>,
    /// Jacobian slot of each local Jacobian nonzero.
    jac_slot: Vec<Option<usize>>,
    /// Hessian slot of each local Hessian nonzero.
    hess_slot: Vec<Option<usize>>,
    /// Multiplier weights per output nonzero (scratch), and the cost weight.
    weights: Vec<f64>,
    cost_weight: f64,
    out: Vec<f64>,
    jac_values: Vec<f64>,
    hess_values: Vec<f64>,
}

impl Instance {
    fn gather(&mut self, x: &[f64]) {
        for (arg, range) in self.args.iter().zip(&self.input_ranges) {
            if let Arg::Vars(idx) = arg {
                for (dst, &i) in self.inputs[range.clone()].iter_mut().zip(idx) {
                    *dst = x[i];
                }
            }
        }
    }
}

/// Evaluators by function, shared by all instances of that function.
struct EvaluatorPool {
    evaluators: Vec<Evaluator>,
}

impl EvaluatorPool {
    fn index_of(&mut self, spec: &'static FunctionSpec) -> usize {
        if let Some(k) = self
            .evaluators
            .iter()
            .position(|e| std::ptr::eq(e.spec(), spec))
        {
            return k;
        }
        self.evaluators.push(Evaluator::new(spec));
        self.evaluators.len() - 1
    }

    fn eval(
        &mut self,
        k: usize,
        inputs: &[f64],
        ranges: &[std::ops::Range<usize>],
        out: &mut [f64],
    ) -> Result<(), EvalError> {
        self.evaluators[k]
            .eval_packed(inputs, ranges, None, out)
            .map_err(|e| EvalError::new(e.to_string()))
    }
}

/// Global variable (or `None` for a constant argument) of each column of
/// the Jacobian `jac` of `value`, i.e. of each entry of vertcat(wrt).
fn wrt_variables(value: &FunctionSpec, jac: &FunctionSpec, args: &[Arg]) -> Vec<Option<usize>> {
    let FunctionKind::Jacobian { wrt, .. } = jac.kind else {
        unreachable!("looked up as a Jacobian")
    };
    let mut var_of = Vec::new();
    for w in wrt {
        let k = value.input_index(w).expect("manifest checked wrt");
        match &args[k] {
            Arg::Vars(idx) => var_of.extend(idx.iter().map(|&i| Some(i))),
            Arg::Const(v) => var_of.extend(std::iter::repeat(None).take(v.len())),
        }
    }
    var_of
}

/// Builds a [`Nlp`]; see the module docs.
pub struct NlpBuilder {
    model: &'static ModelInfo,
    x_l: Vec<f64>,
    x_u: Vec<f64>,
    x0: Vec<f64>,
    g_l: Vec<f64>,
    g_u: Vec<f64>,
    pool: EvaluatorPool,
    constraints: Vec<Instance>,
    costs: Vec<Instance>,
    linear_rows: Vec<(usize, Vec<(usize, f64)>)>,
    linear_cost: Vec<(usize, f64)>,
}

impl NlpBuilder {
    pub fn new(model: &'static ModelInfo) -> Self {
        NlpBuilder {
            model,
            x_l: vec![],
            x_u: vec![],
            x0: vec![],
            g_l: vec![],
            g_u: vec![],
            pool: EvaluatorPool { evaluators: vec![] },
            constraints: vec![],
            costs: vec![],
            linear_rows: vec![],
            linear_cost: vec![],
        }
    }

    pub fn num_variables(&self) -> usize {
        self.x0.len()
    }

    pub fn num_constraints(&self) -> usize {
        self.g_l.len()
    }

    /// Add `len` variables, unbounded, with guess 0.
    pub fn add_variables(&mut self, len: usize) -> VarBlock {
        let start = self.x0.len();
        self.x_l
            .extend(std::iter::repeat(f64::NEG_INFINITY).take(len));
        self.x_u.extend(std::iter::repeat(f64::INFINITY).take(len));
        self.x0.extend(std::iter::repeat(0.0).take(len));
        VarBlock { start, len }
    }

    pub fn set_bounds(&mut self, index: usize, lower: f64, upper: f64) {
        self.x_l[index] = lower;
        self.x_u[index] = upper;
    }

    pub fn fix(&mut self, index: usize, value: f64) {
        self.set_bounds(index, value, value);
        self.x0[index] = value;
    }

    pub fn set_guess(&mut self, index: usize, value: f64) {
        self.x0[index] = value;
    }

    pub fn guess_mut(&mut self) -> &mut [f64] {
        &mut self.x0
    }

    pub fn bounds(&self, index: usize) -> (f64, f64) {
        (self.x_l[index], self.x_u[index])
    }

    fn instance(
        &mut self,
        role: &str,
        args: Vec<Arg>,
        with_hessian: bool,
    ) -> Result<Instance, BuildError> {
        let spec = self.model.function(role)?;
        let jac = self.model.function(&format!("{role}_jac")).map_err(|_| {
            BuildError::MissingDerivative {
                function: spec.name,
                kind: "Jacobian",
            }
        })?;
        let hess = match self.model.function(&format!("{role}_hess")) {
            Ok(h) => Some(h),
            Err(_) if !with_hessian => None,
            Err(_) => {
                return Err(BuildError::MissingDerivative {
                    function: spec.name,
                    kind: "Hessian",
                })
            }
        };
        if args.len() != spec.inputs.len() {
            return Err(BuildError::ArgumentCount {
                function: spec.name,
                expected: spec.inputs.len(),
                got: args.len(),
            });
        }
        let n = self.x0.len();
        let mut inputs = Vec::new();
        let mut input_ranges = Vec::new();
        for (arg, io) in args.iter().zip(spec.inputs) {
            let len = match arg {
                Arg::Vars(idx) => {
                    if let Some(&bad) = idx.iter().find(|&&i| i >= n) {
                        return Err(BuildError::VariableIndex { index: bad, n });
                    }
                    idx.len()
                }
                Arg::Const(v) => v.len(),
            };
            if len != io.len() {
                return Err(BuildError::ArgumentLength {
                    function: spec.name,
                    input: io.name,
                    expected: io.len(),
                    got: len,
                });
            }
            let start = inputs.len();
            match arg {
                Arg::Vars(_) => inputs.extend(std::iter::repeat(0.0).take(len)),
                Arg::Const(v) => inputs.extend_from_slice(v),
            }
            input_ranges.push(start..start + len);
        }
        let evaluator = self.pool.index_of(spec);
        let jac_evaluator = self.pool.index_of(jac);
        let hess_evaluator = hess.map(|h| self.pool.index_of(h));
        let n_out = spec.outputs[0].len();
        Ok(Instance {
            evaluator,
            jac_evaluator,
            hess_evaluator,
            args,
            inputs,
            input_ranges,
            row_of: vec![None; n_out],
            jac_slot: vec![],
            hess_slot: vec![],
            weights: vec![0.0; n_out],
            cost_weight: 0.0,
            out: vec![0.0; n_out],
            jac_values: vec![0.0; jac.outputs[0].len()],
            hess_values: vec![0.0; hess.map_or(0, |h| h.outputs[0].len())],
        })
    }

    /// `lower <= role(args) <= upper`, row-wise; rows with both bounds
    /// infinite are left out of the NLP.
    pub fn add_constraint(
        &mut self,
        role: &str,
        args: Vec<Arg>,
        lower: &[f64],
        upper: &[f64],
    ) -> Result<ConstraintRows, BuildError> {
        let mut inst = self.instance(role, args, true)?;
        let name = self.model.function(role)?.name;
        let n_out = inst.out.len();
        if lower.len() != n_out || upper.len() != n_out {
            return Err(BuildError::BoundsLength {
                function: name,
                expected: n_out,
                got: lower.len().min(upper.len()),
            });
        }
        for k in 0..n_out {
            let (l, u) = (lower[k], upper[k]);
            if l.is_nan() || u.is_nan() || l > u {
                return Err(BuildError::BadBounds {
                    what: format!("row of {name}"),
                    index: k,
                    lower: l,
                    upper: u,
                });
            }
            if l.is_finite() || u.is_finite() {
                inst.row_of[k] = Some(self.g_l.len());
                self.g_l.push(l);
                self.g_u.push(u);
            }
        }
        let rows = ConstraintRows {
            rows: inst.row_of.clone(),
        };
        self.constraints.push(inst);
        Ok(rows)
    }

    /// Add `weight * role(args)` (a scalar function) to the objective.
    pub fn add_cost(&mut self, role: &str, args: Vec<Arg>, weight: f64) -> Result<(), BuildError> {
        let mut inst = self.instance(role, args, true)?;
        inst.cost_weight = weight;
        self.costs.push(inst);
        Ok(())
    }

    /// `lower <= sum coef * x <= upper`.
    pub fn add_linear_constraint(
        &mut self,
        terms: Vec<(usize, f64)>,
        lower: f64,
        upper: f64,
    ) -> Result<usize, BuildError> {
        let n = self.x0.len();
        if let Some(&(bad, _)) = terms.iter().find(|(i, _)| *i >= n) {
            return Err(BuildError::VariableIndex { index: bad, n });
        }
        if lower.is_nan() || upper.is_nan() || lower > upper {
            return Err(BuildError::BadBounds {
                what: "linear constraint".into(),
                index: self.linear_rows.len(),
                lower,
                upper,
            });
        }
        let row = self.g_l.len();
        self.g_l.push(lower);
        self.g_u.push(upper);
        self.linear_rows.push((row, terms));
        Ok(row)
    }

    pub fn add_linear_cost(&mut self, index: usize, coef: f64) {
        self.linear_cost.push((index, coef));
    }

    /// Fix the structure: every triplet slot and index map is made here.
    pub fn build(mut self) -> Result<Nlp, BuildError> {
        for (k, (&l, &u)) in self.x_l.iter().zip(&self.x_u).enumerate() {
            if l.is_nan() || u.is_nan() || l > u {
                return Err(BuildError::BadBounds {
                    what: "variable".into(),
                    index: k,
                    lower: l,
                    upper: u,
                });
            }
        }
        let mut jac_rows = Vec::new();
        let mut jac_cols = Vec::new();
        let mut hess_rows = Vec::new();
        let mut hess_cols = Vec::new();
        let specs: Vec<&'static FunctionSpec> =
            self.pool.evaluators.iter().map(|e| e.spec()).collect();

        let mut layout = |inst: &mut Instance, with_jac: bool| {
            let jspec = specs[inst.jac_evaluator];
            let value_spec = specs[inst.evaluator];
            let var_of = wrt_variables(value_spec, jspec, &inst.args);
            // Output nonzero k -> local row index.
            let out_sp = value_spec.outputs[0].sparsity;
            let out_row_to_nz: Vec<Option<usize>> = {
                let mut m = vec![None; out_sp.nrow * out_sp.ncol];
                for (k, (i, j)) in out_sp.entries().enumerate() {
                    m[i + j * out_sp.nrow] = Some(k);
                }
                m
            };
            if with_jac {
                let jsp = jspec.outputs[0].sparsity;
                inst.jac_slot = jsp
                    .entries()
                    .map(|(r, c)| {
                        let nz = out_row_to_nz[r]?;
                        let row = inst.row_of[nz]?;
                        let col = var_of[c]?;
                        jac_rows.push(row as i32);
                        jac_cols.push(col as i32);
                        Some(jac_rows.len() - 1)
                    })
                    .collect();
            }
            if let Some(h) = inst.hess_evaluator {
                let hsp = specs[h].outputs[0].sparsity;
                inst.hess_slot = hsp
                    .entries()
                    .map(|(r, c)| {
                        let (a, b) = (var_of[r]?, var_of[c]?);
                        hess_rows.push(a.max(b) as i32);
                        hess_cols.push(a.min(b) as i32);
                        Some(hess_rows.len() - 1)
                    })
                    .collect();
            }
        };
        for inst in &mut self.constraints {
            layout(inst, true);
        }
        for inst in &mut self.costs {
            // A cost's single output is "row" 0 of nothing: keep its
            // gradient separately, by mapping the Jacobian's columns.
            inst.row_of = vec![None; inst.out.len()];
            layout(inst, false);
        }
        let mut cost_grad_cols = Vec::new();
        for inst in &self.costs {
            let jspec = specs[inst.jac_evaluator];
            let var_of = wrt_variables(specs[inst.evaluator], jspec, &inst.args);
            cost_grad_cols.push(
                jspec.outputs[0]
                    .sparsity
                    .entries()
                    .map(|(_, c)| var_of[c])
                    .collect::<Vec<_>>(),
            );
        }
        let mut linear_slots = Vec::new();
        for (row, terms) in &self.linear_rows {
            for &(col, _) in terms {
                jac_rows.push(*row as i32);
                jac_cols.push(col as i32);
                linear_slots.push(jac_rows.len() - 1);
            }
        }
        Ok(Nlp {
            x_l: self.x_l,
            x_u: self.x_u,
            x0: self.x0,
            g_l: self.g_l,
            g_u: self.g_u,
            pool: self.pool,
            constraints: self.constraints,
            costs: self.costs,
            cost_grad_cols,
            linear_rows: self.linear_rows,
            linear_slots,
            linear_cost: self.linear_cost,
            jac_rows,
            jac_cols,
            hess_rows,
            hess_cols,
        })
    }
}

/// A built NLP: fixed structure, evaluated through preallocated buffers.
pub struct Nlp {
    x_l: Vec<f64>,
    x_u: Vec<f64>,
    x0: Vec<f64>,
    g_l: Vec<f64>,
    g_u: Vec<f64>,
    pool: EvaluatorPool,
    constraints: Vec<Instance>,
    costs: Vec<Instance>,
    cost_grad_cols: Vec<Vec<Option<usize>>>,
    linear_rows: Vec<(usize, Vec<(usize, f64)>)>,
    linear_slots: Vec<usize>,
    linear_cost: Vec<(usize, f64)>,
    jac_rows: Vec<i32>,
    jac_cols: Vec<i32>,
    hess_rows: Vec<i32>,
    hess_cols: Vec<i32>,
}

impl Nlp {
    pub fn guess(&self) -> &[f64] {
        &self.x0
    }

    pub fn set_guess(&mut self, x0: &[f64]) {
        self.x0.copy_from_slice(x0);
    }

    pub fn variable_bounds(&self) -> (&[f64], &[f64]) {
        (&self.x_l, &self.x_u)
    }

    pub fn constraint_bounds(&self) -> (&[f64], &[f64]) {
        (&self.g_l, &self.g_u)
    }

    /// Change the bounds of constraint rows in place (e.g. a continuation
    /// in a relaxation parameter); the structure is unchanged.
    pub fn set_constraint_bounds(&mut self, row: usize, lower: f64, upper: f64) {
        self.g_l[row] = lower;
        self.g_u[row] = upper;
    }

    pub fn set_variable_bounds(&mut self, index: usize, lower: f64, upper: f64) {
        self.x_l[index] = lower;
        self.x_u[index] = upper;
    }

    /// Worst violation of the variable bounds by `x`.
    pub fn bound_violation(&self, x: &[f64]) -> f64 {
        x.iter()
            .zip(self.x_l.iter().zip(&self.x_u))
            .map(|(&v, (&l, &u))| (l - v).max(v - u).max(0.0))
            .fold(0.0, f64::max)
    }

    /// Worst violation of the constraint bounds by `g`.
    pub fn constraint_violation(&self, g: &[f64]) -> f64 {
        g.iter()
            .zip(self.g_l.iter().zip(&self.g_u))
            .map(|(&v, (&l, &u))| (l - v).max(v - u).max(0.0))
            .fold(0.0, f64::max)
    }
}

fn finite(values: &[f64], what: &str) -> Result<(), EvalError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(EvalError::new(format!("{what}: non-finite value")))
    }
}

impl NlpProblem for Nlp {
    fn num_variables(&self) -> usize {
        self.x0.len()
    }

    fn num_constraints(&self) -> usize {
        self.g_l.len()
    }

    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        x_l.copy_from_slice(&self.x_l);
        x_u.copy_from_slice(&self.x_u);
        g_l.copy_from_slice(&self.g_l);
        g_u.copy_from_slice(&self.g_u);
    }

    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x0);
    }

    fn jacobian_nnz(&self) -> usize {
        self.jac_rows.len()
    }

    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows.copy_from_slice(&self.jac_rows);
        cols.copy_from_slice(&self.jac_cols);
    }

    fn hessian_nnz(&self) -> usize {
        self.hess_rows.len()
    }

    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows.copy_from_slice(&self.hess_rows);
        cols.copy_from_slice(&self.hess_cols);
    }

    fn objective(&mut self, x: &[f64], _new_x: bool) -> Result<f64, EvalError> {
        let mut f: f64 = self.linear_cost.iter().map(|&(i, c)| c * x[i]).sum();
        for inst in &mut self.costs {
            inst.gather(x);
            self.pool.eval(
                inst.evaluator,
                &inst.inputs,
                &inst.input_ranges,
                &mut inst.out,
            )?;
            f += inst.cost_weight * inst.out[0];
        }
        if !f.is_finite() {
            return Err(EvalError::new("objective: non-finite value"));
        }
        Ok(f)
    }

    fn gradient(&mut self, x: &[f64], _new_x: bool, grad: &mut [f64]) -> Result<(), EvalError> {
        grad.fill(0.0);
        for &(i, c) in &self.linear_cost {
            grad[i] += c;
        }
        for (inst, cols) in self.costs.iter_mut().zip(&self.cost_grad_cols) {
            inst.gather(x);
            self.pool.eval(
                inst.jac_evaluator,
                &inst.inputs,
                &inst.input_ranges,
                &mut inst.jac_values,
            )?;
            for (v, col) in inst.jac_values.iter().zip(cols) {
                if let Some(c) = col {
                    grad[*c] += inst.cost_weight * v;
                }
            }
        }
        finite(grad, "objective gradient")
    }

    fn constraints(&mut self, x: &[f64], _new_x: bool, g: &mut [f64]) -> Result<(), EvalError> {
        for inst in &mut self.constraints {
            inst.gather(x);
            self.pool.eval(
                inst.evaluator,
                &inst.inputs,
                &inst.input_ranges,
                &mut inst.out,
            )?;
            for (v, row) in inst.out.iter().zip(&inst.row_of) {
                if let Some(r) = row {
                    g[*r] = *v;
                }
            }
        }
        for (row, terms) in &self.linear_rows {
            g[*row] = terms.iter().map(|&(i, c)| c * x[i]).sum();
        }
        finite(g, "constraints")
    }

    fn jacobian_values(
        &mut self,
        x: &[f64],
        _new_x: bool,
        values: &mut [f64],
    ) -> Result<(), EvalError> {
        for inst in &mut self.constraints {
            inst.gather(x);
            self.pool.eval(
                inst.jac_evaluator,
                &inst.inputs,
                &inst.input_ranges,
                &mut inst.jac_values,
            )?;
            for (v, slot) in inst.jac_values.iter().zip(&inst.jac_slot) {
                if let Some(s) = slot {
                    values[*s] = *v;
                }
            }
        }
        let mut k = 0;
        for (_, terms) in &self.linear_rows {
            for &(_, c) in terms {
                values[self.linear_slots[k]] = c;
                k += 1;
            }
        }
        finite(values, "constraint Jacobian")
    }

    fn hessian_values(
        &mut self,
        x: &[f64],
        _new_x: bool,
        obj_factor: f64,
        lambda: &[f64],
        _new_lambda: bool,
        values: &mut [f64],
    ) -> Result<(), EvalError> {
        values.fill(0.0);
        let pool = &mut self.pool;
        let mut run = |inst: &mut Instance, values: &mut [f64]| -> Result<(), EvalError> {
            let Some(h) = inst.hess_evaluator else {
                return Ok(());
            };
            if inst.weights.iter().all(|&w| w == 0.0) {
                return Ok(());
            }
            inst.gather(x);
            // The Hessian takes the weights as its last input.
            pool.evaluators[h]
                .eval_packed(&inst.inputs, &inst.input_ranges, Some(&inst.weights), &mut inst.hess_values)
                .map_err(|e| EvalError::new(e.to_string()))?;
            for (v, slot) in inst.hess_values.iter().zip(&inst.hess_slot) {
                if let Some(s) = slot {
                    values[*s] += *v;
                }
            }
            Ok(())
        };
        for inst in &mut self.constraints {
            for (w, row) in inst.weights.iter_mut().zip(&inst.row_of) {
                *w = row.map_or(0.0, |r| lambda[r]);
            }
            run(inst, values)?;
        }
        for inst in &mut self.costs {
            inst.weights[0] = obj_factor * inst.cost_weight;
            run(inst, values)?;
        }
        finite(values, "Lagrangian Hessian")
    }
}
