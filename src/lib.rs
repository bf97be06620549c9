//! inertia-cube: contact-implicit trajectory optimization and model
//! predictive control of contact-rich robots, on CasADi-generated models
//! with exact sparse derivatives. The reaction-wheel cube `cube2d` is the
//! default model; every model under `generated/` is built in.
//!
//! - [`models`]: the generated models (typed evaluators, `Params`,
//!   dimensions), [`model`] the default one;
//! - [`problems`]: each model's problem definitions (the cube's swing-up,
//!   roll and balance task);
//! - [`trajopt`]: those problems as contact-implicit NLPs, solved by Ipopt
//!   (the generic transcription lives in [`runtime::trajopt`]);
//! - [`control`]: balance and tracking MPC (Clarabel), baselines, closed
//!   loops on the exact-contact simulator;
//! - [`plot`], [`animate`]: figures and HTML animations of run folders,
//!   drawn from the model's own geometry.
//!
//! # Trajectory optimization from code
//!
//! ```
//! use inertia_cube::trajopt::{self, Friction, RawConfig};
//!
//! // A problem is its settings; anything not given comes from the preset
//! // and the problem's defaults (model: cube2d unless `model` says otherwise).
//! let raw = RawConfig { problem: Some("roll".into()), knots: Some(30), friction: Some(Friction::Cone), ..RawConfig::default() };
//! let cfg = trajopt::resolve(raw).expect("valid settings");
//! let mut t = trajopt::build(&cfg).unwrap();
//! let first = trajopt::solve(&mut t, None, None);
//! assert!(first.success, "residuals {:?}", first.residuals);
//!
//! // Warm start from the solution (e.g. after changing a bound): the same
//! // optimum (in how many iterations depends on the CPU's BLAS kernels).
//! t.set_guess(&first.trajectory);
//! let again = trajopt::solve(&mut t, None, None);
//! assert!(again.success && (again.objective - first.objective).abs() < 1e-6 * first.objective);
//!
//! // Read the trajectory: knots 0..=N, inputs and forces per interval. The
//! // end pose is the model's (the next face down), computed from its contacts.
//! let traj = &again.trajectory;
//! let theta_end = traj.states[traj.knots()][2];
//! assert!((theta_end - t.spec.end[2].unwrap()).abs() < 1e-9);
//! println!("T = {:.3} s, effort {:.3}", traj.duration(), traj.effort());
//! ```
//!
//! # An MPC controller, stepped with a measured state
//!
//! ```
//! use inertia_cube::control::runs::{MpcConfig, Resolve};
//! use inertia_cube::control::{BalanceMpc, Controller};
//!
//! // The model's balance task: the resting pose on corner A, computed from the model.
//! let cfg = MpcConfig::default();
//! let setup = cfg.setup().unwrap();
//! let mut mpc = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(&setup)).unwrap();
//! let state = setup.task.start(&setup.params, &setup.rest, 0.1).unwrap(); // 8 states, 0.1 rad off
//! let mut u = [0.0];
//! let out = mpc.control(0.0, &state, &mut u);
//! assert!(u[0].abs() <= 10.0 && !out.fallback);
//! println!("torque {:.3} N m in {:.3} ms", u[0], 1e3 * out.solve_seconds);
//! ```
//!
//! # The simulator
//!
//! ```
//! use inertia_cube::model::{Params, MODEL_INFO};
//! use inertia_cube::runtime::sim::{SimSettings, Simulator};
//!
//! let p = Params::default().to_array();
//! let mut sim = Simulator::new(&MODEL_INFO, &p, SimSettings::default()).unwrap();
//! sim.reset(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap(); // lying on face AB
//! for _ in 0..1000 {
//!     sim.step(&[0.0]).unwrap(); // 1 ms each; the contact forces come from the LCP
//! }
//! let normal_a = sim.contact_forces()[1];
//! assert!((sim.state()[1] - 0.5).abs() < 1e-9 && normal_a > 0.0);
//! ```

pub mod animate;
pub mod checks;
#[cfg(feature = "cli")]
pub mod cli;
pub mod control;
pub mod model;
pub mod models;
#[cfg(feature = "cli")]
pub mod plot;
pub mod problems;
pub mod registry;
#[cfg(feature = "cli")]
pub mod progress;
pub mod run_info;
pub mod trajopt;

pub use cube_runtime as runtime;
