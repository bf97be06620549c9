//! Trajectory optimization through the C API: the arrays, the summary, and
//! a warm start from a previous solution.

use std::ffi::{c_void, CStr, CString};
use std::ptr::null_mut;

use inertia_cube_c::ic_status::*;
use inertia_cube_c::*;

struct Solution {
    status: ic_status,
    times: Vec<f64>,
    states: Vec<f64>,
    inputs: Vec<f64>,
    forces: Vec<f64>,
    summary: ic_trajopt_summary,
}

unsafe fn solve(t: *mut ic_trajopt) -> Solution {
    let n = unsafe { ic_trajopt_knots(t) };
    let mut s = Solution {
        status: IC_OK,
        times: vec![0.0; n + 1],
        states: vec![0.0; (n + 1) * 8],
        inputs: vec![0.0; n],
        forces: vec![0.0; n * 8],
        summary: ic_trajopt_summary::default(),
    };
    s.status = unsafe {
        ic_trajopt_solve(
            t,
            s.times.as_mut_ptr(),
            s.times.len(),
            s.states.as_mut_ptr(),
            s.states.len(),
            s.inputs.as_mut_ptr(),
            s.inputs.len(),
            s.forces.as_mut_ptr(),
            s.forces.len(),
            &mut s.summary,
        )
    };
    s
}

fn error(t: *mut ic_trajopt) -> String {
    unsafe { CStr::from_ptr(ic_last_error(t as *const c_void)) }.to_str().unwrap().to_string()
}

#[test]
fn roll_solution_and_warm_start() {
    unsafe {
        let toml = CString::new("problem = \"roll\"\nknots = 30\nobjective = \"effort\"").unwrap();
        let t = ic_trajopt_from_toml(toml.as_ptr());
        assert!(!t.is_null());
        let cold = solve(t);
        assert_eq!(cold.status, IC_OK, "{}", error(t));
        let s = cold.summary;
        assert!(s.success && s.ipopt_status == 0 && s.knots == 30, "{s:?}");
        assert!((s.duration - 30.0 * s.h).abs() < 1e-12 && (cold.times[30] - s.duration).abs() < 1e-12);
        let r = s.residuals;
        for v in [r.defect, r.complementarity, r.friction, r.penetration, r.bounds, r.pin, r.periodicity] {
            assert!(v <= 1e-6, "{r:?}");
        }
        assert!(s.objective > 0.0 && s.peak_input > 0.0);
        // End of the roll: theta = pi/2, the cube one side further.
        assert!((cold.states[30 * 8 + 2] - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        // The effort reported is the arrays' sum h u^2.
        let effort: f64 = cold.inputs.iter().map(|u| s.h * u * u).sum();
        assert!((effort - s.objective).abs() < 1e-9 * effort.max(1.0));
        assert!(cold.forces.iter().skip(1).step_by(2).all(|&ln| ln >= -1e-9), "normal forces are >= 0");

        // Warm start from the solution: converges again to the same optimum
        // (the continuation starts again at eps = 1e-2).
        let status = ic_trajopt_set_guess(t, 30, s.h, cold.states.as_ptr(), cold.inputs.as_ptr(), cold.forces.as_ptr());
        assert_eq!(status, IC_OK, "{}", error(t));
        let warm = solve(t);
        assert_eq!(warm.status, IC_OK, "{}", error(t));
        assert!((warm.summary.objective - s.objective).abs() < 1e-4 * s.objective);
        // A guess of another N is resampled.
        assert_eq!(ic_trajopt_set_knots(t, 40), IC_OK);
        let resampled = solve(t);
        assert_eq!(resampled.status, IC_OK, "{}", error(t));
        assert_eq!(resampled.summary.knots, 40);
        // Cleared: the naive guess again gives the cold solve.
        assert_eq!(ic_trajopt_set_knots(t, 30), IC_OK);
        assert_eq!(ic_trajopt_set_guess(t, 0, 0.0, std::ptr::null(), std::ptr::null(), std::ptr::null()), IC_OK);
        let again = solve(t);
        assert_eq!((again.states, again.inputs, again.summary.iterations), (cold.states, cold.inputs, s.iterations));
        ic_trajopt_free(t);
    }
}

#[test]
fn outputs_may_be_skipped() {
    unsafe {
        let t = ic_trajopt_new(CString::new("roll").unwrap().as_ptr());
        assert_eq!(ic_trajopt_set_knots(t, 20), IC_OK);
        let status = ic_trajopt_solve(t, null_mut(), 0, null_mut(), 0, null_mut(), 0, null_mut(), 0, null_mut());
        assert_eq!(status, IC_OK, "{}", error(t));
        // Longer arrays than needed are fine; only the first entries are written.
        let mut inputs = vec![f64::NAN; 25];
        let status = ic_trajopt_solve(t, null_mut(), 0, null_mut(), 0, inputs.as_mut_ptr(), inputs.len(), null_mut(), 0, null_mut());
        assert_eq!(status, IC_OK);
        assert!(inputs[..20].iter().all(|u| u.is_finite()) && inputs[20..].iter().all(|u| u.is_nan()));
        ic_trajopt_free(t);
    }
}

/// A handle sent to another thread; the C API's contract is that only the
/// solving thread uses it, and `ic_trajopt_cancel` does not touch it.
struct Shared(*mut ic_trajopt);
unsafe impl Send for Shared {}

#[test]
fn cancel_from_another_thread_stops_the_solve_with_its_last_iterate() {
    unsafe {
        let t = ic_trajopt_new(CString::new("swing-up").unwrap().as_ptr());
        assert_eq!(ic_trajopt_set_knots(t, 200), IC_OK);
        // With an objective, no coarse mesh: about 5 s uncancelled.
        assert_eq!(ic_trajopt_set_objective(t, CString::new("effort").unwrap().as_ptr()), IC_OK);
        let shared = Shared(t);
        let solver = std::thread::spawn(move || {
            let shared = shared;
            let started = std::time::Instant::now();
            let s = solve(shared.0);
            (s.status, s.summary, s.states.iter().all(|v| v.is_finite()), started.elapsed())
        });
        std::thread::sleep(std::time::Duration::from_millis(700));
        let asked = std::time::Instant::now();
        assert_eq!(ic_trajopt_cancel(t), IC_OK);
        let (status, summary, finite, took) = solver.join().unwrap();
        let after_cancel = asked.elapsed();
        assert_eq!(status, IC_SOLVE_FAILED);
        assert_eq!(summary.ipopt_status, 5, "User_Requested_Stop");
        assert!(!summary.success && finite, "the last iterate is in the arrays");
        assert!(after_cancel < std::time::Duration::from_secs(2), "returned {after_cancel:?} after the cancel ({took:?} in all)");
        assert!(error(t).contains("User_Requested_Stop"), "{}", error(t));
        // The cancel stopped that solve only: the next one runs to the end.
        assert_eq!(ic_trajopt_set_knots(t, 20), IC_OK);
        let again = solve(t);
        assert_eq!(again.status, IC_OK, "{}", error(t));
        // A cancel with no solve running stops the next one at once.
        assert_eq!(ic_trajopt_cancel(t), IC_OK);
        let stopped = solve(t);
        assert_eq!((stopped.status, stopped.summary.iterations), (IC_SOLVE_FAILED, 0));
        ic_trajopt_free(t);
        // A freed handle is not dereferenced, only refused.
        assert_eq!(ic_trajopt_cancel(t), IC_INVALID_ARGUMENT);
        assert_eq!(ic_trajopt_cancel(std::ptr::null()), IC_INVALID_ARGUMENT);
    }
}
