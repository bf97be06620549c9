//! A short soak in its own test binary, so that no other test shares the
//! process whose resident memory it watches.

use inertia_cube::control::runs::{self, MpcConfig, Resolve};

#[test]
fn soak_balance_with_pushes_keeps_working_with_flat_memory() {
    // The documented soak (`cube mpc soak`) runs 10 minutes of simulated time;
    // here 60 s with a push every 3 s, alternating sides.
    let (r, memory) = runs::soak("cube2d", 60.0, 3.0, 7).unwrap();
    assert_eq!(r.metrics.fallbacks, 0, "no failed QP");
    assert!(r.metrics.error.is_none());
    let setup = MpcConfig::default().setup().unwrap();
    let theta = setup.coords.independent[0];
    assert!((r.metrics.final_state[theta] - setup.rest.q[theta]).abs() < 0.02, "still balancing at the end");
    assert!(r.metrics.contact_slip <= 1e-2 && r.metrics.contact_lift <= 1e-3, "{:?}", r.metrics);
    if let Some((before, after)) = memory {
        // 3000 control steps: growth per step would show as megabytes.
        assert!(after <= before + 2048, "resident memory grew from {before} KiB to {after} KiB");
    }
}
