//! The problems of the reaction-wheel cube and its edits (`cube2d`,
//! `cube2d_offset`, `cube2d_rect`): FORMULATION.md section 3.
//!
//! Every pose comes from the model's functions: lying on face AB is where
//! the corners A and B touch the ground; the upright is where the model
//! rests on corner A ([`rest_on_contact`]); the end of a roll is where the
//! body, turned about A, touches the ground with the next corner. What is
//! specific to this family is only which contacts and coordinates play
//! which part, looked up by the names the manifest gives.

use cube_runtime::equilibrium::{rest_on_contact, solve_pose, Axis, PointTarget, RestingPose};
use cube_runtime::trajopt::{Friction, Objective, Pin, Problem, ProblemDefaults, ProblemError, ProblemSpec, StateBound, TrajoptConfig};
use cube_runtime::{ModelInfo, ParamValues};

/// The names this family's problems need from a model.
pub struct CubeNames {
    pub x: usize,
    pub y: usize,
    pub theta: usize,
    pub alpha: usize,
    /// The pivot corner.
    pub a: usize,
    /// The other corner of the face the body starts on.
    pub b: usize,
}

impl CubeNames {
    pub fn of(model: &ModelInfo, problem: &str) -> Result<Self, ProblemError> {
        let missing = |message: String| ProblemError { problem: problem.to_string(), model: model.name, message };
        let coordinate = |n: &str| model.coordinate(n).map_err(missing);
        let contact = |n: &str| model.contact(n).map_err(missing);
        Ok(CubeNames { x: coordinate("x")?, y: coordinate("y")?, theta: coordinate("theta")?, alpha: coordinate("alpha")?, a: contact("A")?, b: contact("B")? })
    }
}

fn problem_error(problem: &str, model: &ModelInfo, message: impl std::fmt::Display) -> ProblemError {
    ProblemError { problem: problem.to_string(), model: model.name, message: message.to_string() }
}

/// Lying on face AB at rest with the centre at x = 0: the pose where A
/// (and, by the body's shape, B) touches the ground at theta = 0.
pub fn lying_on_ab(params: &ParamValues, names: &CubeNames) -> Result<Vec<f64>, String> {
    let q0 = vec![0.0; params.model().dims.nq];
    let q = solve_pose(params, &q0, &[names.y], &[PointTarget { contact: names.a, axis: Axis::Y, value: 0.0 }]).map_err(|e| e.to_string())?;
    let gaps = contact_gaps(params, &q)?;
    if gaps[names.b].abs() > 1e-9 {
        return Err(format!("at theta = 0 with A on the ground, corner B is {:.3e} m above it: face AB is not flat on the ground", gaps[names.b]));
    }
    Ok(q)
}

/// The heights of every contact above the ground at `q`.
pub fn contact_gaps(params: &ParamValues, q: &[f64]) -> Result<Vec<f64>, String> {
    let model = params.model();
    let mut gap = model.evaluator("contact_gap").map_err(|e| e.to_string())?;
    let mut out = vec![0.0; model.dims.n_contacts];
    gap.eval(&[q, params.as_slice()], &mut [&mut out]).map_err(|e| e.to_string())?;
    Ok(out)
}

/// The world positions of every contact at `q`, stacked (x, y).
pub fn contact_points(params: &ParamValues, q: &[f64]) -> Result<Vec<f64>, String> {
    let model = params.model();
    let mut f = model.evaluator("contact_points").map_err(|e| e.to_string())?;
    let mut out = vec![0.0; 2 * model.dims.n_contacts];
    f.eval(&[q, params.as_slice()], &mut [&mut out]).map_err(|e| e.to_string())?;
    Ok(out)
}

/// Balanced on corner A at rest, with A where it is in `q_from` (on the
/// ground): the upright of the swing-up and of the balance controllers.
/// The wheel angle does not enter the dynamics: it is held at its value.
pub fn upright_on_a(params: &ParamValues, names: &CubeNames, q_from: &[f64]) -> Result<RestingPose, String> {
    let pts = contact_points(params, q_from)?;
    let x_a = pts[2 * names.a];
    let nu = params.model().dims.nu;
    rest_on_contact(params, names.a, x_a, q_from, &[names.alpha], &vec![0.0; nu], &[]).map_err(|e| e.to_string())
}

