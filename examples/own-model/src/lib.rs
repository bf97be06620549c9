//! A triangle with a reaction wheel as a model of its own: its generated
//! bindings ([`models`]), a problem of its own ([`Flop`]), and the
//! registry that adds it to the built-in models ([`registry`]), with the
//! cube family's swing-up and corner balance; and the C API over that
//! registry (this crate's `libtribot.so` exports every `ic_*` function,
//! with `tribot` among its models: `c/balance.c`).

use inertia_cube::problems::cube::{self, CubeNames};
use inertia_cube::registry::{Family, Registry};
use inertia_cube::runtime::trajopt::{Friction, Objective, Pin, Problem, ProblemDefaults, ProblemError, ProblemSpec, TrajoptConfig};
use inertia_cube::runtime::ParamValues;

pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}

/// Flop: from lying on face AB at rest, over corner A (held where it
/// starts), onto the next face, and at rest there: one step of a roll that
/// stops. Minimum effort by default. Any polygon with a wheel whose
/// contacts are named A, B, ... can pose it.
pub struct Flop;

impl Problem for Flop {
    fn name(&self) -> &'static str {
        "flop"
    }

    fn about(&self) -> &'static str {
        "roll over corner A onto the next face and stop there"
    }

    fn defaults(&self) -> ProblemDefaults {
        ProblemDefaults {
            objective: Objective::Effort,
            objectives: &[Objective::Effort, Objective::Time],
            t_guess: None,
            t_min: 0.5,
            t_max: 10.0,
            u_max: 20.0,
            knots: 60,
            friction: Friction::Cone,
            f_max: 100.0,
        }
    }

    fn spec(&self, params: &ParamValues, cfg: &TrajoptConfig) -> Result<ProblemSpec, ProblemError> {
        let model = params.model();
        let names = CubeNames::of(model, self.name())?;
        let fail = |message: String| ProblemError { problem: self.name().into(), model: model.name, message };
        let q0 = cube::lying_on_ab(params, &names).map_err(fail)?;
        let (q1, _) = cube::rolled_over_a(params, &names, &q0).map_err(fail)?;
        let nq = model.dims.nq;
        let mut spec = ProblemSpec::free(model, cfg.u_max);
        for i in 0..nq {
            spec.start[i] = Some(q0[i]);
            spec.start[nq + i] = Some(0.0);
            spec.end[nq + i] = Some(0.0);
            if i != names.alpha {
                spec.end[i] = Some(q1[i]);
            }
        }
        spec.pins.push(Pin { contact: names.a, from: 0, to: cfg.knots });
        spec.weight_on = Some(names.a);
        Ok(spec)
    }
}

/// The triangle's problems: its own flop, and the cube family's swing-up.
static PROBLEMS: &[&dyn Problem] = &[&Flop, &cube::SwingUp];

/// The built-in models, and the triangle with its problems and the cube
/// family's balance task on a corner.
pub fn registry() -> Registry {
    Registry::builtin()
        .with_model(&models::tribot::MODEL_INFO, Some(Family { problems: PROBLEMS, balance: Some(&cube::BALANCE) }))
        .with_default_model("tribot")
}

inertia_cube_c::c_api_over!(registry);
