use inertia_cube::control::closed_loop::{run, LoopSettings, SimPlant};
use inertia_cube::control::*;
use inertia_cube::model::Params;
fn main() {
    let p = Params::default();
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(|s| s.as_str()).unwrap_or("mpc");
    for d in [-0.4, -0.35, -0.3, -0.2, -0.1, 0.1, 0.2, 0.3, 0.35, 0.4] {
        let mut plant = SimPlant::new(&p, 1e-3).unwrap();
        let mut c: Box<dyn Controller> = match which {
            "lqr" => Box::new(Lqr::new(&p, settings()).unwrap()),
            "pd" => Box::new(PdBaseline::default()),
            _ => Box::new(BalanceMpc::new(&p, settings()).unwrap()),
        };
        let x0 = on_corner_a(&p, std::f64::consts::FRAC_PI_4 + d);
        let r = run(&mut plant, c.as_mut(), &p, &x0, &LoopSettings::default(), 5.0);
        let m = &r.metrics;
        println!("{which} d={d:+.2} success={} settle={:?} max_u={:.2} lift={:.2e} slip={:.2e} fallbacks={} final_theta={:.3} solve med {:.2e} p99 {:.2e} err={:?}",
            m.success, m.settle_time, m.max_abs_u, m.corner_lift, m.corner_slip, m.fallbacks, m.final_theta, m.solve_median, m.solve_p99, m.error);
    }
}
fn settings() -> BalanceSettings {
    let env = |k: &str, d: f64| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let d = BalanceSettings::default();
    BalanceSettings { q_angle: env("QA", d.q_angle), q_rate: env("QR", d.q_rate), q_wheel_rate: env("QW", d.q_wheel_rate), r_torque: env("RT", d.r_torque), friction_margin: env("FM", d.friction_margin), ..d }
}
