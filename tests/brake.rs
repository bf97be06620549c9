//! The simulator's brake (`cube2d_brake`: input `u_b` is the capacity of a
//! brake between body and wheel, solved as friction on the wheel joint in
//! the contact LCP) against closed forms: braking to rest, holding, slipping,
//! the instant brake's angular-momentum transfer, bad input, no allocation.
//! Run with `--nocapture` to see the measured numbers.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use inertia_cube::runtime::sim::{SimError, SimSettings, Simulator, StepInfo};
use inertia_cube::runtime::{ModelInfo, ParamValues};

const XD: usize = 4;
const THETA: usize = 2;
const THETAD: usize = 6;
const ALPHAD: usize = 7;

fn model() -> &'static ModelInfo {
    inertia_cube::models::by_name("cube2d_brake").unwrap()
}

fn params(overrides: &[(&str, f64)]) -> ParamValues {
    let mut p = ParamValues::defaults(model());
    for &(name, value) in overrides {
        p.set(name, value).unwrap();
    }
    p
}

fn get(p: &ParamValues, name: &str) -> f64 {
    p.get(name).unwrap()
}

fn simulator(p: &ParamValues, settings: SimSettings) -> Simulator {
    Simulator::new(model(), p.as_slice(), settings).unwrap()
}

/// Lying on face AB at rest, the wheel turning at `alphad` relative to the body.
fn on_face(alphad: f64) -> [f64; 8] {
    [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, alphad]
}

fn energy(p: &ParamValues, s: &[f64]) -> f64 {
    let m = get(p, "m_c") + get(p, "m_w");
    0.5 * m * (s[4] * s[4] + s[5] * s[5])
        + 0.5 * get(p, "I_c") * s[6] * s[6]
        + 0.5 * get(p, "I_w") * (s[6] + s[7]).powi(2)
        + m * get(p, "g") * s[1]
}

fn max_body_motion(s: &[f64], s0: &[f64]) -> f64 {
    (0..3)
        .map(|i| (s[i] - s0[i]).abs())
        .chain(s[XD..ALPHAD].iter().map(|v| v.abs()))
        .fold(0.0, f64::max)
}

#[test]
fn a_spinning_wheel_brakes_to_rest_in_the_coulomb_time_and_stays_there() {
    let p = params(&[("b_w", 0.0)]);
    let (w0, c) = (4.0, 2.0);
    // Held by the ground the body does not turn, so the wheel's row of the
    // dynamics is I_w alpha'' = -c (the reaction c is below the tipping torque).
    let tipping = (get(&p, "m_c") + get(&p, "m_w")) * get(&p, "g") * get(&p, "L") / 2.0;
    assert!(c < tipping);
    let t_stop = get(&p, "I_w") * w0 / c;
    let mut sim = simulator(&p, SimSettings::default());
    let s0 = on_face(w0);
    sim.reset(&s0).unwrap();
    let dt = sim.dt();
    let (mut stopped_at, mut after, mut body, mut e_prev) = (None, 0.0f64, 0.0f64, energy(&p, &s0));
    for _ in 0..2000 {
        let info = sim.step(&[0.0, c]).unwrap();
        let s = sim.state();
        let tb = info.brake_torques()[0];
        assert_eq!(tb, sim.brake_torques()[0]);
        match stopped_at {
            None if s[ALPHAD].abs() < 1e-12 => stopped_at = Some(sim.time()),
            None => {
                assert!(s[ALPHAD] > 0.0, "no overshoot through rate 0");
                assert!((tb + c).abs() < 1e-9, "slipping: the full capacity against the rate, got {tb}");
            }
            Some(_) => {
                after = after.max(s[ALPHAD].abs());
                assert!(tb.abs() < 1e-9, "stuck with nothing to hold: {tb}");
            }
        }
        body = body.max(max_body_motion(s, &s0));
        let e = energy(&p, s);
        assert!(e <= e_prev + 1e-10, "the brake only dissipates");
        e_prev = e;
        assert_eq!(info.lcp_size, 4 * 2 + 3, "contacts A, B and the brake");
    }
    let stopped_at = stopped_at.expect("the wheel stops");
    eprintln!(
        "brake c = {c} on w0 = {w0}: stopped at {stopped_at:.4} s (I_w w0 / c = {t_stop:.4} s), then max |alphad| = {after:.1e}, max body motion {body:.1e}"
    );
    assert!((stopped_at - t_stop).abs() <= 2.0 * dt + 1e-12);
    assert!(after < 1e-12, "no chattering at rate 0");
    assert!(body < 1e-9, "the body stays on its face");
}

