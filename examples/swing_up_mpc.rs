//! The tracking MPC on the simulator from a trajectory file (a swing-up of
//! `cube trajopt`), printing the run every 50 ms:
//! `cargo run --release --example swing_up_mpc -- out/ref-swing/trajectory.csv [MODEL]`
use inertia_cube::control::runs::{self, MpcConfig};
use inertia_cube::runtime::trajectory;

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: swing_up_mpc TRAJECTORY.csv [MODEL]")?;
    let cfg = MpcConfig { model: args.next().unwrap_or_else(|| "cube2d".into()), ..MpcConfig::default() };
    let model = inertia_cube::models::by_name(&cfg.model)?;
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{path}: {e}"))?;
    let reference = trajectory::from_csv(model, &text)?;
    let (r, handover) = runs::tracking(&cfg, &reference)?;
    let m = &r.metrics;
    println!(
        "success={} settle={:?} max_u={:.2} lift={:.2e} slip={:.2e} fallbacks={} handover={handover:?} solve med {:.2e} p99 {:.2e} err={:?}",
        m.success, m.settle_time, m.max_abs_u, m.contact_lift, m.contact_slip, m.fallbacks, m.solve_median, m.solve_p99, m.error
    );
    for rec in r.records.iter().step_by(5) {
        let named: Vec<String> = model.state_names.iter().zip(&rec.state).map(|(n, v)| format!("{n}={v:.3}")).collect();
        println!("t={:.2} {} u={:?}", rec.t, named.join(" "), rec.u);
    }
    Ok(())
}
