//! The README's "Use it from your project / Rust" example, kept compiling
//! and running: `cargo run --release --example library_use`.
use inertia_cube::control::runs::{MpcConfig, Resolve};
use inertia_cube::control::{BalanceMpc, Controller, Plant, SimPlant};
use inertia_cube::trajopt::{self, RawConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The cube's swing-up: strict preset, N = 50, from the naive guess.
    let raw = RawConfig { problem: Some("swing-up".into()), knots: Some(50), ..RawConfig::default() };
    let mut problem = trajopt::build(&trajopt::resolve(raw)?)?;
    let outcome = trajopt::solve(&mut problem, None, None);
    assert!(outcome.success, "{} {:?}", outcome.status, outcome.residuals);
    let theta = problem.model().coordinate("theta")?;
    let last = outcome.trajectory.states.last().unwrap();
    println!("swing-up: T = {:.2} s, final theta = {:.6}", outcome.trajectory.duration(), last[theta]);

    // Balance the off-centre-wheel cube on the simulator from 0.1 rad
    // beyond its own equilibrium: the MPC every 20 ms, the plant at 1 kHz.
    let cfg = MpcConfig { model: "cube2d_offset".into(), ..MpcConfig::default() };
    let setup = cfg.setup()?; // model, parameters, pinned coordinates, resting pose
    let mut mpc = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(&setup))?;
    let mut plant = SimPlant::new(setup.model, setup.plant_params.as_slice(), 1e-3)?;
    plant.reset(&setup.task.start(&setup.plant_params, &setup.plant_rest, 0.1)?)?;
    let mut u = vec![0.0; setup.model.dims.nu];
    for k in 0..5000 {
        if k % 20 == 0 {
            mpc.control(k as f64 * 1e-3, plant.state(), &mut u);
        }
        plant.step(&u)?;
    }
    let theta = setup.model.coordinate("theta")?;
    println!("balance: theta = {:.6}, equilibrium {:.6}", plant.state()[theta], setup.rest.q[theta]);
    assert!((plant.state()[theta] - setup.rest.q[theta]).abs() < 0.01);
    Ok(())
}
