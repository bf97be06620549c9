//! Hot paths allocate nothing: the NLP callbacks (what Ipopt calls every
//! iteration) and a balance-MPC control step (Clarabel data update + solve;
//! Clarabel's own timer allocates once per solve, see below).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use inertia_cube::control::runs::{MpcConfig, Resolve};
use inertia_cube::control::{BalanceMpc, Controller, TrackingMpc};
use inertia_cube::runtime::control::pinned::PinnedDynamics;
use inertia_cube::runtime::ipopt::NlpProblem;
use inertia_cube::runtime::trajectory::Trajectory;
use inertia_cube::trajopt::{self, Friction, RawConfig};

struct Counting;

// Per thread: the test harness's own threads must not count.
thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(|c| c.get());
    f();
    ALLOCATIONS.with(|c| c.get()) - before
}

#[test]
fn nlp_callbacks_and_mpc_steps_do_not_allocate() {
    // One test function: the counter is global, so nothing else may run at once.
    for friction in [Friction::Cone, Friction::Coulomb] {
        let cfg = trajopt::resolve(RawConfig { problem: Some("roll".into()), knots: Some(30), friction: Some(friction), ..RawConfig::default() }).unwrap();
        let mut t = trajopt::build(&cfg).unwrap();
        let nlp = &mut t.nlp;
        let x = nlp.guess().to_vec();
        let mut g = vec![0.0; nlp.num_constraints()];
        let mut grad = vec![0.0; nlp.num_variables()];
        let mut jac = vec![0.0; nlp.jacobian_nnz()];
        let mut hess = vec![0.0; nlp.hessian_nnz()];
        let lambda = vec![0.5; nlp.num_constraints()];
        let n = allocations_during(|| {
            for _ in 0..3 {
                nlp.objective(&x, true).unwrap();
                nlp.gradient(&x, false, &mut grad).unwrap();
                nlp.constraints(&x, false, &mut g).unwrap();
                nlp.jacobian_values(&x, false, &mut jac).unwrap();
                nlp.hessian_values(&x, false, 1.0, &lambda, true, &mut hess).unwrap();
            }
        });
        assert_eq!(n, 0, "{friction:?}: NLP callbacks allocated {n} times");
    }

    let cfg = MpcConfig::default();
    let su = cfg.setup().unwrap();
    let settings = cfg.balance_settings(&su);
    let mut mpc = BalanceMpc::new(&su.params, &su.coords, &su.rest, settings.clone()).unwrap();
    let state = su.task.start(&su.params, &su.rest, 0.1).unwrap();
    let mut u = [0.0];
    mpc.control(0.0, &state, &mut u); // the first solve may size internal buffers
    let n = allocations_during(|| {
        for k in 0..20 {
            let mut s = [0.0; 8];
            s.copy_from_slice(&state);
            s[2] += 0.001 * k as f64;
            mpc.control(0.0, &s, &mut u);
            assert!(u[0].is_finite());
        }
    });
    // Our side (state reduction, data update, fallback logic) allocates
    // nothing; Clarabel 0.11's `solve` itself allocates one small block per
    // call for its internal timers (`Timers::start_as_current`, 404 bytes,
    // found with a backtrace in this allocator), which no setting turns off.
    assert!(n <= 20, "MPC control steps allocated {n} times in 20 steps (Clarabel's timer: at most 1 per step)");

    // The time-varying tracking MPC rewrites its QP every step, in place.
    let mut pinned = PinnedDynamics::new(&su.params, &su.coords, [0.0, 0.0]).unwrap();
    let knots = 50;
    let (th0, th1, h) = (0.4, su.rest.q[2], 0.05);
    let rate = (th1 - th0) / (knots as f64 * h);
    let states = (0..=knots).map(|k| pinned.full_state(&su.rest.q, &[th0 + rate * h * k as f64, 0.0], &[rate, 0.0]).unwrap()).collect();
    let reference = Trajectory { h, states, inputs: vec![vec![0.0]; knots], forces: vec![vec![0.0; 8]; knots], slacks: vec![] };
    let tracking = cfg.tracking_settings(&su).unwrap();
    let balance = BalanceMpc::new(&su.params, &su.coords, &su.rest, settings).unwrap();
    let mut swing = TrackingMpc::new(&su.params, &su.coords, &reference, tracking, Box::new(balance), su.rest.q.clone()).unwrap();
    swing.control(0.0, &reference.states[0], &mut u);
    let n = allocations_during(|| {
        for k in 1..21 {
            swing.control(0.02 * k as f64, &reference.states[k], &mut u);
            assert!(u[0].is_finite());
        }
    });
    assert!(n <= 20, "tracking MPC steps allocated {n} times in 20 steps (Clarabel's timer: at most 1 per step)");
}
