//! Numbers in the project's JSON files (`summary.json`): JSON has no NaN or
//! infinity, and serde_json writes them as `null`, which reads like "not
//! applicable". A residual that was infinite or not a number says so, as
//! the text `"inf"`, `"-inf"` or `"NaN"`.

use serde::Serializer;

/// Serialize an `f64` as a number when finite, else as text.
pub fn number<S: Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
    if value.is_finite() {
        s.serialize_f64(*value)
    } else if value.is_nan() {
        s.serialize_str("NaN")
    } else if *value > 0.0 {
        s.serialize_str("inf")
    } else {
        s.serialize_str("-inf")
    }
}

/// [`number`] for an optional value (`None` stays `null`: not applicable).
pub fn optional_number<S: Serializer>(value: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match value {
        Some(v) => number(v, s),
        None => s.serialize_none(),
    }
}
