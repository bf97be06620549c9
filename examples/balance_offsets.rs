//! The balance controllers from a range of offsets on the simulator:
//! `cargo run --release --example balance_offsets -- [mpc|lqr|pd] [MODEL]`
use inertia_cube::control::runs::{self, ControllerKind, MpcConfig};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let controller: ControllerKind = args.get(1).map_or(Ok(ControllerKind::Mpc), |s| s.parse())?;
    let model = args.get(2).cloned().unwrap_or_else(|| "cube2d".into());
    for d in [-0.4, -0.35, -0.3, -0.2, -0.1, 0.1, 0.2, 0.3, 0.35, 0.4] {
        let r = runs::balance(&MpcConfig { model: model.clone(), controller, offset: d, ..MpcConfig::default() })?;
        let m = &r.metrics;
        println!(
            "{controller} d={d:+.2} success={} settle={:?} max_u={:.2} lift={:.2e} slip={:.2e} fallbacks={} solve med {:.2e} p99 {:.2e} err={:?}",
            m.success, m.settle_time, m.max_abs_u, m.contact_lift, m.contact_slip, m.fallbacks, m.solve_median, m.solve_p99, m.error
        );
    }
    Ok(())
}