/// The pose after rolling over corner A: turned about A (held in place)
/// until the next corner touches the ground. Found by turning in small
/// steps from `q_start` until a corner that was in the air reaches the
/// ground, then Newton on that corner's height.
pub fn rolled_over_a(params: &ParamValues, names: &CubeNames, q_start: &[f64]) -> Result<(Vec<f64>, usize), String> {
    let start_pts = contact_points(params, q_start)?;
    let anchor = [
        PointTarget { contact: names.a, axis: Axis::X, value: start_pts[2 * names.a] },
        PointTarget { contact: names.a, axis: Axis::Y, value: start_pts[2 * names.a + 1] },
    ];
    let start_gaps = contact_gaps(params, q_start)?;
    let airborne: Vec<usize> = (0..start_gaps.len()).filter(|&c| start_gaps[c] > 1e-9).collect();
    let about_a = |q: &[f64], theta: f64| -> Result<Vec<f64>, String> {
        let mut q = q.to_vec();
        q[names.theta] = theta;
        solve_pose(params, &q, &[names.x, names.y], &anchor).map_err(|e| e.to_string())
    };
    let step = 0.02;
    let mut q = q_start.to_vec();
    for k in 1..=400 {
        let next = about_a(&q, q_start[names.theta] + k as f64 * step)?;
        let gaps = contact_gaps(params, &next)?;
        if let Some(&c) = airborne.iter().find(|&&c| gaps[c] <= 0.0) {
            let mut targets = anchor.to_vec();
            targets.push(PointTarget { contact: c, axis: Axis::Y, value: 0.0 });
            let end = solve_pose(params, &next, &[names.x, names.y, names.theta], &targets).map_err(|e| e.to_string())?;
            return Ok((end, c));
        }
        q = next;
    }
    Err("turning about corner A, no other corner reaches the ground".into())
}

/// Why one face of rolling does not repeat the start, if it does not: the
/// contact heights (the body's shape on the ground) or the potential
/// energy (where the centre of mass is) differ.
fn one_face_mismatch(params: &ParamValues, q_start: &[f64], q_end: &[f64]) -> Result<Option<String>, String> {
    let mut a = contact_gaps(params, q_start)?;
    let mut b = contact_gaps(params, q_end)?;
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    if a.iter().zip(&b).any(|(x, y)| (x - y).abs() > 1e-9) {
        return Ok(Some(format!(
            "after one face the corners stand at heights {b:.3?} m instead of {a:.3?} m: the faces differ in length"
        )));
    }
    let model = params.model();
    let mut energy = model.evaluator("energy").map_err(|e| e.to_string())?;
    let v = vec![0.0; model.dims.nq];
    let (mut e0, mut e1) = ([0.0; 2], [0.0; 2]);
    energy.eval(&[q_start, &v, params.as_slice()], &mut [&mut e0]).map_err(|e| e.to_string())?;
    energy.eval(&[q_end, &v, params.as_slice()], &mut [&mut e1]).map_err(|e| e.to_string())?;
    if (e1[1] - e0[1]).abs() > 1e-9 * e0[1].abs().max(1.0) {
        return Ok(Some(format!(
            "after one face the potential energy is {:.4} J instead of {:.4} J: the centre of mass is not at the body's centre of symmetry",
            e1[1], e0[1]
        )));
    }
    Ok(None)
}

/// The settings the cube's problems share (FORMULATION.md section 3): T in
/// [0.5, 15] s and a guess at the midpoint of those bounds (the naive
/// guess's h), |u| <= 1000 and |lambda| <= 100. The midpoint against the earlier 2 s, on the
/// 5-guess grid with Ipopt 3.14: median iterations of the swing-up
/// 100/259/325 against 277/478/399 (cone, N = 50/100/200), of the roll
/// 61/69 against 87/105 (cone, N = 50/100).
const CUBE_DEFAULTS: ProblemDefaults = ProblemDefaults {
    objective: Objective::None,
    objectives: &[Objective::None, Objective::Effort, Objective::Time],
    t_guess: None,
    t_min: 0.5,
    t_max: 15.0,
    u_max: 1000.0,
    knots: 100,
    friction: Friction::Cone,
    f_max: 100.0,
};

/// Swing-up (paper III-A): from lying on face AB at rest to balanced on
/// corner A at rest, A held where it starts, the centre never above its
/// height at the upright.
pub struct SwingUp;

