//! `cube animate`: the HTML animation of any model, checked in a real browser.
//!
//! The browser test drives Debian's `chromium` through `chromedriver`'s
//! WebDriver HTTP API (ureq), loads generated pages from file:// URLs opened
//! paused at a chosen time, and checks the page's errors, the drawn contact
//! and outline pixels against the model's own geometry, the wheel's spoke,
//! and a screenshot (decoded by the `png` crate) at the body: for the cube
//! with a non-default side, for the off-centre-wheel and rectangle edits,
//! for the brake (the wheel's rim red while the brake is on) and for the
//! hopper.
//!
//! Needs `apt-get install -y chromium chromium-driver`; without them the test
//! fails, unless `INERTIA_CUBE_SKIP_BROWSER=1` (then it prints a skip line).
//! `CHROMIUM` / `CHROMEDRIVER` may name the binaries.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use inertia_cube::animate::{animate_run, geometry, read_trajectory_csv, Frames};
use inertia_cube::runtime::equilibrium::{solve_pose, Axis, PointTarget};
use inertia_cube::runtime::trajectory::{self, Trajectory};
use inertia_cube::runtime::{ModelInfo, ParamValues};
use serde_json::{json, Value};

// ---------------------------------------------------------------- test data

/// Corner A stays at (PIVOT_X, 0) while the body turns about it.
const PIVOT_X: f64 = 0.3;
const H: f64 = 0.05;
const ROWS: usize = 41;

fn theta_of(t: f64) -> f64 {
    0.1 + 0.5 * t
}
fn alpha_of(t: f64) -> f64 {
    3.0 * t * t
}

/// A trajectory-optimizer run of `model`, written into `dir` with its
/// problem.toml (model and parameter overrides): the cube turning about
/// corner A, the hopper tilting about its foot while its leg works.
fn write_run(dir: &Path, model: &'static ModelInfo, overrides: &[(&str, f64)]) -> ParamValues {
    let mut p = ParamValues::defaults(model);
    let mut toml = format!("model = \"{}\"\nproblem = \"{}\"\n\n[params]\n", model.name, if model.name == "hopper2d" { "hop" } else { "swing-up" });
    for (k, v) in overrides {
        p.set(k, *v).unwrap();
        toml += &format!("{k} = {v}\n");
    }
    let anchor = [PointTarget { contact: 0, axis: Axis::X, value: PIVOT_X }, PointTarget { contact: 0, axis: Axis::Y, value: 0.0 }];
    let pose = |t: f64| -> Vec<f64> {
        let q0 = if model.name == "hopper2d" {
            vec![PIVOT_X, 0.5, theta_of(t) - 0.5, 0.2 * (3.0 * t).sin(), 0.5 + 0.05 * t]
        } else {
            vec![0.0, 0.5, theta_of(t), alpha_of(t)]
        };
        solve_pose(&p, &q0, &[0, 1], &anchor).unwrap()
    };
    let nq = model.dims.nq;
    let states: Vec<Vec<f64>> = (0..ROWS)
        .map(|k| {
            let t = k as f64 * H;
            // Velocities as central differences (the page draws positions only).
            let (a, b) = (pose(t - 1e-6), pose(t + 1e-6));
            pose(t).into_iter().chain((0..nq).map(|i| (b[i] - a[i]) / 2e-6)).collect()
        })
        .collect();
    let n = ROWS - 1;
    let d = model.dims;
    let traj = Trajectory {
        h: H,
        states,
        // A brake is off for the first half (t < 1), then on.
        inputs: (0..n).map(|k| (0..d.nu).map(|i| if model.is_brake(i) && k < n / 2 { 0.0 } else { 0.5 - 0.2 * k as f64 * H }).collect()).collect(),
        forces: (0..n).map(|k| [0.6 + 0.3 * k as f64 * H, 9.81 - 2.0 * k as f64 * H].into_iter().chain(vec![0.0; d.n_forces - 2]).collect()).collect(),
        slacks: vec![],
    };
    std::fs::write(dir.join("trajectory.csv"), trajectory::to_csv(model, &traj)).unwrap();
    std::fs::write(dir.join("problem.toml"), toml).unwrap();
    p
}

