//! `cube animate`: the HTML animation of any model, checked in a real browser. Debian's `chromium`, driven
//! through `chromedriver`'s WebDriver HTTP API (ureq), opens generated pages paused at a chosen time; their
//! errors, drawn contacts, outline and spokes are checked against the model's own geometry and a screenshot
//! (decoded by the `png` crate), for the cube with a non-default side, the off-centre-wheel and rectangle
//! edits, the brake (the wheel's rim red while it is on) and the hopper. Needs `apt-get install -y chromium
//! chromium-driver` (or `CHROMIUM` / `CHROMEDRIVER` naming the binaries), or `INERTIA_CUBE_SKIP_BROWSER=1`.

use std::{path::{Path, PathBuf}, process::{Child, Command, Stdio}, time::Duration};

use base64::Engine as _;
use inertia_cube::animate::{animate_run, geometry, read_trajectory_csv, Frames};
use inertia_cube::models::by_name;
use inertia_cube::runtime::equilibrium::{solve_pose, Axis, PointTarget};
use inertia_cube::runtime::{run_folder::RECORD_FILE, trajectory::{self, Trajectory}, ModelInfo, ParamValues, ShapeKind};
use serde_json::{json, Value};
use tempfile::TempDir;

// ---------------------------------------------------------------- test data

/// Corner A stays at (PIVOT_X, 0) while the body turns about it.
const PIVOT_X: f64 = 0.3;
const H: f64 = 0.05;
const ROWS: usize = 41;

/// The body's angle theta and the wheel's alpha at `t`.
fn angles(t: f64) -> (f64, f64) { (0.1 + 0.5 * t, 3.0 * t * t) }

/// A trajectory-optimizer run of `model`, written into `dir` with its problem.toml (model and parameter
/// overrides): the cube turning about corner A, the hopper tilting about its foot while its leg works.
fn write_run(dir: &Path, model: &'static ModelInfo, overrides: &[(&str, f64)]) -> ParamValues {
    let (hopper, d, n) = (model.name == "hopper2d", model.dims, ROWS - 1);
    let mut p = ParamValues::defaults(model);
    overrides.iter().for_each(|(k, v)| p.set(k, *v).unwrap());
    let params: String = overrides.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
    let toml = format!("model = \"{}\"\nproblem = \"{}\"\n\n[params]\n{params}", model.name, if hopper { "hop" } else { "swing-up" });
    let anchor = [(Axis::X, PIVOT_X), (Axis::Y, 0.0)].map(|(axis, value)| PointTarget { contact: 0, axis, value });
    let pose = |t: f64| {
        let (theta, alpha) = angles(t);
        let q0 = if hopper { vec![PIVOT_X, 0.5, theta - 0.5, 0.2 * (3.0 * t).sin(), 0.5 + 0.05 * t] } else { vec![0.0, 0.5, theta, alpha] };
        solve_pose(&p, &q0, &[0, 1], &anchor).unwrap()
    };
    // Velocities as central differences (the page draws positions only).
    let state = |t: f64| {
        let (a, b) = (pose(t - 1e-6), pose(t + 1e-6));
        pose(t).into_iter().chain((0..d.nq).map(|i| (b[i] - a[i]) / 2e-6)).collect()
    };
    let traj = Trajectory {
        h: H,
        states: (0..ROWS).map(|k| state(k as f64 * H)).collect(),
        // A brake is off for the first half (t < 1), then on.
        inputs: (0..n).map(|k| (0..d.nu).map(|i| if model.is_brake(i) && k < n / 2 { 0.0 } else { 0.5 - 0.2 * k as f64 * H }).collect()).collect(),
        forces: (0..n).map(|k| [0.6 + 0.3 * k as f64 * H, 9.81 - 2.0 * k as f64 * H].into_iter().chain(vec![0.0; d.n_forces - 2]).collect()).collect(),
        slacks: vec![],
    };
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("trajectory.csv"), trajectory::to_csv(model, &traj)).unwrap();
    std::fs::write(dir.join("problem.toml"), toml).unwrap();
    p
}

