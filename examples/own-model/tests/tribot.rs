//! The triangle through the toolchain: its flop and swing-up solve strictly
//! (residuals recomputed from its model), and it balances on its corner.

use inertia_cube::control::runs::{self, MpcConfig};
use inertia_cube::runtime::trajopt::{RawConfig, Residuals};
use inertia_cube::trajopt;

#[test]
fn the_triangle_flops_swings_up_and_balances() {
    // The command line's registry, without running the command line.
    tribot::registry().install();
    for problem in ["flop", "swing-up"] {
        let cfg = trajopt::resolve(RawConfig { model: Some("tribot".into()), problem: Some(problem.into()), knots: Some(40), ..RawConfig::default() }).unwrap();
        let mut t = trajopt::build(&cfg).unwrap();
        let out = trajopt::solve(&mut t, None, None);
        assert!(out.success, "{problem}: {} {:?}", out.status, out.stages);
        let r = Residuals::compute(&t, &out.trajectory).unwrap();
        for v in [r.defect, r.complementarity, r.friction, r.penetration, r.bounds, r.pin] {
            assert!(v <= 1e-6, "{problem}: {r:?}");
        }
    }
    let m = runs::balance(&MpcConfig { model: "tribot".into(), offset: 0.1, ..MpcConfig::default() }).unwrap().metrics;
    assert!(m.success, "{m:?}");
}
