//! C ABI of inertia-cube: the contact-implicit trajectory optimizer, the
//! balance MPC and the exact-contact simulator behind opaque handles.
//!
//! The header `include/inertia_cube.h` is generated from this file and its
//! modules by cbindgen (`tests/header.rs` checks that the committed one is
//! fresh), in the order they are declared below.
//!
//! Conventions of every function:
//!
//! - Functions return an `ic_status`; `IC_OK` is 0. On any other status a
//!   message naming the argument (and, for a value, its allowed range) is
//!   kept: `ic_last_error(handle)` returns the last one of that handle,
//!   `ic_last_error(NULL)` the last one of the calling thread (the only way
//!   to learn why a `*_new` returned NULL).
//! - Nothing panics or unwinds into the caller: every body runs inside
//!   `catch_unwind`, and a caught panic is reported as `IC_INTERNAL`, after
//!   which that handle refuses further calls (free it).
//! - Pointers: handles come from the matching `*_new` and go back to the
//!   matching `*_free` (NULL is a no-op). Arrays are `double`s, row-major;
//!   a fixed-size array (`state[8]`) must have that many entries. An output
//!   array given with a length may be NULL only with length 0 (then it is
//!   not written); a shorter length than needed is `IC_INVALID_ARGUMENT`.
//! - Threads: a handle must not be used by two threads at once; different
//!   handles are independent and may be used from different threads (the
//!   library has no global state but the per-thread error message; Ipopt
//!   solves of different handles run at the same time, and give what they
//!   give alone).
//!
//! Every handle belongs to one generated model (`cube2d` unless a
//! `*_new_model` names another); its lengths (`ic_model_dims`) and its
//! layouts are the model's manifest's (README, "The generated functions"):
//! for `cube2d` the state `(x, y, theta, alpha, xd, yd, thetad, alphad)`,
//! one input `u`, contact forces `(lt_A, ln_A, lt_B, ln_B, lt_C, ln_C, lt_D,
//! ln_D)`, parameters by name (`m_c, m_w, I_c, I_w, b_c, b_w, g, L, mu`).

#![allow(non_camel_case_types)]

// The header lists items in this order (cbindgen reads a module's items,
// then its submodules in declaration order): keep it, or the header changes.
mod status;
mod handle;
mod args;
mod model;
mod trajopt;
mod mpc;
mod sim;

pub use model::{ic_balance_start, ic_dims, ic_model_dims};

/// The C API over a registry of one's own, from a crate that links this one
/// (`crate-type = ["cdylib"]` or `"staticlib"`): every `ic_*` function is
/// exported from that library, and its models, problems and tasks are
/// `$registry()`'s (a `fn() -> inertia_cube::registry::Registry`), so
/// `ic_controller_new("my_robot", ...)` finds the crate's robot and a model
/// argument of NULL its registry's default model.
///
/// ```ignore
/// inertia_cube_c::c_api_over!(crate::registry);
/// ```
///
/// The registry is made on the first call that needs it. What runs at load
/// time is only [`Registry::provide`](cube::registry::Registry::provide),
/// which stores the function: a constructor in the platform's initializer
/// section (`.init_array` on ELF, `__mod_init_func` on Apple platforms,
/// `.CRT$XCU` on Windows), because a C program calls the library's
/// functions with no Rust `main` to install anything first.
#[macro_export]
macro_rules! c_api_over {
    ($registry:path) => {
        #[used]
        #[cfg_attr(
            any(target_os = "linux", target_os = "android", target_os = "freebsd", target_os = "netbsd", target_os = "openbsd", target_os = "dragonfly", target_os = "illumos", target_os = "solaris"),
            link_section = ".init_array"
        )]
        #[cfg_attr(target_vendor = "apple", link_section = "__DATA,__mod_init_func")]
        #[cfg_attr(windows, link_section = ".CRT$XCU")]
        static INERTIA_CUBE_C_API_REGISTRY: extern "C" fn() = {
            extern "C" fn provide_registry() {
                $crate::provide_registry($registry);
            }
            provide_registry
        };
    };
}

/// What [`c_api_over!`] runs when the library is loaded.
#[doc(hidden)]
pub fn provide_registry(make: fn() -> cube::registry::Registry) {
    cube::registry::Registry::provide(make);
}
pub use mpc::{
    ic_controller, ic_controller_free, ic_controller_new, ic_controller_period, ic_controller_statistics, ic_controller_stats,
    ic_controller_step, ic_mpc, ic_mpc_default_options, ic_mpc_fallbacks, ic_mpc_free, ic_mpc_new, ic_mpc_new_model, ic_mpc_options,
    ic_mpc_period, ic_mpc_step, ControllerState, MpcState, IC_CONTROLLER_BALANCE_MPC, IC_CONTROLLER_CONTACT_IMPLICIT_MPC,
    IC_CONTROLLER_LQR, IC_CONTROLLER_PD, IC_CONTROLLER_TRACKING_MPC, IC_FORMULATION_CONDENSED, IC_FORMULATION_SPARSE,
    IC_MPC_OPTIONS_SIZE,
};
pub use sim::{ic_sim, ic_sim_free, ic_sim_get_state, ic_sim_new, ic_sim_new_model, ic_sim_push, ic_sim_reset, ic_sim_step, ic_sim_time, SimState};
pub use status::{ic_last_error, ic_status, ic_version};
pub use trajopt::{
    ic_residuals, ic_trajopt, ic_trajopt_cancel, ic_trajopt_dims, ic_trajopt_free, ic_trajopt_from_toml, ic_trajopt_knots,
    ic_trajopt_merge_toml, ic_trajopt_new, ic_trajopt_new_model, ic_trajopt_set_friction, ic_trajopt_set_guess, ic_trajopt_set_knots,
    ic_trajopt_set_max_iter, ic_trajopt_set_objective, ic_trajopt_set_param, ic_trajopt_set_preset, ic_trajopt_set_problem,
    ic_trajopt_set_time_bounds, ic_trajopt_set_u_max, ic_trajopt_solve, ic_trajopt_summary, ic_trajopt_to_toml, TrajoptState,
};
