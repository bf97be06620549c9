//! The balance MPC (`ic_mpc`) and every controller kind (`ic_controller`),
//! which share the MPC's options. One module because the header lists
//! functions in source order, and the controller functions sit between
//! `ic_mpc_new_model` and `ic_mpc_free` there.

use std::ffi::c_char;

use cube::control::runs::{MpcConfig, Resolve};
use cube::control::{BalanceMpc, Controller, Formulation};
use cube::runtime::trajectory::Trajectory;
use cube::runtime::ModelInfo;

use crate::args::{finite, read_into, read_named, read_params, read_vec, write_optional};
use crate::handle::{call, create, free, run, Opaque, MAGIC_CONTROLLER, MAGIC_MPC};
use crate::model::model_arg;
use crate::status::Error;
use crate::ic_status::{self, *};

/// `ic_mpc_options.formulation`: states kept as QP variables (banded KKT, the default).
pub const IC_FORMULATION_SPARSE: i32 = 0;
/// `ic_mpc_options.formulation`: states eliminated (dense KKT).
pub const IC_FORMULATION_CONDENSED: i32 = 1;

/// `ic_controller_new`'s kinds: the balance MPC on the model's balance
/// contact (Clarabel).
pub const IC_CONTROLLER_BALANCE_MPC: i32 = 0;
/// The LQR of the balance MPC's model and weights, saturated at u_max.
pub const IC_CONTROLLER_LQR: i32 = 1;
/// The paper's PD + QP baseline (the model's, where it has one).
pub const IC_CONTROLLER_PD: i32 = 2;
/// The time-varying MPC along a reference passed in, then the balance MPC.
pub const IC_CONTROLLER_TRACKING_MPC: i32 = 3;
/// The contact-implicit MPC (Ipopt on the full model every period) from
/// the ground, no reference: the swing-up and the balance.
pub const IC_CONTROLLER_CONTACT_IMPLICIT_MPC: i32 = 4;

/// `ic_mpc_options.size` of this version of the header (`sizeof(ic_mpc_options)`).
pub const IC_MPC_OPTIONS_SIZE: usize = 64;
const _: () = assert!(IC_MPC_OPTIONS_SIZE == std::mem::size_of::<ic_mpc_options>());

/// Settings of the balance MPC (`ic_mpc_default_options()` gives the
/// defaults). Versioned: `size` is the caller's `sizeof(ic_mpc_options)`,
/// so a library with more fields still reads an older caller's struct.
// Integer and float fields only: `read_options` copies a caller's prefix of
// any length over the defaults, which is sound because any bytes are a
// valid value of each (a bool or an enum field would not be).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ic_mpc_options {
    /// `sizeof(ic_mpc_options)` (IC_MPC_OPTIONS_SIZE); set by `ic_mpc_default_options`.
    pub size: usize,
    /// Prediction horizon in control periods, [1, 500]. Default 30.
    pub horizon: usize,
    /// Control period [s], [0.001, 1]. Default 0.02.
    pub dt: f64,
    /// Input limit |u| <= u_max, [1e-6, 1e6]. Default 10.
    pub u_max: f64,
    /// The MPC keeps the contact force inside friction_margin * mu, [0, 1]. Default 0.7.
    pub friction_margin: f64,
    /// Least normal force on the contact, as a fraction of its resting value, [0, 1]. Default 0.2.
    pub min_normal_fraction: f64,
    /// Wall-clock limit of one QP solve [s], [1e-4, 10]; a late solve falls back to the LQR. Default 0.05.
    pub qp_time_limit: f64,
    /// IC_FORMULATION_SPARSE (default) or IC_FORMULATION_CONDENSED.
    pub formulation: i32,
}

/// A balance MPC on the model's balance contact (opaque).
pub struct ic_mpc {
    _private: [u8; 0],
}

/// Any controller of a model, one kind of `IC_CONTROLLER_*` (opaque).
pub struct ic_controller {
    _private: [u8; 0],
}

