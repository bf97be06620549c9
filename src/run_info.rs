//! What a run folder says about its model: the model's name and the
//! parameters the run used, from its `problem.toml` (trajectory
//! optimization) or `config.toml` (closed loop: the plant's parameters,
//! which is what moved). A bare CSV without either is matched to the first
//! model whose columns it has.

use std::path::Path;

use cube_runtime::trajectory::csv_columns;
use cube_runtime::{ModelInfo, ParamValues};

/// The model and parameters of the run in `dir` whose CSV has `columns`.
pub fn model_of_run(dir: &Path, columns: &[String]) -> Result<(&'static ModelInfo, ParamValues), String> {
    for (file, tables) in [("problem.toml", &["params"][..]), ("config.toml", &["params", "model_params", "plant_params"][..])] {
        let path = dir.join(file);
        let Ok(text) = cube_runtime::input::read_text(&path, cube_runtime::input::MAX_CONFIG_BYTES) else { continue };
        let value: toml::Table = text.parse().map_err(|e| format!("{}: {e}", path.display()))?;
        let name = match value.get("model") {
            Some(v) => v.as_str().ok_or_else(|| format!("{}: `model` is not a name", path.display()))?,
            None => crate::models::default_name(),
        };
        let model = crate::models::by_name(name).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut params = ParamValues::defaults(model);
        // Later tables win: a closed loop's plant parameters are what was simulated.
        for table in tables {
            let Some(t) = value.get(*table).and_then(|t| t.as_table()) else { continue };
            for (k, v) in t {
                let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).ok_or_else(|| format!("{}: {table}.{k} is not a number", path.display()))?;
                params.set(k, x).map_err(|e| format!("{}: {table}.{k}: {e}", path.display()))?;
            }
        }
        return Ok((model, params));
    }
    let has = |c: &str| columns.iter().any(|x| x == c);
    let models = crate::registry::Registry::current().models();
    models
        .iter()
        .copied()
        .find(|m| csv_columns(m, false).iter().all(|c| has(c)))
        .map(|m| (m, ParamValues::defaults(m)))
        .ok_or_else(|| {
            format!(
                "{}: no problem.toml or config.toml names the model, and the CSV's columns ({}) are not those of any model ({})",
                dir.display(),
                columns.join(","),
                models.iter().map(|m| m.name).collect::<Vec<_>>().join(", ")
            )
        })
}
