//! `cube plot`: figures of synthetic trajectory CSVs (trajectory optimizer
//! layout, and closed-loop layout with `solve_seconds`; of cube2d, and of
//! cube2d_brake with its brake input), decoded and checked.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use inertia_cube::plot::plot_run;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("inertia-cube-plots-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const HEADER: &str = "t,x,y,theta,alpha,xd,yd,thetad,alphad,u,lt_A,ln_A,lt_B,ln_B,lt_C,ln_C,lt_D,ln_D";

/// A smooth made-up trajectory; `closed_loop` adds `solve_seconds` on every
/// other row (as the MPC writes it), otherwise a slack column and an empty
/// last row of inputs and forces (as the trajectory optimizer writes it).
fn synthetic_csv(closed_loop: bool) -> String {
    let n = 60;
    let mut s = String::from(HEADER);
    s += if closed_loop { ",solve_seconds\n" } else { ",lp_A\n" };
    for k in 0..=n {
        let t = 0.05 * k as f64;
        let th = 0.785 + 0.3 * (-t).exp() * (3.0 * t).cos();
        let state = [-0.5 + 0.1 * t.sin(), 0.7 - 0.05 * (2.0 * t).cos(), th, -4.0 * t * t, 0.1 * t.cos(), 0.1 * (2.0 * t).sin(), -0.9 * (3.0 * t).sin(), -8.0 * t];
        write!(s, "{t:.6e}").unwrap();
        for v in state {
            write!(s, ",{v:.9e}").unwrap();
        }
        let last = k == n;
        if last && !closed_loop {
            s += &",".repeat(10);
        } else {
            let u = 3.0 * (1.5 * t).sin();
            write!(s, ",{u:.6e}").unwrap();
            for c in 0..4 {
                let lt = if c == 0 { 0.5 * (2.0 * t).sin() } else { 0.0 };
                let ln = if c == 0 { 9.8 + (t).cos() } else if c == 1 && t < 1.0 { 2.0 } else { 0.0 };
                write!(s, ",{lt:.6e},{ln:.6e}").unwrap();
            }
            if closed_loop {
                if k % 2 == 0 {
                    write!(s, ",{:.3e}", 5e-4 + 1e-4 * ((k * 7919) % 13) as f64 / 13.0).unwrap();
                } else {
                    s += ",";
                }
            } else {
                s += ",1.0e-3";
            }
        }
        s += "\n";
    }
    s
}

/// Decodes a PNG; returns (width, height, luminance per pixel).
fn decode_png(path: &Path) -> (u32, u32, Vec<f64>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    let channels = info.color_type.samples();
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "{}", path.display());
    let lum = buf
        .chunks(channels)
        .map(|px| if channels >= 3 { (px[0] as f64 + px[1] as f64 + px[2] as f64) / 3.0 } else { px[0] as f64 })
        .collect();
    (info.width, info.height, lum)
}

fn check_png(path: &Path, size: (u32, u32)) {
    let (w, h, lum) = decode_png(path);
    assert_eq!((w, h), size, "{}", path.display());
    assert_eq!(lum.len(), (w * h) as usize);
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let var = lum.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / lum.len() as f64;
    let ink = lum.iter().filter(|&&v| v < 200.0).count() as f64 / lum.len() as f64;
    assert!(var > 100.0, "{}: nearly blank (luminance variance {var:.1})", path.display());
    assert!(ink > 0.005 && ink < 0.5, "{}: {:.2} % dark pixels", path.display(), 100.0 * ink);
    assert!(mean > 180.0, "{}: background not white (mean {mean:.0})", path.display());
}

fn check_svg(path: &Path, labels: &[&str]) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.starts_with("<svg") || text.contains("<svg"), "{}: not an SVG", path.display());
    assert!(text.contains("<polyline") || text.contains("<path"), "{}: no polyline/path", path.display());
    assert!(text.contains("<text"), "{}: no text", path.display());
    for l in labels.iter().chain(&["time (s)"]) {
        assert!(text.contains(l), "{}: lacks the text {l:?}", path.display());
    }
}

fn names(files: &[PathBuf]) -> Vec<String> {
    files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect()
}