// ------------------------------------------------------- tests without browser

#[test]
fn csv_reader_is_tolerant_and_names_lines() {
    let (tmp, cube) = (TempDir::new().unwrap(), by_name("cube2d").unwrap());
    write_run(tmp.path(), cube, &[]);
    let read = |text: &str| read_trajectory_csv(cube, text);
    let f = read(&std::fs::read_to_string(tmp.path().join("trajectory.csv")).unwrap()).unwrap();
    assert_eq!(f.t.len(), ROWS);
    assert!(f.u[ROWS - 1].is_none() && f.forces[ROWS - 1].is_none() && f.forces[0].is_some());
    // columns by name, in any order, blank and comment lines, CRLF
    let f = read("# run\r\nalpha,theta,t,y,x\r\n\r\n0,0.1,0,0.5,0\r\n1,0.2,0.1,0.5,0\r\n").unwrap();
    assert_eq!(f.q[1], [0.0, 0.5, 0.2, 1.0]);
    assert!(f.forces.iter().all(Option::is_none));
    for (text, needles) in [
        ("t,x,y,theta,alpha\n0,0,0.5,0,0\n0.1,0,abc,0,0\n", &["line 3", "\"y\""][..]),
        ("t,x,y,theta\n0,0,0.5,0\n", &["alpha"]),
        ("t,x,y,theta,alpha\n0.2,0,0.5,0,0\n0.1,0,0.5,0,0\n", &["line 3"]),
        ("t,x,y,theta,alpha,lt_A,ln_A\n0,0,0.5,0,0,1,\n", &["line 2", "ln_A"]),
        ("", &["empty"]),
    ] {
        let err = read(text).unwrap_err().to_string();
        assert!(needles.iter().all(|n| err.contains(n)), "{err}");
    }
}

#[test]
fn page_is_self_contained() {
    let (tmp, brake) = (TempDir::new().unwrap(), by_name("cube2d_brake").unwrap());
    let (dir, out) = (tmp.path(), tmp.path().join("sub").join("anim.html"));
    let html = |run: &Path, out: &Path| animate_run(run, out, false).map(|()| std::fs::read_to_string(out).unwrap());
    write_run(dir, by_name("cube2d").unwrap(), &[("L", 0.8)]);
    let page = html(dir, &out).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    for needle in ["<canvas", "id=\"play\"", "id=\"slider\"", "id=\"speed\"", "window.cubeAnimation", "\"model\":\"cube2d\"", "\"name\":\"wheel\""] {
        assert!(page.contains(needle), "page lacks {needle}");
    }
    assert!(!page.contains("brake"), "a model without brakes gets no brake data or code");
    for remote in ["http://", "https://", "<link", "src=\""] {
        assert!(!page.contains(remote), "page refers to something outside itself: {remote}");
    }
    write_run(&dir.join("brake"), brake, &[]);
    let page = html(&dir.join("brake"), &dir.join("brake").join("anim.html")).unwrap();
    assert!(page.contains(&format!("\"brakes\":[{}]", brake.brakes[0].input)) && page.contains("drawUnbraked"), "no brake data or code");
    // a CSV path works too, and errors name the file and line
    html(&dir.join("trajectory.csv"), &out).unwrap();
    std::fs::write(dir.join("bad.csv"), "t,x,y,theta,alpha\n0,0,0.5,0,0\n0.1,0,0.5,0,x\n").unwrap();
    let err = html(&dir.join("bad.csv"), &dir.join("bad.html")).unwrap_err();
    assert!(err.contains("bad.csv") && err.contains("line 3"), "{err}");
    assert!(!dir.join("bad.html").exists());
    // The folder's record of what was written there, and the page.
    let leftovers: Vec<_> = std::fs::read_dir(dir.join("sub")).unwrap().map(|e| e.unwrap().file_name()).filter(|n| n != RECORD_FILE).collect();
    assert_eq!(leftovers.len(), 1, "temporary files left: {leftovers:?}");
}

