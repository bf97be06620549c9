//! The JSON manifest `modelgen` writes next to the generated C.

use serde::Deserialize;

/// Manifest format this crate understands.
///
/// Format 2 (documented in the README, "The generated functions"): as 1,
/// plus `generator`, `model_file`, `friction_param` and `drawing`; a
/// parameter bound that is infinite on either side is `null`.
pub const SUPPORTED_FORMAT: u32 = 2;

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: u32,
    /// Who wrote the manifest, for error messages.
    pub generator: String,
    pub model: String,
    /// The model's source, relative to the project root (e.g. `modelgen/models/cube2d.py`).
    pub model_file: String,
    pub casadi_version: String,
    pub source_hash: String,
    pub dimensions: Dimensions,
    pub names: Names,
    pub params: Vec<Param>,
    /// Name of the parameter that is the ground's friction coefficient.
    pub friction_param: String,
    /// The shapes of the generated `drawing` function's output, in order.
    #[serde(default)]
    pub drawing: Vec<Shape>,
    /// Inputs that are brakes on a joint (absent: none).
    #[serde(default)]
    pub brakes: Vec<Brake>,
    pub c_source: String,
    pub c_header: String,
    pub codegen_options: serde_json::Map<String, serde_json::Value>,
    pub functions: Vec<Function>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Dimensions {
    pub nq: usize,
    pub nx: usize,
    pub nu: usize,
    pub n_contacts: usize,
    pub n_forces: usize,
    pub n_slacks: usize,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Names {
    pub q: Vec<String>,
    /// The coordinates that are angles (absent in manifests of generators
    /// before it: none).
    #[serde(default)]
    pub angles: Vec<String>,
    pub x: Vec<String>,
    pub u: Vec<String>,
    pub contacts: Vec<String>,
    pub forces: Vec<String>,
    pub slacks: Vec<String>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Param {
    pub name: String,
    pub default: f64,
    pub doc: String,
    /// `None`: unbounded below.
    pub lower: Option<f64>,
    pub lower_inclusive: bool,
    /// `None`: unbounded above.
    pub upper: Option<f64>,
}

/// An input that is a brake: its torque opposes its joint's rate (the
/// model's `brake_power` rows), up to the parameter `capacity_param`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Brake {
    pub input: String,
    pub capacity_param: String,
}

/// One shape of the model's drawing: `points` (x, y) pairs from `offset`
/// in the `drawing` output, then for a circle its radius and spoke angle.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Shape {
    pub name: String,
    /// `polygon`, `line` or `circle`.
    pub kind: String,
    pub points: usize,
    pub offset: usize,
}

impl Shape {
    /// Values this shape takes in the `drawing` output.
    pub fn len(&self) -> usize {
        2 * self.points + if self.kind == "circle" { 2 } else { 0 }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
pub struct Work {
    pub sz_arg: usize,
    pub sz_res: usize,
    pub sz_iw: usize,
    pub sz_w: usize,
}

impl Manifest {
    /// Parse and check a manifest. Errors name the field (`params[3].lower`)
    /// and the generator that writes manifests, never a bare position.
    pub fn from_json(text: &str) -> Result<Self, String> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            format!(
                "malformed manifest: not valid JSON ({e}); manifests are written by modelgen/generate.py: regenerate the model"
            )
        })?;
        let generator = value.get("generator").and_then(|g| g.as_str()).unwrap_or("an unknown generator").to_string();
        let m: Manifest = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            let field = if path == "." { "the top level".to_string() } else { format!("field `{path}`") };
            format!("malformed manifest (written by {generator}): {field}: {}", e.inner())
        })?;
        m.check().map_err(|e| format!("{e} (manifest written by {})", m.generator))?;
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
        for p in &self.params {
            if !is_identifier(&p.name) || is_keyword(&p.name) {
                return Err(format!("parameter {:?} of {} is not an identifier that Rust accepts as a field name", p.name, self.model_file));
            }
            let (lo, hi) = (p.lower.unwrap_or(f64::NEG_INFINITY), p.upper.unwrap_or(f64::INFINITY));
            // The rule of the runtime's ParamSpec::check and of mechgen: an
            // exclusive lower bound excludes a default on it.
            let above = if p.lower_inclusive { p.default >= lo } else { p.default > lo };
            if !p.default.is_finite() || lo > hi || !above || p.default > hi {
                let open = if p.lower_inclusive { '[' } else { '(' };
                return Err(format!("parameter {}: default {} is not inside {open}{lo}, {hi}] ({})", p.name, p.default, self.model_file));
            }
        }
        if !self.params.iter().any(|p| p.name == self.friction_param) {
            return Err(format!("friction_param {:?} is not a parameter of {}", self.friction_param, self.model_file));
        }
        for b in &self.brakes {
            if !self.names.u.contains(&b.input) || !self.params.iter().any(|p| p.name == b.capacity_param) {
                return Err(format!("brake {:?} (capacity {:?}) is not an input with a parameter of {}", b.input, b.capacity_param, self.model_file));
            }
        }
        if !self.brakes.is_empty() {
            for role in ["brake_jacobian", "brake_power"] {
                if !self.functions.iter().any(|f| f.role == role) {
                    return Err(format!("the model has brakes but no `{role}` function"));
                }
            }
        }
        let d = &self.dimensions;
        if self.names.q.len() != d.nq
            || self.names.x.len() != d.nx
            || d.nx != 2 * d.nq
            || self.names.u.len() != d.nu
            || self.names.contacts.len() != d.n_contacts
            || self.names.forces.len() != d.n_forces
            || d.n_forces != 2 * d.n_contacts
            || self.names.slacks.len() != d.n_slacks
            || d.n_slacks != 3 * d.n_contacts
        {
            return Err("the names do not match the dimensions".into());
        }
        let mut end = 0;
        for s in &self.drawing {
            if !matches!(s.kind.as_str(), "polygon" | "line" | "circle") || s.offset != end {
                return Err(format!("drawing: shape {:?} has an unknown kind {:?} or a wrong offset", s.name, s.kind));
            }
            end += s.len();
        }
        if !self.drawing.is_empty() {
            let f = self.functions.iter().find(|f| f.role == "drawing").ok_or("drawing: there is no `drawing` function")?;
            if f.outputs[0].nrow * f.outputs[0].ncol != end {
                return Err(format!("drawing: the shapes take {end} values, the `drawing` function gives {}", f.outputs[0].nrow));
            }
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

/// Words Rust does not take as a field name.
pub(crate) fn is_keyword(s: &str) -> bool {
    const KEYWORDS: &[&str] = &[
        "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern", "false", "fn", "for", "if", "impl",
        "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return", "self", "Self", "static", "struct", "super", "trait",
        "true", "type", "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "gen", "macro", "override", "priv",
        "try", "typeof", "unsized", "virtual", "yield",
    ];
    KEYWORDS.contains(&s)
}