#[test]
fn trajectory_optimizer_run_folder() {
    let dir = scratch("trajopt");
    std::fs::write(dir.join("trajectory.csv"), synthetic_csv(false)).unwrap();
    let files = plot_run(&dir, None, false).unwrap();
    assert_eq!(names(&files), ["inputs.png", "inputs.svg", "forces.png", "forces.svg", "states.png", "states.svg"]);
    for f in &files {
        assert!(f.exists() && f.starts_with(&dir), "{}", f.display());
    }
    assert!(!dir.join("solve_time.png").exists(), "no solve_seconds column, no solve-time figure");
    check_png(&dir.join("inputs.png"), (900, 500));
    check_png(&dir.join("forces.png"), (900, 700));
    check_png(&dir.join("states.png"), (1200, 700));
    // Every name comes from the model's manifest.
    check_svg(&dir.join("inputs.svg"), &["input u", "cube2d"]);
    check_svg(&dir.join("forces.svg"), &["lt (N)", "ln (N)", "lt_A", "ln_D"]);
    check_svg(&dir.join("states.svg"), &["coordinate x", "coordinate theta", "coordinate alpha", "rate yd", "rate thetad", "rate alphad"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn closed_loop_csv_with_solve_time_into_other_folder() {
    let dir = scratch("mpc");
    let csv = dir.join("run.csv");
    std::fs::write(&csv, synthetic_csv(true)).unwrap();
    let out = dir.join("figures");
    let files = plot_run(&csv, Some(&out), false).unwrap();
    assert_eq!(files.len(), 8);
    assert!(files.iter().all(|f| f.starts_with(&out) && f.exists()));
    check_png(&out.join("solve_time.png"), (900, 500));
    check_png(&out.join("inputs.png"), (900, 500));
    check_svg(&out.join("solve_time.svg"), &["solve time (ms)", "median"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run folder of `cube2d_brake` (named in its problem.toml): the synthetic
/// CSV with a brake input `u_b` after `u`.
fn brake_run(closed_loop: bool) -> PathBuf {
    let dir = scratch(if closed_loop { "brake-mpc" } else { "brake-trajopt" });
    let csv: Vec<String> = synthetic_csv(closed_loop)
        .lines()
        .enumerate()
        .map(|(k, line)| {
            let mut cells: Vec<String> = line.split(',').map(String::from).collect();
            let u_b = if k == 0 { "u_b".into() } else if cells[9].is_empty() { String::new() } else { format!("{:.3}", (k % 7) as f64) };
            cells.insert(10, u_b);
            cells.join(",") + "\n"
        })
        .collect();
    std::fs::write(dir.join("trajectory.csv"), csv.concat()).unwrap();
    std::fs::write(dir.join("problem.toml"), "model = \"cube2d_brake\"\nproblem = \"jump-up\"\n").unwrap();
    dir
}

#[test]
fn a_brake_panel_says_brake_torque_or_capacity() {
    for (closed_loop, what) in [(false, "input u_b: brake torque (held"), (true, "input u_b: brake capacity (held")] {
        let dir = brake_run(closed_loop);
        plot_run(&dir, None, false).unwrap();
        check_png(&dir.join("inputs.png"), (900, 700));
        check_svg(&dir.join("inputs.svg"), &[what, "input u (held over each interval)", "cube2d_brake"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn malformed_and_missing_input_are_named() {
    let dir = scratch("bad");
    let mut lines: Vec<String> = synthetic_csv(false).lines().map(String::from).collect();

    // A cell that is not a number on line 4.
    let mut bad = lines.clone();
    let mut cells: Vec<String> = lines[3].split(',').map(String::from).collect();
    cells[3] = "0.7x".into();
    bad[3] = cells.join(",");
    let path = dir.join("bad_number.csv");
    std::fs::write(&path, bad.join("\n")).unwrap();
    let e = plot_run(&path, None, false).unwrap_err();
    assert!(e.contains("line 4") && e.contains("theta") && e.contains("0.7x"), "{e}");

    // A truncated row on line 7.
    lines[6] = lines[6].split(',').take(5).collect::<Vec<_>>().join(",");
    let path = dir.join("short_row.csv");
    std::fs::write(&path, lines.join("\n")).unwrap();
    let e = plot_run(&path, None, false).unwrap_err();
    assert!(e.contains("line 7"), "{e}");

    // A header without the force columns, in a run folder of cube2d.
    std::fs::write(dir.join("problem.toml"), "model = \"cube2d\"\nproblem = \"roll\"\n").unwrap();
    let path = dir.join("no_forces.csv");
    std::fs::write(&path, "t,x,y,theta,alpha,xd,yd,thetad,alphad,u\n0,0,0,0,0,0,0,0,0,0\n").unwrap();
    let e = plot_run(&path, None, false).unwrap_err();
    assert!(e.contains("line 1") && e.contains("lt_A"), "{e}");

    // Missing file, and a folder without trajectory.csv.
    let e = plot_run(&dir.join("nope.csv"), None, false).unwrap_err();
    assert!(e.contains("nope.csv"), "{e}");
    let empty = dir.join("empty-run");
    std::fs::create_dir_all(&empty).unwrap();
    let e = plot_run(&empty, None, false).unwrap_err();
    assert!(e.contains("trajectory.csv"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn values_at_the_ends_of_f64_are_gaps_not_a_hang() {
    // Finding 8 of the adversarial pass: +-1e308 in a column made the axis
    // span infinite and plotters' tick search spin for ever.
    let dir = scratch("huge");
    let mut lines: Vec<String> = synthetic_csv(false).lines().map(String::from).collect();
    for (row, v) in [(5, "1e308"), (6, "-1e308"), (7, "1e-300")] {
        let mut cells: Vec<&str> = lines[row].split(',').collect();
        cells[3] = v; // theta
        lines[row] = cells.join(",");
    }
    let csv = dir.join("huge.csv");
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    let (done, result) = std::sync::mpsc::channel();
    let (csv2, out) = (csv.clone(), dir.join("figures"));
    std::thread::spawn(move || done.send(plot_run(&csv2, Some(&out), false)).unwrap());
    let files = result.recv_timeout(std::time::Duration::from_secs(60)).expect("plot returns").unwrap();
    assert_eq!(files.len(), 6);
    // A time stamp there is an error naming the line.
    let mut cells: Vec<&str> = lines[5].split(',').collect();
    cells[0] = "1e308";
    lines[5] = cells.join(",");
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    let e = plot_run(&csv, Some(&dir.join("figures2")), false).unwrap_err();
    assert!(e.contains("line 6") && e.contains("time t"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
