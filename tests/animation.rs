//! `cube animate`: the HTML animation, checked in a real browser.
//!
//! The browser test drives Debian's `chromium` through `chromedriver`'s
//! WebDriver HTTP API (a small std::net client below), loads the generated
//! page from a file:// URL opened paused at a chosen time, and checks the
//! page's errors, the drawn corner pixels against the CSV's geometry and a
//! screenshot (decoded by the small PNG/inflate reader below) at the cube.
//!
//! Needs `apt-get install -y chromium chromium-driver`; without them the test
//! fails, unless `INERTIA_CUBE_SKIP_BROWSER=1` (then it prints a skip line).
//! `CHROMIUM` / `CHROMEDRIVER` may name the binaries.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use inertia_cube::animate::{animate_run, read_trajectory_csv};
use serde_json::{json, Value};

// ---------------------------------------------------------------- test data

/// Side length written to the run's problem.toml (not the default 1.0, so the
/// test sees that the page uses it).
const SIDE: f64 = 0.8;
/// Corner A stays at (PIVOT_X, 0) while the cube rotates about it.
const PIVOT_X: f64 = 0.3;
const H: f64 = 0.05;
const ROWS: usize = 41;

fn theta_of(t: f64) -> f64 {
    0.1 + 0.5 * t
}
fn alpha_of(t: f64) -> f64 {
    3.0 * t * t
}

/// Centre of the cube rotated by `theta` about corner A = (PIVOT_X, 0).
fn centre(theta: f64) -> (f64, f64) {
    let a = SIDE / 2.0;
    let (s, c) = theta.sin_cos();
    (PIVOT_X + c * a - s * a, s * a + c * a)
}

fn world_corners(x: f64, y: f64, theta: f64, side: f64) -> [(f64, f64); 4] {
    let a = side / 2.0;
    let (s, c) = theta.sin_cos();
    [(-a, -a), (a, -a), (a, a), (-a, a)].map(|(bx, by)| (x + c * bx - s * by, y + s * bx + c * by))
}

