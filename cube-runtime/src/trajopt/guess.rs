//! Initial guesses: the naive guess of FORMULATION.md and seeded
//! perturbations of a guess (the convergence grid's).

use super::config::{Friction, TrajoptConfig};
use super::problem::ProblemSpec;
use crate::equilibrium::gravity_load;
use crate::params::ParamValues;
use crate::rng::SplitMix64;
use crate::trajectory::Trajectory;

/// A straight line in q from the start to the end over `t_guess`, with the
/// velocities of that line (the boundary values where the problem fixes
/// them), no input, and the weight on the problem's `weight_on` contact.
/// A free start value is 0, a free end value the start's.
pub fn naive_guess(params: &ParamValues, cfg: &TrajoptConfig, spec: &ProblemSpec) -> Trajectory {
    let model = params.model();
    let d = model.dims;
    let (nq, nx, n) = (d.nq, d.nx, cfg.knots);
    let h = cfg.t_guess / n as f64;
    let q0: Vec<f64> = (0..nq).map(|i| spec.start[i].unwrap_or(0.0)).collect();
    let q1: Vec<f64> = (0..nq).map(|i| spec.end[i].unwrap_or(q0[i])).collect();
    let rate: Vec<f64> = (0..nq).map(|i| (q1[i] - q0[i]) / cfg.t_guess).collect();
    let states = (0..=n)
        .map(|k| {
            let f = k as f64 / n as f64;
            let mut s = vec![0.0; nx];
            for i in 0..nq {
                s[i] = q0[i] + f * (q1[i] - q0[i]);
                s[nq + i] = rate[i];
            }
            // Ends at rest where the problem asks for it.
            for i in nq..nx {
                if k == 0 {
                    if let Some(v) = spec.start[i] {
                        s[i] = v;
                    }
                }
                if k == n {
                    if let Some(v) = spec.end[i] {
                        s[i] = v;
                    }
                }
            }
            s
        })
        .collect();
    let mut force = vec![0.0; d.n_forces];
    if let Some(c) = spec.weight_on {
        force[2 * c + 1] = gravity_load(params, &q0).unwrap_or(0.0);
    }
    Trajectory {
        h,
        states,
        inputs: vec![vec![0.0; d.nu]; n],
        forces: vec![force; n],
        slacks: if cfg.friction == Friction::Coulomb { vec![vec![0.0; d.n_slacks]; n] } else { vec![] },
    }
}

/// A seeded perturbation of a guess: noise on the interior states, the
/// inputs and the forces (kept non-negative), and on the time step.
pub fn perturb(traj: &Trajectory, seed: u64, scale: f64) -> Trajectory {
    let mut rng = SplitMix64::new(seed);
    let mut t = traj.clone();
    let n = t.knots();
    let nq = t.states.first().map_or(0, |s| s.len() / 2);
    for k in 1..n {
        for i in 0..nq {
            t.states[k][i] += scale * 0.05 * rng.normal();
            t.states[k][nq + i] += scale * 0.2 * rng.normal();
        }
    }
    for k in 0..n {
        for u in t.inputs[k].iter_mut() {
            *u += scale * 0.5 * rng.normal();
        }
        for f in t.forces[k].iter_mut() {
            *f = (*f + scale * 0.5 * rng.normal()).max(0.0);
        }
    }
    t.h *= 1.0 + scale * 0.1 * rng.uniform(-1.0, 1.0);
    t
}