#[test]
fn a_brake_holds_the_motor_up_to_its_capacity_and_slips_above() {
    let p = params(&[]);
    let u = 1.0;
    let mut sim = simulator(&p, SimSettings::default());
    let s0 = on_face(0.0);
    sim.reset(&s0).unwrap();
    let (mut rate, mut body) = (0.0f64, 0.0f64);
    for _ in 0..2000 {
        let info = sim.step(&[u, 3.0]).unwrap();
        rate = rate.max(sim.state()[ALPHAD].abs());
        body = body.max(max_body_motion(sim.state(), &s0));
        assert!((info.brake_torques()[0] + u).abs() < 1e-9, "holds the motor: {:?}", info.brake_torques());
    }
    eprintln!("held 2 s: max |alphad| = {rate:.1e}, brake torque {:?}, max body motion {body:.1e}", sim.brake_torques());
    assert!(rate < 1e-12 && body < 1e-9);

    // Below the motor torque it slips: I_w alpha'' = u - c - b_w alphad.
    let (c, i_w, b_w) = (0.5, get(&p, "I_w"), get(&p, "b_w"));
    let mut prev = 0.0;
    for _ in 0..500 {
        let info = sim.step(&[u, c]).unwrap();
        let w = sim.state()[ALPHAD];
        assert!(w > prev, "the wheel speeds up");
        assert!((info.brake_torques()[0] + c).abs() < 1e-9);
        prev = w;
    }
    let t = 0.5;
    let expected = (u - c) / b_w * (1.0 - (-b_w * t / i_w).exp());
    let w = sim.state()[ALPHAD];
    eprintln!("slipping at c = {c} for {t} s: alphad = {w:.5} (closed form {expected:.5})");
    assert!((w / expected - 1.0).abs() < 0.01);
    assert!(max_body_motion(sim.state(), &s0) < 1e-9);
}

#[test]
fn an_instant_brake_on_the_ground_tips_the_cube_about_corner_a_with_the_wheels_momentum() {
    let b_max = 1e4;
    let p = params(&[("mu", 1.0), ("B_max", b_max)]);
    // A positive relative spin, stopped, turns the body counter-clockwise:
    // corner A (body (-a, -a)) is pushed into the ground and B lifts.
    let w_w = 6.0;
    let a = get(&p, "L") / 2.0;
    let m = get(&p, "m_c") + get(&p, "m_w");
    let i_a = get(&p, "I_c") + get(&p, "I_w") + m * 2.0 * a * a;
    let omega = get(&p, "I_w") * w_w / i_a;
    let mut sim = simulator(&p, SimSettings::default().dt(1e-3));
    let s0 = on_face(w_w);
    sim.reset(&s0).unwrap();
    let mut e_prev = energy(&p, &s0);
    let mut steps = 0;
    let mut before = s0;
    while sim.state()[ALPHAD].abs() > 1e-9 {
        assert!(steps < 20, "the brake stops the wheel within a few steps");
        before.copy_from_slice(sim.state());
        sim.step(&[0.0, b_max]).unwrap();
        let e = energy(&p, sim.state());
        assert!(e < e_prev, "the brake dissipates");
        e_prev = e;
        steps += 1;
    }
    let s = sim.state();
    // Corner A = centre + R(theta) (-a, -a) and its velocity at the angle
    // `theta` (the step imposes sticking at the angle it starts from).
    let corner_a = |s: &[f64], theta: f64| {
        let (sn, cs) = theta.sin_cos();
        let pos = s[0] - a * cs + a * sn;
        (pos, s[XD] + s[THETAD] * a * (sn + cs), s[XD + 1] + s[THETAD] * a * (sn - cs))
    };
    let (_, vax, vay) = corner_a(s, before[THETA]);
    eprintln!(
        "instant brake of w_w = {w_w}: {steps} step(s), thetad = {:.5} (I_w w_w / I_A = {omega:.5}, {:+.3} %), corner A velocity ({vax:.1e}, {vay:.1e}), brake torque {:.1} N m",
        s[THETAD],
        100.0 * (s[THETAD] / omega - 1.0),
        sim.brake_torques()[0]
    );
    assert!((s[THETAD] / omega - 1.0).abs() < 0.02);
    assert!(vax.abs() < 1e-9 && vay.abs() < 1e-9, "A sticks");
    // A few steps on, the body still pivots about A.
    for _ in 0..50 {
        sim.step(&[0.0, 0.0]).unwrap();
    }
    let (x_a, _, _) = corner_a(sim.state(), sim.state()[THETA]);
    assert!(sim.state()[THETA] > 0.05 && (x_a + a).abs() < 1e-4, "A stays at x = -a: {x_a}");
}