/// A trajectory-optimizer-like CSV: the 18 leading columns, an extra column,
/// and empty u / forces in the last row.
fn synthetic_csv() -> String {
    let mut out = String::from("t,x,y,theta,alpha,xd,yd,thetad,alphad,u,lt_A,ln_A,lt_B,ln_B,lt_C,ln_C,lt_D,ln_D,solve_seconds\n");
    let a = SIDE / 2.0;
    for k in 0..ROWS {
        let t = k as f64 * H;
        let th = theta_of(t);
        let (x, y) = centre(th);
        let thd = 0.5;
        // d/dt of the centre: thd * dR/dtheta * (a, a)
        let (s, c) = th.sin_cos();
        let (xd, yd) = (thd * (-s * a - c * a), thd * (c * a - s * a));
        let mut row = vec![t, x, y, th, alpha_of(t), xd, yd, thd, 6.0 * t];
        let last = k + 1 == ROWS;
        let fields: Vec<String> = if last {
            row.iter().map(|v| format!("{v:.17e}")).chain(std::iter::repeat(String::new()).take(10)).collect()
        } else {
            row.push(0.5 - 0.2 * t); // u
            row.extend([0.6 + 0.3 * t, 9.81 - 2.0 * t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
            row.iter().map(|v| format!("{v:.17e}")).collect()
        };
        out += &fields.join(",");
        out += if last { "\n" } else { ",1.0e-3\n" }; // the last row's solve_seconds is among the 10 empty fields
    }
    out
}

/// Linear interpolation of (x, y, theta, alpha) at `t`, as the page does.
fn interpolate(csv: &str, t: f64) -> [f64; 4] {
    let f = read_trajectory_csv(csv).unwrap();
    let n = f.t.len();
    let t = t.clamp(f.t[0], f.t[n - 1]);
    let k = (0..n - 1).rev().find(|&k| f.t[k] <= t).unwrap_or(0);
    let w = ((t - f.t[k]) / (f.t[k + 1] - f.t[k])).clamp(0.0, 1.0);
    let mut q = [0.0; 4];
    for (i, v) in q.iter_mut().enumerate() {
        *v = f.q[k][i] + w * (f.q[k + 1][i] - f.q[k][i]);
    }
    q
}

fn temp_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
    let dir = std::env::temp_dir().join(format!("inertia-cube-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_run(dir: &Path) {
    std::fs::write(dir.join("trajectory.csv"), synthetic_csv()).unwrap();
    std::fs::write(dir.join("problem.toml"), format!("problem = \"swing-up\"\n\n[params]\nL = {SIDE}\n")).unwrap();
}

// ------------------------------------------------------- tests without browser

#[test]
fn csv_reader_is_tolerant_and_names_lines() {
    let f = read_trajectory_csv(&synthetic_csv()).unwrap();
    assert_eq!(f.t.len(), ROWS);
    assert!(f.u[ROWS - 1].is_none() && f.forces[ROWS - 1].is_none());
    assert!(f.forces[0].is_some());
    // columns by name, in any order, blank and comment lines, CRLF
    let f = read_trajectory_csv("# run\r\nalpha,theta,t,y,x\r\n\r\n0,0.1,0,0.5,0\r\n1,0.2,0.1,0.5,0\r\n").unwrap();
    assert_eq!(f.q[1], [0.0, 0.5, 0.2, 1.0]);
    assert!(f.forces.iter().all(Option::is_none));

    let err = read_trajectory_csv("t,x,y,theta,alpha\n0,0,0.5,0,0\n0.1,0,abc,0,0\n").unwrap_err();
    assert!(err.contains("line 3") && err.contains("\"y\""), "{err}");
    let err = read_trajectory_csv("t,x,y,theta\n0,0,0.5,0\n").unwrap_err();
    assert!(err.contains("line 1") && err.contains("alpha"), "{err}");
    let err = read_trajectory_csv("t,x,y,theta,alpha\n0,0,0.5,0,0\n0.1,0,0.5,,0\n").unwrap_err();
    assert!(err.contains("line 3") && err.contains("theta"), "{err}");
    let err = read_trajectory_csv("t,x,y,theta,alpha\n0.2,0,0.5,0,0\n0.1,0,0.5,0,0\n").unwrap_err();
    assert!(err.contains("line 3"), "{err}");
    let err = read_trajectory_csv("t,x,y,theta,alpha,lt_A,ln_A\n0,0,0.5,0,0,1,\n").unwrap_err();
    assert!(err.contains("line 2") && err.contains("ln_A"), "{err}");
    assert!(read_trajectory_csv("").is_err());
}

#[test]
fn page_is_self_contained() {
    let dir = temp_dir("anim-page");
    write_run(&dir);
    let out = dir.join("sub").join("anim.html");
    animate_run(&dir, &out, false).unwrap();
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    for needle in ["<canvas", "id=\"play\"", "id=\"slider\"", "id=\"speed\"", "window.cubeAnimation", "\"L\":0.8"] {
        assert!(html.contains(needle), "page lacks {needle}");
    }
    for remote in ["http://", "https://", "<link", "src=\""] {
        assert!(!html.contains(remote), "page refers to something outside itself: {remote}");
    }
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

/// A minimal HTTP/1.1 JSON client for chromedriver on 127.0.0.1.
fn http(port: u16, method: &str, path: &str, body: Option<&Value>) -> Result<(u16, Value), String> {
    let mut stream = TcpStream::connect(("127.0.0.1", port)).map_err(|e| format!("connect: {e}"))?;
    stream.set_read_timeout(Some(Duration::from_secs(90))).unwrap();
    let body = body.map(|b| b.to_string()).unwrap_or_default();
    let request = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json; charset=utf-8\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    stream.write_all(request.as_bytes()).map_err(|e| format!("send: {e}"))?;
    let mut raw = vec![];
    let mut buf = [0u8; 65536];
    let (head_end, content_length) = loop {
        let n = stream.read(&mut buf).map_err(|e| format!("receive: {e}"))?;
        if n == 0 {
            return Err("connection closed before the response headers".into());
        }
        raw.extend_from_slice(&buf[..n]);
        if let Some(i) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&raw[..i]).to_ascii_lowercase();
            let cl = head.lines().find_map(|l| l.strip_prefix("content-length:").map(|v| v.trim().parse::<usize>().ok())).flatten();
            break (i + 4, cl);
        }
    };
    let head = String::from_utf8_lossy(&raw[..head_end]).to_string();
    loop {
        if content_length.is_some_and(|cl| raw.len() - head_end >= cl) {
            break;
        }
        let n = stream.read(&mut buf).map_err(|e| format!("receive: {e}"))?;
        if n == 0 {
            break;
        }
        raw.extend_from_slice(&buf[..n]);
    }
    let mut body = raw[head_end..].to_vec();
    if head.to_ascii_lowercase().contains("transfer-encoding: chunked") {
        body = dechunk(&body)?;
    }
    let status: u16 = head.split_whitespace().nth(1).and_then(|s| s.parse().ok()).ok_or_else(|| format!("bad status line: {head}"))?;
    let value: Value = serde_json::from_slice(&body).map_err(|e| format!("bad JSON from chromedriver ({e}): {}", String::from_utf8_lossy(&body)))?;
    Ok((status, value))
}

fn dechunk(mut data: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = vec![];
    loop {
        let eol = data.windows(2).position(|w| w == b"\r\n").ok_or("bad chunk")?;
        let size = usize::from_str_radix(String::from_utf8_lossy(&data[..eol]).split(';').next().unwrap().trim(), 16).map_err(|e| e.to_string())?;
        data = &data[eol + 2..];
        if size == 0 {
            return Ok(out);
        }
        out.extend_from_slice(data.get(..size).ok_or("short chunk")?);
        data = data.get(size + 2..).ok_or("short chunk")?;
    }
}

struct Driver {
    child: Child,
    port: u16,
    session: Option<String>,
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
        let mut d = Driver { child, port, session: None, log, profile };
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Ok((200, v)) = http(port, "GET", "/status", None) {
                if v["value"]["ready"].as_bool() == Some(true) {
                    break;
                }
            }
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
        let v = d.call("POST", "/session", Some(&caps));
        d.session = Some(v["sessionId"].as_str().unwrap_or_else(|| d.fail(&format!("no session id in {v}"))).to_string());
        d
    }

    fn fail(&self, what: &str) -> ! {
        let log = std::fs::read_to_string(&self.log).unwrap_or_default();
        let tail: String = log.lines().rev().take(40).collect::<Vec<_>>().into_iter().rev().collect::<Vec<_>>().join("\n");
        panic!("{what}\n--- chromedriver log tail ({}) ---\n{tail}", self.log.display());
    }

    fn call(&self, method: &str, path: &str, body: Option<&Value>) -> Value {
        match http(self.port, method, path, body) {
            Ok((200, v)) => v["value"].clone(),
            Ok((status, v)) => self.fail(&format!("WebDriver {method} {path}: HTTP {status}: {v}")),
            Err(e) => self.fail(&format!("WebDriver {method} {path}: {e}")),
        }
    }

    fn session_path(&self, tail: &str) -> String {
        format!("/session/{}{tail}", self.session.as_ref().unwrap())
    }

    fn navigate(&self, url: &str) {
        self.call("POST", &self.session_path("/url"), Some(&json!({ "url": url })));
    }

    fn script(&self, script: &str) -> Value {
        self.call("POST", &self.session_path("/execute/sync"), Some(&json!({ "script": script, "args": [] })))
    }

    fn screenshot(&self) -> Vec<u8> {
        let b64 = self.call("GET", &self.session_path("/screenshot"), None);
        base64_decode(b64.as_str().expect("screenshot is a base64 string"))
    }

    /// The browser console (chromedriver's legacy log endpoint), if it answers.
    fn browser_log(&self) -> Option<Vec<Value>> {
        match http(self.port, "POST", &self.session_path("/se/log"), Some(&json!({"type": "browser"}))) {
            Ok((200, v)) => v["value"].as_array().cloned(),
            _ => None,
        }
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        if let Some(s) = self.session.take() {
            let _ = http(self.port, "DELETE", &format!("/session/{s}"), None);
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
        if !std::thread::panicking() {
            let _ = std::fs::remove_file(&self.log); // kept (and its tail printed) when the test fails
        }
    }
}

fn browser_binaries() -> Option<(PathBuf, PathBuf)> {
    let skip = std::env::var("INERTIA_CUBE_SKIP_BROWSER").is_ok_and(|v| v == "1");
    if skip {
        eprintln!("\n*** SKIPPED: animation browser test (INERTIA_CUBE_SKIP_BROWSER=1); the page was NOT checked in a browser ***\n");
        return None;
    }
    let how = "install it with `sudo apt-get install -y chromium chromium-driver` (Debian), \
               point CHROMIUM / CHROMEDRIVER at the binaries, or set INERTIA_CUBE_SKIP_BROWSER=1 to skip this test";
    let chromium = find_binary("CHROMIUM", "chromium", "chromium", how);
    let driver = find_binary("CHROMEDRIVER", "chromedriver", "chromium-driver", how);
    Some((chromium, driver))
}

#[derive(Debug)]
struct Px {
    x: f64,
    y: f64,
}

fn px(v: &Value) -> Px {
    Px { x: v["x"].as_f64().unwrap(), y: v["y"].as_f64().unwrap() }
}

/// Expected drawn corners (CSS px in the canvas) of state `q` under the
/// page's reported transform, and the largest distance to the drawn ones.
fn corner_error(state: &Value, q: [f64; 4]) -> f64 {
    let scale = state["scale"].as_f64().unwrap();
    let origin = px(&state["origin"]);
    let l = state["L"].as_f64().unwrap();
    assert!((l - SIDE).abs() < 1e-12, "page uses L = {l}, the run's problem.toml says {SIDE}");
    let drawn = state["corners"].as_array().unwrap();
    assert_eq!(drawn.len(), 4);
    let mut worst: f64 = 0.0;
    for (i, (wx, wy)) in world_corners(q[0], q[1], q[2], SIDE).iter().enumerate() {
        let (ex, ey) = (origin.x + scale * wx, origin.y - scale * wy);
        let d = px(&drawn[i]);
        let err = (d.x - ex).hypot(d.y - ey);
        eprintln!("  corner {}: drawn ({:8.3}, {:8.3}) px, expected ({:8.3}, {:8.3}) px, error {:.2e} px", ["A", "B", "C", "D"][i], d.x, d.y, ex, ey, err);
        worst = worst.max(err);
    }
    worst
}

#[test]
fn animation_in_a_real_browser() {
    let Some((chromium, chromedriver)) = browser_binaries() else { return };
    let dir = temp_dir("anim-browser");
    write_run(&dir);
    let html = dir.join("anim.html");
    animate_run(&dir, &html, false).unwrap();
    let csv = synthetic_csv();
    let url = format!("file://{}", html.canonicalize().unwrap().display());

    let driver = Driver::start(&chromedriver, &chromium);

    // 1. open paused at t = 1.25 (a knot)
    let t_check = 1.25;
    driver.navigate(&format!("{url}#t={t_check}&paused"));
    let state = driver.script("return window.cubeAnimation ? window.cubeAnimation.state() : {missing: window.cubeAnimationErrors || 'no error recorder'};");
    assert!(state.get("missing").is_none(), "window.cubeAnimation is missing; page errors: {}", state["missing"]);
    let errors = state["errors"].as_array().unwrap();
    assert!(errors.is_empty(), "JavaScript errors on the page: {errors:?}");
    assert_eq!(state["playing"], json!(false), "#paused did not pause");
    let t_shown = state["t"].as_f64().unwrap();
    assert!((t_shown - t_check).abs() < 1e-9, "page shows t = {t_shown}, asked for {t_check}");
    eprintln!("paused at t = {t_shown}:");
    let err_knot = corner_error(&state, interpolate(&csv, t_check));
    // the CSV's geometry itself: corner A is the pivot
    let exact = [centre(theta_of(t_check)).0, centre(theta_of(t_check)).1, theta_of(t_check), alpha_of(t_check)];
    let err_exact = corner_error(&state, exact);
    let wheel = state["wheelAngle"].as_f64().unwrap();
    assert!((wheel - (theta_of(t_check) + alpha_of(t_check))).abs() < 1e-9, "wheel marker at {wheel}, expected theta + alpha");
    let forces = state["forces"].as_array().unwrap();
    assert_eq!(forces.len(), 4, "contact-force arrows: {forces:?}");
    let tip_a = px(&forces[0]["tip"]);
    let a_px = px(&state["corners"][0]);
    assert!(a_px.y - tip_a.y > 20.0, "the normal force at A should point up on the screen: A {a_px:?}, tip {tip_a:?}");

    // 2. screenshot: the cube's centre (and just inside each corner) is drawn, just outside is not
    let png = driver.screenshot();
    let shot_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join("animation-test.png");
    std::fs::create_dir_all(shot_path.parent().unwrap()).unwrap();
    std::fs::write(&shot_path, &png).unwrap();
    eprintln!("screenshot: {}", shot_path.display());
    let img = decode_png(&png).unwrap_or_else(|e| panic!("cannot decode the screenshot {}: {e}", shot_path.display()));
    let dpr = state["devicePixelRatio"].as_f64().unwrap();
    let left = state["canvas"]["left"].as_f64().unwrap();
    let top = state["canvas"]["top"].as_f64().unwrap();
    // the screenshot pixel covering canvas point p (CSS px from the drawing area's top-left)
    let at = |p: &Px| img.pixel(((left + p.x) * dpr).floor() as i64, ((top + p.y) * dpr).floor() as i64);
    let color = |name: &str| parse_hex(state["colors"][name].as_str().unwrap());
    let background = color("background");
    let ground = color("ground");
    let sky = at(&Px { x: state["canvas"]["width"].as_f64().unwrap() - 4.0, y: 4.0 });
    assert!(dist(sky, background) <= 6.0, "the canvas's top-right corner {sky:?} is not the background {background:?}");
    let c = px(&state["centre"]);
    let centre_pixel = at(&c);
    eprintln!("pixel at the cube's centre {centre_pixel:?}, background {background:?}");
    assert!(dist(centre_pixel, background) > 60.0, "the cube's centre {c:?} looks like background: {centre_pixel:?}");
    for (i, corner) in state["corners"].as_array().unwrap().iter().enumerate() {
        let k = px(corner);
        let (dx, dy) = (c.x - k.x, c.y - k.y);
        let d = dx.hypot(dy);
        let inside = at(&Px { x: k.x + 3.0 * dx / d, y: k.y + 3.0 * dy / d });
        let outside = at(&Px { x: k.x - 5.0 * dx / d, y: k.y - 5.0 * dy / d });
        assert!(dist(inside, background) > 40.0 && dist(inside, ground) > 40.0, "corner {i}: 3 px inside is not drawn: {inside:?}");
        assert!(dist(outside, background) <= 6.0 || dist(outside, ground) <= 6.0, "corner {i}: 5 px outside is drawn: {outside:?}");
    }

    // the corners measured in the screenshot itself, independently of the
    // page's own report: along each edge's outward normal, the outline's
    // outer boundary (sub-pixel, from the integrated stroke coverage) at five
    // places; a line fitted per edge; adjacent lines intersected; minus the
    // outline's half width (lineWidth 2)
    let edge_rgb = color("edge");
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
    let drawn_corners: Vec<Px> = state["corners"].as_array().unwrap().iter().map(px).collect();
    // world corners under the page's transform: what the test expects
    let q_knot = interpolate(&csv, t_check);
    let scale = state["scale"].as_f64().unwrap();
    let origin = px(&state["origin"]);
    let expected: Vec<Px> = world_corners(q_knot[0], q_knot[1], q_knot[2], SIDE)
        .iter()
        .map(|(x, y)| Px { x: origin.x + scale * x, y: origin.y - scale * y })
        .collect();
    // outer line of edge i (from corner i to i+1): a point on it and its unit normal
    let outer_line = |i: usize| -> ((f64, f64), (f64, f64), (f64, f64)) {
        let (p, q) = (&expected[i], &expected[(i + 1) % 4]);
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
        let d = ((a1.0 - a0.0) / len, (a1.1 - a0.1) / len);
        (a0, d, n)
    };
    let lines: Vec<_> = (0..4).map(outer_line).collect();
    let mut err_image: f64 = 0.0;
    for i in 0..4 {
        // corner i joins edge i-1 (ending at i) and edge i (starting at i)
        let ((p1, d1, n1), (p2, d2, n2)) = (lines[(i + 3) % 4], lines[i]);
        let det = d1.0 * (-d2.1) - d1.1 * (-d2.0);
        let (rx, ry) = (p2.0 - p1.0, p2.1 - p1.1);
        let s1 = (rx * (-d2.1) - ry * (-d2.0)) / det;
        let hit = (p1.0 + s1 * d1.0, p1.1 + s1 * d1.1);
        let corner = Px { x: hit.0 - n1.0 - n2.0, y: hit.1 - n1.1 - n2.1 };
        let e = (corner.x - expected[i].x).hypot(corner.y - expected[i].y);
        let e_drawn = (drawn_corners[i].x - expected[i].x).hypot(drawn_corners[i].y - expected[i].y);
        eprintln!(
            "  corner {} in the screenshot: ({:8.3}, {:8.3}) px, expected ({:8.3}, {:8.3}) px, error {e:.3} px (reported by the page: {e_drawn:.1e} px)",
            ["A", "B", "C", "D"][i], corner.x, corner.y, expected[i].x, expected[i].y
        );
        err_image = err_image.max(e);
    }
    assert!(err_image <= 1.5, "the screenshot's corners are {err_image:.2} px from the CSV's geometry");

    // 3. setTime between knots follows the interpolated CSV
    let t_mid = 0.737;
    let state = driver.script(&format!("return window.cubeAnimation.setTime({t_mid});"));
    eprintln!("setTime({t_mid}):");
    let err_mid = corner_error(&state, interpolate(&csv, t_mid));
    let err_mid_exact = corner_error(&state, [centre(theta_of(t_mid)).0, centre(theta_of(t_mid)).1, theta_of(t_mid), 0.0]);

    // 4. the controls: speed and play advance the time, pause stops it.
    // Play from t = 0: the animation stops by itself at its end (2 s), and
    // on a loaded machine the wall time between the clicks can be well above
    // the sleep, so leave that much margin.
    driver.script("window.cubeAnimation.setTime(0); document.getElementById('speed').value = '2'; document.getElementById('speed').dispatchEvent(new Event('change')); document.getElementById('play').click(); return null;");
    std::thread::sleep(Duration::from_millis(300));
    let playing = driver.script("return window.cubeAnimation.state();");
    driver.script("document.getElementById('play').click(); return null;");
    let t_play = playing["t"].as_f64().unwrap();
    assert_eq!(playing["playing"], json!(true));
    assert_eq!(playing["speed"].as_f64(), Some(2.0));
    assert!(t_play > 0.1, "playing at 2x for 0.3 s moved the time only from 0 to {t_play}");
    let paused = driver.script("return window.cubeAnimation.state();");
    assert_eq!(paused["playing"], json!(false));
    // the slider drives the time
    let slid = driver.script("var s = document.getElementById('slider'); s.value = '0.5'; s.dispatchEvent(new Event('input')); return window.cubeAnimation.state();");
    assert!((slid["t"].as_f64().unwrap() - 0.5).abs() < 1e-9, "slider set t = {}", slid["t"]);

    let errors = driver.script("return window.cubeAnimation.errors();");
    assert_eq!(errors, json!([]), "JavaScript errors on the page");
    if let Some(log) = driver.browser_log() {
        let severe: Vec<_> = log.iter().filter(|e| e["level"] == "SEVERE").collect();
        assert!(severe.is_empty(), "browser console errors: {severe:?}");
    }

    let worst = err_knot.max(err_mid);
    eprintln!(
        "corner pixel error vs the interpolated CSV: {err_knot:.2e} px at the knot, {err_mid:.2e} px between knots; \
         vs the exact rotation: {err_exact:.2e} / {err_mid_exact:.2e} px; measured in the screenshot: {err_image:.2} px"
    );
    assert!(worst <= 1.5, "drawn corners are {worst} px from the CSV's geometry");
    assert!(err_exact.max(err_mid_exact) <= 1.5, "drawn corners are off the exact rotation about A");
    drop(driver);
    let _ = std::fs::remove_dir_all(&dir);
}

// ------------------------------------------------------- PNG decoding (tests)

fn dist(a: [u8; 3], b: [u8; 3]) -> f64 {
    a.iter().zip(&b).map(|(&x, &y)| (x as f64 - y as f64).powi(2)).sum::<f64>().sqrt()
}

fn parse_hex(s: &str) -> [u8; 3] {
    let s = s.trim_start_matches('#');
    let h = |i: usize| u8::from_str_radix(&s[i..i + 2], 16).unwrap();
    [h(0), h(2), h(4)]
}

fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' | b'-' => 62,
        b'/' | b'_' => 63,
        _ => panic!("bad base64 byte {c}"),
    } as u32;
    let bytes: Vec<u8> = s.bytes().filter(|b| !b.is_ascii_whitespace() && *b != b'=').collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, &b) in chunk.iter().enumerate() {
            acc |= val(b) << (18 - 6 * i);
        }
        out.extend_from_slice(&acc.to_be_bytes()[1..chunk.len()]);
    }
    out
}

