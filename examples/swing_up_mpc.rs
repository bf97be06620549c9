//! MPC swing-up on the simulator from a trajectory file:
//! `cargo run --release --example swing_up_mpc -- out/ref-swing/trajectory.csv`
use inertia_cube::control::closed_loop::{run, LoopSettings, SimPlant};
use inertia_cube::control::swingup::{SwingUpMpc, SwingUpSettings};
use inertia_cube::control::BalanceSettings;
use inertia_cube::model::Params;
use inertia_cube::trajopt::output::parse_trajectory_csv;

fn main() {
    let path = std::env::args().nth(1).expect("trajectory.csv");
    let reference = parse_trajectory_csv(&std::fs::read_to_string(path).unwrap()).unwrap();
    let p = Params::default();
    let mut c = SwingUpMpc::new(&p, &reference, SwingUpSettings::default(), BalanceSettings::default()).unwrap();
    let mut plant = SimPlant::new(&p, 1e-3).unwrap();
    let x0 = reference.states[0];
    let settings = LoopSettings { duration: 12.0, ..LoopSettings::default() };
    let r = run(&mut plant, &mut c, &p, &x0, &settings, 10.0);
    let m = &r.metrics;
    println!("success={} settle={:?} max_u={:.2} lift={:.2e} slip={:.2e} fallbacks={} handover={:?} final_theta={:.4} solve med {:.2e} p99 {:.2e} err={:?}",
        m.success, m.settle_time, m.max_abs_u, m.corner_lift, m.corner_slip, m.fallbacks, c.handover_time, m.final_theta, m.solve_median, m.solve_p99, m.error);
    for rec in r.records.iter().step_by(50) {
        println!("t={:.2} theta={:.3} thd={:.3} ald={:.2} u={:.2} ltA={:.2} lnA={:.2} lnB={:.2}", rec.t, rec.state[2], rec.state[6], rec.state[7], rec.u, rec.forces[0], rec.forces[1], rec.forces[3]);
    }
}
