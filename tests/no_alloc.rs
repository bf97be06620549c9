//! Hot paths allocate nothing: the NLP callbacks (what Ipopt calls every
//! iteration) and a balance-MPC control step (Clarabel data update + solve;
//! Clarabel's own timer allocates once per solve, see below).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use inertia_cube::control::swingup::{PinnedDynamics, SwingUpMpc, SwingUpSettings};
use inertia_cube::control::{on_corner_a, BalanceMpc, BalanceSettings, Controller};
use inertia_cube::trajopt::Trajectory;
use inertia_cube::model::Params;
use inertia_cube::runtime::ipopt::NlpProblem;
use inertia_cube::trajopt::{self, Friction, ProblemKind, RawConfig};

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
        let cfg = RawConfig { problem: Some(ProblemKind::Roll), knots: Some(30), friction: Some(friction), ..RawConfig::default() }.resolve().unwrap();
        let mut t = trajopt::Transcription::build(&cfg).unwrap();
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

    let p = Params::default();
    let mut mpc = BalanceMpc::new(&p, BalanceSettings::default()).unwrap();
    let state = on_corner_a(&p, std::f64::consts::FRAC_PI_4 + 0.1);
    mpc.control(0.0, &state); // the first solve may size internal buffers
    let n = allocations_during(|| {
        for k in 0..20 {
            let mut s = state;
            s[2] += 0.001 * k as f64;
            let out = mpc.control(0.0, &s);
            assert!(out.u.is_finite());
        }
    });
    // Our side (state reduction, data update, fallback logic) allocates
    // nothing; Clarabel 0.11's `solve` itself allocates one small block per
    // call for its internal timers (`Timers::start_as_current`, 404 bytes,
    // found with a backtrace in this allocator), which no setting turns off.
    assert!(n <= 20, "MPC control steps allocated {n} times in 20 steps (Clarabel's timer: at most 1 per step)");

    // The time-varying swing-up MPC rewrites its QP every step, in place.
    let pinned = PinnedDynamics::new(&p);
    let knots = 50;
    let (th0, th1, h) = (0.4, std::f64::consts::FRAC_PI_4, 0.05);
    let rate = (th1 - th0) / (knots as f64 * h);
    let states = (0..=knots).map(|k| pinned.full_state(&[th0 + rate * h * k as f64, rate, 0.0])).collect();
    let reference = Trajectory { h, states, inputs: vec![0.0; knots], forces: vec![[0.0; 8]; knots], slacks: vec![] };
    let mut swing = SwingUpMpc::new(&p, &reference, SwingUpSettings::default(), BalanceSettings::default()).unwrap();
    swing.control(0.0, &reference.states[0]);
    let n = allocations_during(|| {
        for k in 1..21 {
            let out = swing.control(0.02 * k as f64, &reference.states[k]);
            assert!(out.u.is_finite());
        }
    });
    assert!(n <= 20, "swing-up MPC steps allocated {n} times in 20 steps (Clarabel's timer: at most 1 per step)");
}
