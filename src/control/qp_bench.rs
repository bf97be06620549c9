//! The balance QP solved by Clarabel and by OSQP side by side, on the same
//! data: the reduced states a closed-loop MPC run actually met.

use std::time::Instant;

use cube_runtime::mpc::{sparse_qp, MpcSettings, SparseMpc};

use super::runs::{self, MpcConfig, Resolve};
use super::BalanceMpc;

#[derive(Clone, Debug)]
pub struct QpTimes {
    pub solver: &'static str,
    pub horizon: usize,
    pub solved: usize,
    pub total: usize,
    pub min: f64,
    pub median: f64,
    pub p99: f64,
    pub max: f64,
    /// Largest |u0 - u0(Clarabel)| over the states.
    pub max_input_difference: f64,
}

fn stats(solver: &'static str, horizon: usize, mut t: Vec<f64>, solved: usize, diff: f64) -> QpTimes {
    t.sort_by(f64::total_cmp);
    let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize];
    QpTimes { solver, horizon, solved, total: t.len(), min: t[0], median: at(0.5), p99: at(0.99), max: *t.last().unwrap(), max_input_difference: diff }
}

/// Run the balance MPC from `offset`, then re-solve every QP it met with
/// Clarabel (sparse formulation) and OSQP (same matrices, warm-started).
pub fn compare(model: &str, horizon: usize, offset: f64) -> Result<Vec<QpTimes>, String> {
    let cfg = MpcConfig { model: model.to_string(), horizon, offset, duration: 5.0, ..MpcConfig::default() };
    let setup = cfg.setup()?;
    let run = runs::balance_in(&cfg, &setup, &mut |_, _| {}, None)?;
    let settings = cfg.balance_settings(&setup);
    let mpc = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, settings.clone()).map_err(|e| e.to_string())?;
    let n = mpc.model().dim();
    let states: Vec<Vec<f64>> = run
        .records
        .iter()
        .filter(|r| r.solve_seconds.is_finite())
        .map(|r| {
            let mut x = vec![0.0; n];
            mpc.model().reduce(&r.state, &mut x);
            x
        })
        .collect();
    let (stage, cost) = mpc.stage_and_cost();
    let u0 = &setup.rest.u;
    let lo: Vec<f64> = settings.input_limits.iter().zip(u0).map(|(l, u)| l.0 - u).collect();
    let hi: Vec<f64> = settings.input_limits.iter().zip(u0).map(|(l, u)| l.1 - u).collect();
    let mpc_settings = MpcSettings { horizon, ..MpcSettings::default() };

    // Clarabel.
    let mut clarabel = SparseMpc::new(stage.clone(), cost.clone(), lo.clone(), hi.clone(), &mpc_settings).map_err(|e| e.to_string())?;
    let mut times = vec![];
    let mut inputs = vec![];
    let mut solved = 0;
    for x in &states {
        let s = clarabel.step(x).map_err(|e| e.to_string())?;
        times.push(s.seconds);
        solved += s.solved as usize;
        inputs.push(clarabel.input()[0]);
    }
    let clarabel_stats = stats("clarabel", horizon, times, solved, 0.0);

    // OSQP on the same QP: equality rows l = u = b, inequality rows u = b.
    let qp = sparse_qp(&stage, &cost, &lo, &hi, horizon).map_err(|e| e.to_string())?;
    let m = qp.b_const.len();
    let to_osqp = |c: &cube_runtime::mpc::CscMatrix<f64>| osqp::CscMatrix {
        nrows: c.m,
        ncols: c.n,
        indptr: c.colptr.clone().into(),
        indices: c.rowval.clone().into(),
        data: c.nzval.clone().into(),
    };
    let osqp_settings = osqp::Settings::default().verbose(false).eps_abs(1e-6).eps_rel(1e-6).polish(true).max_iter(20_000);
    let q = vec![0.0; qp.n];
    let mut l = vec![f64::NEG_INFINITY; m];
    let mut u = qp.b_const.clone();
    l[..qp.m_eq].copy_from_slice(&qp.b_const[..qp.m_eq]);
    let mut prob = osqp::Problem::new(to_osqp(&qp.p), &q, to_osqp(&qp.a), &l, &u, &osqp_settings).map_err(|e| format!("OSQP set-up: {e:?}"))?;
    let mut times = vec![];
    let mut solved = 0;
    let mut diff = 0.0f64;
    for (x, &u_clarabel) in states.iter().zip(&inputs) {
        let start = Instant::now();
        for i in 0..m {
            let b = qp.b_const[i] + (0..n).map(|j| qp.b_x[j * m + i] * x[j]).sum::<f64>();
            u[i] = b;
            if i < qp.m_eq {
                l[i] = b;
            }
        }
        prob.update_bounds(&l, &u);
        let status = prob.solve();
        let elapsed = start.elapsed().as_secs_f64();
        if let Some(z) = status.x() {
            solved += 1;
            diff = diff.max((z[0] - u_clarabel).abs());
        }
        times.push(elapsed);
    }
    Ok(vec![clarabel_stats, stats("osqp", horizon, times, solved, diff)])
}