/// What a controller's steps have cost so far (`ic_controller_stats`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ic_controller_statistics {
    /// Control steps (`ic_controller_step` calls that returned IC_OK).
    pub steps: usize,
    /// Steps whose optimizer failed or ran out of time, so a safe input was
    /// applied (the balance MPC's LQR, the contact-implicit MPC's last
    /// feasible plan).
    pub fallbacks: usize,
    /// Steps whose optimizer was stopped by its wall-clock limit (its point
    /// used if feasible, else a fallback): the machine was too slow or too
    /// busy for the period.
    pub late: usize,
    /// The optimizer's iterations in all steps and in the last one (0 for
    /// a law without one: the LQR, the PD).
    pub iterations: usize,
    pub last_iterations: usize,
    /// Wall-clock time of the last step and the longest [s].
    pub last_solve_seconds: f64,
    pub max_solve_seconds: f64,
    /// The controller's period now [s] (a contact-implicit MPC that handed
    /// over to the balance MPC runs at the balance MPC's).
    pub period: f64,
}

// SAFETY: MAGIC_MPC is used by this kind only (checked distinct in handle.rs).
unsafe impl Opaque for ic_mpc {
    type Inner = MpcState;
    const MAGIC: u64 = MAGIC_MPC;
    const NAME: &'static str = "ic_mpc";
}

// SAFETY: MAGIC_CONTROLLER is used by this kind only (checked distinct in
// handle.rs).
unsafe impl Opaque for ic_controller {
    type Inner = ControllerState;
    const MAGIC: u64 = MAGIC_CONTROLLER;
    const NAME: &'static str = "ic_controller";
}

pub struct MpcState {
    mpc: BalanceMpc,
    dt: f64,
    wrap: WrapCheck,
    /// The step's state and inputs, kept so that a step allocates nothing.
    x: Vec<f64>,
    u: Vec<f64>,
}

/// The defaults of `cube mpc balance`.
#[no_mangle]
pub extern "C" fn ic_mpc_default_options() -> ic_mpc_options {
    let c = MpcConfig::default();
    ic_mpc_options {
        size: IC_MPC_OPTIONS_SIZE,
        horizon: c.horizon,
        dt: c.dt,
        u_max: c.u_max,
        friction_margin: c.friction_margin,
        min_normal_fraction: c.min_normal_fraction,
        qp_time_limit: c.qp_time_limit,
        formulation: match c.formulation {
            Formulation::Sparse => IC_FORMULATION_SPARSE,
            Formulation::Condensed => IC_FORMULATION_CONDENSED,
        },
    }
}

/// The caller's options: the defaults, overwritten by as many fields as
/// the caller's `size` says its struct has.
///
/// # Safety
///
/// `options` is NULL or points to a struct whose first field, a `size_t`,
/// says how many bytes of it are readable (any alignment).
unsafe fn read_options(options: *const ic_mpc_options) -> Result<ic_mpc_options, Error> {
    let mut o = ic_mpc_default_options();
    if options.is_null() {
        return Ok(o);
    }
    // SAFETY: non-null (checked above); its first field is a readable size_t
    // (this function's contract), read unaligned and without a reference.
    let size = unsafe { std::ptr::addr_of!((*options).size).read_unaligned() };
    if size < std::mem::size_of::<usize>() || size > IC_MPC_OPTIONS_SIZE {
        return Err(Error::invalid(
            "options.size",
            format!("{size} is outside the allowed range [{}, {IC_MPC_OPTIONS_SIZE}]: set it to sizeof(ic_mpc_options), or start from ic_mpc_default_options()", std::mem::size_of::<usize>()),
        ));
    }
    // SAFETY: the caller's struct has `size` readable bytes (this function's
    // contract), and `size` <= IC_MPC_OPTIONS_SIZE, the size of `o` (checked
    // above), a local that cannot overlap it; any bytes are valid values of its
    // integer and float fields, so a partial field is still a value.
    unsafe { std::ptr::copy_nonoverlapping(options as *const u8, std::ptr::addr_of_mut!(o) as *mut u8, size) };
    o.size = IC_MPC_OPTIONS_SIZE;
    Ok(o)
}