impl Problem for SwingUp {
    fn name(&self) -> &'static str {
        "swing-up"
    }

    fn about(&self) -> &'static str {
        "from lying on face AB to balancing on corner A (paper III-A)"
    }

    fn defaults(&self) -> ProblemDefaults {
        ProblemDefaults { objective: Objective::None, objectives: &[Objective::None, Objective::Effort, Objective::Time], ..CUBE_DEFAULTS }
    }

    fn spec(&self, params: &ParamValues, cfg: &TrajoptConfig) -> Result<ProblemSpec, ProblemError> {
        let model = params.model();
        let names = CubeNames::of(model, self.name())?;
        let nq = model.dims.nq;
        let fail = |e: String| problem_error(self.name(), model, e);
        let q0 = lying_on_ab(params, &names).map_err(fail)?;
        let upright = upright_on_a(params, &names, &q0).map_err(fail)?;
        let mut spec = ProblemSpec::free(model, cfg.u_max);
        for i in 0..nq {
            spec.start[i] = Some(q0[i]);
            spec.start[nq + i] = Some(0.0);
            spec.end[nq + i] = Some(0.0);
            if i != names.alpha {
                spec.end[i] = Some(upright.q[i]);
            }
        }
        spec.state_bounds.push(StateBound { state: names.y, lower: f64::NEG_INFINITY, upper: upright.q[names.y] });
        spec.pins.push(Pin { contact: names.a, from: 0, to: cfg.knots });
        spec.weight_on = Some(names.a);
        Ok(spec)
    }
}

/// Roll (paper III-B, the limit cycle): from lying on face AB over corner A
/// onto the next face, A held, the velocities periodic. Defined where one
/// face repeats the start; otherwise the problem says why it is not.
pub struct Roll;

impl Problem for Roll {
    fn name(&self) -> &'static str {
        "roll"
    }

    fn about(&self) -> &'static str {
        "a periodic roll over corner A onto the next face (paper III-B)"
    }

    fn defaults(&self) -> ProblemDefaults {
        ProblemDefaults { objective: Objective::Effort, objectives: Objective::ALL, ..CUBE_DEFAULTS }
    }

    fn spec(&self, params: &ParamValues, cfg: &TrajoptConfig) -> Result<ProblemSpec, ProblemError> {
        let model = params.model();
        let names = CubeNames::of(model, self.name())?;
        let nq = model.dims.nq;
        let fail = |e: String| problem_error(self.name(), model, e);
        let q0 = lying_on_ab(params, &names).map_err(fail)?;
        let (q1, _) = rolled_over_a(params, &names, &q0).map_err(fail)?;
        if let Some(why) = one_face_mismatch(params, &q0, &q1).map_err(fail)? {
            return Err(fail(format!(
                "a periodic roll over one face is ill-posed for this body: {why}. The gait would repeat only after several faces, \
                 with the pivot moving from corner to corner, which this problem does not pose"
            )));
        }
        let mut spec = ProblemSpec::free(model, cfg.u_max);
        for i in 0..nq {
            // The wheel angle never enters the dynamics: fixed at the start
            // only to remove a meaningless degree of freedom.
            spec.start[i] = Some(q0[i]);
            if i != names.alpha {
                spec.end[i] = Some(q1[i]);
            }
        }
        spec.pins.push(Pin { contact: names.a, from: 0, to: cfg.knots });
        spec.periodic = (nq..2 * nq).collect();
        spec.weight_on = Some(names.a);
        Ok(spec)
    }
}

/// The cube family's trajectory-optimization problems.
pub static PROBLEMS: &[&dyn Problem] = &[&SwingUp, &Roll];

// --------------------------------------------------------------- control

use cube_runtime::control::closed_loop::{Criteria, SettleCheck};
use cube_runtime::control::pinned::PinnedCoordinates;
use cube_runtime::control::Pd;

use super::{Balancing, BalanceDefaults, TrackingDefaults};

/// Balancing on corner A (paper IV-A; FORMULATION.md's criteria): pinned
/// at A, moving on the body's angle and the wheel's (whose angle is cyclic).
pub struct CornerBalance;

impl CornerBalance {
    fn names(model: &ModelInfo) -> Result<CubeNames, String> {
        CubeNames::of(model, "balance").map_err(|e| e.to_string())
    }
}

impl Balancing for CornerBalance {
    fn coordinates(&self, model: &ModelInfo) -> Result<PinnedCoordinates, String> {
        PinnedCoordinates::by_name(model, "A", &["theta", "alpha"], &["alpha"])
    }

