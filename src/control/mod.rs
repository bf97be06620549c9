//! Closed-loop control of the registered models: the controllers and the
//! runs of [`cube_runtime::control`] (set up from a model's balance task,
//! [`crate::problems::Balancing`]), with the model found by name in the
//! current registry ([`runs`]).

#[cfg(feature = "cli")]
pub mod qp_bench;
pub mod runs;

pub use cube_runtime::control::balance::{BalanceError, BalanceModel, BalanceMpc, BalanceSettings, Formulation, Lqr};
pub use cube_runtime::control::closed_loop::{self, Criteria, LoopResult, LoopSettings, Metrics, Plant, Push, Record, SimPlant};
pub use cube_runtime::control::tracking::{TrackingMpc, TrackingSettings};
pub use cube_runtime::control::{ControlOutput, Controller, Pd};