/// A balance MPC of the default model `cube2d` on corner A: see
/// `ic_mpc_new_model`.
///
/// # Safety
///
/// As `ic_mpc_new_model`.
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_new(
    options: *const ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
) -> *mut ic_mpc {
    // SAFETY: the same arguments, NULL for the model and no weights.
    unsafe { ic_mpc_new_model(std::ptr::null(), options, param_names, param_values, n_params, std::ptr::null(), std::ptr::null(), 0) }
}

/// A balance MPC of `model` (NULL: `cube2d`), linearized at its resting pose
/// on its balance contact (computed from the model and the parameters),
/// with `options` (NULL: the defaults), the model parameters it believes
/// (`n_params` names and values; the defaults for the others) and weights
/// (`n_weights` names of reduced states or inputs, e.g. for `cube2d`
/// "theta", "thetad", "alphad" [rad, rad/s] and "u"; the model's defaults
/// for the others). NULL on error (see `ic_last_error(NULL)`).
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string; `options` is NULL or an
/// `ic_mpc_options` with at least `options->size` readable bytes; the name
/// and value arrays are NULL or hold `n_params` (`n_weights`) entries, each
/// name NULL or a NUL-terminated string.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ic_mpc_new_model(
    model: *const c_char,
    options: *const ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
    weight_names: *const *const c_char,
    weight_values: *const f64,
    n_weights: usize,
) -> *mut ic_mpc {
    create::<ic_mpc>("ic_mpc_new", || {
        // SAFETY: `model` is NULL or NUL-terminated (this function's contract).
        let m = unsafe { model_arg(model) }?;
        // SAFETY: `options` is NULL or has `size` readable bytes (this
        // function's contract).
        let o = unsafe { read_options(options) }?;
        // SAFETY: the arrays hold `n_params` and `n_weights` entries (this
        // function's contract).
        let cfg = unsafe { mpc_config(m, &o, param_names, param_values, n_params, weight_names, weight_values, n_weights) }?;
        let setup = cfg.setup().map_err(|e| Error::new(IC_INVALID_ARGUMENT, e.to_string()))?;
        let mpc = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(&setup))
            .map_err(|e| Error::new(IC_INVALID_ARGUMENT, format!("no balance MPC for these options and parameters: {e}")))?;
        let wrap = WrapCheck::new(&setup);
        Ok(MpcState { mpc, dt: o.dt, x: vec![0.0; m.dims.nx], u: vec![0.0; m.dims.nu], wrap })
    })
}

/// The configuration an MPC handle is made from: options, parameters and
/// weights by name, as `ic_mpc_new_model` reads them.
///
/// # Safety
///
/// The name and value arrays are as [`read_named`] needs for `n_params`
/// and `n_weights` entries.
unsafe fn mpc_config(
    model: &'static ModelInfo,
    o: &ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
    weight_names: *const *const c_char,
    weight_values: *const f64,
    n_weights: usize,
) -> Result<MpcConfig, Error> {
    let formulation = match o.formulation {
        IC_FORMULATION_SPARSE => Formulation::Sparse,
        IC_FORMULATION_CONDENSED => Formulation::Condensed,
        f => return Err(Error::invalid("formulation", format!("{f} is not IC_FORMULATION_SPARSE (0) or IC_FORMULATION_CONDENSED (1)"))),
    };
    // SAFETY: the parameter arrays hold `n_params` entries (this function's
    // contract).
    let p = unsafe { read_params(model, param_names, param_values, n_params) }?;
    let mut cfg = MpcConfig {
        model: model.name.to_string(),
        horizon: o.horizon,
        dt: o.dt,
        u_max: o.u_max,
        friction_margin: o.friction_margin,
        min_normal_fraction: o.min_normal_fraction,
        qp_time_limit: o.qp_time_limit,
        formulation,
        params: p.to_map(),
        ..MpcConfig::default()
    };
    // SAFETY: the weight arrays hold `n_weights` entries (this function's
    // contract).
    for (name, value) in unsafe { read_named(weight_names, weight_values, n_weights, "weight") }? {
        if model.input_names.contains(&name.as_str()) {
            cfg.input_weights.insert(name, value);
        } else {
            cfg.state_weights.insert(name, value);
        }
    }
    cfg.validate().map_err(|e| Error::new(IC_INVALID_ARGUMENT, e.to_string()))?;
    Ok(cfg)
}