struct Image {
    width: usize,
    height: usize,
    channels: usize,
    data: Vec<u8>,
}

impl Image {
    fn pixel(&self, x: i64, y: i64) -> [u8; 3] {
        assert!(x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height, "pixel ({x}, {y}) outside the {}x{} screenshot", self.width, self.height);
        let i = (y as usize * self.width + x as usize) * self.channels;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

/// 8-bit RGB / RGBA, non-interlaced PNG (what Chromium writes).
fn decode_png(png: &[u8]) -> Result<Image, String> {
    if png.get(..8) != Some(&[137, 80, 78, 71, 13, 10, 26, 10][..]) {
        return Err("not a PNG".into());
    }
    let (mut pos, mut idat, mut ihdr) = (8, vec![], None);
    while pos + 8 <= png.len() {
        let len = u32::from_be_bytes(png[pos..pos + 4].try_into().unwrap()) as usize;
        let kind = &png[pos + 4..pos + 8];
        let data = png.get(pos + 8..pos + 8 + len).ok_or("truncated chunk")?;
        match kind {
            b"IHDR" => ihdr = Some(data.to_vec()),
            b"IDAT" => idat.extend_from_slice(data),
            b"IEND" => break,
            _ => {}
        }
        pos += 12 + len;
    }
    let h = ihdr.ok_or("no IHDR")?;
    let width = u32::from_be_bytes(h[0..4].try_into().unwrap()) as usize;
    let height = u32::from_be_bytes(h[4..8].try_into().unwrap()) as usize;
    let channels = match (h[8], h[9], h[12]) {
        (8, 2, 0) => 3,
        (8, 6, 0) => 4,
        other => return Err(format!("unsupported PNG (bit depth, colour type, interlace) = {other:?}")),
    };
    if idat.len() < 2 || idat[0] & 0x0f != 8 {
        return Err("IDAT is not zlib/deflate".into());
    }
    let raw = inflate(&idat[2..])?;
    let stride = width * channels;
    if raw.len() < height * (stride + 1) {
        return Err(format!("image data too short: {} < {}", raw.len(), height * (stride + 1)));
    }
    let mut data = vec![0u8; height * stride];
    for y in 0..height {
        let filter = raw[y * (stride + 1)];
        let line = &raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)];
        for x in 0..stride {
            let a = if x >= channels { data[y * stride + x - channels] as i32 } else { 0 };
            let b = if y > 0 { data[(y - 1) * stride + x] as i32 } else { 0 };
            let c = if y > 0 && x >= channels { data[(y - 1) * stride + x - channels] as i32 } else { 0 };
            let predict = match filter {
                0 => 0,
                1 => a,
                2 => b,
                3 => (a + b) / 2,
                4 => {
                    let p = a + b - c;
                    let (pa, pb, pc) = ((p - a).abs(), (p - b).abs(), (p - c).abs());
                    if pa <= pb && pa <= pc { a } else if pb <= pc { b } else { c }
                }
                f => return Err(format!("bad PNG filter {f} in row {y}")),
            };
            data[y * stride + x] = (line[x] as i32 + predict) as u8;
        }
    }
    Ok(Image { width, height, channels, data })
}

struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    acc: u32,
    n: u32,
}

impl Bits<'_> {
    fn bits(&mut self, need: u32) -> Result<u32, String> {
        while self.n < need {
            let byte = *self.data.get(self.pos).ok_or("deflate stream ends early")? as u32;
            self.pos += 1;
            self.acc |= byte << self.n;
            self.n += 8;
        }
        let v = self.acc & ((1u32 << need) - 1);
        self.acc >>= need;
        self.n -= need;
        Ok(v)
    }
}

struct Huffman {
    count: [u16; 16],
    symbol: Vec<u16>,
}

impl Huffman {
    fn new(lengths: &[u8]) -> Huffman {
        let mut count = [0u16; 16];
        for &l in lengths {
            count[l as usize] += 1;
        }
        count[0] = 0;
        let mut offs = [0u16; 16];
        for l in 1..15 {
            offs[l + 1] = offs[l] + count[l];
        }
        let mut symbol = vec![0u16; lengths.len()];
        for (s, &l) in lengths.iter().enumerate() {
            if l != 0 {
                symbol[offs[l as usize] as usize] = s as u16;
                offs[l as usize] += 1;
            }
        }
        Huffman { count, symbol }
    }

    fn decode(&self, b: &mut Bits) -> Result<u16, String> {
        let (mut code, mut first, mut index) = (0i32, 0i32, 0i32);
        for len in 1..16 {
            code |= b.bits(1)? as i32;
            let count = self.count[len] as i32;
            if code - count < first {
                return Ok(self.symbol[(index + code - first) as usize]);
            }
            index += count;
            first = (first + count) << 1;
            code <<= 1;
        }
        Err("bad Huffman code".into())
    }
}

