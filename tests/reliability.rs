//! Reliability: arbitrary text into the parsers, solver failures, threads,
//! states far from the linearization, and a (short) soak.

use inertia_cube::control::closed_loop::{run, LoopSettings, Plant, SimPlant};
use inertia_cube::control::runs::{self, MpcConfig, Resolve, Setup};
use inertia_cube::control::{BalanceMpc, Controller};
use inertia_cube::runtime::trajectory;
use inertia_cube::trajopt::{self, output, Friction, RawConfig};
use proptest::prelude::*;

fn setup() -> Setup {
    MpcConfig::default().setup().unwrap()
}

fn balance_mpc(s: &Setup) -> BalanceMpc {
    BalanceMpc::new(&s.params, &s.coords, &s.rest, MpcConfig::default().balance_settings(s)).unwrap()
}

fn raw(problem: &str, knots: usize) -> RawConfig {
    RawConfig { problem: Some(problem.into()), knots: Some(knots), ..RawConfig::default() }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, .. ProptestConfig::default() })]

    /// Any text: a parse error or a config, never a panic; a config that
    /// resolves is valid.
    #[test]
    fn toml_parser_never_panics(text in "\\PC{0,200}") {
        if let Ok(raw) = RawConfig::from_toml(&text) {
            if let Ok(cfg) = trajopt::resolve(raw) {
                let (model, problem) = trajopt::lookup(&cfg.model, &cfg.problem).unwrap();
                prop_assert!(cfg.validate(model, &problem.defaults()).is_ok());
                prop_assert!(!cfg.to_toml().is_empty(), "a valid config serializes");
            }
        }
    }

    /// Plausible problem files with arbitrary values: errors name a field.
    #[test]
    fn toml_values_are_validated(knots in any::<i64>(), u_max in any::<f64>(), mu in any::<f64>(), t_min in any::<f64>()) {
        let text = format!("problem = \"roll\"\nknots = {knots}\nu_max = {u_max:?}\nt_min = {t_min:?}\n[params]\nmu = {mu:?}\n");
        match RawConfig::from_toml(&text).map_err(|e| e.to_string()).and_then(trajopt::resolve) {
            Ok(cfg) => prop_assert!(!cfg.to_toml().is_empty()),
            Err(e) => prop_assert!(e.starts_with("invalid `"), "{e}"),
        }
    }

    /// Any text into the trajectory reader: an error naming a line, or a trajectory.
    #[test]
    fn csv_reader_never_panics(body in "[0-9eE+\\-.,\\n a-z]{0,400}") {
        let model = inertia_cube::models::by_name("cube2d").unwrap();
        let text = format!("{}\n{}", trajectory::csv_columns(model, false).join(","), body);
        match trajectory::from_csv(model, &text) {
            Ok(t) => prop_assert!(t.h > 0.0 && t.states.len() >= 2),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    /// The MPC never returns a non-finite or out-of-limit torque, whatever the state.
    #[test]
    fn mpc_output_is_finite_and_limited(theta in -10.0f64..10.0, rates in prop::array::uniform3(-100.0f64..100.0)) {
        let su = setup();
        let mut mpc = balance_mpc(&su);
        let mut s = su.task.start(&su.params, &su.rest, 0.0).unwrap();
        s[2] = theta;
        s[5] = rates[0];
        s[6] = rates[1];
        s[7] = rates[2];
        let mut u = [f64::NAN];
        mpc.control(0.0, &s, &mut u);
        prop_assert!(u[0].is_finite() && u[0].abs() <= 10.0);
    }
}

#[test]
fn a_failed_solve_returns_its_last_iterate_marked_not_converged() {
    let mut raw = raw("swing-up", 30);
    raw.ipopt.max_iter = Some(5);
    let cfg = trajopt::resolve(raw).unwrap();
    let mut t = trajopt::build(&cfg).unwrap();
    let out = trajopt::solve(&mut t, None, None);
    assert!(!out.success);
    assert_eq!(out.status, inertia_cube::runtime::ipopt::ApplicationStatus::MaximumIterationsExceeded);
    assert_eq!(out.trajectory.knots(), 30);
    assert!(out.trajectory.states.iter().flatten().all(|v| v.is_finite()));
    let dir = std::env::temp_dir().join(format!("ic-failed-{}", std::process::id()));
    let folder = inertia_cube::runtime::run_folder::RunFolder::prepare(&dir, Default::default()).unwrap();
    output::write_run(folder, &cfg, &out).unwrap();
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(summary.contains("\"success\": false") && summary.contains("Maximum_Iterations_Exceeded"));
    assert!(dir.join("trajectory.csv").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn cancellation_stops_a_solve_cleanly() {
    let cfg = trajopt::resolve(raw("swing-up", 60)).unwrap();
    let mut t = trajopt::build(&cfg).unwrap();
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let out = trajopt::solve(&mut t, Some(cancel), None);
    assert!(!out.success);
    assert_eq!(out.status, inertia_cube::runtime::ipopt::ApplicationStatus::UserRequestedStop);
    // The coarse mesh's stage and the first on N, each stopped at once.
    assert_eq!(cfg.coarse_knots, 15);
    assert_eq!(out.stages.iter().map(|s| s.knots).collect::<Vec<_>>(), vec![15, 60], "a cancelled stage is not retried");
    assert!(out.stages.iter().all(|s| s.iterations == 0 && !s.converged && !s.retry), "{:?}", out.stages);
    assert_eq!(out.trajectory.knots(), 60);
}

#[test]
fn solves_and_controllers_on_threads_match_solo_runs() {
    let cfg = trajopt::resolve(RawConfig { friction: Some(Friction::Cone), ..raw("roll", 30) }).unwrap();
    let solo = || {
        let mut t = trajopt::build(&cfg).unwrap();
        trajopt::solve(&mut t, None, None).trajectory
    };
    let balance = |d: f64| runs::balance(&MpcConfig { offset: d, duration: 2.0, ..MpcConfig::default() }).unwrap().records.last().unwrap().state.clone();
    let (traj, b1, b2) = (solo(), balance(0.1), balance(-0.15));
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..3).map(|_| s.spawn(solo)).collect();
        let h1 = s.spawn(|| balance(0.1));
        let h2 = s.spawn(|| balance(-0.15));
        for h in handles {
            assert_eq!(h.join().unwrap(), traj);
        }
        assert_eq!(h1.join().unwrap(), b1);
        assert_eq!(h2.join().unwrap(), b2);
    });
}

