//! Calling CasADi-generated C functions safely.
//!
//! A [`FunctionSpec`] is what the manifest says about one generated function
//! (emitted as a `static` by `cube-gen`), together with the C entry points.
//! An [`Evaluator`] owns the work buffers of one instance, so two evaluators
//! of the same function can run on two threads; nothing is global.

use std::fmt;
use std::os::raw::c_int;

use crate::sparsity::{casadi_compressed_from_ptr, Sparsity};

/// `casadi_int` as the generator is told to emit it (`long long int`).
pub type CasadiInt = i64;

pub type EvalFn = unsafe extern "C" fn(
    arg: *const *const f64,
    res: *const *mut f64,
    iw: *mut CasadiInt,
    w: *mut f64,
    mem: c_int,
) -> c_int;
pub type WorkFn = unsafe extern "C" fn(
    sz_arg: *mut CasadiInt,
    sz_res: *mut CasadiInt,
    sz_iw: *mut CasadiInt,
    sz_w: *mut CasadiInt,
) -> c_int;
pub type SparsityFn = unsafe extern "C" fn(i: CasadiInt) -> *const CasadiInt;
pub type CountFn = unsafe extern "C" fn() -> CasadiInt;

/// The C entry points of one generated function.
#[derive(Clone, Copy)]
pub struct CEntryPoints {
    pub eval: EvalFn,
    pub work: WorkFn,
    pub n_in: CountFn,
    pub n_out: CountFn,
    pub sparsity_in: SparsityFn,
    pub sparsity_out: SparsityFn,
}

/// One input or output: its name and pattern.
#[derive(Clone, Copy, Debug)]
pub struct IoSpec {
    pub name: &'static str,
    pub sparsity: Sparsity,
}

impl IoSpec {
    /// Number of values passed for this argument (its structural nonzeros).
    pub fn len(&self) -> usize {
        self.sparsity.nnz()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Sizes of the argument/result pointer arrays and work vectors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WorkSizes {
    pub sz_arg: usize,
    pub sz_res: usize,
    pub sz_iw: usize,
    pub sz_w: usize,
}

/// What a function computes relative to the others of its model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FunctionKind {
    /// A plain value.
    Value,
    /// `d of / d vertcat(wrt)`, with the inputs of `of`.
    Jacobian {
        of: &'static str,
        wrt: &'static [&'static str],
    },
    /// `tril(d^2 (weights . of) / d vertcat(wrt)^2)`, with the inputs of `of`
    /// followed by `weights`.
    Hessian {
        of: &'static str,
        wrt: &'static [&'static str],
    },
}

/// Everything known at build time about one generated function.
///
/// Only [`FunctionSpec::new`], which is `unsafe`, makes one: an
/// [`Evaluator`] trusts the sizes and patterns to be those of the C code.
pub struct FunctionSpec {
    /// C symbol name, e.g. `cube2d_defect_sie`.
    pub name: &'static str,
    /// Name without the model prefix, e.g. `defect_sie`.
    pub role: &'static str,
    pub doc: &'static str,
    pub kind: FunctionKind,
    pub inputs: &'static [IoSpec],
    pub outputs: &'static [IoSpec],
    pub work: WorkSizes,
    c: CEntryPoints,
}

impl fmt::Debug for FunctionSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FunctionSpec")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .field("inputs", &self.inputs)
            .field("outputs", &self.outputs)
            .finish()
    }
}

/// A mismatch between the manifest and the compiled C code: stale bindings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpecMismatch {
    pub function: &'static str,
    pub what: String,
}

impl fmt::Display for SpecMismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "generated function {} does not match its manifest: {} (regenerate the model and rebuild)",
            self.function, self.what
        )
    }
}

impl std::error::Error for SpecMismatch {}