#[test]
fn a_brake_in_flight_keeps_the_angular_momentum() {
    // Without contact the LCP has only the brake's rows.
    let p = params(&[("b_c", 0.0), ("b_w", 0.0), ("B_max", 1e4)]);
    let (i_c, i_w, w) = (get(&p, "I_c"), get(&p, "I_w"), 5.0);
    let mut sim = simulator(&p, SimSettings::default());
    sim.reset(&[0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, w]).unwrap();
    let info = sim.step(&[0.0, 5e3]).unwrap();
    let s = sim.state();
    eprintln!("brake in flight: thetad = {:.15} (I_w w / (I_c + I_w) = {:.15}), alphad = {:.1e}", s[THETAD], i_w * w / (i_c + i_w), s[ALPHAD]);
    assert_eq!((info.lcp_size, info.n_active()), (3, 0));
    assert!(s[ALPHAD].abs() < 1e-12);
    assert!((s[THETAD] - i_w * w / (i_c + i_w)).abs() < 1e-12);
    let held = i_c * i_w / (i_c + i_w) * w / sim.dt();
    assert!((sim.brake_torques()[0] + held).abs() < 1e-6 * held);
}

#[test]
fn a_contact_the_brake_drives_into_the_ground_is_added_to_the_lcp() {
    // On corner A with B 1e-4 m up: the contact-free prediction leaves B
    // out at margin 0, and the brake's spin (clockwise) drives it down.
    let p = params(&[]);
    let (a, theta) = (0.5f64, 1e-4f64);
    let s0 = [a * (theta.cos() - theta.sin()), a * (theta.sin() + theta.cos()), theta, 0.0, 0.0, 0.0, 0.0, -6.0];
    let run = |margin: f64| {
        let mut sim = simulator(&p, SimSettings::default().contact_margin(margin));
        sim.reset(&s0).unwrap();
        let mut resolved = 0;
        let mut states = Vec::new();
        for k in 0..300 {
            let info = sim.step(&[0.0, if k < 100 { 100.0 } else { 0.0 }]).unwrap();
            resolved += (info.lcp_solves > 1) as usize;
            states.push(sim.state().to_vec());
        }
        (states, resolved)
    };
    let (lazy, resolved) = run(0.0);
    let (all, _) = run(f64::INFINITY);
    let diff = lazy.iter().zip(&all).flat_map(|(x, y)| x.iter().zip(y)).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    eprintln!("braked impact on B: {resolved} step(s) re-solved with B added at margin 0; max state difference to margin inf {diff:.1e}");
    assert!(resolved >= 1);
    assert!(diff < 1e-9);
}