/// What the page draws at `t`: the model's drawing and contact points,
/// linearly interpolated between rows; `exact` evaluates them at the
/// interpolated coordinates instead.
fn expected(p: &ParamValues, frames: &Frames, t: f64, exact: bool) -> (Vec<f64>, Vec<f64>) {
    let n = frames.t.len();
    let k = (0..n - 1).rev().find(|&k| frames.t[k] <= t).unwrap_or(0);
    let w = ((t - frames.t[k]) / (frames.t[k + 1] - frames.t[k])).clamp(0.0, 1.0);
    let lerp = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x + w * (y - x)).collect::<Vec<f64>>();
    if exact {
        let q = lerp(&frames.q[k], &frames.q[k + 1]);
        let one = Frames { t: vec![t], q: vec![q], u: vec![None], forces: vec![None] };
        let (d, pts) = geometry(p, &one).unwrap();
        return (d[0].clone(), pts[0].clone());
    }
    let (d, pts) = geometry(p, frames).unwrap();
    (lerp(&d[k], &d[k + 1]), lerp(&pts[k], &pts[k + 1]))
}

fn temp_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
    let dir = std::env::temp_dir().join(format!("inertia-cube-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn cube() -> &'static ModelInfo {
    inertia_cube::models::by_name("cube2d").unwrap()
}

// ------------------------------------------------------- tests without browser

#[test]
fn csv_reader_is_tolerant_and_names_lines() {
    let dir = temp_dir("anim-reader");
    write_run(&dir, cube(), &[]);
    let f = read_trajectory_csv(cube(), &std::fs::read_to_string(dir.join("trajectory.csv")).unwrap()).unwrap();
    assert_eq!(f.t.len(), ROWS);
    assert!(f.u[ROWS - 1].is_none() && f.forces[ROWS - 1].is_none());
    assert!(f.forces[0].is_some());
    // columns by name, in any order, blank and comment lines, CRLF
    let f = read_trajectory_csv(cube(), "# run\r\nalpha,theta,t,y,x\r\n\r\n0,0.1,0,0.5,0\r\n1,0.2,0.1,0.5,0\r\n").unwrap();
    assert_eq!(f.q[1], [0.0, 0.5, 0.2, 1.0]);
    assert!(f.forces.iter().all(Option::is_none));
    for (text, needles) in [
        ("t,x,y,theta,alpha\n0,0,0.5,0,0\n0.1,0,abc,0,0\n", &["line 3", "\"y\""][..]),
        ("t,x,y,theta\n0,0,0.5,0\n", &["alpha"]),
        ("t,x,y,theta,alpha\n0.2,0,0.5,0,0\n0.1,0,0.5,0,0\n", &["line 3"]),
        ("t,x,y,theta,alpha,lt_A,ln_A\n0,0,0.5,0,0,1,\n", &["line 2", "ln_A"]),
        ("", &["empty"]),
    ] {
        let err = read_trajectory_csv(cube(), text).unwrap_err();
        assert!(needles.iter().all(|n| err.contains(n)), "{err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn page_is_self_contained() {
    let dir = temp_dir("anim-page");
    write_run(&dir, cube(), &[("L", 0.8)]);
    let out = dir.join("sub").join("anim.html");
    animate_run(&dir, &out, false).unwrap();
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    for needle in ["<canvas", "id=\"play\"", "id=\"slider\"", "id=\"speed\"", "window.cubeAnimation", "\"model\":\"cube2d\"", "\"name\":\"wheel\""] {
        assert!(html.contains(needle), "page lacks {needle}");
    }
    assert!(!html.contains("brake"), "a model without brakes gets no brake data or code");
    for remote in ["http://", "https://", "<link", "src=\""] {
        assert!(!html.contains(remote), "page refers to something outside itself: {remote}");
    }
    let brake = inertia_cube::models::by_name("cube2d_brake").unwrap();
    let brake_dir = dir.join("brake");
    std::fs::create_dir_all(&brake_dir).unwrap();
    write_run(&brake_dir, brake, &[]);
    animate_run(&brake_dir, &brake_dir.join("anim.html"), false).unwrap();
    let html = std::fs::read_to_string(brake_dir.join("anim.html")).unwrap();
    assert!(html.contains(&format!("\"brakes\":[{}]", brake.brakes[0].input)) && html.contains("drawUnbraked"), "no brake data or code");
    // a CSV path works too, and errors name the file and line
    animate_run(&dir.join("trajectory.csv"), &out, false).unwrap();
    std::fs::write(dir.join("bad.csv"), "t,x,y,theta,alpha\n0,0,0.5,0,0\n0.1,0,0.5,0,x\n").unwrap();
    let err = animate_run(&dir.join("bad.csv"), &dir.join("bad.html"), false).unwrap_err();
    assert!(err.contains("bad.csv") && err.contains("line 3"), "{err}");
    assert!(!dir.join("bad.html").exists());
    // The folder's record of what was written there, and the page.
    let leftovers: Vec<_> = std::fs::read_dir(dir.join("sub"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != inertia_cube::runtime::run_folder::RECORD_FILE)
        .collect();
    assert_eq!(leftovers.len(), 1, "temporary files left: {leftovers:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

// ------------------------------------------------------------- browser test

fn find_binary(env: &str, name: &str, package: &str, how: &str) -> PathBuf {
    if let Some(p) = std::env::var_os(env) {
        let p = PathBuf::from(p);
        assert!(p.is_file(), "{env}={} is not a file ({name}, Debian package {package}): {how}", p.display());
        return p;
    }
    std::env::var_os("PATH")
        .and_then(|paths| std::env::split_paths(&paths).map(|d| d.join(name)).find(|p| p.is_file()))
        .unwrap_or_else(|| panic!("`{name}` (Debian package {package}) not found on PATH: {how}"))
}

fn browser_binaries() -> Option<(PathBuf, PathBuf)> {
    if std::env::var("INERTIA_CUBE_SKIP_BROWSER").is_ok_and(|v| v == "1") {
        eprintln!("\n*** SKIPPED: animation browser test (INERTIA_CUBE_SKIP_BROWSER=1); the page was NOT checked in a browser ***\n");
        return None;
    }
    let how = "install it with `sudo apt-get install -y chromium chromium-driver` (Debian), \
               point CHROMIUM / CHROMEDRIVER at the binaries, or set INERTIA_CUBE_SKIP_BROWSER=1 to skip this test";
    Some((find_binary("CHROMIUM", "chromium", "chromium", how), find_binary("CHROMEDRIVER", "chromedriver", "chromium-driver", how)))
}

/// chromedriver, its log, and one browser session.
struct Driver {
    child: Child,
    base: String,
    session: String,
    agent: ureq::Agent,
    log: PathBuf,
    profile: PathBuf,
}

impl Driver {
    fn start(chromedriver: &Path, chromium: &Path) -> Driver {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let profile = temp_dir("chromium-profile");
        let log = profile.with_extension("chromedriver.log");
        let child = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .arg(format!("--log-path={}", log.display()))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", chromedriver.display()));
        let agent = ureq::Agent::config_builder().http_status_as_error(false).timeout_global(Some(Duration::from_secs(90))).build().new_agent();
        let mut d = Driver { child, base: format!("http://127.0.0.1:{port}"), session: String::new(), agent, log, profile };
        let deadline = Instant::now() + Duration::from_secs(30);
        while !d.request("GET", "/status", None).is_ok_and(|v| v["value"]["ready"] == json!(true)) {
            if Instant::now() > deadline {
                d.fail("chromedriver did not become ready within 30 s");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:loggingPrefs": {"browser": "ALL"},
            "goog:chromeOptions": {
                "binary": chromium.to_string_lossy(),
                "args": [
                    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
                    "--force-device-scale-factor=1", "--window-size=1100,800",
                    format!("--user-data-dir={}", d.profile.display()),
                ]
            }
        }}});
        let v = d.call("POST", "/session", Some(caps));
        d.session = v["sessionId"].as_str().unwrap_or_else(|| d.fail(&format!("no session id in {v}"))).to_string();
        d
    }

    fn request(&self, method: &str, path: &str, body: Option<Value>) -> Result<Value, String> {
        let url = format!("{}{path}", self.base);
        let response = match (method, body) {
            ("GET", _) => self.agent.get(&url).call(),
            ("DELETE", _) => self.agent.delete(&url).call(),
            (_, b) => self.agent.post(&url).send_json(b.unwrap_or(json!({}))),
        };
        let mut response = response.map_err(|e| e.to_string())?;
        let status = response.status();
        let v: Value = response.body_mut().read_json().map_err(|e| e.to_string())?;
        if status != 200 {
            return Err(format!("HTTP {status}: {v}"));
        }
        Ok(v)
    }

    fn fail(&self, what: &str) -> ! {
        let log = std::fs::read_to_string(&self.log).unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(40).collect();
        panic!("{what}\n--- chromedriver log tail ({}) ---\n{}", self.log.display(), tail.into_iter().rev().collect::<Vec<_>>().join("\n"));
    }

    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        self.request(method, path, body).map(|v| v["value"].clone()).unwrap_or_else(|e| self.fail(&format!("WebDriver {method} {path}: {e}")))
    }

    fn navigate(&self, url: &str) {
        self.call("POST", &format!("/session/{}/url", self.session), Some(json!({ "url": url })));
    }

    fn script(&self, script: &str) -> Value {
        self.call("POST", &format!("/session/{}/execute/sync", self.session), Some(json!({ "script": script, "args": [] })))
    }

    fn screenshot(&self) -> Vec<u8> {
        let b64 = self.call("GET", &format!("/session/{}/screenshot", self.session), None);
        base64::engine::general_purpose::STANDARD.decode(b64.as_str().expect("screenshot is a base64 string")).unwrap()
    }

    /// The browser console (chromedriver's legacy log endpoint), if it answers.
    fn browser_log(&self) -> Option<Vec<Value>> {
        self.request("POST", &format!("/session/{}/se/log", self.session), Some(json!({"type": "browser"}))).ok().and_then(|v| v["value"].as_array().cloned())
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.request("DELETE", &format!("/session/{}", self.session), None);
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
        if !std::thread::panicking() {
            let _ = std::fs::remove_file(&self.log); // kept (and its tail printed) when the test fails
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Px {
    x: f64,
    y: f64,
}

fn px(v: &Value) -> Px {
    Px { x: v["x"].as_f64().unwrap(), y: v["y"].as_f64().unwrap() }
}

/// World points (x, y pairs) under the page's reported transform.
fn to_px(state: &Value, world: &[f64]) -> Vec<Px> {
    let scale = state["scale"].as_f64().unwrap();
    let o = px(&state["origin"]);
    world.chunks(2).map(|c| Px { x: o.x + scale * c[0], y: o.y - scale * c[1] }).collect()
}

/// The largest distance between drawn and expected points.
fn worst(drawn: &[Px], expected: &[Px]) -> f64 {
    assert_eq!(drawn.len(), expected.len());
    drawn.iter().zip(expected).map(|(d, e)| (d.x - e.x).hypot(d.y - e.y)).fold(0.0, f64::max)
}

/// The page's contacts and body outline against the model's geometry at `t`.
fn geometry_error(state: &Value, p: &ParamValues, frames: &Frames, t: f64, exact: bool) -> f64 {
    let (draw, points) = expected(p, frames, t, exact);
    let contacts: Vec<Px> = state["contacts"].as_array().unwrap().iter().map(px).collect();
    let body = p.model().drawing.iter().find(|s| s.name == "body").expect("the cube draws its body");
    let outline: Vec<Px> = state["shapes"][0]["points"].as_array().unwrap().iter().map(px).collect();
    worst(&contacts, &to_px(state, &points)).max(worst(&outline, &to_px(state, &draw[body.offset..body.offset + 2 * body.points])))
}

struct Image {
    width: usize,
    rgb: Vec<u8>,
    channels: usize,
}

impl Image {
    fn decode(png_bytes: &[u8]) -> Image {
        let mut decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
        decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        Image { width: info.width as usize, rgb: buf, channels: info.color_type.samples() }
    }

    fn pixel(&self, x: i64, y: i64) -> [u8; 3] {
        let i = (y as usize * self.width + x as usize) * self.channels;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

fn dist(a: [u8; 3], b: [u8; 3]) -> f64 {
    a.iter().zip(&b).map(|(&x, &y)| (x as f64 - y as f64).powi(2)).sum::<f64>().sqrt()
}

fn parse_hex(s: &str) -> [u8; 3] {
    let s = s.trim_start_matches('#');
    let h = |i: usize| u8::from_str_radix(&s[i..i + 2], 16).unwrap();
    [h(0), h(2), h(4)]
}

/// The body's corners measured in the screenshot itself, independently of
/// the page's own report: along each edge's outward normal, the outline's
/// outer boundary (sub-pixel, from the integrated stroke coverage) at five
/// places; a line fitted per edge; adjacent lines intersected; minus the
/// outline's half width (lineWidth 2). The largest distance to `expected`.
fn corners_in_screenshot(img: &Image, state: &Value, expected: &[Px]) -> f64 {
    let dpr = state["devicePixelRatio"].as_f64().unwrap();
    let (left, top) = (state["canvas"]["left"].as_f64().unwrap(), state["canvas"]["top"].as_f64().unwrap());
    let edge_rgb = parse_hex(state["colors"]["edge"].as_str().unwrap());
    let c = px(&state["centre"]);
    let sample = |x: f64, y: f64| -> [f64; 3] {
        // bilinear between pixel centres; (x, y) in canvas CSS px
        let (fx, fy) = ((left + x) * dpr - 0.5, (top + y) * dpr - 0.5);
        let (ix, iy) = (fx.floor(), fy.floor());
        let (wx, wy) = (fx - ix, fy - iy);
        let mut out = [0.0; 3];
        for (dx, dy, w) in [(0, 0, (1.0 - wx) * (1.0 - wy)), (1, 0, wx * (1.0 - wy)), (0, 1, (1.0 - wx) * wy), (1, 1, wx * wy)] {
            let p = img.pixel(ix as i64 + dx, iy as i64 + dy);
            for k in 0..3 {
                out[k] += w * p[k] as f64;
            }
        }
        out
    };
    let n_c = expected.len();
    let outer_line = |i: usize| -> ((f64, f64), (f64, f64), (f64, f64)) {
        let (p, q) = (&expected[i], &expected[(i + 1) % n_c]);
        let len = (q.x - p.x).hypot(q.y - p.y);
        let t = ((q.x - p.x) / len, (q.y - p.y) / len);
        let mut n = (t.1, -t.0);
        if ((p.x + q.x) / 2.0 - c.x) * n.0 + ((p.y + q.y) / 2.0 - c.y) * n.1 < 0.0 {
            n = (-n.0, -n.1); // outward: away from the centre
        }
        let (mut ss, mut oo) = (vec![], vec![]);
        for s in [0.3, 0.4, 0.5, 0.6, 0.7] {
            let base = (p.x + s * len * t.0, p.y + s * len * t.1);
            let outside = sample(base.0 + 4.5 * n.0, base.1 + 4.5 * n.1);
            let axis: Vec<f64> = (0..3).map(|k| edge_rgb[k] as f64 - outside[k]).collect();
            let norm2: f64 = axis.iter().map(|a| a * a).sum();
            let coverage = |o: f64| {
                let v = sample(base.0 + o * n.0, base.1 + o * n.1);
                (0..3).map(|k| (v[k] - outside[k]) * axis[k]).sum::<f64>() / norm2
            };
            let (a, b, steps) = (-0.5, 4.0, 90);
            let dh = (b - a) / steps as f64;
            let integral: f64 = (0..steps).map(|j| 0.5 * dh * (coverage(a + j as f64 * dh) + coverage(a + (j + 1) as f64 * dh))).sum();
            ss.push(s * len);
            oo.push(a + integral); // the outer boundary's offset from the expected edge
        }
        // least-squares line o(s) = o0 + o1 s
        let m = ss.len() as f64;
        let (sm, om) = (ss.iter().sum::<f64>() / m, oo.iter().sum::<f64>() / m);
        let o1 = ss.iter().zip(&oo).map(|(s, o)| (s - sm) * (o - om)).sum::<f64>() / ss.iter().map(|s| (s - sm).powi(2)).sum::<f64>();
        let o0 = om - o1 * sm;
        let a0 = (p.x + o0 * n.0, p.y + o0 * n.1);
        let a1 = (p.x + len * t.0 + (o0 + o1 * len) * n.0, p.y + len * t.1 + (o0 + o1 * len) * n.1);
        ((a0.0, a0.1), ((a1.0 - a0.0) / len, (a1.1 - a0.1) / len), n)
    };
    let lines: Vec<_> = (0..n_c).map(outer_line).collect();
    let mut err: f64 = 0.0;
    for i in 0..n_c {
        // corner i joins edge i-1 (ending at i) and edge i (starting at i)
        let ((p1, d1, n1), (p2, d2, n2)) = (lines[(i + n_c - 1) % n_c], lines[i]);
        let det = d1.0 * (-d2.1) - d1.1 * (-d2.0);
        let (rx, ry) = (p2.0 - p1.0, p2.1 - p1.1);
        let s1 = (rx * (-d2.1) - ry * (-d2.0)) / det;
        let hit = (p1.0 + s1 * d1.0, p1.1 + s1 * d1.1);
        let corner = Px { x: hit.0 - n1.0 - n2.0, y: hit.1 - n1.1 - n2.1 };
        let e = (corner.x - expected[i].x).hypot(corner.y - expected[i].y);
        eprintln!("  corner {i} in the screenshot: ({:8.3}, {:8.3}) px, expected ({:8.3}, {:8.3}) px, error {e:.3} px", corner.x, corner.y, expected[i].x, expected[i].y);
        err = err.max(e);
    }
    err
}

/// Of points just outside every circle's rim, (how many are in the brake's
/// colour, or red on a page without brakes; how many).
fn braked_rim(img: &Image, state: &Value) -> (usize, usize) {
    let (dpr, left, top) = (state["devicePixelRatio"].as_f64().unwrap(), state["canvas"]["left"].as_f64().unwrap(), state["canvas"]["top"].as_f64().unwrap());
    let red = parse_hex(state["colors"]["brake"].as_str().unwrap_or("#ff0000"));
    let circles: Vec<&Value> = state["shapes"].as_array().unwrap().iter().filter(|s| s["kind"] == "circle").collect();
    let rim = |c: &Value, a: f64| (px(&c["points"][0]), c["radius"].as_f64().unwrap() + 2.0, a);
    let points: Vec<_> = circles.iter().flat_map(|c| (0..12).map(move |j| rim(c, j as f64 * std::f64::consts::PI / 6.0 + 0.2))).collect();
    let hits = points.iter().filter(|(c, r, a)| dist(img.pixel(((left + c.x + r * a.cos()) * dpr) as i64, ((top + c.y + r * a.sin()) * dpr) as i64), red) < 40.0).count();
    (hits, points.len())
}

/// One model's page: geometry, wheel, screenshot, interpolation.
fn check_page(driver: &Driver, model: &'static ModelInfo, overrides: &[(&str, f64)], controls: bool, measure_edges: bool) {
    let dir = temp_dir(&format!("anim-{}", model.name));
    let p = write_run(&dir, model, overrides);
    let html = dir.join("anim.html");
    animate_run(&dir, &html, false).unwrap();
    let frames = read_trajectory_csv(model, &std::fs::read_to_string(dir.join("trajectory.csv")).unwrap()).unwrap();
    let url = format!("file://{}", html.canonicalize().unwrap().display());

    // 1. open paused at t = 1.25 (a knot)
    let t_check = 1.25;
    driver.navigate(&format!("{url}#t={t_check}&paused"));
    let state = driver.script("return window.cubeAnimation ? window.cubeAnimation.state() : {missing: window.cubeAnimationErrors || 'no error recorder'};");
    assert!(state.get("missing").is_none(), "window.cubeAnimation is missing; page errors: {}", state["missing"]);
    assert_eq!(state["errors"], json!([]), "JavaScript errors on the page");
    assert_eq!(state["playing"], json!(false), "#paused did not pause");
    assert_eq!(state["model"], json!(model.name));
    assert!((state["t"].as_f64().unwrap() - t_check).abs() < 1e-9, "page shows t = {}", state["t"]);
    let err_knot = geometry_error(&state, &p, &frames, t_check, false);
    let err_exact = geometry_error(&state, &p, &frames, t_check, true);
    // Every circle (the cube's wheel, the hopper's foot): where the model
    // puts it, its spoke at the model's angle (the cube's: theta + alpha).
    let (draw, _) = expected(&p, &frames, t_check, true);
    for shape in model.drawing.iter().filter(|s| s.kind == inertia_cube::runtime::ShapeKind::Circle) {
        let drawn = state["shapes"].as_array().unwrap().iter().find(|s| s["name"] == shape.name).unwrap();
        let angle = drawn["angle"].as_f64().unwrap();
        assert!((angle - draw[shape.offset + 3]).abs() < 1e-9, "{} spoke at {angle}, the model says {}", shape.name, draw[shape.offset + 3]);
        let centre = to_px(&state, &draw[shape.offset..shape.offset + 2])[0];
        let err = worst(&[px(&drawn["points"][0])], &[centre]);
        assert!(err < 1e-6, "{}: the {} is drawn {err} px from the model's", model.name, shape.name);
    }
    if model.name.starts_with("cube2d") {
        let wheel = state["shapes"].as_array().unwrap().iter().find(|s| s["name"] == "wheel").unwrap();
        assert!((wheel["angle"].as_f64().unwrap() - (theta_of(t_check) + alpha_of(t_check))).abs() < 1e-9, "the cube's wheel spoke is at theta + alpha");
    }
    let forces = state["forces"].as_array().unwrap();
    assert_eq!(forces.len(), model.dims.n_contacts, "contact-force arrows: {forces:?}");
    let (tip_a, a_px) = (px(&forces[0]["tip"]), px(&state["contacts"][0]));
    assert!(a_px.y - tip_a.y > 20.0, "the normal force at A should point up on the screen: A {a_px:?}, tip {tip_a:?}");

    // 2. screenshot: the body's centre (and just inside each corner) is drawn, just outside is not
    let png_bytes = driver.screenshot();
    let shot = Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join(format!("animation-test-{}.png", model.name));
    std::fs::create_dir_all(shot.parent().unwrap()).unwrap();
    std::fs::write(&shot, &png_bytes).unwrap();
    eprintln!("{}: screenshot {}", model.name, shot.display());
    let img = Image::decode(&png_bytes);
    let dpr = state["devicePixelRatio"].as_f64().unwrap();
    let (left, top) = (state["canvas"]["left"].as_f64().unwrap(), state["canvas"]["top"].as_f64().unwrap());
    let at = |q: &Px| img.pixel(((left + q.x) * dpr).floor() as i64, ((top + q.y) * dpr).floor() as i64);
    let color = |name: &str| parse_hex(state["colors"][name].as_str().unwrap());
    let (background, ground) = (color("background"), color("ground"));
    let sky = at(&Px { x: state["canvas"]["width"].as_f64().unwrap() - 4.0, y: 4.0 });
    assert!(dist(sky, background) <= 6.0, "the canvas's top-right corner {sky:?} is not the background {background:?}");
    let c = px(&state["centre"]);
    assert!(dist(at(&c), background) > 60.0, "the body's centre {c:?} looks like background: {:?}", at(&c));
    let outline: Vec<Px> = state["shapes"][0]["points"].as_array().unwrap().iter().map(px).collect();
    for (i, k) in outline.iter().enumerate() {
        let (dx, dy) = (c.x - k.x, c.y - k.y);
        let d = dx.hypot(dy);
        let inside = at(&Px { x: k.x + 3.0 * dx / d, y: k.y + 3.0 * dy / d });
        let outside = at(&Px { x: k.x - 5.0 * dx / d, y: k.y - 5.0 * dy / d });
        assert!(dist(inside, background) > 40.0 && dist(inside, ground) > 40.0, "corner {i}: 3 px inside is not drawn: {inside:?}");
        assert!(dist(outside, background) <= 6.0 || dist(outside, ground) <= 6.0, "corner {i}: 5 px outside is drawn: {outside:?}");
    }
    // At t = 1.25 a brake is on: every circle is drawn braked (with brakes).
    let braked = !model.brakes.is_empty();
    let (hits, n_rim) = braked_rim(&img, &state);
    assert!(if braked { hits + 2 >= n_rim } else { hits == 0 }, "{}: {hits} of {n_rim} rim points in the brake's colour", model.name);
    assert!(state["shapes"].as_array().unwrap().iter().all(|s| s["braked"].as_bool().unwrap_or(false) == (braked && s["kind"] == "circle")));
    let body = model.drawing.iter().find(|s| s.name == "body").unwrap();
    // The hopper's leg is drawn across its body's bottom edge: the edge fit
    // is for outlines that stand alone.
    let err_image = if measure_edges {
        let e = corners_in_screenshot(&img, &state, &to_px(&state, &draw[body.offset..body.offset + 2 * body.points]));
        assert!(e <= 1.5, "{}: the screenshot's corners are {e:.2} px from the model's geometry", model.name);
        e
    } else {
        f64::NAN
    };

    // 3. setTime between knots follows the interpolated rows, and the exact geometry
    let t_mid = 0.737;
    let state = driver.script(&format!("return window.cubeAnimation.setTime({t_mid});"));
    let err_mid = geometry_error(&state, &p, &frames, t_mid, false);
    let err_mid_exact = geometry_error(&state, &p, &frames, t_mid, true);
    assert_eq!(braked_rim(&Image::decode(&driver.screenshot()), &state).0, 0, "at t = {t_mid} the brake is off");
    assert!(state["shapes"].as_array().unwrap().iter().all(|s| s.get("braked").is_none()));
    eprintln!(
        "{}: pixel error vs the interpolated rows {err_knot:.2e} px at the knot, {err_mid:.2e} px between knots; \
         vs the exact geometry {err_exact:.2e} / {err_mid_exact:.2e} px; measured in the screenshot {err_image:.2} px",
        model.name
    );
    assert!(err_knot.max(err_mid) <= 1e-6, "drawn points are {} px from the model's geometry", err_knot.max(err_mid));
    assert!(err_exact.max(err_mid_exact) <= 1.5, "drawn points are off the exact geometry");

    // 4. the controls: speed and play advance the time, pause stops it.
    // Play from t = 0: the animation stops by itself at its end (2 s), and
    // on a loaded machine the wall time between the clicks can be well above
    // the sleep, so leave that much margin.
    if controls {
        driver.script("window.cubeAnimation.setTime(0); document.getElementById('speed').value = '2'; document.getElementById('speed').dispatchEvent(new Event('change')); document.getElementById('play').click(); return null;");
        std::thread::sleep(Duration::from_millis(300));
        let playing = driver.script("return window.cubeAnimation.state();");
        driver.script("document.getElementById('play').click(); return null;");
        assert_eq!(playing["playing"], json!(true));
        assert_eq!(playing["speed"].as_f64(), Some(2.0));
        assert!(playing["t"].as_f64().unwrap() > 0.1, "playing at 2x for 0.3 s moved the time only from 0 to {}", playing["t"]);
        assert_eq!(driver.script("return window.cubeAnimation.state();")["playing"], json!(false));
        let slid = driver.script("var s = document.getElementById('slider'); s.value = '0.5'; s.dispatchEvent(new Event('input')); return window.cubeAnimation.state();");
        assert!((slid["t"].as_f64().unwrap() - 0.5).abs() < 1e-9, "slider set t = {}", slid["t"]);
    }
    assert_eq!(driver.script("return window.cubeAnimation.errors();"), json!([]), "JavaScript errors on the page");
    if let Some(log) = driver.browser_log() {
        let severe: Vec<_> = log.iter().filter(|e| e["level"] == "SEVERE").collect();
        assert!(severe.is_empty(), "browser console errors: {severe:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn animation_in_a_real_browser() {
    let Some((chromium, chromedriver)) = browser_binaries() else { return };
    let driver = Driver::start(&chromedriver, &chromium);
    // The cube with a side the page must take from the run's problem.toml,
    // and the edit with the wheel off-centre, which must be drawn where it is.
    check_page(&driver, cube(), &[("L", 0.8)], true, true);
    check_page(&driver, inertia_cube::models::by_name("cube2d_offset").unwrap(), &[("e", 0.15)], false, true);
    // The rectangle, with a height of its own: its outline, not a square.
    check_page(&driver, inertia_cube::models::by_name("cube2d_rect").unwrap(), &[("H", 0.5)], false, true);
    // The brake: off, then on (the wheel drawn braked).
    check_page(&driver, inertia_cube::models::by_name("cube2d_brake").unwrap(), &[], false, true);
    // A second robot: its body box, leg and foot.
    check_page(&driver, inertia_cube::models::by_name("hopper2d").unwrap(), &[], false, false);
}
