//! Why a closed-loop run could not be set up or run.

/// Why a closed-loop run could not be set up or run: the configuration's
/// field at fault with its allowed range, what the model's problem
/// definitions lack (and what they offer), a reference that did not
/// converge or does not fit, or the message of the part that refused (the
/// model's task, a controller, the plant, a problem).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// A field of the configuration is outside its allowed range, or names
    /// what the model does not have.
    #[error("invalid `{field}`: {reason}")]
    Invalid { field: String, reason: String },
    /// A model, problem or task the run needs is not there.
    #[error(transparent)]
    Lookup(#[from] crate::control::task::LookupError),
    /// The model's problem definitions do not offer this run.
    #[error("model {model} has no {run}; it offers {offers}")]
    NotOffered { model: &'static str, run: &'static str, offers: String },
    /// A trajectory optimization the run needs did not converge.
    #[error("the {what} did not converge: {status} {residuals}")]
    NotConverged { what: &'static str, status: String, residuals: String },
    /// The reference given to a tracking run does not fit it.
    #[error("{0}")]
    Reference(String),
    /// The model's task, a controller, the plant or a problem refused.
    #[error("{0}")]
    Failed(String),
}

impl RunError {
    pub(crate) fn invalid(field: impl Into<String>, reason: impl std::fmt::Display) -> Self {
        RunError::Invalid { field: field.into(), reason: reason.to_string() }
    }
}

impl From<String> for RunError {
    fn from(message: String) -> Self {
        RunError::Failed(message)
    }
}

impl From<&str> for RunError {
    fn from(message: &str) -> Self {
        RunError::Failed(message.to_string())
    }
}

/// For callers whose errors are messages (the CLI).
impl From<RunError> for String {
    fn from(e: RunError) -> Self {
        e.to_string()
    }
}
