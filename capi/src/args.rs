//! Reading the caller's arguments: strings, input arrays, named values,
//! and writing output arrays.

use std::ffi::{c_char, CStr};

use cube::runtime::{ModelInfo, ParamValues};

use crate::status::Error;
use crate::ic_status::*;

pub(crate) unsafe fn str_arg<'a>(ptr: *const c_char, field: &str) -> Result<&'a str, Error> {
    if ptr.is_null() {
        return Err(Error::null(field));
    }
    unsafe { CStr::from_ptr(ptr) }.to_str().map_err(|_| Error::invalid(field, "is not valid UTF-8"))
}

pub(crate) fn finite(field: &str, value: f64) -> Result<f64, Error> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::invalid(field, format!("{value} is not finite")))
    }
}

/// An input array of `n` values, copied and checked finite.
pub(crate) unsafe fn read_vec(ptr: *const f64, n: usize, field: &str) -> Result<Vec<f64>, Error> {
    let mut out = vec![0.0; n];
    unsafe { read_into(ptr, &mut out, field) }?;
    Ok(out)
}

/// [`read_vec`] into a buffer the handle keeps: the step functions
/// allocate nothing (the field is named only on an error).
pub(crate) unsafe fn read_into(ptr: *const f64, out: &mut [f64], field: &str) -> Result<(), Error> {
    if ptr.is_null() {
        return Err(Error::null(field));
    }
    for (i, o) in out.iter_mut().enumerate() {
        *o = unsafe { ptr.add(i).read_unaligned() };
        if !o.is_finite() {
            return Err(Error::invalid(&format!("{field}[{i}]"), format!("{o} is not finite")));
        }
    }
    Ok(())
}

/// Write `values` to an optional fixed-size output (NULL: skipped).
pub(crate) unsafe fn write_optional(ptr: *mut f64, values: &[f64]) {
    if !ptr.is_null() {
        for (i, &v) in values.iter().enumerate() {
            unsafe { ptr.add(i).write_unaligned(v) };
        }
    }
}

/// An output array with its length: NULL only with length 0 (not written).
#[derive(Clone, Copy)]
pub(crate) struct OutArray {
    ptr: *mut f64,
    len: usize,
}

impl OutArray {
    pub(crate) unsafe fn new(ptr: *mut f64, len: usize, need: usize, field: &str, formula: &str, n: usize) -> Result<Self, Error> {
        if ptr.is_null() {
            if len != 0 {
                return Err(Error::new(IC_NULL_POINTER, format!("`{field}` is NULL but {field}_len = {len} (pass 0 to skip it)")));
            }
            return Ok(OutArray { ptr, len: 0 });
        }
        if len < need {
            return Err(Error::invalid(
                &format!("{field}_len"),
                format!("{len} is outside the allowed range [{need}, inf): {formula} entries for N = {n}"),
            ));
        }
        Ok(OutArray { ptr, len: need })
    }

    pub(crate) unsafe fn set(&self, i: usize, v: f64) {
        if i < self.len {
            unsafe { self.ptr.add(i).write_unaligned(v) };
        }
    }
}

/// `n` names and values (arrays that may be NULL only when `n` is 0).
pub(crate) unsafe fn read_named(names: *const *const c_char, values: *const f64, n: usize, what: &str) -> Result<Vec<(String, f64)>, Error> {
    if n == 0 {
        return Ok(vec![]);
    }
    if names.is_null() {
        return Err(Error::new(IC_NULL_POINTER, format!("`{what}_names` is NULL but n_{what}s = {n}")));
    }
    if values.is_null() {
        return Err(Error::new(IC_NULL_POINTER, format!("`{what}_values` is NULL but n_{what}s = {n}")));
    }
    if n > 1024 {
        return Err(Error::invalid(&format!("n_{what}s"), format!("{n} is outside the allowed range [0, 1024]")));
    }
    let mut out = vec![];
    for i in 0..n {
        let name = unsafe { str_arg(names.add(i).read_unaligned(), &format!("{what}_names[{i}]")) }?;
        let value = finite(&format!("{what}_values[{i}]"), unsafe { values.add(i).read_unaligned() })?;
        out.push((name.to_string(), value));
    }
    Ok(out)
}

/// Model parameters: the defaults with `n` overrides by name.
pub(crate) unsafe fn read_params(model: &'static ModelInfo, names: *const *const c_char, values: *const f64, n: usize) -> Result<ParamValues, Error> {
    let mut p = ParamValues::defaults(model);
    for (i, (name, value)) in unsafe { read_named(names, values, n, "param") }?.into_iter().enumerate() {
        p.set(&name, value).map_err(|e| Error::invalid(&format!("param_names[{i}]"), e))?;
    }
    Ok(p)
}

/// One of `allowed` names, as its type parses it.
pub(crate) fn parse_name<T: std::str::FromStr<Err = String>>(field: &str, value: &str) -> Result<T, Error> {
    value.parse::<T>().map_err(|e| Error::invalid(field, e))
}

#[cfg(test)]
mod tests {
    use cube::trajopt;

    use super::*;

    #[test]
    fn enum_names_are_the_toml_names() {
        assert_eq!(parse_name::<trajopt::Friction>("friction", "coulomb").ok(), Some(trajopt::Friction::Coulomb));
        let e = parse_name::<trajopt::Friction>("friction", "sticky").err().unwrap();
        assert_eq!(e.message, "invalid `friction`: \"sticky\" is not one of cone, coulomb");
    }
}