    fn rest(&self, params: &ParamValues) -> Result<RestingPose, String> {
        // With A at the origin: the controller does not care where A is.
        let names = Self::names(params.model())?;
        let mut q = lying_on_ab(params, &names)?;
        let pts = contact_points(params, &q)?;
        q[names.x] -= pts[2 * names.a];
        upright_on_a(params, &names, &q)
    }

    fn start(&self, params: &ParamValues, rest: &RestingPose, offset: f64) -> Result<Vec<f64>, String> {
        let names = Self::names(params.model())?;
        let pts = contact_points(params, &rest.q)?;
        let mut q = rest.q.clone();
        q[names.theta] += offset;
        let anchor = [
            PointTarget { contact: names.a, axis: Axis::X, value: pts[2 * names.a] },
            PointTarget { contact: names.a, axis: Axis::Y, value: pts[2 * names.a + 1] },
        ];
        let q = solve_pose(params, &q, &[names.x, names.y], &anchor).map_err(|e| e.to_string())?;
        let mut s = q;
        s.extend(std::iter::repeat_n(0.0, params.model().dims.nq));
        Ok(s)
    }

    fn criteria(&self, model: &ModelInfo, rest: &RestingPose, deadline: f64) -> Result<Criteria, String> {
        let names = Self::names(model)?;
        let nq = model.dims.nq;
        Ok(Criteria {
            settle: vec![
                SettleCheck { state: names.theta, target: rest.q[names.theta], tolerance: 0.01 },
                SettleCheck { state: nq + names.theta, target: 0.0, tolerance: 0.05 },
            ],
            deadline,
            contact: names.a,
            max_lift: 1e-3,
            max_slip: 1e-2,
        })
    }

    fn defaults(&self, u_max: f64) -> BalanceDefaults {
        // Physical units (rad, rad/s): the same controller as the earlier
        // weights 100, 1, 1 on a normalized coordinate, (theta - theta*) *
        // sqrt(1.5) for the unit cube.
        BalanceDefaults {
            state_weights: vec![("theta".into(), 150.0), ("thetad".into(), 1.5), ("alphad".into(), 1.0)],
            input_weights: vec![("u".into(), 0.01)],
            input_limits: vec![(-u_max, u_max)],
        }
    }

    fn pd(&self, model: &ModelInfo, rest: &RestingPose, u_max: f64, dt: f64) -> Option<Pd> {
        // The paper's PD + QP: Kp = 50, Kd = 10 on the body's angle.
        let names = Self::names(model).ok()?;
        Some(Pd { input: 0, coordinate: names.theta, nq: model.dims.nq, target: rest.q[names.theta], kp: 50.0, kd: 10.0, u_max, dt })
    }

    fn push_direction(&self, model: &ModelInfo) -> Vec<f64> {
        let mut d = vec![0.0; model.dims.nq];
        if let Ok(names) = Self::names(model) {
            d[names.x] = 1.0;
        }
        d
    }

    fn mismatch_params(&self) -> &'static [&'static str] {
        &["m_c", "m_w", "I_c", "I_w", "b_c", "b_w", "mu"]
    }

    fn tracking(&self) -> Option<TrackingDefaults> {
        Some(TrackingDefaults {
            problem: "swing-up",
            // A strict swing-up under |u| <= 8 (margin to the MPC's 10),
            // minimum effort in T in [3, 8] s, planned with 70 % of mu so it
            // stays inside the real cone with margin. Its guess is at the
            // midpoint of these T bounds, 5.5 s: from 4 s Ipopt 3.14's first
            // stage took 2154 iterations, from 5.5 s 182.
            reference_u_max: 8.0,
            reference_t_min: 3.0,
            reference_t_max: 8.0,
            reference_knots: 100,
            reference_friction_fraction: 0.7,
            state_weights: vec![200.0, 5.0, 0.01],
            input_weights: vec![0.01],
            terminal_factor: 10.0,
            friction_margin: 0.8,
            handover_tolerance: 0.05,
            // A reference on the cone's edge stays feasible; the pivot keeps
            // most of the reference's load.
            cone_slack: 0.05,
            min_normal_fraction: 0.8,
        })
    }
}

/// The cube family's balance task.
pub static BALANCE: CornerBalance = CornerBalance;
