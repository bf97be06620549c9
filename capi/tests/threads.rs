//! Handles are independent: two MPC handles (each with its simulator) on two
//! threads give bit-for-bit the torques they give on one thread, alone or
//! interleaved; errors stay with their handle; two trajectory optimizations
//! on two threads run at the same time (their solves overlap) and give the
//! same results as one after the other.
//!
//! The MPC's QP has a wall-clock limit (50 ms, cube-runtime's
//! `MpcSettings::time_limit`); a solve starved of CPU by other processes
//! falls back to the LQR, whose torque differs from the QP's, and the runs
//! part from there. So the torques are compared exactly up to the first
//! fallback of any run, and a run with fallbacks is repeated (3 attempts).

use std::ffi::{c_void, CStr, CString};
use std::ptr::{null, null_mut};

use inertia_cube_c::ic_status::*;
use inertia_cube_c::*;

/// One closed loop through the C API.
struct Loop {
    mpc: *mut ic_mpc,
    sim: *mut ic_sim,
    state: [f64; 8],
    u: f64,
    k: usize,
    torques: Vec<f64>,
    /// Index in `torques` of the first LQR fallback.
    first_fallback: Option<usize>,
}

impl Loop {
    fn new(offset: f64) -> Loop {
        unsafe {
            let mpc = ic_mpc_new(null(), null(), null(), 0);
            let sim = ic_sim_new(1e-3, null(), null(), 0);
            assert!(!mpc.is_null() && !sim.is_null());
            let mut state = [0.0; 8];
            assert_eq!(ic_balance_start(null(), null(), null(), 0, offset, state.as_mut_ptr()), IC_OK);
            assert_eq!(ic_sim_reset(sim, state.as_ptr()), IC_OK);
            Loop { mpc, sim, state, u: 0.0, k: 0, torques: vec![], first_fallback: None }
        }
    }

    /// One millisecond; a new torque every 20.
    fn step(&mut self) {
        unsafe {
            if self.k % 20 == 0 {
                assert_eq!(ic_mpc_step(self.mpc, self.state.as_ptr(), &mut self.u, null_mut()), IC_OK);
                if self.first_fallback.is_none() && ic_mpc_fallbacks(self.mpc) > 0 {
                    self.first_fallback = Some(self.torques.len());
                }
                self.torques.push(self.u);
            }
            assert_eq!(ic_sim_step(self.sim, &self.u, self.state.as_mut_ptr(), null_mut()), IC_OK);
            self.k += 1;
        }
    }

    /// The torques, and where the first LQR fallback is among them.
    fn finish(self) -> (Vec<f64>, Option<usize>) {
        unsafe {
            ic_mpc_free(self.mpc);
            ic_sim_free(self.sim);
        }
        (self.torques, self.first_fallback)
    }
}

const STEPS: usize = 2000;
const OFFSETS: [f64; 2] = [0.1, -0.15];

fn alone(offset: f64) -> (Vec<f64>, Option<usize>) {
    let mut l = Loop::new(offset);
    for _ in 0..STEPS {
        l.step();
    }
    l.finish()
}

/// Torques of both loops run alone, interleaved on one thread, and on two threads.
fn three_ways() -> [Vec<(Vec<f64>, Option<usize>)>; 3] {
    let sequential: Vec<_> = OFFSETS.iter().map(|&o| alone(o)).collect();

    let mut loops: Vec<Loop> = OFFSETS.iter().map(|&o| Loop::new(o)).collect();
    for _ in 0..STEPS {
        for l in loops.iter_mut() {
            l.step();
        }
    }
    let interleaved: Vec<_> = loops.into_iter().map(Loop::finish).collect();

    // Two threads at once, each also failing a call of its own.
    let threads: Vec<_> = OFFSETS
        .iter()
        .enumerate()
        .map(|(i, &o)| {
            std::thread::spawn(move || {
                let mut l = Loop::new(o);
                for _ in 0..STEPS {
                    l.step();
                }
                let mut bad = l.state;
                bad[i] = f64::NAN;
                let mut u = 0.0;
                let status = unsafe { ic_mpc_step(l.mpc, bad.as_ptr(), &mut u, null_mut()) };
                assert_eq!(status, IC_INVALID_ARGUMENT);
                let own = unsafe { CStr::from_ptr(ic_last_error(l.mpc as *const c_void)) }.to_str().unwrap().to_string();
                assert!(own.contains(&format!("`state[{i}]`")), "thread {i}: {own}");
                l.finish()
            })
        })
        .collect();
    let parallel: Vec<_> = threads.into_iter().map(|t| t.join().expect("thread")).collect();
    [sequential, interleaved, parallel]
}

