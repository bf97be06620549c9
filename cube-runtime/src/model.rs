//! What a generated model exposes to the runtime.
//!
//! The runtime drives any model through [`ModelInfo`]: its dimensions, names,
//! physical parameters and generated functions, looked up by role
//! (`"defect_sie"`, `"contact_jacobian"`, ...). Look-ups happen once, when a
//! solver is set up, never inside a callback.

use std::fmt;

use crate::function::{Evaluator, FunctionSpec, SpecMismatch};

/// A physical parameter: a runtime input of every generated function.
#[derive(Clone, Copy, Debug)]
pub struct ParamSpec {
    pub name: &'static str,
    pub default: f64,
    pub doc: &'static str,
    pub lower: f64,
    pub lower_inclusive: bool,
    /// `f64::INFINITY` when unbounded.
    pub upper: f64,
}

impl ParamSpec {
    pub fn allowed_range(&self) -> String {
        let open = if self.lower_inclusive && self.lower.is_finite() { '[' } else { '(' };
        let lower = if self.lower.is_finite() { crate::fmt_number(self.lower) } else { "-inf".into() };
        if self.upper.is_finite() {
            format!("{open}{lower}, {}]", crate::fmt_number(self.upper))
        } else {
            format!("{open}{lower}, inf)")
        }
    }

    pub fn check(&self, value: f64) -> Result<(), ParamError> {
        let above = if self.lower_inclusive {
            value >= self.lower
        } else {
            value > self.lower
        };
        if value.is_finite() && above && value <= self.upper {
            Ok(())
        } else {
            Err(ParamError::OutOfRange {
                name: self.name,
                value,
                allowed: self.allowed_range(),
            })
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum ParamError {
    OutOfRange {
        name: &'static str,
        value: f64,
        allowed: String,
    },
    Unknown {
        name: String,
        known: Vec<&'static str>,
        /// The model and its source file, where the parameter would be declared.
        model: &'static str,
        model_file: &'static str,
    },
    Length {
        expected: usize,
        got: usize,
    },
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamError::OutOfRange {
                name,
                value,
                allowed,
            } => {
                write!(
                    f,
                    "parameter {name} = {} is outside the allowed range {allowed}",
                    crate::fmt_number(*value)
                )
            }
            ParamError::Unknown { name, known, model, model_file } => {
                write!(f, "model {model} ({model_file}) has no parameter {name:?}; its parameters are {}", known.join(", "))
            }
            ParamError::Length { expected, got } => {
                write!(f, "parameter vector has {got} entries, expected {expected}")
            }
        }
    }
}

impl std::error::Error for ParamError {}

/// Sizes of a planar contact model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dimensions {
    /// Generalized coordinates (= velocities).
    pub nq: usize,
    /// States, `2 nq`: coordinates then velocities.
    pub nx: usize,
    pub nu: usize,
    pub n_contacts: usize,
    /// Contact force components, `(tangential, normal)` per contact.
    pub n_forces: usize,
    /// Maximal-dissipation slacks `(lp, lm, gamma)` per contact.
    pub n_slacks: usize,
}

/// How a [`Shape`] of a model's drawing is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeKind {
    /// A closed outline through its points.
    Polygon,
    /// A segment from its first point to its second.
    Line,
    /// Centre (its one point), then radius and the world angle of a spoke.
    Circle,
}

/// One shape of the generated `drawing` function's output, which stacks
/// every shape's values: `points` (x, y) pairs from `offset`, then for a
/// circle its radius and spoke angle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shape {
    pub name: &'static str,
    pub kind: ShapeKind,
    pub points: usize,
    pub offset: usize,
}

