//! Why an NLP could not be built, named by the block or constraint at fault.

use std::fmt;

use crate::model::UnknownFunction;

#[derive(Clone, Debug, PartialEq)]
pub enum BuildError {
    Function(UnknownFunction),
    MissingDerivative {
        function: &'static str,
        kind: &'static str,
    },
    ArgumentCount {
        function: &'static str,
        expected: usize,
        got: usize,
    },
    ArgumentLength {
        function: &'static str,
        input: &'static str,
        expected: usize,
        got: usize,
    },
    BoundsLength {
        function: &'static str,
        expected: usize,
        got: usize,
    },
    VariableIndex {
        index: usize,
        n: usize,
    },
    BadBounds {
        what: String,
        index: usize,
        lower: f64,
        upper: f64,
    },
    /// A problem's boundary conditions do not fit its model.
    BadProblem(String),
    /// The solve would need more memory than the machine has available.
    TooLarge { knots: usize, estimate_bytes: f64, available_bytes: f64 },
}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BuildError::Function(e) => write!(f, "{e}"),
            BuildError::MissingDerivative { function, kind } => {
                write!(f, "{function} has no generated {kind}")
            }
            BuildError::ArgumentCount {
                function,
                expected,
                got,
            } => write!(f, "{function}: {got} arguments given, {expected} expected"),
            BuildError::ArgumentLength {
                function,
                input,
                expected,
                got,
            } => {
                write!(
                    f,
                    "{function}: argument {input} has {got} entries, {expected} expected"
                )
            }
            BuildError::BoundsLength {
                function,
                expected,
                got,
            } => write!(f, "{function}: {got} bounds given for {expected} rows"),
            BuildError::BadProblem(e) => write!(f, "the problem does not fit the model: {e}"),
            BuildError::TooLarge { knots, estimate_bytes, available_bytes } => write!(
                f,
                "invalid `knots`: N = {knots} needs about {:.1} GB to solve (measured: about {:.0} kB per interval of this transcription), \
                 more than the {:.1} GB this machine has available; use fewer knots",
                estimate_bytes / 1e9,
                estimate_bytes / 1e3 / *knots as f64,
                available_bytes / 1e9
            ),
            BuildError::VariableIndex { index, n } => {
                write!(f, "variable index {index} out of range (n = {n})")
            }
            BuildError::BadBounds {
                what,
                index,
                lower,
                upper,
            } => {
                write!(
                    f,
                    "{what} {index}: lower bound {lower} above upper bound {upper} (or NaN)"
                )
            }
        }
    }
}

impl std::error::Error for BuildError {}

impl From<UnknownFunction> for BuildError {
    fn from(e: UnknownFunction) -> Self {
        BuildError::Function(e)
    }
}
