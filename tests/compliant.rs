//! The compliant-contact plant (`cube_runtime::compliant`) on the cube:
//! the resting penetration against the load over the stiffness, the energy
//! a drop loses against the damping ratio, and stick and slip under a
//! horizontal force against mu, each against the contact law's closed form.

use inertia_cube::model::{Params, MODEL_INFO, NQ, NX};
use inertia_cube::runtime::compliant::{CompliantPlant, CompliantSettings};
use inertia_cube::runtime::control::closed_loop::Plant;

const G: f64 = 9.81;

fn plant(settings: CompliantSettings) -> (CompliantPlant, Params) {
    let p = Params::default();
    (CompliantPlant::new(&MODEL_INFO, &p.to_array(), settings).unwrap(), p)
}

fn run(plant: &mut CompliantPlant, seconds: f64, mut each: impl FnMut(&CompliantPlant)) {
    for _ in 0..(seconds / plant.dt()).round() as usize {
        plant.step(&[0.0]).unwrap();
        each(plant);
    }
}

#[test]
fn a_resting_cube_sinks_by_its_load_over_the_contact_stiffness() {
    for tau in [2e-3, 5e-4, 2e-2] {
        let (mut plant, p) = plant(CompliantSettings::default().time_constant(tau));
        plant.reset(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        run(&mut plant, 1.0, |_| {});
        let (m, a) = (p.m_c + p.m_w, p.L / 2.0);
        // Lying on face AB, each of A and B carries half the weight. Its
        // effective mass (1 / (Jn M^-1 Jn')) couples the fall with the
        // rotation about the centre: 1 / (1 / m + a^2 / I_c), the wheel
        // being free; k = m_c / tau^2.
        let m_eff = 1.0 / (1.0 / m + a * a / p.I_c);
        let k = m_eff / (tau * tau);
        let f = plant.forces();
        for c in [0, 1] {
            assert!((f[2 * c + 1] - m * p.g / 2.0).abs() < 1e-6 * m * p.g, "tau {tau}: contact {c} carries {}", f[2 * c + 1]);
            assert!((plant.contact_stiffness()[c] - k).abs() < 1e-9 * k);
            assert!(f[2 * c].abs() < 1e-9, "no friction at rest: {}", f[2 * c]);
        }
        assert!(f[5] == 0.0 && f[7] == 0.0, "C and D are in the air");
        let sink = 0.5 - plant.state()[1];
        let expected = m * p.g / 2.0 / k;
        assert!((sink - expected).abs() < 1e-3 * expected, "tau {tau}: sinks {sink:e}, load over stiffness {expected:e}");
        assert!(plant.state()[2].abs() < 1e-12 && plant.state()[NQ..].iter().all(|v| v.abs() < 1e-9));
    }
}

/// The rebound speed over the impact speed of one contact under the
/// clamped linear spring-damper (`ln = max(0, k delta + d delta')`), from
/// its exact solution: it leaves when the force returns to zero, while the
/// damper would already pull.
fn restitution(zeta: f64) -> f64 {
    // Unit impact speed and natural frequency; the penetration's rate.
    let rate = |t: f64| {
        if zeta < 1.0 {
            let wd = (1.0 - zeta * zeta).sqrt();
            (-zeta * t).exp() * ((wd * t).cos() - zeta / wd * (wd * t).sin())
        } else {
            (-t).exp() * (1.0 - t)
        }
    };
    let depth = |t: f64| {
        if zeta < 1.0 {
            let wd = (1.0 - zeta * zeta).sqrt();
            (-zeta * t).exp() * (wd * t).sin() / wd
        } else {
            t * (-t).exp()
        }
    };
    let force = |t: f64| depth(t) + 2.0 * zeta * rate(t);
    // The force is positive from the impact until it first returns to zero.
    let (mut lo, mut hi) = (1e-9, 1e-9);
    while force(hi) > 0.0 {
        lo = hi;
        hi += 0.01;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if force(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    -rate(lo)
}

#[test]
fn a_drop_onto_a_corner_loses_the_energy_its_damping_ratio_says() {
    // Upright above corner A, so A's normal passes through the centre of
    // mass (its effective mass is m) and the drop is one spring-damper.
    let drop = 0.05;
    let theta = std::f64::consts::FRAC_PI_4;
    let upright = |lift: f64| -> [f64; NX] { [-0.5, 2f64.sqrt() / 2.0 + lift, theta, 0.0, 0.0, 0.0, 0.0, 0.0] };
    let v0 = (2.0 * G * drop).sqrt();
    for zeta in [0.2, 0.5, 1.0] {
        // Substeps well below the contact's period, so the implicit step's
        // own damping is small against the law's.
        let (mut plant, _) = plant(CompliantSettings::default().dt(1e-4).damping_ratio(zeta));
        plant.reset(&upright(drop)).unwrap();
        let (mut impact, mut rebound, mut touched, mut left) = (0.0f64, 0.0f64, false, false);
        run(&mut plant, 0.2, |p| {
            let (ln, vy) = (p.forces()[1], p.state()[NQ + 1]);
            if !touched && ln > 0.0 {
                touched = true;
            }
            if !touched {
                impact = -vy;
            }
            if touched && !left && ln == 0.0 {
                left = true;
            }
            if left {
                rebound = rebound.max(vy);
            }
        });
        // Measured over one 0.1 ms step around the impact and the release.
        assert!((impact - v0).abs() < 2e-3 * v0, "impact at {impact}, free fall gives {v0}");
        let e = rebound / impact;
        let expected = restitution(zeta);
        assert!((e - expected).abs() < 0.01, "zeta {zeta}: restitution {e}, the clamped law's {expected}");
        assert!(left, "zeta {zeta}: the contact releases");
    }
    // The default, critically damped, bounces by about 13.5 %: 1.8 % of the
    // energy is returned.
    assert!((restitution(1.0) - (-2f64).exp()).abs() < 1e-9);
}

#[test]
fn friction_holds_below_mu_times_the_load_and_slides_above_it() {
    let (m, mu) = (1.0, 0.1);
    for ratio in [0.5, 1.5] {
        // Steps short enough that the force's impulse per step (the plant
        // takes forces as impulses) changes the speed by far less than vs.
        let (mut plant, _) = plant(CompliantSettings::default().dt(1e-5));
        plant.reset(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        run(&mut plant, 0.2, |_| {});
        // A horizontal force at the centre (below the tipping force m g).
        let f = ratio * mu * m * G;
        let dt = plant.dt();
        let x0 = plant.state()[0];
        let seconds = 1.0;
        for _ in 0..(seconds / dt).round() as usize {
            plant.push(&[f * dt, 0.0, 0.0, 0.0]).unwrap();
            plant.step(&[0.0]).unwrap();
        }
        let (x, vx) = (plant.state()[0] - x0, plant.state()[NQ]);
        let _ = vx;
        if ratio < 1.0 {
            // Regularized Coulomb: under r mu ln a contact creeps at
            // vs r / sqrt(1 - r^2).
            let vs = plant.settings().slip_velocity;
            let creep = vs * ratio / (1.0 - ratio * ratio).sqrt();
            assert!((x / seconds - creep).abs() < 0.05 * creep, "creeps at {:e} m/s, the law gives {creep:e}", x / seconds);
            let f_t: f64 = (0..4).map(|c| plant.forces()[2 * c]).sum();
            assert!((f_t + f).abs() < 1e-3 * f, "friction {f_t} balances the force");
        } else {
            let a = (f - mu * m * G) / m;
            assert!((x - a * seconds * seconds / 2.0).abs() < 0.02 * a * seconds * seconds / 2.0, "slides {x} m, (F - mu m g) t^2 / 2 m gives {}", a * seconds * seconds / 2.0);
        }
        assert!(plant.state()[2].abs() < 1e-3, "stays on its face");
    }
}

#[test]
fn bad_settings_and_inputs_are_named() {
    let p = Params::default().to_array();
    for (s, name) in [
        (CompliantSettings::default().time_constant(0.0), "time_constant"),
        (CompliantSettings::default().damping_ratio(-1.0), "damping_ratio"),
        (CompliantSettings::default().dt(f64::NAN), "dt"),
        (CompliantSettings::default().slip_velocity(0.0), "slip_velocity"),
    ] {
        let e = CompliantPlant::new(&MODEL_INFO, &p, s).err().unwrap().to_string();
        assert!(e.contains(name), "{e}");
    }
    let (mut plant, _) = plant(CompliantSettings::default());
    plant.reset(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
    assert!(plant.step(&[f64::NAN]).unwrap_err().contains("u[0]"));
    assert!(plant.step(&[0.0, 1.0]).unwrap_err().contains("u has 2 entries"));
    assert_eq!(plant.state()[1], 0.5, "a refused step changes nothing");
}

