//! Run folders never destroy what the user did not ask to replace
//! (README, "Reliability"). Each test is a finding of the adversarial pass
//! that lost data, run through the `cube` binary as a user would.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn cube() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cube"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ic-runfolders-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[&str]) -> Output {
    cube().args(args).output().expect("cube runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Hidden staging or aside folders left beside `dir`'s children.
fn leftovers(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".staging-") || n.contains(".aside-") || n.contains(".tmp-"))
        .collect()
}

fn summary_success(dir: &Path) -> bool {
    let s = fs::read_to_string(dir.join("summary.json")).unwrap();
    s.contains("\"success\": true")
}

const ROLL: [&str; 4] = ["trajopt", "roll", "--knots", "10"];

#[test]
fn out_naming_a_folder_with_other_files_is_refused_and_nothing_is_deleted() {
    let root = scratch("foreign");
    let out = root.join("out");
    fs::create_dir_all(out.join("demo")).unwrap();
    fs::write(out.join("demo/notes.txt"), "x\n").unwrap();
    fs::write(out.join("thesis.tex"), "y\n").unwrap();

    let o = run(&[&ROLL[..], &["--out", path(&out)]].concat());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a run folder"), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(out.join("demo/notes.txt")).unwrap(), "x\n");
    assert_eq!(fs::read_to_string(out.join("thesis.tex")).unwrap(), "y\n");
    assert_eq!(fs::read_dir(&out).unwrap().count(), 2, "nothing added to the refused folder");

    // The closed loop's folder is protected the same way.
    let data = root.join("proj2/data");
    fs::create_dir_all(&data).unwrap();
    fs::write(data.join("measurements.csv"), "1,2\n").unwrap();
    let o = run(&["mpc", "balance", "--duration", "0.1", "--out", path(&data)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(data.join("measurements.csv")).unwrap(), "1,2\n");
    assert!(leftovers(&root).is_empty() && leftovers(&root.join("proj2")).is_empty());

    // A file the user added to a run folder makes it foreign too.
    let good = root.join("good");
    assert!(run(&[&ROLL[..], &["--out", path(&good)]].concat()).status.success());
    fs::write(good.join("my-notes.md"), "keep\n").unwrap();
    let o = run(&[&ROLL[..], &["--out", path(&good)]].concat());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("my-notes.md"), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(good.join("my-notes.md")).unwrap(), "keep\n");
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_failed_or_rejected_rerun_never_replaces_a_successful_run() {
    let root = scratch("rerun");
    let out = root.join("roll");
    let o = run(&[&ROLL[..], &["--out", path(&out)]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let good_csv = fs::read(out.join("trajectory.csv")).unwrap();

    // A typo in an Ipopt option is refused before any work: no folder is written.
    let o = run(&[&ROLL[..], &["--ipopt", "mu_strategy=adaptve", "--out", path(&out)]].concat());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("mu_strategy"), "{}", stderr(&o));
    let o = run(&[&ROLL[..], &["--ipopt", "mumps_pivot_ordr=3", "--out", path(&out)]].concat());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("ipopt.mumps_pivot_ordr"), "{}", stderr(&o));
    // Finding 20: a linear solver Ipopt lacks, or an output file it cannot
    // create, is named with its value, not only "Invalid_Option".
    for (option, named) in [("linear_solver=ma57", "`ipopt.linear_solver`: \"ma57\" is not a linear solver"), ("output_file=/proc/none/log", "`ipopt.output_file`")] {
        let o = run(&[&ROLL[..], &["--ipopt", option, "--out", path(&out)]].concat());
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains(named), "{}", stderr(&o));
    }
    assert!(!root.join("roll.failed").exists());

    // A solve that fails is written beside the good run.
    let o = run(&[&ROLL[..], &["--max-iter", "2", "--out", path(&out)]].concat());
    assert_eq!(o.status.code(), Some(3), "a failed solve has its own exit code: {}", stderr(&o));
    assert!(stderr(&o).contains("roll.failed"), "{}", stderr(&o));
    assert_eq!(fs::read(out.join("trajectory.csv")).unwrap(), good_csv, "the good run is untouched");
    assert!(summary_success(&out));
    assert!(!summary_success(&root.join("roll.failed")));

    // --overwrite says the failed run may replace it.
    let o = run(&[&ROLL[..], &["--max-iter", "2", "--overwrite", "--out", path(&out)]].concat());
    assert_eq!(o.status.code(), Some(3));
    assert!(!summary_success(&out));
    assert!(leftovers(&root).is_empty(), "{:?}", leftovers(&root));
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn an_interrupted_rerun_keeps_the_successful_run() {
    let root = scratch("interrupt");
    let out = root.join("swing");
    let o = run(&["trajopt", "swing-up", "--knots", "30", "--out", path(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let good_csv = fs::read(out.join("trajectory.csv")).unwrap();
    // A long solve (on N directly: the coarse mesh, or the refinement from
    // coarser meshes, would finish it first), interrupted by SIGINT once it
    // runs.
    let mut child = cube()
        .args(["trajopt", "swing-up", "--knots", "600", "--coarse-knots", "0", "--strategy", "mesh_base_knots=0", "--out", path(&out)])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: signalling a child process this test started.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let started = Instant::now();
    let status = child.wait().unwrap();
    assert!(started.elapsed() < Duration::from_secs(20), "the interrupt stops the solve");
    assert_eq!(status.code(), Some(130));
    assert_eq!(fs::read(out.join("trajectory.csv")).unwrap(), good_csv);
    let failed = root.join("swing.failed");
    assert!(!summary_success(&failed) && failed.join("trajectory.csv").exists(), "the interrupted iterate is kept beside");
    assert!(leftovers(&root).is_empty(), "{:?}", leftovers(&root));
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn concurrent_writers_to_one_out_lose_no_result_and_leave_nothing_behind() {
    let root = scratch("concurrent");
    let out = root.join("roll");
    for _round in 0..2 {
        let children: Vec<_> = (0..8)
            .map(|_| cube().args([&ROLL[..], &["--quiet", "--out", path(&out)]].concat()).stderr(Stdio::piped()).spawn().unwrap())
            .collect();
        let outputs: Vec<Output> = children.into_iter().map(|c| c.wait_with_output().unwrap()).collect();
        let wins = outputs.iter().filter(|o| o.status.success()).count();
        assert!(wins >= 1);
        for o in outputs.iter().filter(|o| !o.status.success()) {
            assert_eq!(o.status.code(), Some(1));
            assert!(stderr(o).contains("another inertia-cube process is writing"), "{}", stderr(o));
        }
        assert!(summary_success(&out));
        assert!(leftovers(&root).is_empty(), "{:?}", leftovers(&root));
    }
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn an_unusable_out_is_refused_before_the_solve() {
    let root = scratch("unusable");
    let file = root.join("results.txt");
    fs::write(&file, "mine\n").unwrap();
    // swing-up N = 400 takes about a minute: each of these must refuse at once.
    let long = ["trajopt", "swing-up", "--knots", "400", "--out"];
    for (target, expect) in [(path(&file), "not a folder"), ("/proc/inertia-cube-test/out", "cannot"), ("/", "not a folder name")] {
        let started = Instant::now();
        let o = run(&[&long[..], &[target]].concat());
        assert_eq!(o.status.code(), Some(1), "{target}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{target}: {}", stderr(&o));
        assert!(started.elapsed() < Duration::from_secs(10), "{target}: refused only after {:?}", started.elapsed());
    }
    assert_eq!(fs::read_to_string(&file).unwrap(), "mine\n");
    // A file output that is not this project's is refused before the work too.
    let o = run(&["trajopt-grid", "--problems", "roll", "--knots", "400", "--frictions", "coulomb", "--out", path(&file)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(&file).unwrap(), "mine\n");
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_killed_run_is_recovered_at_the_next_start() {
    use inertia_cube::runtime::run_folder::RECORD_FILE;
    let root = scratch("killed");
    let out = root.join("roll");
    assert!(run(&[&ROLL[..], &["--out", path(&out)]].concat()).status.success());
    // What a kill leaves: a staging folder of a process that no longer exists.
    let dead = 999_999;
    let stale = root.join(format!(".roll.staging-{dead}-0-0"));
    fs::create_dir(&stale).unwrap();
    fs::write(stale.join(RECORD_FILE), fs::read(out.join(RECORD_FILE)).unwrap()).unwrap();
    // And a previous run moved aside by a replacement that was killed before
    // the new run was moved in.
    let aside = root.join(format!(".roll.aside-{dead}-0-0"));
    fs::rename(&out, &aside).unwrap();
    let o = run(&[&ROLL[..], &["--max-iter", "2", "--out", path(&out)]].concat());
    assert_eq!(o.status.code(), Some(3));
    assert!(summary_success(&out), "the aside copy was restored, and the failed run went beside it");
    assert!(root.join("roll.failed").exists());
    assert!(leftovers(&root).is_empty(), "{:?}", leftovers(&root));
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn figures_and_animations_never_replace_files_this_project_did_not_write() {
    let root = scratch("figures");
    let out = root.join("roll");
    assert!(run(&[&ROLL[..], &["--out", path(&out)]].concat()).status.success());
    let mine = root.join("mine");
    fs::create_dir(&mine).unwrap();
    fs::write(mine.join("inputs.png"), "my own figure").unwrap();
    let o = run(&["plot", path(&out), "-o", path(&mine)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(mine.join("inputs.png")).unwrap(), "my own figure");
    assert_eq!(fs::read_dir(&mine).unwrap().count(), 1, "nothing drawn when one target is refused");
    let thesis = root.join("thesis.tex");
    fs::write(&thesis, "\\documentclass{article}").unwrap();
    let o = run(&["animate", path(&out), "-o", path(&thesis)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(&thesis).unwrap(), "\\documentclass{article}");

    // Into the run folder itself, and again: its own figures are replaced.
    for _ in 0..2 {
        let o = run(&["plot", path(&out)]);
        assert!(o.status.success(), "{}", stderr(&o));
        let o = run(&["animate", path(&out), "-o", path(&out.join("animation.html"))]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // And the run folder, figures included, is still replaceable by a new run.
    let o = run(&[&ROLL[..], &["--out", path(&out)]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("inputs.png").exists(), "a new run starts a clean folder");
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn ctrl_c_inside_a_long_factorization_exits_within_two_seconds_and_keeps_the_old_run() {
    // Finding 7 of the adversarial pass: at N = 100 000 MUMPS's analysis of
    // the KKT matrix takes minutes and never reaches an iteration, where a
    // stop is seen. The run is abandoned, and `--out` keeps the earlier run.
    use std::io::{BufRead, BufReader};
    let dir = scratch("sigint");
    let out = dir.join("run");
    assert!(run(&["trajopt", "roll", "--knots", "10", "--quiet", "--out", path(&out)]).status.success());
    let before = fs::read(out.join("trajectory.csv")).unwrap();
    // Ipopt's banner comes just before its first factorization; stdbuf
    // makes the C library's stdout line-buffered so the banner shows when
    // it is printed (it execs, so the pid is the command's).
    let mut child = Command::new("stdbuf")
        .arg("-oL")
        .arg(env!("CARGO_BIN_EXE_cube"))
        .args(["trajopt", "roll", "--knots", "100000", "--strategy", "mesh_base_knots=0", "--verbose", "--out", path(&out)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("stdbuf (coreutils) runs");
    let (seen, inside) = std::sync::mpsc::channel();
    let stdout = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        // Keep reading so that the pipe never blocks the child.
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if line.contains("This is Ipopt") {
                let _ = seen.send(());
            }
        }
    });
    inside.recv_timeout(Duration::from_secs(300)).expect("Ipopt starts");
    std::thread::sleep(Duration::from_millis(1000));
    let stopped = Instant::now();
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(stopped.elapsed() < Duration::from_secs(30), "no exit 30 s after SIGINT");
        std::thread::sleep(Duration::from_millis(20));
    };
    let took = stopped.elapsed();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(took <= Duration::from_secs(2), "exited {took:?} after SIGINT");
    assert!(err.contains("keeps what it held"), "{err}");
    assert_eq!(fs::read(out.join("trajectory.csv")).unwrap(), before, "the earlier run is untouched");
    assert!(!dir.join("run.failed").exists());
    // The next run with this --out removes the abandoned staging folder.
    assert!(run(&["trajopt", "roll", "--knots", "10", "--quiet", "--out", path(&out)]).status.success());
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    fs::remove_dir_all(&dir).unwrap();
}

/// A problem that cannot fit in memory is refused before anything is
/// allocated or written, with the estimate (here against a 1 GB cap).
#[test]
fn a_problem_too_large_for_the_memory_is_refused_before_any_work() {
    let dir = scratch("memory");
    let out = dir.join("run");
    let started = Instant::now();
    let o = cube().env("INERTIA_CUBE_MEMORY_BYTES", "1e9").args(["trajopt", "roll", "--knots", "50000", "--out", path(&out)]).output().unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("invalid `knots`: N = 50000 needs about") && e.contains("1.0 GB"), "{e}");
    assert!(started.elapsed() < Duration::from_secs(20), "refused only after {:?}", started.elapsed());
    assert!(!out.join("trajectory.csv").exists());
    // The estimate grows with N and with the Coulomb slacks.
    let model = inertia_cube::models::by_name("cube2d").unwrap();
    use inertia_cube::trajopt::Friction;
    let est = |n, f| inertia_cube::runtime::trajopt::memory_estimate(model, n, f);
    assert!(est(8000, Friction::Cone) > 4.5e8 && est(8000, Friction::Cone) < 6.5e8, "against the 528 MB measured");
    assert!(est(1000, Friction::Coulomb) > est(1000, Friction::Cone));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 16, .. proptest::prelude::ProptestConfig::default() })]

    /// Any folder holding files the project did not write, at any depth and
    /// with any names, is refused and keeps every byte.
    #[test]
    fn a_folder_with_anything_of_the_users_is_refused_and_kept(
        names in proptest::collection::vec("[a-zA-Z0-9_.-]{1,12}", 1..4),
        nested in proptest::prelude::any::<bool>(),
        content in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..64),
    ) {
        let dir = scratch("prop");
        let mut written = vec![];
        for (i, n) in names.iter().enumerate() {
            if n == "." || n == ".." {
                continue;
            }
            let at = if nested && i == 0 { dir.join("sub").join(n) } else { dir.join(n) };
            fs::create_dir_all(at.parent().unwrap()).unwrap();
            if at.exists() {
                continue;
            }
            fs::write(&at, &content).unwrap();
            written.push(at);
        }
        proptest::prop_assume!(!written.is_empty());
        let o = run(&["trajopt", "roll", "--knots", "5", "--out", path(&dir)]);
        proptest::prop_assert!(!o.status.success(), "{}", stderr(&o));
        for f in &written {
            proptest::prop_assert_eq!(fs::read(f).unwrap(), content.clone());
        }
        let _ = fs::remove_dir_all(&dir);
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 24, .. proptest::prelude::ProptestConfig::default() })]

    /// Any value of a numeric flag, at the extremes, is a documented exit
    /// code (0 / 1 error / 2 usage / 3 not successful), never a panic (101).
    #[test]
    fn extreme_flag_values_give_an_exit_code_not_a_panic(
        flag in proptest::sample::select(vec!["--u-max", "--eps", "--t-min", "--t-max", "--f-max", "--seed", "--eps-factor", "--t-guess"]),
        value in proptest::sample::select(vec!["1e308", "-1e308", "1e-300", "NaN", "inf", "-1", "0", "18446744073709551615", "99999999999999999999", "0.5"]),
    ) {
        let dir = scratch("flags");
        let out = dir.join("run");
        let o = cube()
            .args(["trajopt", "roll", "--knots", "5", "--max-iter", "5", "--quiet", "--out", path(&out), flag, value])
            .output()
            .unwrap();
        let code = o.status.code();
        proptest::prop_assert!(matches!(code, Some(0 | 1 | 2 | 3)), "{flag} {value}: exit {code:?}: {}", stderr(&o));
        proptest::prop_assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
        let _ = fs::remove_dir_all(&dir);
    }
}
