//! The CasADi reference of the benchmark: the same problems written directly
//! in CasADi's Python API and solved with its bundled Ipopt
//! (`bench/casadi_reference.py`, see `bench/README.md`), run as a
//! subprocess so that the Rust side never needs Python.
//!
//! The script prints one JSON line on stdout; [`run_reference`] runs it and
//! parses that line into a [`ReferenceResult`].

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Deserializer, Serialize};


/// One reference solve, as the script reports it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceResult {
    pub problem: String,
    /// Number of intervals N.
    pub knots: usize,
    /// Every continuation stage converged (or stopped on primal feasibility)
    /// and the recomputed residuals are within 1e-6 of what the problem allows.
    pub success: bool,
    /// Ipopt iterations summed over all stages and retries.
    pub iterations: usize,
    /// Wall time of the `nlpsol` calls only (building excluded).
    #[serde(deserialize_with = "number_or_nan")]
    pub solve_seconds: f64,
    /// The problem's own objective (0 for a feasibility problem).
    #[serde(deserialize_with = "number_or_nan")]
    pub objective: f64,
    /// N h.
    #[serde(deserialize_with = "number_or_nan")]
    pub total_time: f64,
    #[serde(deserialize_with = "number_or_nan")]
    pub max_defect: f64,
    #[serde(deserialize_with = "number_or_nan")]
    pub max_complementarity: f64,
    /// Ipopt's status of the last stage.
    #[serde(default)]
    pub status: Option<String>,
    /// Time to build the expressions and solvers (not in `solve_seconds`).
    #[serde(default)]
    pub build_seconds: Option<f64>,
    /// CasADi version the script ran with.
    #[serde(default)]
    pub casadi: Option<String>,
}

/// Non-finite numbers are written as `null` (strict JSON); read them as NaN.
fn number_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The script's name on its command line.

/// `bench/casadi_reference.py` of this source tree.
pub fn default_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bench").join("casadi_reference.py")
}

/// Parse the script's stdout: its last non-empty line is the JSON result.
pub fn parse_reference_output(stdout: &str) -> Result<ReferenceResult, String> {
    let line = stdout
        .lines()
        .map(str::trim)
        .rev()
        .find(|l| !l.is_empty())
        .ok_or_else(|| "the reference script printed nothing".to_string())?;
    serde_json::from_str(line).map_err(|e| format!("cannot parse the reference script's output ({e}): {line}"))
}

/// Run `python script --problem P --knots N` and parse its result.
///
/// `python` is an interpreter with casadi (e.g. `modelgen/.venv/bin/python`);
/// Ipopt's own output is off, so the wall time includes nothing but the
/// script. Errors name what failed: the interpreter could not start, the
/// script exited with an error (its stderr tail is included), or the output
/// is not the expected JSON for this problem.
pub fn run_reference(python: &Path, script: &Path, problem: &str, knots: usize, friction: &str) -> Result<ReferenceResult, String> {
    let output = Command::new(python)
        .arg(script)
        .args(["--problem", problem, "--knots", &knots.to_string(), "--friction", friction])
        .output()
        .map_err(|e| format!("cannot run {} {}: {e}", python.display(), script.display()))?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        let tail: Vec<&str> = stderr.lines().rev().take(20).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(format!(
            "{} {} --problem {} --knots {knots} --friction {friction} failed ({}):\n{}",
            python.display(),
            script.display(),
            problem,
            output.status,
            tail.join("\n")
        ));
    }
    let r = parse_reference_output(&stdout)?;
    if r.problem != problem || r.knots != knots {
        return Err(format!("the reference script answered for {:?} N = {} instead of {problem:?} N = {knots}", r.problem, r.knots));
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_scripts_json_line() {
        let out = "\n{\"problem\": \"swing-up\", \"knots\": 50, \"friction\": \"cone\", \"success\": true, \
                   \"iterations\": 149, \"solve_seconds\": 0.98, \"objective\": 0.0, \"total_time\": 5.85, \
                   \"max_defect\": 7.8e-11, \"max_complementarity\": null, \"status\": \"User_Requested_Stop\", \
                   \"stages\": [{\"eps\": 0.01, \"inf_pr\": null}]}\n";
        let r = parse_reference_output(out).unwrap();
        assert_eq!(r.problem, "swing-up");
        assert_eq!((r.knots, r.iterations, r.success), (50, 149, true));
        assert_eq!(r.status.as_deref(), Some("User_Requested_Stop"));
        assert!(r.max_complementarity.is_nan());
        assert_eq!(r.build_seconds, None);
    }

    #[test]
    fn reports_unparsable_output() {
        assert!(parse_reference_output("").is_err());
        assert!(parse_reference_output("Traceback ...").unwrap_err().contains("Traceback"));
    }

    #[test]
    fn a_missing_interpreter_is_an_error() {
        let e = run_reference(Path::new("/nonexistent/python"), &default_script(), "roll", 10, "cone").unwrap_err();
        assert!(e.contains("cannot run"), "{e}");
    }
}
