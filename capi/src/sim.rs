//! The exact-contact simulator (`ic_sim`).

use std::ffi::c_char;

use cube::runtime::sim::{SimSettings, Simulator};
use cube::runtime::ModelInfo;

use crate::args::{read_into, read_params, read_vec, write_optional};
use crate::handle::{call, create, free, run, Opaque, MAGIC_SIM};
use crate::model::model_arg;
use crate::status::Error;
use crate::ic_status::{self, *};

/// The exact-contact simulator of a model (opaque).
pub struct ic_sim {
    _private: [u8; 0],
}

// SAFETY: MAGIC_SIM is used by this kind only (checked distinct in handle.rs).
unsafe impl Opaque for ic_sim {
    type Inner = SimState;
    const MAGIC: u64 = MAGIC_SIM;
    const NAME: &'static str = "ic_sim";
}

pub struct SimState {
    sim: Simulator,
    model: &'static ModelInfo,
    /// The step's inputs, kept so that a step allocates nothing.
    u: Vec<f64>,
}

/// The exact-contact simulator of the default model `cube2d`: see `ic_sim_new_model`.
///
/// # Safety
///
/// As `ic_sim_new_model`.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_new(dt: f64, param_names: *const *const c_char, param_values: *const f64, n_params: usize) -> *mut ic_sim {
    // SAFETY: the same arguments, and NULL for the model.
    unsafe { ic_sim_new_model(std::ptr::null(), dt, param_names, param_values, n_params) }
}

/// The exact-contact simulator (semi-implicit Euler, Stewart-Trinkle LCP
/// per step) of `model` (NULL: `cube2d`) at step `dt` in [1e-6, 0.1] s,
/// with `n_params` parameters by name (the defaults for the others). The
/// state starts at zero: call `ic_sim_reset`. NULL on error (see
/// `ic_last_error(NULL)`).
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string; `param_names` and
/// `param_values` are NULL or hold `n_params` entries, each name NULL or a
/// NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_new_model(
    model: *const c_char,
    dt: f64,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
) -> *mut ic_sim {
    create::<ic_sim>("ic_sim_new", || {
        // SAFETY: `model` is NULL or NUL-terminated (this function's contract).
        let m = unsafe { model_arg(model) }?;
        if !(dt.is_finite() && (1e-6..=0.1).contains(&dt)) {
            return Err(Error::invalid("dt", format!("{dt} is outside the allowed range [1e-6, 0.1]")));
        }
        // SAFETY: the arrays hold `n_params` entries (this function's
        // contract).
        let p = unsafe { read_params(m, param_names, param_values, n_params) }?;
        let sim = Simulator::new(m, p.as_slice(), SimSettings::default().dt(dt)).map_err(|e| Error::new(IC_INVALID_ARGUMENT, e.to_string()))?;
        Ok(SimState { sim, model: m, u: vec![0.0; m.dims.nu] })
    })
}

/// Frees a simulator (NULL: nothing).
///
/// # Safety
///
/// No other thread uses `sim` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_free(sim: *mut ic_sim) {
    // SAFETY: `free` only looks `sim` up in the handle table; no other thread
    // uses the handle during the call (this function's contract).
    unsafe { free(sim, "ic_sim_free") }
}

/// Sets the state (`nx` values, finite) and the time to zero.
///
/// # Safety
///
/// No other thread uses `sim` during the call; `state` is NULL or holds
/// `nx` doubles.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_reset(sim: *mut ic_sim, state: *const f64) -> ic_status {
    // SAFETY: `call` only looks `sim` up in the handle table (a NULL, freed or
    // foreign value is refused unread); no other thread uses the handle during
    // the call (this function's contract).
    unsafe {
        call(sim, "ic_sim_reset", |s| {
            // SAFETY: `state` is NULL (refused) or holds nx doubles, the
            // handle's model's (this function's contract).
            let x = read_vec(state, s.model.dims.nx, "state")?;
            s.sim.reset(&x).map_err(|e| Error::invalid("state", e))
        })
    }
}