// ------------------------------------------------------------- browser test

/// chromium and chromedriver; None (after a loud skip line) with INERTIA_CUBE_SKIP_BROWSER=1.
fn browser_binaries() -> Option<(PathBuf, PathBuf)> {
    if std::env::var("INERTIA_CUBE_SKIP_BROWSER").is_ok_and(|v| v == "1") {
        eprintln!("\n*** SKIPPED: animation browser test (INERTIA_CUBE_SKIP_BROWSER=1); the page was NOT checked in a browser ***\n");
        return None;
    }
    let how = "install it with `sudo apt-get install -y chromium chromium-driver` (Debian), \
               point CHROMIUM / CHROMEDRIVER at the binaries, or set INERTIA_CUBE_SKIP_BROWSER=1 to skip this test";
    let find = |env: &str, name: &str, package: &str| {
        let on_path = || std::env::split_paths(&std::env::var_os("PATH")?).map(|d| d.join(name)).find(|p| p.is_file());
        let path = std::env::var_os(env).map(PathBuf::from).or_else(on_path).filter(|p| p.is_file());
        path.unwrap_or_else(|| panic!("`{name}` (Debian package {package}) not found (as ${env}, else on PATH): {how}"))
    };
    Some((find("CHROMIUM", "chromium", "chromium"), find("CHROMEDRIVER", "chromedriver", "chromium-driver")))
}

/// chromedriver and one browser session: `base` is the session's URL (chromedriver's until it starts),
/// `dir` holds chromium's profile and chromedriver's log.
struct Driver { child: Child, agent: ureq::Agent, base: String, dir: TempDir }

impl Driver {
    fn start(chromium: &Path, chromedriver: &Path) -> Driver {
        let (port, dir) = (std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port(), TempDir::new().unwrap());
        let log = format!("--log-path={}", dir.path().join("chromedriver.log").display());
        let child = Command::new(chromedriver).args([format!("--port={port}"), log]).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null()).spawn();
        // WebDriver errors are JSON answers with an error status: read them rather than fail on the status.
        let agent = ureq::Agent::config_builder().http_status_as_error(false).timeout_global(Some(Duration::from_secs(90))).build().new_agent();
        let mut d = Driver { child: child.unwrap_or_else(|e| panic!("cannot start {}: {e}", chromedriver.display())), agent, base: format!("http://127.0.0.1:{port}"), dir };
        let ready = |_| { std::thread::sleep(Duration::from_millis(100)); d.request("/status", None).is_ok_and(|v| v["ready"] == json!(true)) };
        assert!((0..300).any(ready), "chromedriver did not become ready within 30 s; its log is in {}", d.dir.path().display());
        let args = json!(["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
                          "--disable-dev-shm-usage", "--force-device-scale-factor=1", "--window-size=1100,800", format!("--user-data-dir={}", d.dir.path().join("profile").display())]);
        let chrome = json!({"browserName": "chrome", "goog:loggingPrefs": {"browser": "ALL"}, "goog:chromeOptions": {"binary": chromium.to_string_lossy(), "args": args}});
        let v = d.call("/session", Some(json!({ "capabilities": { "alwaysMatch": chrome } })));
        d.base += &format!("/session/{}", v["sessionId"].as_str().unwrap_or_else(|| panic!("no session id in {v}")));
        d
    }

    /// GET `path` below `base`, or POST `body` to it: the answer's value.
    fn request(&self, path: &str, body: Option<Value>) -> Result<Value, String> {
        let url = format!("{}{path}", self.base);
        let response = match body { Some(body) => self.agent.post(&url).send_json(body), None => self.agent.get(&url).call() };
        let mut response = response.map_err(|e| e.to_string())?;
        let v: Value = response.body_mut().read_json().map_err(|e| e.to_string())?;
        if response.status() == 200 { Ok(v["value"].clone()) } else { Err(format!("HTTP {}: {v}", response.status())) }
    }

    fn call(&self, path: &str, body: Option<Value>) -> Value {
        self.request(path, body).unwrap_or_else(|e| panic!("WebDriver {path}: {e}; chromedriver's log is in {}", self.dir.path().display()))
    }
    fn script(&self, script: &str) -> Value { self.call("/execute/sync", Some(json!({ "script": script, "args": [] }))) }
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.agent.delete(&self.base).call(); // ends the session
        let _ = (self.child.kill(), self.child.wait());
        let _ = std::fs::remove_dir_all(self.dir.path().join("profile"));
        self.dir.disable_cleanup(std::thread::panicking()); // chromedriver's log is kept when the test fails
    }
}

