//! The problems of the planar hopper (`hopper2d`): a forward hop and
//! balancing on the foot. Every pose comes from the model: standing is
//! where it rests on its foot with the body level and the leg at its
//! standing length ([`rest_on_contact`]); the hop lands the same pose 0.5 m
//! further on.

use cube_runtime::control::closed_loop::{Criteria, SettleCheck};
use cube_runtime::control::pinned::PinnedCoordinates;
use cube_runtime::equilibrium::{rest_on_contact, solve_pose, Axis, PointTarget, RestingPose};
use cube_runtime::trajectory::Trajectory;
use cube_runtime::trajopt::{naive_guess, Friction, Objective, Problem, ProblemDefaults, ProblemError, ProblemSpec, StateBound, TrajoptConfig};
use cube_runtime::{ModelInfo, ParamValues};

use super::{BalanceDefaults, Balancing};

/// The coordinates and contact the hopper's problems use, by name.
struct Names {
    x: usize,
    z: usize,
    phi: usize,
    psi: usize,
    l: usize,
    foot: usize,
}

impl Names {
    fn of(model: &ModelInfo) -> Result<Self, String> {
        let q = |n: &str| model.coordinate(n);
        let foot = model.contact("foot")?;
        Ok(Names { x: q("x")?, z: q("z")?, phi: q("phi")?, psi: q("psi")?, l: q("l")?, foot })
    }
}

/// Standing on the foot at `(foot_x, 0)`, body level, leg at `l0`.
fn standing(params: &ParamValues, foot_x: f64) -> Result<RestingPose, String> {
    let model = params.model();
    let n = Names::of(model)?;
    let l0 = params.get("l0").map_err(|e| e.to_string())?;
    let mut q = vec![0.0; model.dims.nq];
    q[n.x] = foot_x;
    q[n.z] = l0;
    q[n.l] = l0;
    rest_on_contact(params, n.foot, foot_x, &q, &[n.phi, n.l], &vec![0.0; model.dims.nu], &[]).map_err(|e| e.to_string())
}

/// A forward hop: from standing at rest to standing at rest 0.5 m further
/// on, strict complementarity; when the foot leaves the ground and lands is
/// the optimizer's choice.
pub struct Hop;

/// How far the hop goes.
pub const HOP_DISTANCE: f64 = 0.5;

impl Problem for Hop {
    fn name(&self) -> &'static str {
        "hop"
    }

    fn about(&self) -> &'static str {
        "from standing at rest, hop 0.5 m forward and land at rest"
    }

    fn defaults(&self) -> ProblemDefaults {
        ProblemDefaults {
            objective: Objective::Effort,
            objectives: &[Objective::Effort, Objective::Time],
            t_guess: Some(1.0),
            t_min: 0.3,
            t_max: 3.0,
            u_max: 100.0,
            knots: 40,
            // With the cone alone the foot may skate along the ground at no
            // cost; maximal dissipation makes sliding cost what it should.
            friction: Friction::Coulomb,
            // A landing takes several times the weight: a bound that binds
            // there would be projected on by Ipopt and show in the residuals.
            f_max: 500.0,
        }
    }

    fn spec(&self, params: &ParamValues, cfg: &TrajoptConfig) -> Result<ProblemSpec, ProblemError> {
        let model = params.model();
        let fail = |message: String| ProblemError { problem: self.name().into(), model: model.name, message };
        let n = Names::of(model).map_err(fail)?;
        let (start, end) = (standing(params, 0.0).map_err(fail)?, standing(params, HOP_DISTANCE).map_err(fail)?);
        let nq = model.dims.nq;
        let mut spec = ProblemSpec::free(model, cfg.u_max);
        for i in 0..nq {
            spec.start[i] = Some(start.q[i]);
            spec.end[i] = Some(end.q[i]);
            spec.start[nq + i] = Some(0.0);
            spec.end[nq + i] = Some(0.0);
        }
        // The prismatic joint's travel.
        let l0 = start.q[n.l];
        spec.state_bounds.push(StateBound { state: n.l, lower: 0.4 * l0, upper: 2.0 * l0 });
        spec.weight_on = Some(n.foot);
        Ok(spec)
    }

    /// The naive guess with an arc: in the middle half of the time the
    /// hopper is lifted (a parabola 0.1 m high) and carries no contact
    /// force. The optimizer decides the real flight phase.
    fn guess(&self, params: &ParamValues, cfg: &TrajoptConfig, spec: &ProblemSpec) -> Trajectory {
        let mut g = naive_guess(params, cfg, spec);
        // `spec` found the names already.
        let Ok(names) = Names::of(params.model()) else { return g };
        let n = g.knots();
        for k in 0..=n {
            let s = k as f64 / n as f64;
            if (0.25..=0.75).contains(&s) {
                let w = (s - 0.25) / 0.5;
                g.states[k][names.z] += 0.4 * w * (1.0 - w);
            }
            if k < n && (0.25..0.75).contains(&s) {
                g.forces[k].fill(0.0);
            }
        }
        g
    }
}

