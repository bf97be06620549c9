//! The problems of the reaction-wheel cube and its edits (`cube2d`,
//! `cube2d_offset`, `cube2d_rect`, `cube2d_brake`): FORMULATION.md section 3.
//!
//! Every pose comes from the model's functions: lying on face AB is where
//! the corners A and B touch the ground; the upright is where the model
//! rests on corner A ([`rest_on_contact`]); the end of a roll is where the
//! body, turned about A, touches the ground with the next corner. What is
//! specific to this family is only which contacts and coordinates play
//! which part, looked up by the names the manifest gives.

use cube_runtime::equilibrium::{rest_on_contact, solve_pose, Axis, PointTarget, RestingPose};
use cube_runtime::trajectory::Trajectory;
use cube_runtime::trajopt::{naive_guess, Friction, Objective, Pin, Problem, ProblemDefaults, ProblemError, ProblemSpec, SolutionReport, StateBound, TrajoptConfig};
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

/// From lying on face AB at rest (wheel at rest) to balanced on corner A
/// at rest, A held where it starts, the centre never above its height at
/// the upright: the boundary values the swing-up and the jump-up share.
fn face_to_corner(problem: &str, params: &ParamValues, cfg: &TrajoptConfig) -> Result<ProblemSpec, ProblemError> {
    let model = params.model();
    let names = CubeNames::of(model, problem)?;
    let nq = model.dims.nq;
    let fail = |e: String| problem_error(problem, model, e);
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
        face_to_corner(self.name(), params, cfg)
    }
}

/// The motor limit of the jump-up: below the tipping torque (m_c + m_w) g
/// L/2 = 4.9 N m of the default cube, so no swing-up exists without the
/// brake, and above what spinning the wheel up against its damping needs
/// (steady wheel speed u / b_w = 8 rad/s against the 4.94 rad/s an instant
/// brake needs; the body's damping during the rise asks for more).
pub const JUMP_U_MAX: f64 = 4.0;

/// Jump-up (Cubli, Gajamohan et al. 2012, one axis): the swing-up's
/// boundary values with a motor too weak to tip the cube and the model's
/// brake free within its capacity. The optimizer spins the wheel up and
/// brakes it; the wheel's momentum turns the body about A, B leaves the
/// ground through complementarity. Minimum time by default.
pub struct JumpUp;

impl Problem for JumpUp {
    fn name(&self) -> &'static str {
        "jump-up"
    }

    fn about(&self) -> &'static str {
        "spin the wheel up and brake it: from face AB onto corner A with a motor below the tipping torque (a model with a brake)"
    }

    fn defaults(&self) -> ProblemDefaults {
        ProblemDefaults { objective: Objective::Time, objectives: &[Objective::Time, Objective::None], u_max: JUMP_U_MAX, t_guess: Some(3.0), ..CUBE_DEFAULTS }
    }

    fn poses(&self, model: &ModelInfo) -> Result<(), String> {
        if model.brakes.is_empty() {
            return Err(format!("model {} has no brake (an input declared with add_brake); the jump-up is posed on cube2d_brake", model.name));
        }
        Ok(())
    }

    fn spec(&self, params: &ParamValues, cfg: &TrajoptConfig) -> Result<ProblemSpec, ProblemError> {
        let model = params.model();
        self.poses(model).map_err(|e| problem_error(self.name(), model, e))?;
        let mut spec = face_to_corner(self.name(), params, cfg)?;
        for brake in model.brakes {
            let capacity = params.as_slice()[brake.capacity_param];
            spec.input_bounds[brake.input] = (-capacity, capacity);
        }
        Ok(spec)
    }

    /// The naive guess says nothing of a spin-up and lets no solver find
    /// one (from it Ipopt shortens T below any spin-up and reports the
    /// problem locally infeasible). This guess has the physics' shape: the
    /// first half at rest on AB with the motors at 90 % of their limit and
    /// the wheel's rate ramping to 1.3 times the instant-brake bound, one
    /// interval of braking, then the naive straight line to the upright with
    /// the wheel locked and the weight on A.
    fn guess(&self, params: &ParamValues, cfg: &TrajoptConfig, spec: &ProblemSpec) -> Trajectory {
        let mut g = naive_guess(params, cfg, spec);
        let model = params.model();
        let (Ok(names), Ok(bound)) = (CubeNames::of(model, self.name()), instant_brake_bound(params)) else { return g };
        let (nq, n) = (model.dims.nq, cfg.knots);
        let kb = n / 2;
        let t1 = kb as f64 * g.h;
        let omega = 1.3 * bound.wheel_speed;
        let s0 = g.states[0].clone();
        let s1 = g.states[n].clone();
        let weight = g.forces[0][2 * names.a + 1];
        for k in 0..=kb {
            let t = k as f64 * g.h;
            let s = &mut g.states[k];
            s.copy_from_slice(&s0);
            s[names.alpha] = 0.5 * omega * t * t / t1;
            s[nq + names.alpha] = omega * t / t1;
        }
        let alpha_locked = g.states[kb][names.alpha];
        for k in kb + 1..=n {
            let f = (k - kb) as f64 / (n - kb) as f64;
            let s = &mut g.states[k];
            for i in 0..nq {
                s[i] = s0[i] + f * (s1[i] - s0[i]);
                s[nq + i] = if k == n { 0.0 } else { (s1[i] - s0[i]) / ((n - kb) as f64 * g.h) };
            }
            s[names.alpha] = alpha_locked;
            s[nq + names.alpha] = 0.0;
        }
        for k in 0..n {
            for i in 0..model.dims.nu {
                let (lo, hi) = spec.input_bounds[i];
                g.inputs[k][i] = if model.is_brake(i) {
                    if k == kb { (-bound.wheel_coupling * omega / g.h).max(lo) } else { 0.0 }
                } else if k < kb {
                    0.9 * hi
                } else {
                    0.0
                };
            }
            let f = &mut g.forces[k];
            f.fill(0.0);
            if k < kb {
                f[2 * names.a + 1] = 0.5 * weight;
                f[2 * names.b + 1] = 0.5 * weight;
            } else {
                f[2 * names.a + 1] = weight;
            }
        }
        g
    }

    fn report(&self, params: &ParamValues, trajectory: &Trajectory) -> Option<SolutionReport> {
        let m = jump_metrics(params, trajectory).ok()?;
        Some(SolutionReport { label: "jump", text: m.to_string(), fields: serde_json::to_value(m).ok()? })
    }
}