/// A point in the canvas's CSS pixels, as the page reports them.
#[derive(Clone, Copy, Debug)]
struct Px { x: f64, y: f64 }

fn num(v: &Value) -> f64 { v.as_f64().unwrap_or_else(|| panic!("not a number: {v}")) }
fn px(v: &Value) -> Px { Px { x: num(&v["x"]), y: num(&v["y"]) } }
fn points(v: &Value) -> Vec<Px> { v.as_array().unwrap().iter().map(px).collect() }
fn shapes(state: &Value) -> &Vec<Value> { state["shapes"].as_array().unwrap() }

/// A page colour; only the brake's may be absent (on a page without brakes): then the red it would be.
fn color(state: &Value, name: &str) -> [f64; 3] {
    let hex = state["colors"][name].as_str().or((name == "brake").then_some("#ff0000")).unwrap().trim_start_matches('#');
    [0, 2, 4].map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap() as f64)
}
fn dist(a: [f64; 3], b: [f64; 3]) -> f64 { (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt() }

/// World points (x, y pairs) under the page's reported transform.
fn to_px(state: &Value, world: &[f64]) -> Vec<Px> {
    let (scale, o) = (num(&state["scale"]), px(&state["origin"]));
    world.chunks(2).map(|c| Px { x: o.x + scale * c[0], y: o.y - scale * c[1] }).collect()
}
/// The largest distance between drawn and expected points.
fn worst(drawn: &[Px], expected: &[Px]) -> f64 {
    assert_eq!(drawn.len(), expected.len());
    drawn.iter().zip(expected).map(|(d, e)| (d.x - e.x).hypot(d.y - e.y)).fold(0.0, f64::max)
}

/// What the page draws at `t`, (the model's drawing, its contact points): linearly interpolated between
/// rows, and evaluated at the interpolated coordinates.
fn expected(p: &ParamValues, frames: &Frames, t: f64) -> [(Vec<f64>, Vec<f64>); 2] {
    let k = (0..frames.t.len() - 1).rev().find(|&k| frames.t[k] <= t).unwrap_or(0);
    let w = ((t - frames.t[k]) / (frames.t[k + 1] - frames.t[k])).clamp(0.0, 1.0);
    let lerp = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x + w * (y - x)).collect::<Vec<f64>>();
    let (d, pts) = geometry(p, frames).unwrap();
    let (exact_d, exact_pts) = geometry(p, &Frames { t: vec![t], q: vec![lerp(&frames.q[k], &frames.q[k + 1])], u: vec![None], forces: vec![None] }).unwrap();
    [(lerp(&d[k], &d[k + 1]), lerp(&pts[k], &pts[k + 1])), (exact_d[0].clone(), exact_pts[0].clone())]
}
/// The body's outline in `draw` (the model's drawing), on the page.
fn body_px(state: &Value, model: &ModelInfo, draw: &[f64]) -> Vec<Px> {
    let body = model.drawing.iter().find(|s| s.name == "body").expect("the model draws its body");
    to_px(state, &draw[body.offset..body.offset + 2 * body.points])
}
/// The page's contacts and body outline against the model's geometry at `t` (interpolated between rows,
/// and exact): the largest errors.
fn geometry_error(state: &Value, p: &ParamValues, frames: &Frames, t: f64) -> [f64; 2] {
    let (contacts, outline) = (points(&state["contacts"]), points(&state["shapes"][0]["points"]));
    expected(p, frames, t).map(|(draw, pts)| worst(&contacts, &to_px(state, &pts)).max(worst(&outline, &body_px(state, p.model(), &draw))))
}

