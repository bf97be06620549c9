//! Models: their sizes and the start of a balance run.

use std::ffi::c_char;

use cube::runtime::ModelInfo;

use crate::args::{finite, read_params, str_arg, write_optional};
use crate::handle::call_free;
use crate::status::Error;
use crate::ic_status;

/// The sizes of a model: every array of the API has a length made of these.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ic_dims {
    /// Generalized coordinates.
    pub nq: usize,
    /// States: the coordinates, then their rates (2 nq).
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Contact points.
    pub n_contacts: usize,
    /// Contact force components, `(lt, ln)` per contact (2 n_contacts).
    pub n_forces: usize,
    /// Physical parameters.
    pub n_params: usize,
}

/// A model by name (NULL: the default model, `cube2d`).
///
/// # Safety
///
/// `name` is NULL or a NUL-terminated string, valid during the call (the
/// model returned does not borrow it).
pub(crate) unsafe fn model_arg(name: *const c_char) -> Result<&'static ModelInfo, Error> {
    if name.is_null() {
        return cube::models::by_name(cube::models::default_name()).map_err(|e| Error::invalid("model", e));
    }
    // SAFETY: non-null (checked above) and NUL-terminated by this function's
    // contract; the &str is only looked up.
    let name = unsafe { str_arg(name, "model") }?;
    cube::models::by_name(name).map_err(|e| Error::invalid("model", e))
}

pub(crate) fn dims_of(model: &ModelInfo) -> ic_dims {
    let d = model.dims;
    ic_dims { nq: d.nq, nx: d.nx, nu: d.nu, n_contacts: d.n_contacts, n_forces: d.n_forces, n_params: model.params.len() }
}

/// The sizes of `model` (NULL: `cube2d`) into `dims`.
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string; `dims` is NULL or points to
/// a writable `ic_dims`.
#[no_mangle]
pub unsafe extern "C" fn ic_model_dims(model: *const c_char, dims: *mut ic_dims) -> ic_status {
    call_free("ic_model_dims", || {
        // SAFETY: `model` is NULL or NUL-terminated (this function's contract).
        let m = unsafe { model_arg(model) }?;
        if dims.is_null() {
            return Err(Error::null("dims"));
        }
        // SAFETY: non-null (checked above) and writable by this function's
        // contract; an unaligned write needs no alignment.
        unsafe { dims.write_unaligned(dims_of(m)) };
        Ok(())
    })
}

/// The start of a balance run (`cube mpc balance --offset`): the model at
/// rest on its balance contact, `offset` away from the resting pose (for
/// `cube2d`: the cube's angle theta* + offset, corner A at the origin), with
/// `n_params` parameters by name. Writes `nx` values into `state`.
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string; `param_names` and
/// `param_values` are NULL or hold `n_params` entries, each name NULL or a
/// NUL-terminated string; `state` is NULL or has room for `nx` doubles.
#[no_mangle]
pub unsafe extern "C" fn ic_balance_start(
    model: *const c_char,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
    offset: f64,
    state: *mut f64,
) -> ic_status {
    call_free("ic_balance_start", || {
        // SAFETY: `model` is NULL or NUL-terminated (this function's contract).
        let m = unsafe { model_arg(model) }?;
        finite("offset", offset)?;
        // SAFETY: the arrays hold `n_params` entries (this function's
        // contract).
        let p = unsafe { read_params(m, param_names, param_values, n_params) }?;
        if state.is_null() {
            return Err(Error::null("state"));
        }
        let task = cube::problems::balancing(m).map_err(|e| Error::invalid("model", e))?;
        let rest = task.rest(&p).map_err(|e| Error::invalid("param_values", e))?;
        let s = task.start(&p, &rest, offset).map_err(|e| Error::invalid("offset", e))?;
        // SAFETY: `state` is non-null (checked above) with room for nx doubles
        // (this function's contract); `write_optional` checks that the start
        // has nx values.
        unsafe { write_optional(state, &s, m.dims.nx) };
        Ok(())
    })
}
