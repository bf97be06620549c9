//! inertia-cube: contact-implicit trajectory optimization and model
//! predictive control for the reaction-wheel cube, on a CasADi-generated
//! model with exact sparse derivatives.
//!
//! - [`model`]: the generated cube (typed evaluators, `Params`, dimensions).
//! - [`trajopt`]: swing-up and roll as contact-implicit NLPs, solved by Ipopt.
//! - [`control`]: balance and swing-up MPC (Clarabel), baselines, the closed
//!   loop on [`runtime::sim`], the exact-contact simulator.
//! - [`plot`], [`animate`]: figures and HTML animations of run folders.
//!
//! # Trajectory optimization from code
//!
//! ```
//! use inertia_cube::trajopt::{self, Friction, ProblemKind, RawConfig};
//!
//! // A problem is its settings; anything not given comes from the preset.
//! let cfg = RawConfig { problem: Some(ProblemKind::Roll), knots: Some(30), friction: Some(Friction::Cone), ..RawConfig::default() }
//!     .resolve()
//!     .expect("valid settings");
//! let mut t = trajopt::Transcription::build(&cfg).unwrap();
//! let first = trajopt::solve(&mut t, None, None);
//! assert!(first.success, "residuals {:?}", first.residuals);
//!
//! // Warm start from the solution (e.g. after changing a bound).
//! t.set_guess(&first.trajectory);
//! let again = trajopt::solve(&mut t, None, None);
//! assert!(again.success && again.iterations <= first.iterations);
//!
//! // Read the trajectory: knots 0..=N, torque and forces per interval.
//! let traj = &again.trajectory;
//! let theta_end = traj.states[traj.knots()][2];
//! assert!((theta_end - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
//! println!("T = {:.3} s, effort {:.3}", traj.duration(), trajopt::effort(traj));
//! ```
//!
//! # An MPC controller, stepped with a measured state
//!
//! ```
//! use inertia_cube::control::{on_corner_a, BalanceMpc, BalanceSettings, Controller};
//! use inertia_cube::model::Params;
//!
//! let p = Params::default();
//! let mut mpc = BalanceMpc::new(&p, BalanceSettings::default()).unwrap();
//! let state = on_corner_a(&p, std::f64::consts::FRAC_PI_4 + 0.1); // 8 states
//! let out = mpc.control(0.0, &state);
//! assert!(out.u.abs() <= 10.0 && !out.fallback);
//! println!("torque {:.3} N m in {:.3} ms", out.u, 1e3 * out.solve_seconds);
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
pub mod control;
pub mod csv_table;
pub mod model;
pub mod models;
pub mod plot;
pub mod trajopt;

pub use cube_runtime as runtime;
