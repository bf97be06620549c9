//! Ipopt 3.14 with MUMPS, behind the small C interface of `cpp/ic_ipopt.h`.
//!
//! Ipopt is compiled from the source the `ipopt-src` crate carries (nothing
//! is downloaded) and gets Debian's sequential MUMPS (`libmumps-seq-dev`)
//! through Ipopt's custom-linear-solver hook. The build script prints every
//! link line, so dependent crates need no configuration of their own.
//!
//! Safe use is `cube_runtime::ipopt`; this crate is only the boundary.
#![allow(non_camel_case_types)]

// Links Ipopt's static library, which this crate's C++ calls into.
extern crate ipopt_src;

use std::ffi::{c_char, c_int, c_long, c_void};

pub type ic_number = f64;
pub type ic_index = c_int;
pub type ic_bool = c_int;
pub type ic_user_data = *mut c_void;

pub type ic_sizes_cb = Option<
    unsafe extern "C" fn(*mut ic_index, *mut ic_index, *mut ic_index, *mut ic_index, ic_user_data) -> ic_bool,
>;
pub type ic_init_cb = Option<
    unsafe extern "C" fn(
        ic_index,
        ic_bool,
        *mut ic_number,
        ic_bool,
        *mut ic_number,
        *mut ic_number,
        ic_index,
        ic_bool,
        *mut ic_number,
        ic_user_data,
    ) -> ic_bool,
>;
pub type ic_bounds_cb = Option<
    unsafe extern "C" fn(
        ic_index,
        *mut ic_number,
        *mut ic_number,
        ic_index,
        *mut ic_number,
        *mut ic_number,
        ic_user_data,
    ) -> ic_bool,
>;
pub type ic_eval_f_cb =
    Option<unsafe extern "C" fn(ic_index, *const ic_number, ic_bool, *mut ic_number, ic_user_data) -> ic_bool>;
pub type ic_eval_grad_f_cb =
    Option<unsafe extern "C" fn(ic_index, *const ic_number, ic_bool, *mut ic_number, ic_user_data) -> ic_bool>;
pub type ic_eval_g_cb = Option<
    unsafe extern "C" fn(ic_index, *const ic_number, ic_bool, ic_index, *mut ic_number, ic_user_data) -> ic_bool,
>;
pub type ic_eval_jac_g_cb = Option<
    unsafe extern "C" fn(
        ic_index,
        *const ic_number,
        ic_bool,
        ic_index,
        ic_index,
        *mut ic_index,
        *mut ic_index,
        *mut ic_number,
        ic_user_data,
    ) -> ic_bool,
>;
pub type ic_eval_h_cb = Option<
    unsafe extern "C" fn(
        ic_index,
        *const ic_number,
        ic_bool,
        ic_number,
        ic_index,
        *const ic_number,
        ic_bool,
        ic_index,
        *mut ic_index,
        *mut ic_index,
        *mut ic_number,
        ic_user_data,
    ) -> ic_bool,
>;
pub type ic_intermediate_cb = Option<
    unsafe extern "C" fn(
        ic_index,
        ic_index,
        ic_number,
        ic_number,
        ic_number,
        ic_number,
        ic_number,
        ic_number,
        ic_number,
        ic_number,
        ic_number,
        ic_index,
        ic_user_data,
    ) -> ic_bool,
>;

#[repr(C)]
#[derive(Clone, Copy)]
pub struct ic_callbacks {
    pub sizes: ic_sizes_cb,
    pub init: ic_init_cb,
    pub bounds: ic_bounds_cb,
    pub eval_f: ic_eval_f_cb,
    pub eval_grad_f: ic_eval_grad_f_cb,
    pub eval_g: ic_eval_g_cb,
    pub eval_jac_g: ic_eval_jac_g_cb,
    pub eval_h: ic_eval_h_cb,
    pub intermediate: ic_intermediate_cb,
}

