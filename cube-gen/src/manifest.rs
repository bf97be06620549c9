//! The JSON manifest `modelgen` writes next to the generated C.

use serde::Deserialize;

/// Manifest format this crate understands.
pub const SUPPORTED_FORMAT: u32 = 1;

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Manifest {
    pub format: u32,
    pub model: String,
    pub casadi_version: String,
    pub source_hash: String,
    pub dimensions: Dimensions,
    pub names: Names,
    pub params: Vec<Param>,
    pub c_source: String,
    pub c_header: String,
    pub codegen_options: serde_json::Map<String, serde_json::Value>,
    pub functions: Vec<Function>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Dimensions {
    pub nq: usize,
    pub nx: usize,
    pub nu: usize,
    pub n_contacts: usize,
    pub n_forces: usize,
    pub n_slacks: usize,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Names {
    pub q: Vec<String>,
    pub x: Vec<String>,
    pub u: Vec<String>,
    pub contacts: Vec<String>,
    pub forces: Vec<String>,
    pub slacks: Vec<String>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Param {
    pub name: String,
    pub default: f64,
    pub doc: String,
    pub lower: f64,
    pub lower_inclusive: bool,
    pub upper: Option<f64>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Function {
    pub name: String,
    pub role: String,
    pub kind: String,
    pub doc: String,
    #[serde(default)]
    pub of: Option<String>,
    #[serde(default)]
    pub wrt: Option<Vec<String>>,
    pub inputs: Vec<Io>,
    pub outputs: Vec<Io>,
    pub work: Work,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Io {
    pub name: String,
    pub nrow: usize,
    pub ncol: usize,
    pub colind: Vec<usize>,
    pub row: Vec<usize>,
}

impl Io {
    pub fn nnz(&self) -> usize {
        self.row.len()
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Work {
    pub sz_arg: usize,
    pub sz_res: usize,
    pub sz_iw: usize,
    pub sz_w: usize,
}

impl Manifest {
    pub fn from_json(text: &str) -> Result<Self, String> {
        let m: Manifest = serde_json::from_str(text).map_err(|e| format!("malformed manifest: {e}"))?;
        m.check()?;
        Ok(m)
    }

    /// Semantic checks that make the generated bindings well-formed.
    pub fn check(&self) -> Result<(), String> {
        if self.format != SUPPORTED_FORMAT {
            return Err(format!("manifest format {} is not supported (expected {SUPPORTED_FORMAT})", self.format));
        }
        let int = self.codegen_options.get("casadi_int").and_then(|v| v.as_str());
        if int != Some("long long int") {
            return Err(format!("casadi_int must be \"long long int\", manifest says {int:?}"));
        }
        let real = self.codegen_options.get("casadi_real").and_then(|v| v.as_str());
        if real != Some("double") {
            return Err(format!("casadi_real must be \"double\", manifest says {real:?}"));
        }
        if !is_identifier(&self.model) {
            return Err(format!("model name {:?} is not an identifier", self.model));
        }
        for f in &self.functions {
            if !is_identifier(&f.role) || f.name != format!("{}_{}", self.model, f.role) {
                return Err(format!("function {:?} (role {:?}) is not named MODEL_ROLE", f.name, f.role));
            }
            if !matches!(f.kind.as_str(), "value" | "jacobian" | "hessian") {
                return Err(format!("function {}: unknown kind {:?}", f.name, f.kind));
            }
            if f.kind != "value" {
                let of = f.of.as_deref().ok_or_else(|| format!("function {}: a derivative needs `of`", f.name))?;
                let target = self
                    .functions
                    .iter()
                    .find(|g| g.name == of)
                    .ok_or_else(|| format!("function {}: `of` names unknown function {of}", f.name))?;
                for w in f.wrt.as_deref().unwrap_or_default() {
                    if !target.inputs.iter().any(|io| &io.name == w) {
                        return Err(format!("function {}: wrt {w} is not an input of {of}", f.name));
                    }
                }
            }
            for io in f.inputs.iter().chain(&f.outputs) {
                if !is_identifier(&io.name) {
                    return Err(format!("function {}: argument name {:?} is not an identifier", f.name, io.name));
                }
                if io.colind.len() != io.ncol + 1 || io.colind.last() != Some(&io.row.len()) {
                    return Err(format!("function {}: sparsity of {} is inconsistent", f.name, io.name));
                }
            }
            if f.outputs.len() != 1 {
                return Err(format!("function {}: exactly one output is supported", f.name));
            }
        }
        Ok(())
    }
}

pub(crate) fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}
