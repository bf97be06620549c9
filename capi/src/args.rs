//! Reading the caller's arguments: strings, input arrays, named values,
//! and writing output arrays.

use std::ffi::{c_char, CStr};

use cube::runtime::{ModelInfo, ParamValues};

use crate::status::Error;
use crate::ic_status::*;

/// A string argument, which must be UTF-8.
///
/// # Safety
///
/// `ptr` is NULL or points to a NUL-terminated string that stays valid and
/// unchanged for `'a`.
pub(crate) unsafe fn str_arg<'a>(ptr: *const c_char, field: &str) -> Result<&'a str, Error> {
    if ptr.is_null() {
        return Err(Error::null(field));
    }
    // SAFETY: non-null (checked above) and, by this function's contract, a
    // NUL-terminated string valid for 'a.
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
///
/// # Safety
///
/// `ptr` is NULL or valid for reading `n` doubles (any alignment).
pub(crate) unsafe fn read_vec(ptr: *const f64, n: usize, field: &str) -> Result<Vec<f64>, Error> {
    let mut out = vec![0.0; n];
    // SAFETY: `out` has the `n` entries this function's contract makes readable
    // at `ptr`.
    unsafe { read_into(ptr, &mut out, field) }?;
    Ok(out)
}

/// [`read_vec`] into a buffer the handle keeps: the step functions
/// allocate nothing (the field is named only on an error).
///
/// # Safety
///
/// `ptr` is NULL or valid for reading `out.len()` doubles (any alignment).
pub(crate) unsafe fn read_into(ptr: *const f64, out: &mut [f64], field: &str) -> Result<(), Error> {
    if ptr.is_null() {
        return Err(Error::null(field));
    }
    for (i, o) in out.iter_mut().enumerate() {
        // SAFETY: non-null (checked above) and i < out.len(), which this
        // function's contract makes readable; unaligned reads need no
        // alignment.
        *o = unsafe { ptr.add(i).read_unaligned() };
        if !o.is_finite() {
            return Err(Error::invalid(&format!("{field}[{i}]"), format!("{o} is not finite")));
        }
    }
    Ok(())
}

/// Write `values` to an optional output of `n` entries (NULL: skipped).
///
/// # Safety
///
/// `ptr` is NULL or valid for writing `n` doubles (any alignment).
pub(crate) unsafe fn write_optional(ptr: *mut f64, values: &[f64], n: usize) {
    // The caller sized its array from the model's dims, while `values` comes
    // from library or model code (a problem's balance start, say): a length
    // of its own must not write past the array. The panic is caught and
    // reported as IC_INTERNAL.
    assert_eq!(values.len(), n, "internal: an output of {n} entries got {} values", values.len());
    if !ptr.is_null() {
        for (i, &v) in values.iter().enumerate() {
            // SAFETY: non-null (checked above) and i < n (asserted above),
            // which this function's contract makes writable.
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
    /// `ptr` and its length `len` as the caller passed them, for `need`
    /// entries (`formula` for N = `n`, named in the error).
    ///
    /// # Safety
    ///
    /// `ptr` is NULL or valid for writing `len` doubles (any alignment) for
    /// as long as the `OutArray` is used.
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

    /// Entry `i` (none when `i` is past the entries `new` was asked for).
    pub(crate) fn set(&self, i: usize, v: f64) {
        if i < self.len {
            // SAFETY: `len` is 0 for NULL, else `need`, which `new` checked is
            // at most the caller's length, valid for writing by `new`'s
            // contract; i < len.
            unsafe { self.ptr.add(i).write_unaligned(v) };
        }
    }
}

/// `n` names and values (arrays that may be NULL only when `n` is 0).
///
/// # Safety
///
/// `names` and `values` are NULL or valid for reading `n` entries (any
/// alignment); each name is NULL or a NUL-terminated string.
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
        // SAFETY: `names` is non-null (checked above) and i < n, readable by
        // this function's contract, as is the string it points to (NULL is
        // refused by `str_arg`); the name is copied before returning.
        let name = unsafe { str_arg(names.add(i).read_unaligned(), &format!("{what}_names[{i}]")) }?;
        // SAFETY: `values` is non-null (checked above) and i < n, readable by
        // this function's contract.
        let value = finite(&format!("{what}_values[{i}]"), unsafe { values.add(i).read_unaligned() })?;
        out.push((name.to_string(), value));
    }
    Ok(out)
}

/// Model parameters: the defaults with `n` overrides by name.
///
/// # Safety
///
/// As [`read_named`].
pub(crate) unsafe fn read_params(model: &'static ModelInfo, names: *const *const c_char, values: *const f64, n: usize) -> Result<ParamValues, Error> {
    let mut p = ParamValues::defaults(model);
    // SAFETY: this function's contract is `read_named`'s.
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

    #[test]
    fn an_output_of_another_length_is_refused_before_writing() {
        let mut out = [7.0; 3];
        // SAFETY: `out` has the 3 entries claimed.
        let wrote = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe { write_optional(out.as_mut_ptr(), &[1.0; 4], 3) }));
        assert!(wrote.is_err(), "4 values into 3 entries must panic (caught as IC_INTERNAL)");
        assert_eq!(out, [7.0; 3], "nothing written");
        // SAFETY: as above.
        unsafe { write_optional(out.as_mut_ptr(), &[1.0, 2.0, 3.0], 3) };
        assert_eq!(out, [1.0, 2.0, 3.0]);
        // SAFETY: NULL is skipped.
        unsafe { write_optional(std::ptr::null_mut(), &[1.0], 1) };
    }
}