#[repr(C)]
pub struct ic_solution {
    pub x: *mut ic_number,
    pub z_l: *mut ic_number,
    pub z_u: *mut ic_number,
    pub g: *mut ic_number,
    pub lambda: *mut ic_number,
    pub objective: ic_number,
    pub finalized: ic_bool,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct ic_profile {
    pub factorizations: c_long,
    pub factorization_seconds: f64,
    pub backsolves: c_long,
    pub backsolve_seconds: f64,
    pub symbolic_seconds: f64,
    pub kkt_rows: c_long,
    pub factored_rows: c_long,
    pub skipped_attempts: c_long,
    pub delayed_pivots: c_long,
    pub singular: c_long,
    pub relaxed_pivots: c_long,
    pub fallback_unstable: c_long,
    pub fallback_weak: c_long,
    pub fallback_quality: c_long,
    pub shadow_factorizations: c_long,
    pub shadow_mismatches: c_long,
    pub shadow_singular_disputed: c_long,
    pub mumps_wait_seconds: f64,
    pub right_hand_sides: c_long,
    pub checked_right_hand_sides: c_long,
    pub worst_backward_error: f64,
}

#[repr(C)]
pub struct ic_problem {
    _private: [u8; 0],
}

extern "C" {
    pub fn ic_problem_new() -> *mut ic_problem;
    pub fn ic_problem_free(problem: *mut ic_problem);
    pub fn ic_add_str_option(problem: *mut ic_problem, name: *const c_char, value: *const c_char) -> ic_bool;
    pub fn ic_add_int_option(problem: *mut ic_problem, name: *const c_char, value: ic_index) -> ic_bool;
    pub fn ic_add_num_option(problem: *mut ic_problem, name: *const c_char, value: ic_number) -> ic_bool;
    pub fn ic_solve(
        problem: *mut ic_problem,
        callbacks: *const ic_callbacks,
        user_data: ic_user_data,
        solution: *mut ic_solution,
        profile: *mut ic_profile,
    ) -> c_int;
    pub fn ic_ipopt_version() -> *const c_char;
    pub fn ic_ldl_solve(
        n: ic_index,
        n_primal: ic_index,
        nnz: ic_index,
        rows: *const ic_index,
        cols: *const ic_index,
        values: *const ic_number,
        pivtol: ic_number,
        nrhs: ic_index,
        rhs: *mut ic_number,
        negatives: *mut ic_index,
    ) -> c_int;
    pub fn ic_ldl_forget_analyses();
}

/// The libraries this crate links, as C linker flags (`-ldmumps_seq ...`):
/// what a C program that links a static library built on this crate adds
/// after it.
pub const LINK_FLAGS: &str = include_str!(concat!(env!("OUT_DIR"), "/link_flags.txt"));

/// Ipopt's ApplicationReturnStatus codes (IpReturnCodes_inc.h).
pub mod status {
    pub const SOLVE_SUCCEEDED: i32 = 0;
    pub const SOLVED_TO_ACCEPTABLE_LEVEL: i32 = 1;
    pub const INFEASIBLE_PROBLEM_DETECTED: i32 = 2;
    pub const SEARCH_DIRECTION_BECOMES_TOO_SMALL: i32 = 3;
    pub const DIVERGING_ITERATES: i32 = 4;
    pub const USER_REQUESTED_STOP: i32 = 5;
    pub const FEASIBLE_POINT_FOUND: i32 = 6;
    pub const MAXIMUM_ITERATIONS_EXCEEDED: i32 = -1;
    pub const RESTORATION_FAILED: i32 = -2;
    pub const ERROR_IN_STEP_COMPUTATION: i32 = -3;
    pub const MAXIMUM_CPUTIME_EXCEEDED: i32 = -4;
    pub const MAXIMUM_WALLTIME_EXCEEDED: i32 = -5;
    pub const NOT_ENOUGH_DEGREES_OF_FREEDOM: i32 = -10;
    pub const INVALID_PROBLEM_DEFINITION: i32 = -11;
    pub const INVALID_OPTION: i32 = -12;
    pub const INVALID_NUMBER_DETECTED: i32 = -13;
    pub const UNRECOVERABLE_EXCEPTION: i32 = -100;
    pub const NONIPOPT_EXCEPTION_THROWN: i32 = -101;
    pub const INSUFFICIENT_MEMORY: i32 = -102;
    pub const INTERNAL_ERROR: i32 = -199;
}

/// Ipopt's AlgorithmMode: 1 in the restoration phase.
pub const RESTORATION_PHASE_MODE: ic_index = 1;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_ipopt_3_14() {
        // SAFETY: a static NUL-terminated string.
        let version = unsafe { std::ffi::CStr::from_ptr(ic_ipopt_version()) };
        assert!(version.to_str().unwrap().starts_with("3.14."), "{version:?}");
    }
}