impl FunctionSpec {
    /// # Safety
    ///
    /// `work`, `inputs` and `outputs` must be the work sizes and the
    /// sparsity patterns of the C function behind `c` (as `cube-gen` writes
    /// them from the manifest of the same generation): [`Evaluator::eval`]
    /// hands the C code buffers of exactly these sizes. [`FunctionSpec::verify`]
    /// checks them against the compiled code.
    #[allow(clippy::too_many_arguments)]
    pub const unsafe fn new(
        name: &'static str,
        role: &'static str,
        doc: &'static str,
        kind: FunctionKind,
        inputs: &'static [IoSpec],
        outputs: &'static [IoSpec],
        work: WorkSizes,
        c: CEntryPoints,
    ) -> FunctionSpec {
        FunctionSpec { name, role, doc, kind, inputs, outputs, work, c }
    }

    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|io| io.name == name)
    }

    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|io| io.name == name)
    }

    /// Total length of the inputs a derivative is taken with respect to.
    pub fn wrt_len(&self, wrt: &[&str]) -> usize {
        wrt.iter()
            .map(|w| self.input_index(w).map_or(0, |i| self.inputs[i].len()))
            .sum()
    }

    /// Cross-check the C side (`*_work`, `*_n_in`, `*_sparsity_in/out`)
    /// against what the manifest said when the bindings were generated.
    pub fn verify(&self) -> Result<(), SpecMismatch> {
        let err = |what: String| SpecMismatch {
            function: self.name,
            what,
        };
        let (mut a, mut r, mut iw, mut w) = (0, 0, 0, 0);
        // SAFETY: the generated *_work only writes through the four pointers.
        let rc = unsafe { (self.c.work)(&mut a, &mut r, &mut iw, &mut w) };
        if rc != 0 {
            return Err(err(format!("*_work returned {rc}")));
        }
        let c_sizes = WorkSizes {
            sz_arg: a as usize,
            sz_res: r as usize,
            sz_iw: iw as usize,
            sz_w: w as usize,
        };
        if c_sizes != self.work {
            return Err(err(format!(
                "work sizes: C {c_sizes:?}, manifest {:?}",
                self.work
            )));
        }
        // SAFETY: plain getters without arguments.
        let (n_in, n_out) = unsafe { ((self.c.n_in)(), (self.c.n_out)()) };
        if n_in as usize != self.inputs.len() || n_out as usize != self.outputs.len() {
            return Err(err(format!(
                "C has {n_in} inputs / {n_out} outputs, manifest {} / {}",
                self.inputs.len(),
                self.outputs.len()
            )));
        }
        for (k, io) in self.inputs.iter().enumerate() {
            io.sparsity
                .validate()
                .map_err(|e| err(format!("input {}: {e}", io.name)))?;
            // SAFETY: k < n_in; the C side returns a static array.
            let c = unsafe { casadi_compressed_from_ptr((self.c.sparsity_in)(k as CasadiInt)) };
            if !io.sparsity.matches_casadi(&c) {
                return Err(err(format!("sparsity of input {}", io.name)));
            }
        }
        for (k, io) in self.outputs.iter().enumerate() {
            io.sparsity
                .validate()
                .map_err(|e| err(format!("output {}: {e}", io.name)))?;
            // SAFETY: k < n_out; the C side returns a static array.
            let c = unsafe { casadi_compressed_from_ptr((self.c.sparsity_out)(k as CasadiInt)) };
            if !io.sparsity.matches_casadi(&c) {
                return Err(err(format!("sparsity of output {}", io.name)));
            }
        }
        Ok(())
    }
}

/// Why an evaluation did not happen or failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EvalError {
    ArgumentCount {
        function: &'static str,
        inputs: usize,
        outputs: usize,
        expected: (usize, usize),
    },
    InputLength {
        function: &'static str,
        input: &'static str,
        expected: usize,
        got: usize,
    },
    OutputLength {
        function: &'static str,
        output: &'static str,
        expected: usize,
        got: usize,
    },
    /// The generated code returned a nonzero status.
    Failed { function: &'static str, code: i32 },
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EvalError::ArgumentCount {
                function,
                inputs,
                outputs,
                expected,
            } => write!(
                f,
                "{function}: called with {inputs} inputs and {outputs} outputs, expects {} and {}",
                expected.0, expected.1
            ),
            EvalError::InputLength {
                function,
                input,
                expected,
                got,
            } => {
                write!(
                    f,
                    "{function}: input {input} has {got} values, expects {expected}"
                )
            }
            EvalError::OutputLength {
                function,
                output,
                expected,
                got,
            } => {
                write!(
                    f,
                    "{function}: output {output} has room for {got} values, needs {expected}"
                )
            }
            EvalError::Failed { function, code } => {
                write!(f, "{function}: evaluation failed with code {code}")
            }
        }
    }
}

impl std::error::Error for EvalError {}

/// Per-instance work buffers for one generated function.
///
/// Creating one allocates; [`Evaluator::eval`] never does.
pub struct Evaluator {
    spec: &'static FunctionSpec,
    arg: Vec<*const f64>,
    res: Vec<*mut f64>,
    iw: Vec<CasadiInt>,
    w: Vec<f64>,
}