/// Angles are not wrapped by the controllers: a kept coordinate that the
/// model declares an angle (`ModelInfo::angles`, from its manifest) and
/// that is more than pi from its resting value is refused, naming it. A
/// length, such as the hopper's leg, is never taken for an angle.
#[derive(Clone, Debug)]
struct WrapCheck {
    angles: Vec<(usize, f64, &'static str)>,
}

impl WrapCheck {
    fn new(setup: &cube::control::runs::Setup) -> Self {
        let names = setup.model.coordinate_names;
        let angles = setup.coords.kept().into_iter().filter(|&i| setup.model.is_angle(i)).map(|i| (i, setup.rest.q[i], names[i])).collect();
        WrapCheck { angles }
    }

    fn check(&self, state: &[f64]) -> Result<(), Error> {
        for &(i, rest, name) in &self.angles {
            if (state[i] - rest).abs() > std::f64::consts::PI {
                return Err(Error::invalid(
                    &format!("state[{i}]"),
                    format!("{name} = {} is more than pi from the resting {rest}: wrap the angle into (rest - pi, rest + pi]", state[i]),
                ));
            }
        }
        Ok(())
    }
}

pub struct ControllerState {
    controller: Box<dyn Controller + Send>,
    wrap: WrapCheck,
    x: Vec<f64>,
    u: Vec<f64>,
    stats: ic_controller_statistics,
}

/// A controller of `model` (NULL: `cube2d`) of kind `kind`
/// (`IC_CONTROLLER_*`), with `options` (NULL: the defaults; `horizon`,
/// `dt`, the friction and QP fields are those of the balance MPC, which the
/// LQR shares and the tracking and contact-implicit MPCs hand over to or
/// are compared with; `u_max` bounds every kind), the model parameters it
/// believes and weights by name as for `ic_mpc_new_model`.
///
/// `reference_*` are used by IC_CONTROLLER_TRACKING_MPC only (NULL and 0
/// for the others): a swing-up trajectory in the layout `ic_trajopt_solve`
/// writes, `reference_knots` = N intervals of `reference_h` seconds,
/// states `(N + 1) * nx`, inputs `N * nu`, forces `N * n_forces`; it must
/// start where the model's swing-up starts and end at its upright.
///
/// IC_CONTROLLER_CONTACT_IMPLICIT_MPC builds its transcription here and
/// makes its first plan, to convergence, from the model's swing-up start
/// (lying on face AB at rest for the cube: a fraction of a second, before
/// any step), then solves from the measured state at every step, each
/// solve stopped at its period; its period is 40 ms until, near the
/// upright, it hands over to the balance MPC, whose period
/// (`ic_controller_period`, asked after every step) it then has. Its
/// settings are the model's (README, "MPC swing-up without a reference").
///
/// NULL on error (see `ic_last_error(NULL)`).
///
/// # Safety
///
/// As `ic_mpc_new_model` for `model`, `options`, the parameters and the
/// weights; for IC_CONTROLLER_TRACKING_MPC, `reference_states`,
/// `reference_inputs` and `reference_forces` are NULL or hold the
/// `(N + 1) * nx`, `N * nu` and `N * n_forces` doubles above (other kinds
/// do not read them).
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ic_controller_new(
    model: *const c_char,
    kind: i32,
    options: *const ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
    weight_names: *const *const c_char,
    weight_values: *const f64,
    n_weights: usize,
    reference_knots: usize,
    reference_h: f64,
    reference_states: *const f64,
    reference_inputs: *const f64,
    reference_forces: *const f64,
) -> *mut ic_controller {
    create::<ic_controller>("ic_controller_new", || {
        // SAFETY: `model` is NULL or NUL-terminated (this function's contract).
        let m = unsafe { model_arg(model) }?;
        // SAFETY: `options` is NULL or has `size` readable bytes (this
        // function's contract).
        let o = unsafe { read_options(options) }?;
        // SAFETY: the arrays hold `n_params` and `n_weights` entries (this
        // function's contract).
        let mut cfg = unsafe { mpc_config(m, &o, param_names, param_values, n_params, weight_names, weight_values, n_weights) }?;
        let bad = |e: cube::control::runs::RunError| Error::new(IC_INVALID_ARGUMENT, e.to_string());
        let controller: Box<dyn Controller + Send> = match kind {
            IC_CONTROLLER_BALANCE_MPC | IC_CONTROLLER_LQR | IC_CONTROLLER_PD => {
                cfg.controller = match kind {
                    IC_CONTROLLER_BALANCE_MPC => cube::control::runs::ControllerKind::Mpc,
                    IC_CONTROLLER_LQR => cube::control::runs::ControllerKind::Lqr,
                    _ => cube::control::runs::ControllerKind::Pd,
                };
                let setup = cfg.setup().map_err(bad)?;
                cfg.controller(&setup).map_err(bad)?
            }
            IC_CONTROLLER_TRACKING_MPC => {
                let d = m.dims;
                let n = reference_knots;
                if n == 0 || n > 100_000 {
                    return Err(Error::invalid("reference_knots", format!("{n} is outside the allowed range [1, 100000]")));
                }
                if !(reference_h.is_finite() && reference_h > 0.0) {
                    return Err(Error::invalid("reference_h", format!("{reference_h} must be positive and finite")));
                }
                // SAFETY: each of the three arrays is NULL (refused) or holds
                // the (N + 1) * nx, N * nu and N * n_forces doubles of the
                // model (this function's contract); N <= 100000 (checked
                // above), so the lengths do not overflow.
                let states = unsafe { read_vec(reference_states, (n + 1) * d.nx, "reference_states") }?;
                // SAFETY: see above.
                let inputs = unsafe { read_vec(reference_inputs, n * d.nu, "reference_inputs") }?;
                // SAFETY: see above.
                let forces = unsafe { read_vec(reference_forces, n * d.n_forces, "reference_forces") }?;
                let reference = Trajectory {
                    h: reference_h,
                    states: states.chunks(d.nx).map(<[f64]>::to_vec).collect(),
                    inputs: inputs.chunks(d.nu).map(<[f64]>::to_vec).collect(),
                    forces: forces.chunks(d.n_forces).map(<[f64]>::to_vec).collect(),
                    slacks: vec![],
                };
                let setup = cfg.setup().map_err(bad)?;
                cube::control::runs::check_reference_in(&setup, &reference).map_err(|e| Error::invalid("reference", e))?;
                Box::new(cube::control::runs::tracking_controller(&cfg, &setup, &reference).map_err(bad)?)
            }
            IC_CONTROLLER_CONTACT_IMPLICIT_MPC => {
                let setup = cfg.setup().map_err(bad)?;
                let (_, start, _) = cube::control::runs::reference_free_settings(&cfg, &setup).map_err(bad)?;
                Box::new(cube::control::runs::reference_free_controller(&cfg, &setup, &start, true).map_err(bad)?)
            }
            k => return Err(Error::invalid("kind", format!("{k} is not an IC_CONTROLLER_* kind (0 to 4)"))),
        };
        let setup = cfg.setup().map_err(bad)?;
        Ok(ControllerState { controller, wrap: WrapCheck::new(&setup), x: vec![0.0; m.dims.nx], u: vec![0.0; m.dims.nu], stats: ic_controller_statistics::default() })
    })
}

/// Frees a controller (NULL: nothing).
///
/// # Safety
///
/// No other thread uses `controller` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_controller_free(controller: *mut ic_controller) {
    // SAFETY: `free` only looks `controller` up in the handle table; no other
    // thread uses the handle during the call (this function's contract).
    unsafe { free(controller, "ic_controller_free") }
}