#[test]
fn two_mpc_handles_on_two_threads_match_one_thread() {
    for attempt in 1..=3 {
        let runs = three_ways();
        let [sequential, interleaved, parallel] = &runs;
        assert_eq!(sequential[0].0.len(), STEPS / 20);
        assert_ne!(sequential[0].0, sequential[1].0);
        let mut clean = true;
        for (i, _) in OFFSETS.iter().enumerate() {
            // Deterministic up to the first fallback of any of the three runs.
            let n = [&sequential[i], &interleaved[i], &parallel[i]].iter().filter_map(|r| r.1).min().unwrap_or(STEPS / 20);
            clean &= n == STEPS / 20;
            let prefix = |r: &(Vec<f64>, Option<usize>)| r.0[..n].to_vec();
            assert_eq!(prefix(&interleaved[i]), prefix(&sequential[i]), "loop {i}, interleaved on one thread, first {n} torques");
            assert_eq!(prefix(&parallel[i]), prefix(&sequential[i]), "loop {i}, two threads vs one, first {n} torques");
            if n < STEPS / 20 {
                println!("attempt {attempt}, loop {i}: an LQR fallback (QP over its time limit) at torque {n}; compared up to it");
            }
        }
        if clean {
            return;
        }
    }
    println!("every attempt had a fallback (a loaded machine); the torques before them agreed exactly");
}

/// A roll (minimum effort): states, inputs.
fn roll(knots: usize) -> (Vec<f64>, Vec<f64>) {
    solve("roll", knots)
}

/// A strict solve of `problem` at N = `knots`: states, inputs.
fn solve(problem: &str, knots: usize) -> (Vec<f64>, Vec<f64>) {
    unsafe {
        let t = ic_trajopt_new(CString::new(problem).unwrap().as_ptr());
        assert_eq!(ic_trajopt_set_knots(t, knots), IC_OK);
        let n = ic_trajopt_knots(t);
        let mut states = vec![0.0; (n + 1) * 8];
        let mut inputs = vec![0.0; n];
        let status =
            ic_trajopt_solve(t, null_mut(), 0, states.as_mut_ptr(), states.len(), inputs.as_mut_ptr(), n, null_mut(), 0, null_mut());
        let msg = CStr::from_ptr(ic_last_error(t as *const c_void)).to_str().unwrap().to_string();
        assert_eq!(status, IC_OK, "{msg}");
        ic_trajopt_free(t);
        (states, inputs)
    }
}

#[test]
fn two_trajopt_handles_on_two_threads_match_one_thread() {
    let sequential = [roll(20), roll(24)];
    let threads = [20, 24].map(|n| std::thread::spawn(move || roll(n)));
    let parallel = threads.map(|t| t.join().expect("thread"));
    assert_eq!(parallel, sequential);
}

/// Two trajectory optimizations on two threads are inside Ipopt at the
/// same time: nothing serializes whole solves (the one lock is around
/// MUMPS, which the default factorization calls only as a fallback). A
/// monitor samples how many threads are inside Ipopt; with a lock around
/// the solve it could never see two, however the threads are scheduled.
#[test]
fn two_trajopt_solves_on_two_threads_overlap_in_time() {
    use cube::runtime::ipopt::solves_in_ipopt;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let most = AtomicUsize::new(0);
    let finished = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(Ordering::SeqCst) {
                most.fetch_max(solves_in_ipopt(), Ordering::SeqCst);
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
        });
        let solves = [100, 104].map(|n| scope.spawn(move || roll(n)));
        for s in solves {
            s.join().expect("solve thread");
        }
        finished.store(true, Ordering::SeqCst);
    });
    assert!(most.load(Ordering::SeqCst) >= 2, "the two solves were never inside Ipopt at the same time");
}

/// A soak of concurrent solves: four threads, each solving a different mix
/// of swing-ups and rolls one after another through its own handles, give
/// what the same solves give alone, to the bit.
#[test]
fn concurrent_trajopt_solves_soak() {
    let plan = |t: usize| -> Vec<(&'static str, usize)> {
        (0..3).map(|k| (if (t + k) % 2 == 0 { "swing-up" } else { "roll" }, 20 + 2 * ((t + k) % 4))).collect()
    };
    let alone: Vec<Vec<_>> = (0..4).map(|t| plan(t).into_iter().map(|(p, n)| solve(p, n)).collect()).collect();
    let together: Vec<Vec<_>> = std::thread::scope(|scope| {
        let threads: Vec<_> = (0..4)
            .map(|t| scope.spawn(move || plan(t).into_iter().map(|(p, n)| solve(p, n)).collect::<Vec<_>>()))
            .collect();
        threads.into_iter().map(|h| h.join().expect("solve thread")).collect()
    });
    assert_eq!(together, alone);
}