#[test]
fn a_brake_at_zero_capacity_is_no_brake() {
    // Same trajectory as cube2d (the model without the brake) to round-off.
    let cube = inertia_cube::models::by_name("cube2d").unwrap();
    let p_cube = ParamValues::defaults(cube);
    let mut p = params(&[]);
    for spec in cube.params {
        p.set(spec.name, p_cube.get(spec.name).unwrap()).unwrap();
    }
    let mut braked = simulator(&p, SimSettings::default());
    let mut plain = Simulator::new(cube, p_cube.as_slice(), SimSettings::default()).unwrap();
    let theta = std::f64::consts::FRAC_PI_4 + 0.05;
    let s0 = [0.5 * (theta.cos() - theta.sin()), 0.5 * (theta.sin() + theta.cos()), theta, 0.0, 0.0, 0.0, 0.0, 0.0];
    braked.reset(&s0).unwrap();
    plain.reset(&s0).unwrap();
    let mut diff = 0.0f64;
    for k in 0..1500 {
        let u = 0.5 * (k as f64 * 0.01).sin();
        let a: StepInfo = braked.step(&[u, 0.0]).unwrap();
        let b = plain.step(&[u]).unwrap();
        assert_eq!(a.lcp_size, b.lcp_size, "no brake rows at capacity 0");
        assert_eq!(a.brake_torques(), &[0.0]);
        assert!(b.brake_torques().is_empty() && plain.brake_torques().is_empty());
        diff = braked.state().iter().zip(plain.state()).fold(diff, |m, (x, y)| m.max((x - y).abs()));
    }
    eprintln!("cube2d_brake at u_b = 0 vs cube2d over 1.5 s of toppling: max state difference {diff:.1e}");
    assert!(diff < 1e-9);
}

#[test]
fn bad_brake_inputs_are_errors_naming_the_input() {
    let p = params(&[]);
    let mut sim = simulator(&p, SimSettings::default());
    let s0 = on_face(2.0);
    sim.reset(&s0).unwrap();
    for bad in [-1.0, 100.5, f64::NAN, f64::INFINITY] {
        let err = sim.step(&[0.0, bad]).unwrap_err();
        assert!(matches!(err, SimError::BrakeCapacity { input: "u_b", .. }), "{err:?}");
        assert_eq!(sim.state(), &s0, "nothing committed");
        assert_eq!(sim.steps(), 0);
    }
    let msg = sim.step(&[0.0, -1.0]).unwrap_err().to_string();
    eprintln!("{msg}");
    assert!(msg.contains("brake capacity u_b = -1 is outside [0, 100]"), "{msg}");
    assert!(matches!(sim.step(&[f64::NAN, 1.0]), Err(SimError::NonFinite { what: "u", index: 0, .. })));
    assert!(matches!(sim.step(&[0.0]), Err(SimError::Length { what: "u", .. })));
    // The limits themselves are allowed; a capacity parameter of 0 allows only 0.
    sim.step(&[0.0, 100.0]).unwrap();
    sim.step(&[0.0, 0.0]).unwrap();
    sim.set_params(params(&[("B_max", 0.0)]).as_slice()).unwrap();
    sim.step(&[0.0, 0.0]).unwrap();
    let msg = sim.step(&[0.0, 1e-3]).unwrap_err().to_string();
    assert!(msg.contains("u_b = 0.001 is outside [0, 0]"), "{msg}");
}

struct Counting;

// Per thread: the test harness's own threads must not count.
thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn braked_steps_do_not_allocate() {
    let p = params(&[]);
    let mut sim = simulator(&p, SimSettings::default());
    sim.reset(&on_face(3.0)).unwrap();
    sim.step(&[0.0, 1.0]).unwrap();
    let before = ALLOCATIONS.with(|c| c.get());
    // Slipping, sticking, released, an error, and in flight.
    for k in 0..3000 {
        let c = if k < 2000 { 1.0 } else { 0.0 };
        sim.step(&[2.0 * (k as f64 * 0.003).sin(), c]).unwrap();
    }
    assert!(sim.step(&[0.0, -1.0]).is_err());
    sim.reset(&[0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]).unwrap();
    sim.step(&[0.0, 10.0]).unwrap();
    let n = ALLOCATIONS.with(|c| c.get()) - before;
    assert_eq!(n, 0, "braked steps allocated {n} times");
}