/// A screenshot's RGB pixels (decoded by the `png` crate), read at canvas points by where the page says
/// its canvas is and its device pixel ratio.
struct Shot { rgb: Vec<[f64; 3]>, width: usize, canvas: Px, dpr: f64 }

impl Shot {
    /// The page now, with `state` its `state()`; and the PNG.
    fn take(driver: &Driver, state: &Value) -> (Shot, Vec<u8>) {
        let png = base64::engine::general_purpose::STANDARD.decode(driver.call("/screenshot", None).as_str().expect("a base64 string")).unwrap();
        let mut decoder = png::Decoder::new(&png[..]);
        decoder.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        let rgb = buf.chunks(info.color_type.samples()).map(|p| [p[0], p[1], p[2]].map(f64::from)).collect();
        let canvas = Px { x: num(&state["canvas"]["left"]), y: num(&state["canvas"]["top"]) };
        (Shot { rgb, width: info.width as usize, canvas, dpr: num(&state["devicePixelRatio"]) }, png)
    }

    /// The pixel that canvas point `q`, moved by (dx, dy) screen pixels, falls in.
    fn at(&self, q: Px, dx: f64, dy: f64) -> [f64; 3] {
        self.rgb[((self.canvas.y + q.y) * self.dpr + dy) as usize * self.width + ((self.canvas.x + q.x) * self.dpr + dx) as usize]
    }

    /// Bilinear between pixel centres, at canvas point `q`.
    fn sample(&self, q: Px) -> [f64; 3] {
        let (x, y) = ((self.canvas.x + q.x) * self.dpr - 0.5, (self.canvas.y + q.y) * self.dpr - 0.5);
        let (a, b, c, d) = (self.at(q, -0.5, -0.5), self.at(q, 0.5, -0.5), self.at(q, -0.5, 0.5), self.at(q, 0.5, 0.5));
        let (wx, wy) = (x - x.floor(), y - y.floor());
        [0, 1, 2].map(|k| (1.0 - wy) * ((1.0 - wx) * a[k] + wx * b[k]) + wy * ((1.0 - wx) * c[k] + wx * d[k]))
    }
}

