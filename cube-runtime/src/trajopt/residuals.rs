//! Residuals recomputed from the model's own functions at a trajectory:
//! success is never the solver's word alone.

use serde::Serialize;

use super::config::{Integrator, TrajoptConfig};
use super::Transcription;
use crate::trajectory::Trajectory;

/// Every residual FORMULATION.md's acceptance test looks at.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Residuals {
    /// max |s_{n+1} - step(s_n, u_n, lam_n, h)|.
    #[serde(serialize_with = "crate::json::number")]
    pub defect: f64,
    /// max of phi * ln and of the maximal-dissipation products.
    #[serde(serialize_with = "crate::json::number")]
    pub complementarity: f64,
    /// max(|lt| - mu ln, 0), and the Coulomb sign rows' violations.
    #[serde(serialize_with = "crate::json::number")]
    pub friction: f64,
    /// max(-phi, 0) at every knot after the first.
    #[serde(serialize_with = "crate::json::number")]
    pub penetration: f64,
    /// Worst violation of a variable bound (limits and boundary conditions).
    #[serde(serialize_with = "crate::json::number")]
    pub bounds: f64,
    /// max |p_c(q_n) - p_c(q_from)| over the pinned contacts.
    #[serde(serialize_with = "crate::json::number")]
    pub pin: f64,
    /// max |s_N - s_0| over the periodic states (0 when there are none).
    #[serde(serialize_with = "crate::json::number")]
    pub periodicity: f64,
    /// max(u_b * rate, 0) over the brakes at the end of every interval:
    /// power a brake would put in (0 for a model without brakes).
    #[serde(serialize_with = "crate::json::number")]
    pub brake: f64,
}

impl Residuals {
    /// Residuals that could not be computed: every one is NaN, so the
    /// acceptance test fails.
    pub fn not_computed() -> Residuals {
        let nan = f64::NAN;
        Residuals { defect: nan, complementarity: nan, friction: nan, penetration: nan, bounds: nan, pin: nan, periodicity: nan, brake: nan }
    }

    /// The residuals of `traj` as a solution of `t`'s problem, from the
    /// model's step, gap and contact-point functions.
    pub fn compute(t: &Transcription, traj: &Trajectory) -> Result<Residuals, String> {
        let model = t.model();
        let d = model.dims;
        let (nq, nc) = (d.nq, d.n_contacts);
        traj.check(model)?;
        if traj.knots() != t.layout.knots {
            return Err(format!("the trajectory has {} intervals, the problem {}", traj.knots(), t.layout.knots));
        }
        let p = t.params.as_slice();
        let mu = t.params.friction();
        let cfg = &t.config;
        let mut r = Residuals::default();
        let err = |e: crate::function::EvalError| e.to_string();
        let mut step = model
            .evaluator(match cfg.integrator {
                Integrator::SemiImplicitEuler => "step_sie",
                Integrator::ExplicitEuler => "step_ee",
            })
            .map_err(|e| e.to_string())?;
        let mut gap = model.evaluator("contact_gap").map_err(|e| e.to_string())?;
        let mut points = model.evaluator("contact_points").map_err(|e| e.to_string())?;
        let n = traj.knots();
        let q = |k: usize| &traj.states[k][..nq];
        // Contact positions once per knot: the pins and the sliding velocities use them.
        let mut pts = vec![vec![0.0; 2 * nc]; n + 1];
        for (k, out) in pts.iter_mut().enumerate() {
            points.eval(&[q(k), p], &mut [out]).map_err(err)?;
        }
        let mut next = vec![0.0; d.nx];
        let mut phi = vec![0.0; nc];
        for k in 0..n {
            step.eval(&[&traj.states[k], &traj.inputs[k], &traj.forces[k], &[traj.h], p], &mut [&mut next]).map_err(err)?;
            for (a, b) in next.iter().zip(&traj.states[k + 1]) {
                r.defect = r.defect.max((a - b).abs());
            }
            gap.eval(&[q(k + 1), p], &mut [&mut phi]).map_err(err)?;
            let lam = &traj.forces[k];
            for c in 0..nc {
                let (lt, ln) = (lam[2 * c], lam[2 * c + 1]);
                r.penetration = r.penetration.max(-phi[c]);
                r.complementarity = r.complementarity.max(phi[c] * ln);
                r.friction = r.friction.max(lt.abs() - mu * ln);
            }
            if let Some(sl) = traj.slacks.get(k) {
                let (prev, next_pts) = (&pts[k], &pts[k + 1]);
                for c in 0..nc {
                    let (lp, lm, gamma) = (sl[c], sl[nc + c], sl[2 * nc + c]);
                    let psi = (next_pts[2 * c] - prev[2 * c]) / traj.h;
                    let (plus, minus, cone) = (gamma + psi, gamma - psi, mu * lam[2 * c + 1] - lp - lm);
                    r.friction = r.friction.max((lam[2 * c] - (lp - lm)).abs()).max(-plus).max(-minus).max(-cone);
                    r.complementarity = r.complementarity.max(lp * plus).max(lm * minus).max(gamma * cone);
                }
            }
        }
        for pin in &t.spec.pins {
            let (ix, iy) = (2 * pin.contact, 2 * pin.contact + 1);
            let p0 = &pts[pin.from];
            for pk in &pts[pin.from + 1..=pin.to] {
                r.pin = r.pin.max((pk[ix] - p0[ix]).abs()).max((pk[iy] - p0[iy]).abs());
            }
        }
        if !model.brakes.is_empty() {
            let mut power = model.evaluator("brake_power").map_err(|e| e.to_string())?;
            let mut out = vec![0.0; model.brakes.len()];
            for k in 0..n {
                power.eval(&[&traj.states[k + 1], &traj.inputs[k], p], &mut [&mut out]).map_err(err)?;
                r.brake = out.iter().fold(r.brake, |m, &w| m.max(w));
            }
        }
        let x = t.decision_vector(traj);
        r.bounds = t.nlp.bound_violation(&x);
        for &i in &t.spec.periodic {
            r.periodicity = r.periodicity.max((traj.states[n][i] - traj.states[0][i]).abs());
        }
        Ok(r)
    }

    /// The strict acceptance test: every residual <= `tol` beyond what the
    /// problem allows, for a point solved at relaxation `eps`. A residual
    /// that is not a number fails.
    pub fn accept(&self, cfg: &TrajoptConfig, eps: f64, tol: f64) -> bool {
        self.excess(cfg, eps) <= tol
    }

    /// The largest amount by which a residual exceeds what the problem
    /// allows at relaxation `eps` (infinite for a residual that is not a
    /// number): `accept` is `excess <= tol`.
    pub fn excess(&self, cfg: &TrajoptConfig, eps: f64) -> f64 {
        [
            self.defect - cfg.defect_tol,
            self.complementarity - eps.max(0.0),
            self.friction,
            self.penetration - cfg.pen_max,
            self.bounds,
            self.pin,
            self.periodicity,
            self.brake,
        ]
        .into_iter()
        .map(|e| if e.is_nan() { f64::INFINITY } else { e })
        .fold(f64::NEG_INFINITY, f64::max)
    }
}
