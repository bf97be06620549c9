//! A model's parameter values, read and set by the names its manifest gives.
//!
//! Model-specific code (a problem definition, a controller's settings)
//! reads parameters through [`ParamValues::get`], never through a struct
//! field: after a model edit removes or renames a parameter, the error names
//! the model file and the parameters it has, instead of a compiler error in
//! code far from the edit.

use std::collections::BTreeMap;

use crate::model::{ModelInfo, ParamError};

/// Values of every parameter of one model, in the manifest's order.
#[derive(Clone, Debug)]
pub struct ParamValues {
    model: &'static ModelInfo,
    values: Vec<f64>,
}

impl PartialEq for ParamValues {
    fn eq(&self, other: &Self) -> bool {
        std::ptr::eq(self.model, other.model) && self.values == other.values
    }
}

impl ParamValues {
    /// The manifest's defaults.
    pub fn defaults(model: &'static ModelInfo) -> Self {
        ParamValues { model, values: model.default_params() }
    }

    /// The defaults with `overrides` (name -> value), each range-checked.
    pub fn with_overrides(model: &'static ModelInfo, overrides: &BTreeMap<String, f64>) -> Result<Self, ParamError> {
        let mut p = Self::defaults(model);
        for (name, &value) in overrides {
            p.set(name, value)?;
        }
        Ok(p)
    }

    /// From a full vector, validated.
    pub fn from_slice(model: &'static ModelInfo, values: &[f64]) -> Result<Self, ParamError> {
        model.validate_params(values)?;
        Ok(ParamValues { model, values: values.to_vec() })
    }

    pub fn model(&self) -> &'static ModelInfo {
        self.model
    }

    /// The vector passed as input `p` of the generated functions.
    pub fn as_slice(&self) -> &[f64] {
        &self.values
    }

    /// A parameter by name; an unknown name is an error that names the
    /// model file and its parameters.
    pub fn get(&self, name: &str) -> Result<f64, ParamError> {
        Ok(self.values[self.model.param_index(name)?])
    }

    /// Set a parameter by name; the value is range-checked.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let index = self.model.param_index(name)?;
        self.model.params[index].check(value)?;
        self.values[index] = value;
        Ok(())
    }

    /// The ground friction coefficient (the manifest's `friction_param`).
    pub fn friction(&self) -> f64 {
        self.values[self.model.friction_param]
    }

    /// Every parameter as name -> value (for a run's config file).
    pub fn to_map(&self) -> BTreeMap<String, f64> {
        self.model.params.iter().zip(&self.values).map(|(p, &v)| (p.name.to_string(), v)).collect()
    }
}