/// The body's corners measured in the screenshot itself, independently of the page's own report: along
/// each edge's outward normal, the outline's outer boundary (sub-pixel, from the integrated stroke coverage)
/// at five places; a line fitted per edge and moved in by the outline's half width (lineWidth 2); adjacent
/// lines intersected.
fn corners_in_screenshot(shot: &Shot, state: &Value, expected: &[Px]) -> Vec<Px> {
    let (edge_rgb, c, n_c) = (color(state, "edge"), px(&state["centre"]), expected.len());
    // Edge i (corner i to i + 1) as the line g . d = r, d a point's offset from the edge's start (r0) or end (r1).
    let edges: Vec<(Px, f64, f64)> = (0..n_c).map(|i| {
        let (p, q) = (expected[i], expected[(i + 1) % n_c]);
        let len = (q.x - p.x).hypot(q.y - p.y);
        let t = Px { x: (q.x - p.x) / len, y: (q.y - p.y) / len };
        let out = if ((p.x + q.x) / 2.0 - c.x) * t.y < ((p.y + q.y) / 2.0 - c.y) * t.x { -1.0 } else { 1.0 }; // away from the centre
        let n = Px { x: out * t.y, y: -out * t.x };
        let at = |s: f64, o: f64| shot.sample(Px { x: p.x + s * t.x + o * n.x, y: p.y + s * t.y + o * n.y });
        // At (0.5 + u) of the edge, the outer boundary's offset along n: the stroke's coverage
        // (1 in its colour, 0 as 4.5 px out) integrated over [a, b] (trapezoids) puts it at a + the integral.
        let fit = [-0.2, -0.1, 0.0, 0.1, 0.2].map(|u| {
            let (s, (a, b, steps)) = ((0.5 + u) * len, (-0.5, 4.0, 90));
            let (outside, dh) = (at(s, 4.5), (b - a) / steps as f64);
            let axis = [0, 1, 2].map(|k| edge_rgb[k] - outside[k]);
            let coverage = |o: f64| (0..3).map(|k| (at(s, o)[k] - outside[k]) * axis[k]).sum::<f64>() / axis.iter().map(|a| a * a).sum::<f64>();
            (u, a + (0..steps).map(|j| 0.5 * dh * (coverage(a + j as f64 * dh) + coverage(a + (j + 1) as f64 * dh))).sum::<f64>())
        });
        // least squares o = mid + rise u, so o = mid - rise / 2 + (rise / len) s; a point
        // p + s t + (o - 1) n (moved in by the half width) has (n - rise / len t) . d = o(0 or len) - 1
        let mid = fit.iter().map(|f| f.1).sum::<f64>() / 5.0;
        let rise = fit.iter().map(|(u, o)| u * (o - mid)).sum::<f64>() / fit.iter().map(|(u, _)| u * u).sum::<f64>();
        (Px { x: n.x - rise / len * t.x, y: n.y - rise / len * t.y }, mid - rise / 2.0 - 1.0, mid + rise / 2.0 - 1.0)
    }).collect();
    // Corner i ends edge i - 1 and starts edge i: where their lines cross.
    (0..n_c).map(|i| {
        let ((g1, _, r1), (g2, r2, _), e) = (edges[(i + n_c - 1) % n_c], edges[i], expected[i]);
        let det = g1.x * g2.y - g1.y * g2.x;
        Px { x: e.x + (r1 * g2.y - g1.y * r2) / det, y: e.y + (g1.x * r2 - r1 * g2.x) / det }
    }).collect()
}

/// Of points just outside every circle's rim, (how many are in the brake's colour, or red on a page
/// without brakes; how many).
fn braked_rim(shot: &Shot, state: &Value) -> (usize, usize) {
    let rims: Vec<Px> = shapes(state).iter().filter(|s| s["kind"] == "circle").flat_map(|c| {
        let (o, r) = (px(&c["points"][0]), num(&c["radius"]) + 2.0);
        (0..12).map(move |j| j as f64 * std::f64::consts::PI / 6.0 + 0.2).map(move |a| Px { x: o.x + r * a.cos(), y: o.y + r * a.sin() })
    }).collect();
    (rims.iter().filter(|&&q| dist(shot.at(q, 0.0, 0.0), color(state, "brake")) < 40.0).count(), rims.len())
}