/// One control step at time `t` [s] since the start of the run (the
/// tracking MPC reads its reference at `t`; the others ignore it): the
/// inputs (`nu` values into `u`, held for `ic_controller_period`) for the
/// measured full state (`nx` values, finite; the balance controllers read
/// the pinned coordinates only, for `cube2d` theta, thetad and alphad, not
/// x and y; the tracking and contact-implicit MPCs read all of it). Angles
/// are not wrapped: a balance coordinate more than pi from its resting
/// value (theta near pi/4 + 2 pi) is IC_INVALID_ARGUMENT. `solve_seconds`
/// may be NULL. A failed or late solve falls back (the balance MPC to its
/// LQR, the contact-implicit MPC to its last feasible plan) and is still
/// IC_OK.
///
/// # Safety
///
/// No other thread uses `controller` during the call; `state` is NULL or
/// holds `nx` doubles; `u` is NULL or has room for `nu`; `solve_seconds` is
/// NULL or points to a writable double.
#[no_mangle]
pub unsafe extern "C" fn ic_controller_step(controller: *mut ic_controller, t: f64, state: *const f64, u: *mut f64, solve_seconds: *mut f64) -> ic_status {
    // SAFETY: `call` only looks `controller` up in the handle table (a NULL,
    // freed or foreign value is refused unread); no other thread uses the
    // handle during the call (this function's contract).
    unsafe {
        call(controller, "ic_controller_step", |s| {
            finite("t", t)?;
            // SAFETY: `state` is NULL (refused) or holds nx doubles, `s.x`'s
            // length (made from the model's nx in `ic_controller_new`).
            read_into(state, &mut s.x, "state")?;
            if u.is_null() {
                return Err(Error::null("u"));
            }
            s.wrap.check(&s.x)?;
            let info = s.controller.control(t, &s.x, &mut s.u);
            let st = &mut s.stats;
            st.steps += 1;
            st.fallbacks += info.fallback as usize;
            st.late += info.late as usize;
            st.iterations += info.iterations;
            st.last_iterations = info.iterations;
            st.last_solve_seconds = info.solve_seconds;
            st.max_solve_seconds = st.max_solve_seconds.max(info.solve_seconds);
            // SAFETY: `u` is non-null (checked above) with room for nu doubles,
            // and `s.u` has nu (made from the model's nu in
            // `ic_controller_new`, only lent as a slice since); `solve_seconds`
            // is NULL (skipped) or one writable double (this function's
            // contract).
            write_optional(u, &s.u, s.u.len());
            write_optional(solve_seconds, &[info.solve_seconds], 1);
            Ok(())
        })
    }
}

