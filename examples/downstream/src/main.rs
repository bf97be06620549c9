//! A roll of the cube by trajectory optimization, then the balance MPC on
//! the exact-contact simulator: what a project that links the toolchain
//! does first.
use inertia_cube::control::runs::{MpcConfig, Resolve};
use inertia_cube::control::{BalanceMpc, Controller, Plant, SimPlant};
use inertia_cube::trajopt::{self, RawConfig, Residuals};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The periodic 90-degree roll: strict preset, N = 40, minimum effort.
    let raw = RawConfig { problem: Some("roll".into()), knots: Some(40), ..RawConfig::default() };
    let mut problem = trajopt::build(&trajopt::resolve(raw)?)?;
    let outcome = trajopt::solve(&mut problem, None, None);
    // Recomputed from the model's functions, not taken from Ipopt.
    let r = Residuals::compute(&problem, &outcome.trajectory).map_err(|e| e.to_string())?;
    let worst = [r.defect, r.complementarity, r.friction, r.penetration, r.bounds, r.pin, r.periodicity]
        .into_iter()
        .fold(0.0, f64::max);
    println!(
        "roll: success {}, {} iterations, effort {:.4}, worst residual {worst:.1e}",
        outcome.success, outcome.iterations, outcome.objective
    );

    // The balance MPC from 0.1 rad off the corner: control every 20 ms,
    // the plant at 1 kHz, for 3 s.
    let cfg = MpcConfig::default();
    let setup = cfg.setup()?;
    let mut mpc = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(&setup))?;
    let mut plant = SimPlant::new(setup.model, setup.plant_params.as_slice(), 1e-3)?;
    plant.reset(&setup.task.start(&setup.plant_params, &setup.plant_rest, 0.1)?)?;
    let mut u = vec![0.0; setup.model.dims.nu];
    for k in 0..3000 {
        if k % 20 == 0 {
            mpc.control(k as f64 * 1e-3, plant.state(), &mut u);
        }
        plant.step(&u)?;
    }
    let theta = setup.model.coordinate("theta")?;
    let error = (plant.state()[theta] - setup.rest.q[theta]).abs();
    println!("balance: |theta - upright| = {error:.2e} after 3 s");
    if !outcome.success || worst > 1e-6 || error > 0.01 {
        return Err("the roll or the balance failed".into());
    }
    println!("downstream: OK");
    Ok(())
}
