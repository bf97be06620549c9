//! The contact simulator (`cube_runtime::sim`) on the cube: rest, drop,
//! slide, topple, energy, disturbances and bad input. Run with
//! `--nocapture` to see the measured numbers.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
use std::time::Instant;

use inertia_cube::model::{ContactGap, Energy, MassMatrix, Params, MODEL_INFO, NQ, NX};
use inertia_cube::runtime::rng::SplitMix64;
use inertia_cube::runtime::sim::{
    SimError, SimSettings, Simulator,
};

fn simulator(p: &Params) -> Simulator {
    Simulator::new(&MODEL_INFO, &p.to_array(), SimSettings::default()).unwrap()
}

fn q_v(s: &[f64]) -> ([f64; NQ], [f64; NQ]) {
    (s[..NQ].try_into().unwrap(), s[NQ..].try_into().unwrap())
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Lying on face AB with corner A at `x`.
fn on_face(x: f64) -> [f64; NX] {
    [x, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
}

/// Standing on corner A at x = 0 with angle `theta`, at rest.
fn on_corner_a(theta: f64) -> [f64; NX] {
    let a = 0.5;
    [
        a * (theta.cos() - theta.sin()),
        a * (theta.sin() + theta.cos()),
        theta,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ]
}

#[test]
fn cube_at_rest_on_a_face_stays_at_rest() {
    let p = Params::default();
    let mut sim = simulator(&p);
    let s0 = on_face(0.0);
    sim.reset(&s0).unwrap();
    let (mut dq, mut dv) = (0.0f64, 0.0f64);
    let mut max_pivots = 0;
    let start = Instant::now();
    for _ in 0..10_000 {
        let info = sim.step(&[0.0]).unwrap();
        max_pivots = max_pivots.max(info.lcp_pivots);
        let s = sim.state();
        dq = dq.max(
            s[..NQ]
                .iter()
                .zip(&s0[..NQ])
                .fold(0.0, |m, (a, b)| m.max((a - b).abs())),
        );
        dv = dv.max(max_abs(&s[NQ..]));
    }
    let elapsed = start.elapsed().as_secs_f64();
    let f = sim.contact_forces();
    eprintln!(
        "rest 10 s: max|q-q0| = {dq:.3e}, max|v| = {dv:.3e}, ln_A + ln_B = {:.12} (m g = {:.12}), {max_pivots} pivots/step, {:.0} steps/s",
        f[1] + f[3],
        (p.m_c + p.m_w) * p.g,
        10_000.0 / elapsed
    );
    assert!(dq <= 1e-6 && dv <= 1e-6);
    assert!((f[1] + f[3] - (p.m_c + p.m_w) * p.g).abs() < 1e-9);
    assert!((f[1] - f[3]).abs() < 1e-9, "symmetric load");
    assert!(max_abs(&[f[0], f[2], f[4], f[5], f[6], f[7]]) < 1e-12);
}

#[test]
fn dropped_cube_lands_and_settles() {
    let p = Params::default();
    let mut sim = simulator(&p);
    sim.reset(&[0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    let mut gap = ContactGap::new();
    let pa = p.to_array();
    let (mut min_gap, mut landed_at) = (f64::INFINITY, None);
    for k in 0..3000 {
        let info = sim.step(&[0.0]).unwrap();
        if landed_at.is_none() && info.loaded != 0 {
            landed_at = Some(k);
        }
        let mut phi = [0.0; 4];
        gap.eval(&sim.state()[..NQ].try_into().unwrap(), &pa, &mut phi)
            .unwrap();
        min_gap = min_gap.min(phi.iter().copied().fold(f64::INFINITY, f64::min));
    }
    let s = sim.state();
    eprintln!(
        "drop from 1.5: first contact at t = {:.3} s (free fall sqrt(2/g) = {:.3}), after 3 s |v| = {:.3e}, y - 0.5 = {:.3e}, min gap {min_gap:.3e}",
        landed_at.unwrap() as f64 * 1e-3,
        (2.0 / p.g).sqrt(),
        max_abs(&s[NQ..]),
        s[1] - 0.5
    );
    assert!(max_abs(&s[NQ..]) < 1e-6);
    assert!((s[1] - 0.5).abs() < 1e-6);
    assert!(min_gap > -1e-9, "no penetration");
}

#[test]
fn sliding_cube_stops_after_the_coulomb_distance() {
    for (v0, mu) in [(1.0, 0.1), (2.0, 0.3)] {
        let p = Params {
            mu,
            ..Default::default()
        };
        let mut sim = simulator(&p);
        let mut s0 = on_face(0.0);
        s0[4] = v0;
        sim.reset(&s0).unwrap();
        let mut stop = None;
        let mut max_tilt = 0.0f64;
        for _ in 0..3000 {
            sim.step(&[0.0]).unwrap();
            max_tilt = max_tilt.max(sim.state()[2].abs());
            if stop.is_none() && sim.state()[4].abs() < 1e-12 {
                stop = Some(sim.time());
            }
        }
        let distance = sim.state()[0];
        let expected = v0 * v0 / (2.0 * mu * p.g);
        let t_expected = v0 / (mu * p.g);
        let stop = stop.expect("stops");
        eprintln!(
            "slide v0 = {v0}, mu = {mu}: distance {distance:.5} m vs v0^2/(2 mu g) = {expected:.5} ({:+.3} %), stopped at {stop:.3} s vs {t_expected:.3} s, max |theta| {max_tilt:.1e}",
            100.0 * (distance / expected - 1.0)
        );
        assert!((distance / expected - 1.0).abs() < 0.02);
        assert!((stop - t_expected).abs() < 2e-3);
        assert!(max_abs(&sim.state()[NQ..]) < 1e-9);
    }
}

#[test]
fn released_near_upright_topples_to_the_correct_side_and_lies_on_a_face() {
    let p = Params::default();
    let corner_a_x = |s: &[f64]| s[0] - 0.5 * s[2].cos() + 0.5 * s[2].sin();
    for (d, target) in [(0.05, FRAC_PI_2), (-0.05, 0.0)] {
        let mut sim = simulator(&p);
        let s0 = on_corner_a(FRAC_PI_4 + d);
        sim.reset(&s0).unwrap();
        let (mut prev, mut prev_ax) = (s0[2], corner_a_x(&s0));
        let (mut down_at, mut slip_at, mut overshoot) = (None, None, 0.0f64);
        let (mut stick_drift, mut stick_lift) = (0.0f64, 0.0f64);
        for _ in 0..6000 {
            sim.step(&[0.0]).unwrap();
            let s = sim.state();
            let th = s[2];
            if down_at.is_none() {
                // Until it is down, theta moves only towards the target side.
                assert!(
                    (th - prev) * d >= -1e-12,
                    "d = {d}: theta went back towards upright at t = {}",
                    sim.time()
                );
                if slip_at.is_none() && (corner_a_x(s) - prev_ax).abs() > 1e-3 * sim.dt() {
                    slip_at = Some((sim.time(), th));
                }
                if slip_at.is_none() {
                    stick_drift = stick_drift.max(corner_a_x(s).abs());
                    stick_lift = stick_lift.max(s[1] - 0.5 * s[2].sin() - 0.5 * s[2].cos());
                }
                if (th - target).abs() < 1e-3 {
                    down_at = Some(sim.time());
                }
            } else {
                overshoot = overshoot.max((th - target) * d.signum());
            }
            prev = th;
            prev_ax = corner_a_x(s);
        }
        let s = sim.state();
        let (slip_t, slip_th) = slip_at.unwrap();
        eprintln!(
            "topple d = {d:+}: corner A sticks (drift {stick_drift:.1e} m, lift {stick_lift:.1e} m) until t = {slip_t:.3} s (theta = {slip_th:.3}), down at t = {:.3} s, rocks on past the face by {overshoot:.4} rad; after 6 s theta - target = {:.2e}, y - 0.5 = {:.2e}, x = {:.4}, max |xd, yd, thetad| = {:.2e} (wheel still spinning down: alphad = {:.2e})",
            down_at.unwrap(),
            s[2] - target,
            s[1] - 0.5,
            s[0],
            max_abs(&s[NQ..NQ + 3]),
            s[NX - 1]
        );
        assert!(down_at.is_some());
        assert!((s[2] - target).abs() < 1e-6);
        assert!((s[1] - 0.5).abs() < 1e-6);
        assert!(max_abs(&s[NQ..NQ + 3]) < 1e-6);
    }
}

fn energy(e: &mut Energy, s: &[f64], p: &[f64; 9]) -> f64 {
    let (q, v) = q_v(s);
    let mut out = [0.0; 2];
    e.eval(&q, &v, p, &mut out).unwrap();
    out[0] + out[1]
}

#[test]
fn energy_never_increases_with_damping_and_no_torque() {
    let p = Params::default();
    let pa = p.to_array();
    let mut e = Energy::new();
    let cases: [(&str, [f64; NX]); 5] = [
        ("at rest on a face", on_face(0.0)),
        (
            "spinning wheel on a face",
            [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 30.0],
        ),
        ("tumbling drop", [0.0, 2.0, 0.3, 0.0, 1.0, 0.0, 3.0, -5.0]),
        ("toppling from a corner", on_corner_a(FRAC_PI_4 + 0.05)),
        (
            "sliding and spinning",
            [0.0, 0.5, 0.0, 0.0, 2.0, 0.0, 0.0, -20.0],
        ),
    ];
    for (name, s0) in cases {
        let mut sim = simulator(&p);
        sim.reset(&s0).unwrap();
        let e0 = energy(&mut e, &s0, &pa);
        let mut prev = e0;
        let (mut worst, mut impacts) = (f64::NEG_INFINITY, 0);
        let mut was_loaded = 0u64;
        for _ in 0..3000 {
            let info = sim.step(&[0.0]).unwrap();
            impacts += (info.loaded & !was_loaded).count_ones();
            was_loaded = info.loaded;
            let en = energy(&mut e, sim.state(), &pa);
            worst = worst.max(en - prev);
            prev = en;
        }
        eprintln!(
            "energy, {name}: {e0:.6} -> {prev:.6} J over 3 s, largest step-to-step change {worst:+.3e} J, {impacts} contact onsets"
        );
        assert!(worst <= 1e-9, "{name}: energy rose by {worst:e}");
    }
}

#[test]
fn the_contact_margin_does_not_change_the_result() {
    let p = Params::default();
    let s0 = [0.0, 2.0, 0.3, 0.0, 1.0, 0.0, 3.0, -5.0];
    let mut lazy = simulator(&p);
    let mut full = Simulator::new(
        &MODEL_INFO,
        &p.to_array(),
        SimSettings::default().contact_margin(f64::INFINITY),
    )
    .unwrap();
    let mut tight = Simulator::new(
        &MODEL_INFO,
        &p.to_array(),
        SimSettings::default().contact_margin(0.0),
    )
    .unwrap();
    lazy.reset(&s0).unwrap();
    full.reset(&s0).unwrap();
    tight.reset(&s0).unwrap();
    let (mut diff, mut resolves, mut sizes) = (0.0f64, 0, [0usize; 2]);
    for _ in 0..3000 {
        let a = lazy.step(&[0.0]).unwrap();
        let b = full.step(&[0.0]).unwrap();
        let c = tight.step(&[0.0]).unwrap();
        resolves += c.lcp_solves - 1;
        sizes[0] += a.lcp_size;
        sizes[1] += b.lcp_size;
        for other in [tight.state(), full.state()] {
            diff = diff.max(
                lazy.state()
                    .iter()
                    .zip(other)
                    .fold(0.0, |m, (x, y)| m.max((x - y).abs())),
            );
        }
    }
    eprintln!(
        "margin: max state difference default/inf/0 = {diff:.3e}; mean LCP size {:.2} (default) vs {:.2} (all contacts); margin 0 re-solved {resolves} times",
        sizes[0] as f64 / 3000.0,
        sizes[1] as f64 / 3000.0
    );
    assert!(diff < 1e-9);
}

#[test]
fn pushes_and_noise_are_deterministic() {
    let p = Params::default();
    let pa = p.to_array();
    // apply_impulse adds M^-1 * impulse.
    let mut sim = simulator(&p);
    sim.reset(&on_face(0.0)).unwrap();
    let impulse = [0.3, 0.0, 0.2, -0.1];
    sim.apply_impulse(&impulse).unwrap();
    let mut m_nz = [0.0; inertia_cube::model::mass_matrix::OUTPUT_NNZ];
    MassMatrix::new()
        .eval(&on_face(0.0)[..NQ].try_into().unwrap(), &pa, &mut m_nz)
        .unwrap();
    let mut m = [0.0; 16];
    inertia_cube::model::mass_matrix::OUTPUT_SPARSITY.to_dense_column_major(&m_nz, &mut m);
    for i in 0..NQ {
        let mv: f64 = (0..NQ).map(|j| m[i + NQ * j] * sim.state()[NQ + j]).sum();
        assert!((mv - impulse[i]).abs() < 1e-14, "M dv = impulse");
    }
    assert!(sim.apply_impulse(&[1.0, 2.0]).is_err());
    assert!(sim.apply_impulse(&[f64::NAN, 0.0, 0.0, 0.0]).is_err());

}

/// Pushes and input noise of the closed loop (the runtime's one way to
/// disturb a run): deterministic for a seed, applied at their times, and
/// validated (finding 16 of the adversarial pass: a negative, NaN or huge
/// duration was accepted).
#[test]
fn pushes_and_noise_of_the_closed_loop() {
    use inertia_cube::control::closed_loop::{run, Criteria, LoopSettings, Push, SimPlant};
    use inertia_cube::control::{ControlOutput, Controller};
    struct Zero;
    impl Controller for Zero {
        fn name(&self) -> &str {
            "zero"
        }
        fn period(&self) -> f64 {
            0.01
        }
        fn control(&mut self, _: f64, _: &[f64], u: &mut [f64]) -> ControlOutput {
            u.fill(0.0);
            ControlOutput::default()
        }
    }
    let p = Params::default().to_array();
    let criteria = Criteria { settle: vec![], deadline: 1.0, contact: 0, max_lift: 1.0, max_slip: 10.0 };
    let go = |seed: u64, pushes: Vec<Push>| {
        let mut plant = SimPlant::new(&MODEL_INFO, &p, 1e-3).unwrap();
        let mut settings = LoopSettings::new(&MODEL_INFO, 1.0);
        settings.pushes = pushes;
        settings.input_noise_std = 0.5;
        settings.seed = seed;
        let mut pushed_at = vec![];
        let mut last_vx = 0.0;
        let mut watch = |t: f64, s: &[f64], _: &[f64]| {
            if (s[4] - last_vx).abs() > 0.05 {
                pushed_at.push(t);
            }
            last_vx = s[4];
        };
        let r = run(&mut plant, &mut Zero, &p, &on_face(0.0), &settings, &criteria, &mut watch, &mut |_, _| {}, None);
        (r, pushed_at)
    };
    let pushes = vec![Push { time: 0.5, impulse: vec![0.5, 0.0, 0.0, 0.0], duration: 0.0 }, Push { time: 0.2, impulse: vec![0.0, 0.0, 0.3, 0.0], duration: 0.0 }];
    let (a, ta) = go(1, pushes.clone());
    let (b, _) = go(1, pushes.clone());
    let (c, _) = go(2, pushes.clone());
    assert!(a.metrics.error.is_none(), "{:?}", a.metrics.error);
    assert_eq!(a.metrics.final_state, b.metrics.final_state);
    assert_ne!(a.metrics.final_state, c.metrics.final_state);
    assert!(ta.iter().any(|t| (t - 0.501).abs() < 1e-9), "the x push at 0.5 s: {ta:?}");
    assert!(a.metrics.final_state[0] > 0.01, "the x push made it slide");
    for (bad, field) in [(-1.0, "duration"), (f64::NAN, "duration"), (1e308, "duration")] {
        let (r, _) = go(1, vec![Push { time: 0.1, impulse: vec![0.1, 0.0, 0.0, 0.0], duration: bad }]);
        let e = r.metrics.error.unwrap();
        assert!(e.contains(&format!("pushes[0].{field}")) && !e.contains("000000000"), "{e}");
    }
    let (r, _) = go(1, vec![Push { time: 0.1, impulse: vec![1.0], duration: 0.0 }]);
    assert!(r.metrics.error.unwrap().contains("4 coordinates"));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let p = Params::default();
    let mut bad = p.to_array();
    bad[0] = -0.5; // m_c
    assert!(matches!(
        Simulator::new(&MODEL_INFO, &bad, SimSettings::default()),
        Err(SimError::Params(_))
    ));
    assert!(matches!(
        Simulator::new(&MODEL_INFO, &bad[..5], SimSettings::default()),
        Err(SimError::Params(_))
    ));
    assert!(matches!(
        Simulator::new(&MODEL_INFO, &p.to_array(), SimSettings::default().dt(-1e-3)),
        Err(SimError::Settings { .. })
    ));

    let mut sim = simulator(&p);
    sim.reset(&on_face(0.0)).unwrap();
    assert!(matches!(sim.set_params(&bad), Err(SimError::Params(_))));
    let mut bad_mass = p.to_array();
    bad_mass[1] = -1.0; // m_w
    assert!(sim.set_params(&bad_mass).is_err());
    assert_eq!(sim.params(), &p.to_array()[..]);

    assert!(matches!(sim.step(&[]), Err(SimError::Length { .. })));
    assert!(matches!(
        sim.step(&[0.0, 1.0]),
        Err(SimError::Length { .. })
    ));
    assert!(matches!(
        sim.step(&[f64::NAN]),
        Err(SimError::NonFinite { .. })
    ));
    assert!(matches!(
        sim.step(&[f64::INFINITY]),
        Err(SimError::NonFinite { .. })
    ));

    let mut nan_state = on_face(0.0);
    nan_state[5] = f64::NAN;
    assert!(matches!(
        sim.reset(&nan_state),
        Err(SimError::NonFinite { index: 5, .. })
    ));
    assert!(matches!(sim.reset(&[0.0; 3]), Err(SimError::Length { .. })));
    // Nothing above changed the simulator.
    assert_eq!(sim.state(), &on_face(0.0)[..]);
    assert_eq!(sim.time(), 0.0);
    sim.step(&[1.0]).unwrap();
    assert!(sim.state().iter().all(|x| x.is_finite()));

    // A huge but finite torque overflows nothing silently.
    let mut sim = simulator(&p);
    sim.reset(&on_face(0.0)).unwrap();
    match sim.step(&[1e308]) {
        Ok(_) => assert!(sim.state().iter().all(|x| x.is_finite())),
        Err(e) => {
            eprintln!("u = 1e308: {e}");
            assert_eq!(sim.state(), &on_face(0.0)[..]);
        }
    }
}

/// Random tumbles with a varying torque: no LCP failure, with every contact
/// in every LCP (the most degenerate problems: four contacts, a rank-3
/// Jacobian) and with the default margin.
#[test]
fn random_tumbles_never_fail_the_lcp() {
    for (mu, margin, runs) in [
        (0.0, f64::INFINITY, 10),
        (0.1, f64::INFINITY, 20),
        (0.5, f64::INFINITY, 10),
        (0.1, 1e-2, 40),
    ] {
        let p = Params {
            mu,
            ..Default::default()
        };
        let mut rng = SplitMix64::new(11);
        let (mut steps, mut retried, mut regularized, mut max_pivots) =
            (0usize, 0usize, 0usize, 0usize);
        let start = Instant::now();
        for _ in 0..runs {
            let s0 = [
                rng.uniform(-1.0, 1.0),
                rng.uniform(0.75, 2.5),
                rng.uniform(-3.0, 3.0),
                0.0,
                rng.uniform(-3.0, 3.0),
                rng.uniform(-3.0, 3.0),
                rng.uniform(-8.0, 8.0),
                rng.uniform(-30.0, 30.0),
            ];
            let amplitude = rng.uniform(0.0, 20.0);
            let settings = SimSettings::default().contact_margin(margin);
            let mut sim = Simulator::new(&MODEL_INFO, &p.to_array(), settings).unwrap();
            sim.reset(&s0).unwrap();
            for k in 0..2000 {
                let info = sim.step(&[amplitude * (k as f64 * 0.01).sin()]).unwrap();
                steps += 1;
                retried += (info.lcp_retries > 0) as usize;
                regularized += info.regularized as usize;
                max_pivots = max_pivots.max(info.lcp_pivots);
            }
            assert!(sim.state().iter().all(|x| x.is_finite()));
        }
        eprintln!(
            "random tumbles, mu = {mu}, margin = {margin}: {steps} steps, {retried} needed a second Lemke attempt, {regularized} regularized, max {max_pivots} pivots/step, {:.0} steps/s",
            steps as f64 / start.elapsed().as_secs_f64()
        );
        assert!(retried * 1000 < steps);
    }
}

/// Wall time per simulated second with the default settings.
#[test]
fn throughput() {
    let p = Params::default();
    let mut report = Vec::new();
    for (name, s0, u) in [
        ("at rest on a face", on_face(0.0), 0.0),
        ("toppling from a corner", on_corner_a(FRAC_PI_4 + 0.05), 0.0),
        ("rocking under a 6 N m torque", on_face(0.0), 6.0),
    ] {
        let mut sim = simulator(&p);
        sim.reset(&s0).unwrap();
        let start = Instant::now();
        let mut pivots = 0;
        for _ in 0..5000 {
            pivots += sim.step(&[u]).unwrap().lcp_pivots;
        }
        let rate = 5000.0 / start.elapsed().as_secs_f64();
        report.push(format!(
            "{name}: {rate:.0} steps/s = {:.2} ms per simulated second, {:.1} pivots/step",
            1e6 / rate,
            pivots as f64 / 5000.0
        ));
        assert!(rate > 2e4, "{name}: {rate} steps/s");
    }
    eprintln!("throughput (dt = 1 ms): {}", report.join("; "));
}