#[test]
fn far_from_the_linearization_the_loop_reports_failure_not_nan() {
    let su = setup();
    let start = |offset: f64| su.task.start(&su.params, &su.rest, offset).unwrap();
    // Lying on another face, spinning wheel, large offsets.
    let mut lying_on_bc = start(-su.rest.q[2]);
    lying_on_bc[2] = std::f64::consts::FRAC_PI_2;
    let mut spinning = start(0.05);
    spinning[7] = 200.0;
    for (name, x0) in [("offset 0.7", start(0.7)), ("on face DA", lying_on_bc), ("wheel at 200 rad/s", spinning)] {
        let mut plant = SimPlant::new(su.model, su.params.as_slice(), 1e-3).unwrap();
        let mut mpc = balance_mpc(&su);
        let criteria = su.task.criteria(su.model, &su.rest, 5.0).unwrap();
        let r = run(&mut plant, &mut mpc, su.params.as_slice(), &x0, &LoopSettings::new(su.model, 2.0), &criteria, &mut |_: f64, _: &[f64], _: &[f64]| {}, &mut |_, _| {}, None);
        assert!(r.metrics.error.is_none(), "{name}: {:?}", r.metrics.error);
        assert!(r.records.iter().all(|rec| rec.state.iter().all(|v| v.is_finite())), "{name}: NaN state");
        assert!(r.metrics.max_abs_u <= 10.0 + 1e-12, "{name}");
        assert!(plant.state().iter().all(|v| v.is_finite()));
    }
}

#[test]
fn an_option_ipopt_refuses_is_a_failed_solve_not_a_panic() {
    let mut raw = raw("roll", 10);
    raw.ipopt.options.insert("bogus_option".into(), inertia_cube::runtime::ipopt::ConfigValue::Integer(1));
    let cfg = trajopt::resolve(raw).unwrap();
    let mut t = trajopt::build(&cfg).unwrap();
    let out = trajopt::solve(&mut t, None, None);
    assert!(!out.success);
    assert!(out.stages[0].status.contains("bogus_option"), "{:?}", out.stages);
}

#[test]
fn a_closed_stdout_pipe_ends_the_cli_quietly() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_cube"))
        .args(["mpc", "bench", "--horizons", "10"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert!(first.starts_with("| formulation"), "{first}");
    // The reader is gone now; the next print must not panic.
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn an_endless_guess_file_is_refused_not_read_until_memory_runs_out() {
    // Finding 9 of the adversarial pass: `--guess /dev/zero`.
    let mut r = raw("roll", 10);
    r.guess = Some("/dev/zero".into());
    let e = trajopt::build(&trajopt::resolve(r).unwrap()).err().unwrap();
    assert!(e.contains("/dev/zero") && e.contains("MiB"), "{e}");
}