/// The hopper's trajectory-optimization problems.
pub static PROBLEMS: &[&dyn Problem] = &[&Hop];

/// The hopper's problem definitions.
pub const FAMILY: crate::registry::Family = crate::registry::Family { problems: PROBLEMS, balance: Some(&BALANCE) };

/// Standing on the foot: pinned at the foot, moving on the body's pitch,
/// the hip angle and the leg length.
pub struct FootBalance;

impl Balancing for FootBalance {
    fn coordinates(&self, model: &ModelInfo) -> Result<PinnedCoordinates, String> {
        PinnedCoordinates::by_name(model, "foot", &["phi", "psi", "l"], &[])
    }

    fn rest(&self, params: &ParamValues) -> Result<RestingPose, String> {
        standing(params, 0.0)
    }

    /// The whole hopper tilted by `offset` about its foot (body and leg
    /// together), at rest.
    fn start(&self, params: &ParamValues, rest: &RestingPose, offset: f64) -> Result<Vec<f64>, String> {
        let model = params.model();
        let n = Names::of(model)?;
        let mut q = rest.q.clone();
        q[n.phi] += offset;
        let anchor = [PointTarget { contact: n.foot, axis: Axis::X, value: 0.0 }, PointTarget { contact: n.foot, axis: Axis::Y, value: 0.0 }];
        let q = solve_pose(params, &q, &[n.x, n.z], &anchor).map_err(|e| e.to_string())?;
        Ok(q.iter().copied().chain(std::iter::repeat_n(0.0, model.dims.nq)).collect())
    }

    fn criteria(&self, model: &ModelInfo, rest: &RestingPose, deadline: f64) -> Result<Criteria, String> {
        let n = Names::of(model)?;
        let nq = model.dims.nq;
        Ok(Criteria {
            settle: vec![
                SettleCheck { state: n.phi, target: rest.q[n.phi], tolerance: 0.01 },
                SettleCheck { state: n.psi, target: rest.q[n.psi], tolerance: 0.02 },
                SettleCheck { state: nq + n.phi, target: 0.0, tolerance: 0.05 },
            ],
            deadline,
            contact: n.foot,
            max_lift: 1e-3,
            max_slip: 1e-2,
        })
    }

    fn defaults(&self, u_max: f64) -> BalanceDefaults {
        BalanceDefaults {
            state_weights: vec![
                ("phi".into(), 100.0),
                ("psi".into(), 10.0),
                ("l".into(), 100.0),
                ("phid".into(), 1.0),
                ("psid".into(), 1.0),
                ("ld".into(), 1.0),
            ],
            input_weights: vec![("tau_hip".into(), 0.01), ("f_leg".into(), 0.001)],
            // The hip torque within u_max; the leg pushes (it cannot pull the
            // ground) up to ten times that, which holds the weight.
            input_limits: vec![(-u_max, u_max), (-10.0 * u_max, 10.0 * u_max)],
        }
    }

    fn push_direction(&self, model: &ModelInfo) -> Vec<f64> {
        let mut d = vec![0.0; model.dims.nq];
        if let Ok(n) = Names::of(model) {
            d[n.x] = 1.0;
        }
        d
    }

    fn mismatch_params(&self) -> &'static [&'static str] {
        &["m_b", "I_b", "m_f", "I_l", "b_h", "b_l", "mu"]
    }

    fn near_rest(&self) -> (f64, f64) {
        // The body's pitch within 0.05 rad of upright, slower than 0.3 rad/s.
        (0.05, 0.3)
    }
}

/// The hopper's balance task.
pub static BALANCE: FootBalance = FootBalance;