/// What an instant brake on face AB needs (issue "jump-up by braking"):
/// braked while the body rests, the wheel's angular momentum about A is
/// kept, and the body with the locked wheel turns about A at omega = h_w /
/// I_A. It reaches the upright if I_A omega^2 / 2 covers the rise of the
/// potential energy: h_w >= sqrt(2 I_A dV). Everything from the model's
/// functions at the lying pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InstantBrakeBound {
    /// Inertia about A of the body with the wheel locked (kg m^2).
    pub inertia_about_a: f64,
    /// Angular momentum about A per unit relative wheel rate (kg m^2)
    /// (I_w for the cube).
    pub wheel_coupling: f64,
    /// Potential energy from lying to the upright (J).
    pub rise_energy: f64,
    /// The least relative wheel rate at the brake (rad/s).
    pub wheel_speed: f64,
}

pub fn instant_brake_bound(params: &ParamValues) -> Result<InstantBrakeBound, String> {
    use cube_runtime::equilibrium::dense;
    let model = params.model();
    let names = CubeNames::of(model, "jump-up").map_err(|e| e.to_string())?;
    let (nq, p) = (model.dims.nq, params.as_slice());
    let q0 = lying_on_ab(params, &names)?;
    let upright = upright_on_a(params, &names, &q0)?;
    let err = |e: cube_runtime::UnknownFunction| e.to_string();
    let mass = dense(&mut model.evaluator("mass_matrix").map_err(err)?, &[&q0, p])?;
    let jac = dense(&mut model.evaluator("contact_jacobian").map_err(err)?, &[&q0, p])?;
    // Turning about A with the wheel locked: theta-rate 1, alpha-rate 0, and
    // x, y such that A does not move.
    let rows = [2 * names.a, 2 * names.a + 1];
    let ja = nalgebra::Matrix2::new(jac[(rows[0], names.x)], jac[(rows[0], names.y)], jac[(rows[1], names.x)], jac[(rows[1], names.y)]);
    let rhs = -nalgebra::Vector2::new(jac[(rows[0], names.theta)], jac[(rows[1], names.theta)]);
    let xy = ja.lu().solve(&rhs).ok_or("corner A's Jacobian in x and y is singular")?;
    let mut turn = nalgebra::DVector::zeros(nq);
    turn[names.x] = xy[0];
    turn[names.y] = xy[1];
    turn[names.theta] = 1.0;
    let mut wheel = nalgebra::DVector::zeros(nq);
    wheel[names.alpha] = 1.0;
    let inertia_about_a = (turn.transpose() * &mass * &turn)[0];
    let wheel_coupling = (turn.transpose() * &mass * &wheel)[0];
    let mut energy = model.evaluator("energy").map_err(err)?;
    let (mut lying, mut up) = ([0.0; 2], [0.0; 2]);
    let v0 = vec![0.0; nq];
    energy.eval(&[&q0, &v0, p], &mut [&mut lying]).map_err(|e| e.to_string())?;
    energy.eval(&[&upright.q, &v0, p], &mut [&mut up]).map_err(|e| e.to_string())?;
    let rise_energy = up[1] - lying[1];
    let wheel_speed = (2.0 * inertia_about_a * rise_energy).sqrt() / wheel_coupling;
    Ok(InstantBrakeBound { inertia_about_a, wheel_coupling, rise_energy, wheel_speed })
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
pub static PROBLEMS: &[&dyn Problem] = &[&SwingUp, &Roll, &JumpUp];

/// The cube family's problem definitions, for any polygon with a wheel
/// whose contacts are named A, B, ... (`Registry::with_model_like`).
pub const FAMILY: crate::registry::Family = crate::registry::Family { problems: PROBLEMS, balance: Some(&BALANCE) };

// --------------------------------------------------------------- control

use cube_runtime::control::closed_loop::{Criteria, SettleCheck};
use cube_runtime::control::contact_implicit::HorizonSolve;
use cube_runtime::control::pinned::PinnedCoordinates;
use cube_runtime::control::Pd;

use super::{Balancing, BalanceDefaults, ReferenceFreeDefaults, TrackingDefaults};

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

    fn near_rest(&self) -> (f64, f64) {
        // theta within 0.05 rad of the upright, turning slower than 0.3 rad/s.
        (0.05, 0.3)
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

    fn reference_free(&self) -> Option<ReferenceFreeDefaults> {
        // Chosen on the closed loop (README, "MPC swing-up without a
        // reference"): a 1 s horizon at the 40 ms period; the terminal
        // state 30 times a stage's; at most 20 iterations per period, as a
        // real-time iteration scheme caps them (on the robustness table of
        // both plants, 19/19 each with a cap of 10, 20 or 100: 20 puts the
        // slowest solve at half the period with 5 fallbacks in 825 solves,
        // 10 at a third with 20, 100 at the period's wall-clock stop); the
        // first plan, made before the loop, to convergence.
        Some(ReferenceFreeDefaults {
            problem: "swing-up",
            solve: HorizonSolve { horizon: 25, dt: 0.04, eps: 1e-3, max_iter: 20, time_limit: 0.04, feasibility_tol: 1e-4, first_max_iter: 3000 },
            state_weights: vec![("theta", 100.0), ("thetad", 1.0), ("alphad", 0.001)],
            terminal_factor: 30.0,
            input_weight: 0.01,
            friction_fraction: 0.7,
            // At rest perturbed by 1e-9 to 1e-3 in the angle and the height
            // (below: into the ground), by small rates, and spun.
            perturbed_starts: vec![
                vec![("theta", 1e-9)],
                vec![("theta", -1e-9)],
                vec![("theta", 1e-3)],
                vec![("theta", -1e-3)],
                vec![("y", -1e-9)],
                vec![("y", -1e-6)],
                vec![("y", 1e-3)],
                vec![("thetad", 0.3)],
                vec![("xd", 0.01), ("yd", -0.01)],
                vec![("alphad", 5.0)],
                vec![("alphad", -5.0), ("xd", 0.05)],
            ],
            // Chosen on the robustness table of both plants (README, "MPC
            // swing-up without a reference"): the balance MPC takes over
            // where the jump-up's does, and spends the wheel's angular
            // momentum with half the balance task's weight on its rate
            // (1: 19/19 exact, 17/19 compliant, the heavier plants settle
            // at 10.3 s; 0.3: 19/19 both, the slowest at 9.3 s; 0.5:
            // 19/19 both, the slowest at 8.5 s).
            handover: (0.05, 0.3),
            handover_state_weights: vec![("alphad", 0.5)],
        })
    }
}

/// The cube family's balance task.
pub static BALANCE: CornerBalance = CornerBalance;

/// The figures of a jump-up trajectory the README reports.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct JumpMetrics {
    /// Time of the first interval of braking (s).
    pub spin_up_time: f64,
    /// The wheel's relative rate at that moment (rad/s).
    pub wheel_speed_at_brake: f64,
    /// What an instant brake with no motor after it would need
    /// ([`instant_brake_bound`]) (rad/s).
    pub instant_brake_bound: f64,
    /// The first braking's duration (consecutive intervals) (s).
    pub braking_duration: f64,
    /// The largest brake torque of the trajectory (N m).
    pub peak_brake_torque: f64,
    /// The first time the body's angle is within 0.01 rad of the end's (s).
    pub upright_time: f64,
}