/// The controller's period [s] (NaN for an invalid handle). It may change
/// after a step: a contact-implicit MPC that hands over to the balance MPC
/// near the upright then runs at the balance MPC's period, so a loop asks
/// again after every step.
///
/// # Safety
///
/// No other thread uses `controller` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_controller_period(controller: *const ic_controller) -> f64 {
    // SAFETY: `run` only looks `controller` up in the handle table (a NULL,
    // freed or foreign value is refused unread); no other thread uses the
    // handle during the call (this function's contract).
    unsafe { run(controller as *mut ic_controller, "ic_controller_period", |s| Ok(s.controller.period())) }.unwrap_or(f64::NAN)
}

/// The controller's statistics so far into `stats` (see
/// `ic_controller_statistics`): steps, fallbacks, the optimizer's
/// iterations and solve times, the current period.
///
/// # Safety
///
/// No other thread uses `controller` during the call; `stats` is NULL or
/// points to a writable `ic_controller_statistics`.
#[no_mangle]
pub unsafe extern "C" fn ic_controller_stats(controller: *const ic_controller, stats: *mut ic_controller_statistics) -> ic_status {
    // SAFETY: `call` only looks `controller` up in the handle table (a NULL,
    // freed or foreign value is refused unread); no other thread uses the
    // handle during the call (this function's contract).
    unsafe {
        call(controller as *mut ic_controller, "ic_controller_stats", |s| {
            if stats.is_null() {
                return Err(Error::null("stats"));
            }
            let mut out = s.stats;
            out.period = s.controller.period();
            // SAFETY: non-null (checked above) and, by this function's
            // contract, one writable ic_controller_statistics; written
            // unaligned, as every other output, so no alignment is assumed.
            stats.write_unaligned(out);
            Ok(())
        })
    }
}