// SAFETY: the pointer arrays are scratch space, filled from borrowed slices at
// the start of every call and never dereferenced outside it.
unsafe impl Send for Evaluator {}

impl Evaluator {
    pub fn new(spec: &'static FunctionSpec) -> Self {
        let n_arg = spec.work.sz_arg.max(spec.inputs.len());
        let n_res = spec.work.sz_res.max(spec.outputs.len());
        Evaluator {
            spec,
            arg: vec![std::ptr::null(); n_arg],
            res: vec![std::ptr::null_mut(); n_res],
            iw: vec![0; spec.work.sz_iw],
            w: vec![0.0; spec.work.sz_w],
        }
    }

    pub fn spec(&self) -> &'static FunctionSpec {
        self.spec
    }

    /// Evaluate a single-output function whose inputs lie in `data` at
    /// `ranges`, one range per input, followed by `last` as the final input
    /// if given (a Hessian's weights). For callers that keep their inputs
    /// packed in one buffer: no slice of slices, no allocation, any number
    /// of inputs.
    pub fn eval_packed(&mut self, data: &[f64], ranges: &[std::ops::Range<usize>], last: Option<&[f64]>, output: &mut [f64]) -> Result<(), EvalError> {
        let spec = self.spec;
        let n_in = ranges.len() + usize::from(last.is_some());
        if n_in != spec.inputs.len() || spec.outputs.len() != 1 {
            return Err(EvalError::ArgumentCount { function: spec.name, inputs: n_in, outputs: 1, expected: (spec.inputs.len(), spec.outputs.len()) });
        }
        let slices = ranges.iter().map(|r| data.get(r.clone())).chain(last.map(Some));
        for (k, (x, io)) in slices.zip(spec.inputs).enumerate() {
            let x = x.ok_or(EvalError::InputLength { function: spec.name, input: io.name, expected: io.len(), got: 0 })?;
            if x.len() != io.len() {
                return Err(EvalError::InputLength { function: spec.name, input: io.name, expected: io.len(), got: x.len() });
            }
            self.arg[k] = x.as_ptr();
        }
        let io = &spec.outputs[0];
        if output.len() != io.len() {
            return Err(EvalError::OutputLength { function: spec.name, output: io.name, expected: io.len(), got: output.len() });
        }
        self.res[0] = output.as_mut_ptr();
        self.call()
    }

    /// Evaluate: one slice per input (its nonzeros) and per output.
    pub fn eval(&mut self, inputs: &[&[f64]], outputs: &mut [&mut [f64]]) -> Result<(), EvalError> {
        let spec = self.spec;
        if inputs.len() != spec.inputs.len() || outputs.len() != spec.outputs.len() {
            return Err(EvalError::ArgumentCount {
                function: spec.name,
                inputs: inputs.len(),
                outputs: outputs.len(),
                expected: (spec.inputs.len(), spec.outputs.len()),
            });
        }
        for (k, (x, io)) in inputs.iter().zip(spec.inputs).enumerate() {
            if x.len() != io.len() {
                return Err(EvalError::InputLength {
                    function: spec.name,
                    input: io.name,
                    expected: io.len(),
                    got: x.len(),
                });
            }
            self.arg[k] = x.as_ptr();
        }
        for (k, (y, io)) in outputs.iter_mut().zip(spec.outputs).enumerate() {
            if y.len() != io.len() {
                return Err(EvalError::OutputLength {
                    function: spec.name,
                    output: io.name,
                    expected: io.len(),
                    got: y.len(),
                });
            }
            self.res[k] = y.as_mut_ptr();
        }
        self.call()
    }

    /// Run the C function on the pointers set by the caller.
    fn call(&mut self) -> Result<(), EvalError> {
        let spec = self.spec;
        // SAFETY: the callers set one argument pointer per input and one
        // result pointer per output, each to exactly the declared number of
        // nonzeros; iw / w have the sizes the C code asked for
        // (FunctionSpec::new's contract).
        let code = unsafe {
            (spec.c.eval)(
                self.arg.as_ptr(),
                self.res.as_ptr(),
                self.iw.as_mut_ptr(),
                self.w.as_mut_ptr(),
                0,
            )
        };
        self.arg.fill(std::ptr::null());
        self.res.fill(std::ptr::null_mut());
        if code != 0 {
            return Err(EvalError::Failed {
                function: spec.name,
                code,
            });
        }
        Ok(())
    }
}