impl std::fmt::Display for JumpMetrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "spin-up {:.3} s to {:.3} rad/s (instant-brake bound {:.3} rad/s), braking {:.3} s, peak brake {:.1} N m, upright at {:.3} s",
            self.spin_up_time, self.wheel_speed_at_brake, self.instant_brake_bound, self.braking_duration, self.peak_brake_torque, self.upright_time
        )
    }
}

/// The jump-up figures of `traj`. An interval brakes when its brake torque
/// is above 5 % of the trajectory's peak.
pub fn jump_metrics(params: &ParamValues, traj: &Trajectory) -> Result<JumpMetrics, String> {
    let model = params.model();
    let names = CubeNames::of(model, "jump-up").map_err(|e| e.to_string())?;
    let brake = model.brakes.first().ok_or_else(|| format!("model {} has no brake", model.name))?.input;
    let nq = model.dims.nq;
    let peak = traj.inputs.iter().fold(0.0f64, |m, u| m.max(u[brake].abs()));
    let braking = |k: usize| traj.inputs[k][brake].abs() > 0.05 * peak;
    let first = (0..traj.knots()).find(|&k| braking(k)).ok_or("the trajectory never brakes")?;
    let last = (first..traj.knots()).take_while(|&k| braking(k)).last().unwrap_or(first);
    let theta_end = traj.states[traj.knots()][names.theta];
    let upright = (0..=traj.knots()).find(|&k| (traj.states[k][names.theta] - theta_end).abs() < 0.01).unwrap_or(traj.knots());
    Ok(JumpMetrics {
        spin_up_time: first as f64 * traj.h,
        wheel_speed_at_brake: traj.states[first][nq + names.alpha],
        instant_brake_bound: instant_brake_bound(params)?.wheel_speed,
        braking_duration: (last + 1 - first) as f64 * traj.h,
        peak_brake_torque: peak,
        upright_time: upright as f64 * traj.h,
    })
}

