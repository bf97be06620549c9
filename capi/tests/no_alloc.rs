//! The C API's step functions allocate nothing on our side: `ic_sim_step`
//! not at all, `ic_mpc_step` only Clarabel's one timer block per solve
//! (see the root crate's tests/no_alloc.rs).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ptr::{null, null_mut};

use inertia_cube_c::ic_status::IC_OK;
use inertia_cube_c::*;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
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
fn simulator_and_mpc_steps_do_not_allocate() {
    unsafe {
        let sim = ic_sim_new(1e-3, null(), null(), 0);
        let mpc = ic_mpc_new(null(), null(), null(), 0);
        assert!(!sim.is_null() && !mpc.is_null());
        let mut state = [0.0; 8];
        let mut forces = [0.0; 8];
        assert_eq!(ic_balance_start(null(), null(), null(), 0, 0.1, state.as_mut_ptr()), IC_OK);
        assert_eq!(ic_sim_reset(sim, state.as_ptr()), IC_OK);
        let mut u = 0.0;
        // The first steps may size internal buffers.
        assert_eq!(ic_mpc_step(mpc, state.as_ptr(), &mut u, null_mut()), IC_OK);
        assert_eq!(ic_sim_step(sim, &u, state.as_mut_ptr(), forces.as_mut_ptr()), IC_OK);
        let n = allocations_during(|| {
            for _ in 0..200 {
                assert_eq!(ic_sim_step(sim, &u, state.as_mut_ptr(), forces.as_mut_ptr()), IC_OK);
            }
        });
        assert_eq!(n, 0, "200 simulator steps allocated {n} times");
        let n = allocations_during(|| {
            for _ in 0..20 {
                assert_eq!(ic_mpc_step(mpc, state.as_ptr(), &mut u, null_mut()), IC_OK);
            }
        });
        assert!(n <= 20, "20 MPC steps allocated {n} times (Clarabel's timer: at most 1 per step)");
        ic_mpc_free(mpc);
        ic_sim_free(sim);
    }
}