/// One step of dt under the inputs `u` (`nu` values, finite). A brake
/// input (a model with brakes, e.g. `cube2d_brake`'s `u_b`) is the brake's
/// capacity, in [0, its capacity parameter]; outside it IC_INVALID_ARGUMENT.
/// Writes the new state (`nx` values) to `state` and the step's mean
/// contact forces (`n_forces` values) to `forces` (either may be NULL).
/// IC_SOLVE_FAILED when the contact LCP cannot be solved (the state is then
/// left unchanged).
///
/// # Safety
///
/// No other thread uses `sim` during the call; `u` is NULL or holds `nu`
/// doubles; `state` is NULL or has room for `nx`, `forces` NULL or room for
/// `n_forces`.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_step(sim: *mut ic_sim, u: *const f64, state: *mut f64, forces: *mut f64) -> ic_status {
    // SAFETY: `call` only looks `sim` up in the handle table (a NULL, freed or
    // foreign value is refused unread); no other thread uses the handle during
    // the call (this function's contract).
    unsafe {
        call(sim, "ic_sim_step", |s| {
            // SAFETY: `u` is NULL (refused) or holds nu doubles, `s.u`'s length
            // (made from the model's nu in `ic_sim_new_model`).
            read_into(u, &mut s.u, "u")?;
            let info = s.sim.step(&s.u).map_err(|e| {
                let code = if matches!(e, cube::runtime::sim::SimError::BrakeCapacity { .. }) { IC_INVALID_ARGUMENT } else { IC_SOLVE_FAILED };
                Error::new(code, e.to_string())
            })?;
            let d = s.model.dims;
            // SAFETY: `state` and `forces` are NULL (skipped) or have room for
            // nx and n_forces doubles (this function's contract);
            // `write_optional` checks the values have those lengths.
            write_optional(state, s.sim.state(), d.nx);
            write_optional(forces, info.contact_forces(), d.n_forces);
            Ok(())
        })
    }
}

/// The current state into `state` (`nx` values).
///
/// # Safety
///
/// No other thread uses `sim` during the call; `state` is NULL or has room
/// for `nx` doubles.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_get_state(sim: *const ic_sim, state: *mut f64) -> ic_status {
    // SAFETY: `call` only looks `sim` up in the handle table (a NULL, freed or
    // foreign value is refused unread); no other thread uses the handle during
    // the call (this function's contract).
    unsafe {
        call(sim as *mut ic_sim, "ic_sim_get_state", |s| {
            if state.is_null() {
                return Err(Error::null("state"));
            }
            // SAFETY: non-null (checked above) with room for nx doubles (this
            // function's contract); `write_optional` checks the length.
            write_optional(state, s.sim.state(), s.model.dims.nx);
            Ok(())
        })
    }
}

/// Time since the last reset [s] (NaN for an invalid handle).
///
/// # Safety
///
/// No other thread uses `sim` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_time(sim: *const ic_sim) -> f64 {
    // SAFETY: `run` only looks `sim` up in the handle table (a NULL, freed or
    // foreign value is refused unread); no other thread uses the handle during
    // the call (this function's contract).
    unsafe { run(sim as *mut ic_sim, "ic_sim_time", |s| Ok(s.sim.time())) }.unwrap_or(f64::NAN)
}

/// A push: adds M(q)^-1 impulse to the velocities, for a generalized
/// impulse `impulse` of `nq` values (finite; for `cube2d` on (x, y, theta,
/// alpha)).
///
/// # Safety
///
/// No other thread uses `sim` during the call; `impulse` is NULL or holds
/// `nq` doubles.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_push(sim: *mut ic_sim, impulse: *const f64) -> ic_status {
    // SAFETY: `call` only looks `sim` up in the handle table (a NULL, freed or
    // foreign value is refused unread); no other thread uses the handle during
    // the call (this function's contract).
    unsafe {
        call(sim, "ic_sim_push", |s| {
            // SAFETY: `impulse` is NULL (refused) or holds nq doubles, the
            // handle's model's (this function's contract).
            let j = read_vec(impulse, s.model.dims.nq, "impulse")?;
            s.sim.apply_impulse(&j).map_err(|e| Error::new(IC_SOLVE_FAILED, e.to_string()))
        })
    }
}