/// One model's page: geometry, wheel, screenshot, interpolation.
fn check_page(driver: &Driver, model: &'static ModelInfo, overrides: &[(&str, f64)], controls: bool, measure_edges: bool) {
    let tmp = TempDir::new().unwrap();
    let (p, html) = (write_run(tmp.path(), model, overrides), tmp.path().join("anim.html"));
    animate_run(tmp.path(), &html, false).unwrap();
    let frames = read_trajectory_csv(model, &std::fs::read_to_string(tmp.path().join("trajectory.csv")).unwrap()).unwrap();

    // 1. open paused at t = 1.25 (a knot)
    let t_check = 1.25;
    driver.call("/url", Some(json!({ "url": format!("file://{}#t={t_check}&paused", html.canonicalize().unwrap().display()) })));
    let state = driver.script("return window.cubeAnimation ? window.cubeAnimation.state() : {missing: window.cubeAnimationErrors || 'no error recorder'};");
    assert!(state.get("missing").is_none(), "window.cubeAnimation is missing; page errors: {}", state["missing"]);
    assert_eq!(state["errors"], json!([]), "JavaScript errors on the page");
    assert_eq!(state["playing"], json!(false), "#paused did not pause");
    assert_eq!(state["model"], json!(model.name));
    assert!((num(&state["t"]) - t_check).abs() < 1e-9, "page shows t = {}", state["t"]);
    let [err_knot, err_exact] = geometry_error(&state, &p, &frames, t_check);
    // Every circle (the cube's wheel, the hopper's foot): where the model puts it, its spoke at the
    // model's angle (the cube's wheel's: theta + alpha, as this test's run has them).
    let ([_, (draw, _)], (theta, alpha)) = (expected(&p, &frames, t_check), angles(t_check));
    for shape in model.drawing.iter().filter(|s| s.kind == ShapeKind::Circle) {
        let drawn = shapes(&state).iter().find(|s| s["name"] == shape.name).unwrap();
        let (angle, model_angle) = (num(&drawn["angle"]), draw[shape.offset + 3]);
        assert!((angle - model_angle).abs() < 1e-9, "{} spoke at {angle}, the model says {model_angle}", shape.name);
        let wheel = model.name.starts_with("cube2d") && shape.name == "wheel";
        assert!(!wheel || (angle - (theta + alpha)).abs() < 1e-9, "the cube's wheel spoke is at {angle}, not theta + alpha");
        let err = worst(&[px(&drawn["points"][0])], &to_px(&state, &draw[shape.offset..shape.offset + 2]));
        assert!(err < 1e-6, "{}: the {} is drawn {err} px from the model's", model.name, shape.name);
    }
    let forces = state["forces"].as_array().unwrap();
    assert_eq!(forces.len(), model.dims.n_contacts, "contact-force arrows: {forces:?}");
    let (tip_a, a_px) = (px(&forces[0]["tip"]), px(&state["contacts"][0]));
    assert!(a_px.y - tip_a.y > 20.0, "the normal force at A should point up on the screen: A {a_px:?}, tip {tip_a:?}");

    // 2. screenshot: the body's centre (and just inside each corner) is drawn, just outside is not
    let (shot, png) = Shot::take(driver, &state);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join(format!("animation-test-{}.png", model.name));
    std::fs::create_dir_all(path.parent().unwrap()).and_then(|()| std::fs::write(&path, png)).unwrap();
    eprintln!("{}: screenshot {}", model.name, path.display());
    let (background, ground, c, at) = (color(&state, "background"), color(&state, "ground"), px(&state["centre"]), |q| shot.at(q, 0.0, 0.0));
    let sky = at(Px { x: num(&state["canvas"]["width"]) - 4.0, y: 4.0 });
    assert!(dist(sky, background) <= 6.0, "the canvas's top-right corner {sky:?} is not the background {background:?}");
    assert!(dist(at(c), background) > 60.0, "the body's centre {c:?} looks like background: {:?}", at(c));
    for (i, k) in points(&state["shapes"][0]["points"]).into_iter().enumerate() {
        let d = (c.x - k.x).hypot(c.y - k.y);
        let [inside, outside] = [3.0, -5.0].map(|r| at(Px { x: k.x + r * (c.x - k.x) / d, y: k.y + r * (c.y - k.y) / d }));
        assert!(dist(inside, background) > 40.0 && dist(inside, ground) > 40.0, "corner {i}: 3 px inside is not drawn: {inside:?}");
        assert!(dist(outside, background) <= 6.0 || dist(outside, ground) <= 6.0, "corner {i}: 5 px outside is drawn: {outside:?}");
    }
    // At t = 1.25 a brake is on: every circle is drawn braked (with brakes).
    let ((hits, n_rim), braked) = (braked_rim(&shot, &state), !model.brakes.is_empty());
    assert!(if braked { hits + 2 >= n_rim } else { hits == 0 }, "{}: {hits} of {n_rim} rim points in the brake's colour", model.name);
    assert!(shapes(&state).iter().all(|s| s["braked"].as_bool().unwrap_or(false) == (braked && s["kind"] == "circle")));
    // The hopper's leg is drawn across its body's bottom edge: the edge fit is for outlines that stand alone.
    let outline = body_px(&state, model, &draw);
    let corners = if measure_edges { corners_in_screenshot(&shot, &state, &outline) } else { vec![] };
    let err_image = if measure_edges { worst(&corners, &outline) } else { f64::NAN };
    assert!(err_image.is_nan() || err_image <= 1.5, "{}: the screenshot's corners {corners:?} are {err_image:.2} px from the model's {outline:?}", model.name);

    // 3. setTime between knots follows the interpolated rows, and the exact geometry
    let t_mid = 0.737;
    let state = driver.script(&format!("return window.cubeAnimation.setTime({t_mid});"));
    let [err_mid, err_mid_exact] = geometry_error(&state, &p, &frames, t_mid);
    assert_eq!(braked_rim(&Shot::take(driver, &state).0, &state).0, 0, "at t = {t_mid} the brake is off");
    assert!(shapes(&state).iter().all(|s| s.get("braked").is_none()));
    eprintln!("{}: pixel error vs the interpolated rows {err_knot:.2e} px at the knot, {err_mid:.2e} px between knots; vs the exact geometry \
               {err_exact:.2e} / {err_mid_exact:.2e} px; measured in the screenshot {err_image:.2} px", model.name);
    assert!(err_knot.max(err_mid) <= 1e-6, "drawn points are {} px from the model's geometry", err_knot.max(err_mid));
    assert!(err_exact.max(err_mid_exact) <= 1.5, "drawn points are off the exact geometry");

    // 4. the controls: speed and play advance the time, pause stops it. Play from t = 0: the animation stops by
    // itself at its end (2 s), and on a loaded machine the wall time between the clicks can be well above the sleep.
    if controls {
        driver.script("window.cubeAnimation.setTime(0); document.getElementById('speed').value = '2'; document.getElementById('speed').dispatchEvent(new Event('change')); document.getElementById('play').click(); return null;");
        std::thread::sleep(Duration::from_millis(300));
        let playing = driver.script("return window.cubeAnimation.state();");
        driver.script("document.getElementById('play').click(); return null;");
        assert_eq!(playing["playing"], json!(true));
        assert_eq!(playing["speed"].as_f64(), Some(2.0));
        assert!(num(&playing["t"]) > 0.1, "playing at 2x for 0.3 s moved the time only from 0 to {}", playing["t"]);
        assert_eq!(driver.script("return window.cubeAnimation.state();")["playing"], json!(false));
        let slid = driver.script("var s = document.getElementById('slider'); s.value = '0.5'; s.dispatchEvent(new Event('input')); return window.cubeAnimation.state();");
        assert!((num(&slid["t"]) - 0.5).abs() < 1e-9, "slider set t = {}", slid["t"]);
    }
    assert_eq!(driver.script("return window.cubeAnimation.errors();"), json!([]), "JavaScript errors on the page");
    // The browser console, through chromedriver's legacy log endpoint, if it answers.
    let log = driver.request("/se/log", Some(json!({"type": "browser"}))).ok().and_then(|v| v.as_array().cloned());
    let severe: Vec<_> = log.iter().flatten().filter(|e| e["level"] == "SEVERE").collect();
    assert!(severe.is_empty(), "browser console errors: {severe:?}");
}

#[test]
fn animation_in_a_real_browser() {
    let Some(driver) = browser_binaries().map(|(chromium, chromedriver)| Driver::start(&chromium, &chromedriver)) else { return };
    // (model, parameter overrides, try the controls, measure the corners in the screenshot)
    for (name, overrides, controls, measure_edges) in [
        ("cube2d", &[("L", 0.8)][..], true, true), // a side the page must take from the run's problem.toml
        ("cube2d_offset", &[("e", 0.15)], false, true), // the wheel off-centre, which must be drawn where it is
        ("cube2d_rect", &[("H", 0.5)], false, true), // a height of its own: its outline, not a square
        ("cube2d_brake", &[], false, true), // the brake: off, then on (the wheel drawn braked)
        ("hopper2d", &[], false, false), // a second robot: its body box, leg and foot
    ] {
        check_page(&driver, by_name(name).unwrap(), overrides, controls, measure_edges);
    }
}
