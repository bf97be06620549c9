//! Which physics a closed loop runs on: the exact-contact simulator
//! ([`crate::sim`], rigid contact from an LCP) or the compliant-contact
//! plant ([`crate::compliant`], spring-dampers and regularized Coulomb
//! friction). A controller is judged on both: the first is the model the
//! controllers plan with, the second what a real plant or another engine
//! does (a resting body sinks, contacts ring, sticking creeps).

use serde::{Deserialize, Serialize};

use super::closed_loop::{Plant, SimPlant};
use crate::compliant::{CompliantPlant, CompliantSettings};
use crate::model::ModelInfo;

/// The contact model of a plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ContactModel {
    /// Exact complementarity (the LCP simulator).
    #[serde(rename = "exact")]
    Exact,
    /// Spring-damper contacts, regularized Coulomb friction.
    #[serde(rename = "compliant")]
    Compliant,
}

impl ContactModel {
    pub const ALL: [ContactModel; 2] = [ContactModel::Exact, ContactModel::Compliant];

    pub fn as_str(self) -> &'static str {
        match self {
            ContactModel::Exact => "exact",
            ContactModel::Compliant => "compliant",
        }
    }
}

impl std::fmt::Display for ContactModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for ContactModel {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        ContactModel::ALL.into_iter().find(|c| c.as_str() == s).ok_or_else(|| format!("{s:?} is not one of exact, compliant"))
    }
}

/// A run file's `[plant]`: the contact model and, for the compliant one, its
/// law ([`CompliantSettings`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    pub contact: ContactModel,
    /// The compliant contact's time constant (s).
    pub time_constant: f64,
    /// The compliant contact's damping ratio.
    pub damping_ratio: f64,
    /// The compliant friction's regularization speed (m/s).
    pub slip_velocity: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        let c = CompliantSettings::default();
        PlantConfig { contact: ContactModel::Exact, time_constant: c.time_constant, damping_ratio: c.damping_ratio, slip_velocity: c.slip_velocity }
    }
}

impl PlantConfig {
    pub fn compliant() -> Self {
        PlantConfig { contact: ContactModel::Compliant, ..PlantConfig::default() }
    }

    fn compliant_settings(&self, dt: f64) -> CompliantSettings {
        CompliantSettings::default().dt(dt).time_constant(self.time_constant).damping_ratio(self.damping_ratio).slip_velocity(self.slip_velocity)
    }

    /// Every field in its allowed range, named as `plant.FIELD`.
    pub fn validate(&self) -> Result<(), String> {
        self.compliant_settings(1e-3).validate().map_err(|e| match e {
            crate::sim::SimError::Settings { name, value, allowed } => {
                format!("invalid `plant.{name}`: {} is outside the allowed range {allowed}", crate::fmt_number(value))
            }
            other => other.to_string(),
        })
    }

    /// The plant of `model` with `params` at the fine step `dt`.
    pub fn build(&self, model: &'static ModelInfo, params: &[f64], dt: f64) -> Result<Box<dyn Plant + Send>, String> {
        self.validate()?;
        Ok(match self.contact {
            ContactModel::Exact => Box::new(SimPlant::new(model, params, dt)?),
            ContactModel::Compliant => Box::new(CompliantPlant::new(model, params, self.compliant_settings(dt)).map_err(|e| e.to_string())?),
        })
    }

    /// One line for a run's report: `exact contact` or `compliant contact
    /// (time constant 2 ms, damping ratio 1)`.
    pub fn describe(&self) -> String {
        match self.contact {
            ContactModel::Exact => "exact contact".into(),
            ContactModel::Compliant => {
                format!("compliant contact (time constant {} ms, damping ratio {})", crate::fmt_number(self.time_constant * 1e3), crate::fmt_number(self.damping_ratio))
            }
        }
    }
}