// ---------------------------------------------------------------------------
// The jump-up in a closed loop: its plan, and the margin of its brake
// ---------------------------------------------------------------------------

use crate::control::runs::{jump_up_in, MpcConfig, Resolve, RunError, Setup};
use crate::trajopt;

/// The jump-up's plan for a closed loop: the strict `jump-up` of the
/// controller's model and parameters (minimum time, the motor within
/// `cfg.u_max`).
pub fn jump_plan_config(cfg: &MpcConfig) -> Result<trajopt::TrajoptConfig, RunError> {
    let setup = cfg.setup()?;
    let mut raw = trajopt::RawConfig {
        model: Some(setup.model.name.to_string()),
        problem: Some("jump-up".into()),
        u_max: Some(cfg.u_max),
        ..trajopt::RawConfig::default()
    };
    raw.params = setup.params.to_map();
    Ok(trajopt::resolve(raw)?)
}

/// Solve [`jump_plan_config`]; an error if it does not converge.
pub fn jump_plan(cfg: &MpcConfig) -> Result<Trajectory, RunError> {
    let mut t = trajopt::build(&jump_plan_config(cfg)?)?;
    let out = trajopt::solve(&mut t, None, None);
    if !out.success {
        return Err(RunError::NotConverged { what: "jump-up plan", status: out.status.to_string(), residuals: format!("{:?}", out.residuals) });
    }
    Ok(out.trajectory)
}

/// One closed-loop jump with the first brake at a scaled wheel speed.
#[derive(Clone, Debug, serde::Serialize)]
pub struct JumpMarginRow {
    pub scale: f64,
    /// The wheel's relative rate the brake fired at (rad/s).
    pub wheel_speed: f64,
    pub success: bool,
    pub settle_time: Option<f64>,
    /// How far the body's angle went past the upright (rad; 0 if never).
    pub overshoot: f64,
    pub contact_slip: f64,
    pub contact_lift: f64,
}

/// The margin of the jump: the closed loop of [`jump_up_in`] with the first
/// brake at `scales` times the plan's wheel speed. The body's angle is
/// looked up by the cube family's name, `theta`.
pub fn jump_margins(cfg: &MpcConfig, setup: &Setup, plan: &Trajectory, scales: &[f64], progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<JumpMarginRow>, RunError> {
    let model = setup.model;
    let theta = model.coordinate("theta")?;
    let jump = jump_metrics(&setup.params, plan)?;
    let upright = plan.states.last().ok_or("the plan has no knots")?[theta];
    let mut rows = vec![];
    for (i, &scale) in scales.iter().enumerate() {
        progress(i, scales.len());
        let (r, _) = jump_up_in(cfg, setup, plan, Some(scale), &mut |_, _| {}, None)?;
        let overshoot = r.records.iter().fold(0.0f64, |m, rec| m.max(rec.state[theta] - upright));
        rows.push(JumpMarginRow {
            scale,
            wheel_speed: scale * jump.wheel_speed_at_brake,
            success: r.metrics.success,
            settle_time: r.metrics.settle_time,
            overshoot,
            contact_slip: r.metrics.contact_slip,
            contact_lift: r.metrics.contact_lift,
        });
    }
    progress(scales.len(), scales.len());
    Ok(rows)
}