/// Raw DEFLATE (RFC 1951), after the puff reference decoder.
fn inflate(data: &[u8]) -> Result<Vec<u8>, String> {
    const LBASE: [u16; 29] = [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258];
    const LEXT: [u8; 29] = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0];
    const DBASE: [u16; 30] = [1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577];
    const DEXT: [u8; 30] = [0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13];
    const ORDER: [usize; 19] = [16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15];
    let mut b = Bits { data, pos: 0, acc: 0, n: 0 };
    let mut out: Vec<u8> = vec![];
    loop {
        let last = b.bits(1)?;
        match b.bits(2)? {
            0 => {
                b.acc = 0;
                b.n = 0;
                let hdr = data.get(b.pos..b.pos + 4).ok_or("truncated stored block")?;
                let len = u16::from_le_bytes([hdr[0], hdr[1]]) as usize;
                b.pos += 4;
                out.extend_from_slice(data.get(b.pos..b.pos + len).ok_or("truncated stored block")?);
                b.pos += len;
            }
            kind @ (1 | 2) => {
                let (lit, dist) = if kind == 1 {
                    let mut l = [8u8; 288];
                    l[144..256].fill(9);
                    l[256..280].fill(7);
                    (Huffman::new(&l), Huffman::new(&[5u8; 30]))
                } else {
                    let nlen = b.bits(5)? as usize + 257;
                    let ndist = b.bits(5)? as usize + 1;
                    let ncode = b.bits(4)? as usize + 4;
                    let mut cl = [0u8; 19];
                    for &o in &ORDER[..ncode] {
                        cl[o] = b.bits(3)? as u8;
                    }
                    let clh = Huffman::new(&cl);
                    let mut lengths = vec![];
                    while lengths.len() < nlen + ndist {
                        let sym = clh.decode(&mut b)?;
                        let (value, repeat) = match sym {
                            0..=15 => (sym as u8, 1),
                            16 => (*lengths.last().ok_or("repeat with no previous length")?, 3 + b.bits(2)?),
                            17 => (0, 3 + b.bits(3)?),
                            _ => (0, 11 + b.bits(7)?),
                        };
                        lengths.extend(std::iter::repeat(value).take(repeat as usize));
                    }
                    if lengths.len() != nlen + ndist {
                        return Err("code lengths overrun".into());
                    }
                    (Huffman::new(&lengths[..nlen]), Huffman::new(&lengths[nlen..]))
                };
                loop {
                    let sym = lit.decode(&mut b)? as usize;
                    if sym < 256 {
                        out.push(sym as u8);
                    } else if sym == 256 {
                        break;
                    } else {
                        let s = sym - 257;
                        if s >= 29 {
                            return Err("bad length symbol".into());
                        }
                        let len = LBASE[s] as usize + b.bits(LEXT[s] as u32)? as usize;
                        let d = dist.decode(&mut b)? as usize;
                        if d >= 30 {
                            return Err("bad distance symbol".into());
                        }
                        let back = DBASE[d] as usize + b.bits(DEXT[d] as u32)? as usize;
                        if back > out.len() {
                            return Err("distance too far back".into());
                        }
                        let start = out.len() - back;
                        for i in 0..len {
                            out.push(out[start + i]);
                        }
                    }
                }
            }
            _ => return Err("bad block type 3".into()),
        }
        if last == 1 {
            return Ok(out);
        }
    }
}