/// Frees an MPC (NULL: nothing).
///
/// # Safety
///
/// No other thread uses `mpc` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_free(mpc: *mut ic_mpc) {
    // SAFETY: `free` only looks `mpc` up in the handle table; no other thread
    // uses the handle during the call (this function's contract).
    unsafe { free(mpc, "ic_mpc_free") }
}

/// One control step: the inputs (`nu` values into `u`) for the measured
/// full state `state` (`nx` values, finite), to be held for one control
/// period (`ic_mpc_period`). The controller reads the pinned coordinates
/// only (for `cube2d`: theta, thetad, alphad; not x, y). `solve_seconds`
/// may be NULL. When the QP fails the saturated LQR of the same model gives
/// the inputs (still IC_OK; `ic_mpc_fallbacks` counts these).
///
/// # Safety
///
/// No other thread uses `mpc` during the call; `state` is NULL or holds
/// `nx` doubles; `u` is NULL or has room for `nu`; `solve_seconds` is NULL
/// or points to a writable double.
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_step(mpc: *mut ic_mpc, state: *const f64, u: *mut f64, solve_seconds: *mut f64) -> ic_status {
    // SAFETY: `call` only looks `mpc` up in the handle table (a NULL, freed or
    // foreign value is refused unread); no other thread uses the handle during
    // the call (this function's contract).
    unsafe {
        call(mpc, "ic_mpc_step", |s| {
            // SAFETY: `state` is NULL (refused) or holds nx doubles, `s.x`'s
            // length (made from the model's nx in `ic_mpc_new_model`).
            read_into(state, &mut s.x, "state")?;
            if u.is_null() {
                return Err(Error::null("u"));
            }
            s.wrap.check(&s.x)?;
            let info = s.mpc.control(0.0, &s.x, &mut s.u);
            // SAFETY: `u` is non-null (checked above) with room for nu doubles,
            // and `s.u` has nu (made from the model's nu in `ic_mpc_new_model`,
            // only lent as a slice since); `solve_seconds` is NULL (skipped) or
            // one writable double (this function's contract).
            write_optional(u, &s.u, s.u.len());
            write_optional(solve_seconds, &[info.solve_seconds], 1);
            Ok(())
        })
    }
}

/// The control period dt [s] (NaN for an invalid handle).
///
/// # Safety
///
/// No other thread uses `mpc` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_period(mpc: *const ic_mpc) -> f64 {
    // SAFETY: `run` only looks `mpc` up in the handle table (a NULL, freed or
    // foreign value is refused unread); no other thread uses the handle during
    // the call (this function's contract).
    unsafe { run(mpc as *mut ic_mpc, "ic_mpc_period", |s| Ok(s.dt)) }.unwrap_or(f64::NAN)
}

/// Steps whose QP failed and whose inputs came from the saturated LQR.
///
/// # Safety
///
/// No other thread uses `mpc` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_fallbacks(mpc: *const ic_mpc) -> usize {
    // SAFETY: `run` only looks `mpc` up in the handle table (a NULL, freed or
    // foreign value is refused unread); no other thread uses the handle during
    // the call (this function's contract).
    unsafe { run(mpc as *mut ic_mpc, "ic_mpc_fallbacks", |s| Ok(s.mpc.fallbacks)) }.unwrap_or(0)
}
