//! A short soak in its own test binary, so that no other test shares the
//! process whose resident memory it watches.

use std::f64::consts::FRAC_PI_4;

use inertia_cube::control::closed_loop::{run, LoopSettings, Plant, Push, SimPlant};
use inertia_cube::control::{on_corner_a, BalanceMpc, BalanceSettings};
use inertia_cube::model::Params;
use inertia_cube::runtime::rng::SplitMix64;

#[test]
fn soak_balance_with_pushes_keeps_working_with_flat_memory() {
    // The documented soak (`cube mpc soak`) runs 10 minutes of simulated time;
    // here 60 s with a push every 3 s, alternating sides.
    let p = Params::default();
    let mut rng = SplitMix64::new(7);
    let pushes: Vec<Push> = (1..20)
        .map(|k| Push { time: 3.0 * k as f64, impulse: [if k % 2 == 0 { 0.1 } else { -0.1 } * rng.uniform(0.5, 1.0), 0.0, 0.0, 0.0], duration: 0.1 })
        .collect();
    let mut plant = SimPlant::new(&p, 1e-3).unwrap();
    let mut mpc = BalanceMpc::new(&p, BalanceSettings::default()).unwrap();
    let x0 = on_corner_a(&p, FRAC_PI_4 + 0.05);
    let settings = LoopSettings { duration: 60.0, pushes, record_every: 1000, ..LoopSettings::default() };
    let rss_before = resident_kib();
    let r = run(&mut plant, &mut mpc, &p, &x0, &settings, 60.0);
    let rss_after = resident_kib();
    assert_eq!(r.metrics.fallbacks, 0, "no failed QP");
    assert!(r.metrics.error.is_none());
    assert!((plant.state()[2] - FRAC_PI_4).abs() < 0.02, "still balancing at the end");
    assert!(r.metrics.corner_slip <= 1e-2 && r.metrics.corner_lift <= 1e-3, "{:?}", r.metrics);
    if let (Some(a), Some(b)) = (rss_before, rss_after) {
        // 3000 control steps: growth per step would show as megabytes.
        assert!(b <= a + 2048, "resident memory grew from {a} KiB to {b} KiB");
    }
}

fn resident_kib() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4)
}