impl Shape {
    /// Values the shape takes in the `drawing` output.
    pub fn len(&self) -> usize {
        2 * self.points + if self.kind == ShapeKind::Circle { 2 } else { 0 }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// An input that is a brake on a joint, not a motor. Trajectory
/// optimization treats the input as the brake's torque (kept dissipative
/// by the model's `brake_power` rows, within the capacity); the simulator
/// as the commanded capacity `0 <= c <= capacity`; linear controllers
/// leave it at zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Brake {
    pub input: usize,
    /// The parameter that is the most the brake holds.
    pub capacity_param: usize,
}

/// Everything the runtime needs to know about a generated model.
#[derive(Debug)]
pub struct ModelInfo {
    pub name: &'static str,
    /// The model's source, relative to the project root
    /// (`modelgen/models/NAME.py`): where an edit happens.
    pub model_file: &'static str,
    /// Index of the parameter that is the ground friction coefficient.
    pub friction_param: usize,
    /// What `drawing` computes (empty: the model has no drawing).
    pub drawing: &'static [Shape],
    /// The inputs that are brakes (empty: every input is a motor).
    pub brakes: &'static [Brake],
    pub casadi_version: &'static str,
    /// Hash of the generator sources the code was generated from.
    pub source_hash: &'static str,
    pub dims: Dimensions,
    pub coordinate_names: &'static [&'static str],
    /// The coordinates that are angles (indices into q, ascending): the
    /// same pose recurs every 2 pi in each (the model file's `angles`).
    pub angles: &'static [usize],
    pub state_names: &'static [&'static str],
    pub input_names: &'static [&'static str],
    pub contact_names: &'static [&'static str],
    pub force_names: &'static [&'static str],
    pub slack_names: &'static [&'static str],
    pub params: &'static [ParamSpec],
    pub functions: &'static [&'static FunctionSpec],
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownFunction {
    pub model: &'static str,
    pub role: String,
}

impl fmt::Display for UnknownFunction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "model {} has no generated function {:?}",
            self.model, self.role
        )
    }
}

impl std::error::Error for UnknownFunction {}

impl ModelInfo {
    /// A generated function by role (`"defect_sie"`) or full C name.
    pub fn function(&self, role: &str) -> Result<&'static FunctionSpec, UnknownFunction> {
        self.functions
            .iter()
            .copied()
            .find(|f| f.role == role || f.name == role)
            .ok_or_else(|| UnknownFunction {
                model: self.name,
                role: role.to_string(),
            })
    }

    /// Whether input `i` is a brake.
    pub fn is_brake(&self, i: usize) -> bool {
        self.brakes.iter().any(|b| b.input == i)
    }

    pub fn evaluator(&self, role: &str) -> Result<Evaluator, UnknownFunction> {
        self.function(role).map(Evaluator::new)
    }

    pub fn default_params(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.default).collect()
    }

    /// A coordinate's index by name; the error names the model file and
    /// the coordinates it has.
    pub fn coordinate(&self, name: &str) -> Result<usize, String> {
        self.coordinate_names.iter().position(|c| *c == name).ok_or_else(|| {
            format!("model {} ({}) has no coordinate {name:?}; it has {}", self.name, self.model_file, self.coordinate_names.join(", "))
        })
    }

    /// Whether coordinate `i` is an angle.
    pub fn is_angle(&self, i: usize) -> bool {
        self.angles.contains(&i)
    }

    /// A state's index by name (`"theta"`, `"thetad"`), like
    /// [`coordinate`](Self::coordinate).
    pub fn state(&self, name: &str) -> Result<usize, String> {
        self.state_names.iter().position(|c| *c == name).ok_or_else(|| {
            format!("model {} ({}) has no state {name:?}; it has {}", self.name, self.model_file, self.state_names.join(", "))
        })
    }

    /// A contact's index by name, like [`coordinate`](Self::coordinate).
    pub fn contact(&self, name: &str) -> Result<usize, String> {
        self.contact_names.iter().position(|c| *c == name).ok_or_else(|| {
            format!("model {} ({}) has no contact {name:?}; it has {}", self.name, self.model_file, self.contact_names.join(", "))
        })
    }

    pub fn param_index(&self, name: &str) -> Result<usize, ParamError> {
        self.params
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| ParamError::Unknown {
                name: name.to_string(),
                known: self.params.iter().map(|p| p.name).collect(),
                model: self.name,
                model_file: self.model_file,
            })
    }

    pub fn validate_params(&self, values: &[f64]) -> Result<(), ParamError> {
        if values.len() != self.params.len() {
            return Err(ParamError::Length {
                expected: self.params.len(),
                got: values.len(),
            });
        }
        self.params
            .iter()
            .zip(values)
            .try_for_each(|(spec, &v)| spec.check(v))
    }

    /// Cross-check every function's C side against the manifest.
    pub fn verify(&self) -> Result<(), SpecMismatch> {
        self.functions.iter().try_for_each(|f| f.verify())
    }
}

/// Implemented by the bindings `cube-gen` writes for each model.
pub trait Model {
    fn info() -> &'static ModelInfo;
}
