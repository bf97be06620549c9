//! `cube animate`: a self-contained HTML animation of a trajectory.
//!
//! [`animate_run`] reads a run folder (or a `trajectory.csv` directly),
//! embeds the trajectory as JSON in a single HTML page and writes it
//! atomically. The page needs no network: one canvas shows the ground, the
//! cube (from `x, y, theta`), the wheel with a spoke at its absolute angle
//! `theta + alpha`, the world-frame contact forces `(lt, ln)` of every corner
//! as arrows scaled to their magnitude, and the time; below it are
//! play/pause, a time slider and a speed control.
//!
//! For tests and scripting the page exposes
//! `window.cubeAnimation = { setTime(t), state(), play(), pause(), errors() }`;
//! `state()` returns the time shown and the drawn canvas pixel positions of
//! the four corners (CSS pixels from the canvas's top-left corner) with the
//! world-to-pixel transform (`px = origin.x + scale * x`,
//! `py = origin.y - scale * y`). The URL fragment `#t=1.25&paused` opens it
//! paused at t = 1.25 s (`speed=2` sets the speed). JavaScript errors
//! (`window.onerror`, unhandled rejections, `console.error`) are collected in
//! `window.cubeAnimationErrors`.

use std::path::{Path, PathBuf};

use cube_runtime::csv_table::CsvTable;

/// The columns the animation reads; any other column is ignored.
const STATE_COLUMNS: [&str; 5] = ["t", "x", "y", "theta", "alpha"];
const FORCE_COLUMNS: [&str; 8] = ["lt_A", "ln_A", "lt_B", "ln_B", "lt_C", "ln_C", "lt_D", "ln_D"];

/// A trajectory as the animation needs it: one entry per CSV row.
#[derive(Debug, Clone, PartialEq)]
pub struct Frames {
    pub t: Vec<f64>,
    /// `(x, y, theta, alpha)` per row.
    pub q: Vec<[f64; 4]>,
    /// Torque of the interval starting at the row (None where empty).
    pub u: Vec<Option<f64>>,
    /// World-frame `(lt, ln)` per corner A..D of the interval starting at the row.
    pub forces: Vec<Option<[f64; 8]>>,
}

/// Reads a `trajectory.csv` (trajectory-optimizer or closed-loop run).
///
/// Columns are found by name in the header (see [`CsvTable`]), so extra
/// columns (slacks, `solve_seconds`, ...) in any position are ignored.
/// `t, x, y, theta, alpha` are required and finite in every row, with `t`
/// non-decreasing; `u` and the eight force columns may be empty (the last
/// row of a run leaves them empty) or absent, but a row gives all eight
/// forces or none. Errors name the 1-based line.
pub fn read_trajectory_csv(text: &str) -> Result<Frames, String> {
    let table = CsvTable::parse(text)?;
    let state_idx = table.require(&STATE_COLUMNS)?;
    let u_idx = table.index("u");
    let force_idx: Vec<Option<usize>> = FORCE_COLUMNS.iter().map(|n| table.index(n)).collect();
    let mut frames = Frames { t: vec![], q: vec![], u: vec![], forces: vec![] };
    for (row, &line_no) in table.row_lines.iter().enumerate() {
        let finite = |i: usize| -> Result<Option<f64>, String> {
            match table.values[i][row] {
                Some(v) if !v.is_finite() => Err(format!("line {line_no}: column {:?} is not finite ({v})", table.columns[i])),
                v => Ok(v),
            }
        };
        let mut s = [0.0; 5];
        for (k, &i) in state_idx.iter().enumerate() {
            s[k] = finite(i)?.ok_or_else(|| format!("line {line_no}: column {:?} is empty", table.columns[i]))?;
        }
        if let Some(&prev) = frames.t.last() {
            if s[0] < prev {
                return Err(format!("line {line_no}: time {} is before the previous row's {prev}", s[0]));
            }
        }
        let u = u_idx.map(finite).transpose()?.flatten();
        let mut f = [0.0; 8];
        let mut missing = vec![];
        for (k, idx) in force_idx.iter().enumerate() {
            match idx.map(finite).transpose()?.flatten() {
                Some(v) => f[k] = v,
                None => missing.push(FORCE_COLUMNS[k]),
            }
        }
        let forces = match missing.len() {
            0 => Some(f),
            8 => None,
            _ => return Err(format!("line {line_no}: some contact forces are given but {} missing", missing.join(", "))),
        };
        frames.t.push(s[0]);
        frames.q.push([s[1], s[2], s[3], s[4]]);
        frames.u.push(u);
        frames.forces.push(forces);
    }
    Ok(frames)
}

/// The side length of the run's cube: `params.L` of `problem.toml`
/// (trajectory optimizer) or `plant_params.L` / `model_params.L` of
/// `config.toml` (closed loop) in `dir`, else 1.0.
pub fn side_length(dir: &Path) -> Result<f64, String> {
    for (file, tables) in [("problem.toml", &["params"][..]), ("config.toml", &["plant_params", "params", "model_params"][..])] {
        let path = dir.join(file);
        let Ok(text) = std::fs::read_to_string(&path) else { continue };
        let value: toml::Table = text.parse().map_err(|e| format!("{}: {e}", path.display()))?;
        for table in tables {
            if let Some(l) = value.get(*table).and_then(|t| t.get("L")) {
                let l = l
                    .as_float()
                    .or_else(|| l.as_integer().map(|i| i as f64))
                    .ok_or_else(|| format!("{}: {table}.L is not a number", path.display()))?;
                if !(l.is_finite() && l > 0.0) {
                    return Err(format!("{}: {table}.L = {l} is not a positive length", path.display()));
                }
                return Ok(l);
            }
        }
    }
    Ok(1.0)
}

/// Writes the HTML animation of `input` (a run folder holding
/// `trajectory.csv`, or a CSV file; the side length comes from the folder's
/// `problem.toml` / `config.toml`) to `out_html`, atomically.
/// An existing file is only replaced when this project wrote it (or
/// `overwrite`), see [`cube_runtime::run_folder::write_owned_file`].
pub fn animate_run(input: &Path, out_html: &Path, overwrite: bool) -> Result<(), String> {
    cube_runtime::run_folder::check_owned_file(out_html, overwrite).map_err(|e| e.to_string())?;
    let (csv_path, dir): (PathBuf, PathBuf) = if input.is_dir() {
        (input.join("trajectory.csv"), input.to_path_buf())
    } else {
        let parent = input.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        (input.to_path_buf(), parent.to_path_buf())
    };
    let text = std::fs::read_to_string(&csv_path).map_err(|e| format!("cannot read {}: {e}", csv_path.display()))?;
    let frames = read_trajectory_csv(&text).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let l = side_length(&dir)?;
    let title = run_title(input);
    let html = render_html(&frames, l, &title);
    cube_runtime::run_folder::write_owned_file(out_html, html.as_bytes(), overwrite).map_err(|e| e.to_string())
}

fn run_title(input: &Path) -> String {
    let name = |p: &Path| p.file_name().map(|s| s.to_string_lossy().into_owned());
    if input.is_dir() {
        name(input).unwrap_or_else(|| input.display().to_string())
    } else {
        match (input.parent().and_then(name), name(input)) {
            (Some(dir), Some(file)) => format!("{dir}/{file}"),
            _ => input.display().to_string(),
        }
    }
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The page: data as JSON in a `<script type="application/json">`, made
/// safe for embedding (`<`, `>`, `&` escaped as `\u00XX`, valid in JSON).
pub fn render_html(frames: &Frames, side_length: f64, title: &str) -> String {
    let column = |k: usize| frames.q.iter().map(|q| q[k]).collect::<Vec<f64>>();
    let data = serde_json::json!({
        "title": title,
        "L": side_length,
        "t": frames.t,
        "x": column(0),
        "y": column(1),
        "theta": column(2),
        "alpha": column(3),
        "u": frames.u,
        "f": frames.forces,
    });
    let json = serde_json::to_string(&data)
        .expect("finite numbers serialize")
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026");
    PAGE.replace("__TITLE__", &html_escape(title)).replace("__DATA__", &json)
}

const PAGE: &str = r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>cube animation: __TITLE__</title>
<script>
(function () {
  var errors = window.cubeAnimationErrors = [];
  window.onerror = function (message, source, line, column) {
    errors.push(String(message) + (source ? " (" + source + ":" + line + ":" + column + ")" : ""));
    return false;
  };
  window.addEventListener("unhandledrejection", function (e) { errors.push("unhandled rejection: " + String(e.reason)); });
  var consoleError = console.error;
  console.error = function () {
    errors.push("console.error: " + Array.prototype.map.call(arguments, String).join(" "));
    return consoleError.apply(console, arguments);
  };
})();
</script>
<style>
  body { font-family: sans-serif; margin: 12px; background: #ffffff; color: #222; }
  h1 { font-size: 16px; margin: 0 0 8px 0; font-weight: normal; }
  canvas { display: block; border: 1px solid #999; }
  #controls { margin-top: 8px; display: flex; align-items: center; gap: 12px; width: 962px; }
  #slider { flex: 1; }
  #clock { font-family: monospace; min-width: 15em; }
  #legend { font-size: 13px; color: #555; margin-top: 6px; }
</style>
</head>
<body>
<h1>cube animation: __TITLE__</h1>
<canvas id="view"></canvas>
<div id="controls">
  <button id="play" type="button">Play</button>
  <input id="slider" type="range" min="0" max="1" step="any" value="0" aria-label="time">
  <span id="clock"></span>
  <label>speed <select id="speed">
    <option value="0.1">0.1x</option><option value="0.25">0.25x</option><option value="0.5">0.5x</option>
    <option value="1" selected>1x</option><option value="2">2x</option><option value="4">4x</option><option value="10">10x</option>
  </select></label>
</div>
<div id="legend"></div>
<script id="cube-data" type="application/json">__DATA__</script>
<script>
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("cube-data").textContent);
  var n = D.t.length, L = D.L, a = L / 2;
  var BODY = [[-a, -a], [a, -a], [a, a], [-a, a]], NAMES = ["A", "B", "C", "D"];
  var COLORS = { background: "#eef3fa", ground: "#cdbf9f", groundLine: "#5b4a2c", cube: "#6f98cf", edge: "#1f3550",
                 wheel: "#f2c14e", spoke: "#b3261e", force: "#1b8a3a", text: "#222222" };
  var CW = 960, CH = 540;
  var WHEEL_RADIUS = 0.3 * L;
  var canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
  var dpr = window.devicePixelRatio || 1;
  canvas.style.width = CW + "px";
  canvas.style.height = CH + "px";
  canvas.width = Math.round(CW * dpr);
  canvas.height = Math.round(CH * dpr);

  function corners(x, y, th) {
    var c = Math.cos(th), s = Math.sin(th);
    return BODY.map(function (b) { return [x + c * b[0] - s * b[1], y + s * b[0] + c * b[1]]; });
  }

  // Arrow scale: the largest force of the run is drawn 0.8 L long.
  var fmax = 0;
  D.f.forEach(function (f) {
    if (!f) return;
    for (var i = 0; i < 4; i++) fmax = Math.max(fmax, Math.hypot(f[2 * i], f[2 * i + 1]));
  });
  var forceScale = fmax > 0 ? 0.8 * L / fmax : 0; // world length per newton

  // A fixed view holding every corner, wheel and arrow tip of the run and the ground.
  var xmin = Infinity, xmax = -Infinity, ymin = 0, ymax = -Infinity;
  function grow(x, y) { xmin = Math.min(xmin, x); xmax = Math.max(xmax, x); ymin = Math.min(ymin, y); ymax = Math.max(ymax, y); }
  for (var k = 0; k < n; k++) {
    var cs = corners(D.x[k], D.y[k], D.theta[k]);
    for (var i = 0; i < 4; i++) {
      grow(cs[i][0], cs[i][1]);
      var f = D.f[k];
      if (f) grow(cs[i][0] + forceScale * f[2 * i], cs[i][1] + forceScale * f[2 * i + 1]);
    }
  }
  var pad = 0.25 * L;
  xmin -= pad; xmax += pad; ymax += pad; ymin -= 0.35 * L;
  var scale = Math.min(CW / (xmax - xmin), CH / (ymax - ymin));
  var ox = CW / 2 - scale * (xmin + xmax) / 2, oy = CH / 2 + scale * (ymin + ymax) / 2;
  function P(x, y) { return [ox + scale * x, oy - scale * y]; }

  var t0 = D.t[0], t1 = D.t[n - 1];
  function sample(t) {
    t = Math.min(Math.max(t, t0), t1);
    if (n === 1) return { t: t, k: 0, w: 0, x: D.x[0], y: D.y[0], theta: D.theta[0], alpha: D.alpha[0], u: D.u[0], f: D.f[0] };
    var lo = 0, hi = n - 2; // the interval [t_k, t_k+1] holding t
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (D.t[mid] <= t) lo = mid; else hi = mid - 1; }
    var dt = D.t[lo + 1] - D.t[lo];
    var w = dt > 0 ? Math.min(Math.max((t - D.t[lo]) / dt, 0), 1) : 0;
    function lerp(v) { return v[lo] + w * (v[lo + 1] - v[lo]); }
    // u and forces belong to the interval starting at knot k.
    return { t: t, k: lo, w: w, x: lerp(D.x), y: lerp(D.y), theta: lerp(D.theta), alpha: lerp(D.alpha), u: D.u[lo], f: D.f[lo] };
  }

  function arrow(x0, y0, x1, y1) {
    var dx = x1 - x0, dy = y1 - y0, len = Math.hypot(dx, dy);
    if (len < 1) return;
    var head = Math.min(10, 0.4 * len), ux = dx / len, uy = dy / len;
    ctx.beginPath();
    ctx.moveTo(x0, y0);
    ctx.lineTo(x1 - ux * head * 0.8, y1 - uy * head * 0.8);
    ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(x1, y1);
    ctx.lineTo(x1 - ux * head - uy * head * 0.45, y1 - uy * head + ux * head * 0.45);
    ctx.lineTo(x1 - ux * head + uy * head * 0.45, y1 - uy * head - ux * head * 0.45);
    ctx.closePath();
    ctx.fill();
  }

  var drawn = null;
  function draw(s) {
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = COLORS.background;
    ctx.fillRect(0, 0, CW, CH);
    var g = P(0, 0)[1];
    ctx.fillStyle = COLORS.ground;
    ctx.fillRect(0, g, CW, CH - g);
    ctx.strokeStyle = COLORS.groundLine;
    ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(0, g); ctx.lineTo(CW, g); ctx.stroke();

    // cube
    var cw = corners(s.x, s.y, s.theta), cp = cw.map(function (c) { return P(c[0], c[1]); });
    ctx.beginPath();
    ctx.moveTo(cp[0][0], cp[0][1]);
    for (var i = 1; i < 4; i++) ctx.lineTo(cp[i][0], cp[i][1]);
    ctx.closePath();
    ctx.fillStyle = COLORS.cube;
    ctx.fill();
    ctx.strokeStyle = COLORS.edge;
    ctx.lineWidth = 2;
    ctx.lineJoin = "miter";
    ctx.stroke();

    // wheel, its spoke at the absolute angle theta + alpha
    var c = P(s.x, s.y), r = WHEEL_RADIUS * scale, phi = s.theta + s.alpha;
    ctx.beginPath(); ctx.arc(c[0], c[1], r, 0, 2 * Math.PI);
    ctx.fillStyle = COLORS.wheel; ctx.fill();
    ctx.strokeStyle = COLORS.edge; ctx.lineWidth = 1.5; ctx.stroke();
    for (var j = 1; j < 4; j++) { // thin spokes at 90 degrees
      var pj = phi + j * Math.PI / 2;
      ctx.beginPath(); ctx.moveTo(c[0], c[1]); ctx.lineTo(c[0] + r * Math.cos(pj), c[1] - r * Math.sin(pj));
      ctx.strokeStyle = COLORS.edge; ctx.lineWidth = 1; ctx.stroke();
    }
    var mx = c[0] + r * Math.cos(phi), my = c[1] - r * Math.sin(phi);
    ctx.beginPath(); ctx.moveTo(c[0], c[1]); ctx.lineTo(mx, my);
    ctx.strokeStyle = COLORS.spoke; ctx.lineWidth = 3; ctx.stroke();
    ctx.beginPath(); ctx.arc(mx, my, Math.max(3, 0.12 * r), 0, 2 * Math.PI); ctx.fillStyle = COLORS.spoke; ctx.fill();
    ctx.beginPath(); ctx.arc(c[0], c[1], Math.max(2.5, 0.08 * r), 0, 2 * Math.PI); ctx.fillStyle = COLORS.edge; ctx.fill();

    // corner labels, inside the cube next to the diagonal (a pivot's force arrow runs along it)
    ctx.fillStyle = COLORS.text;
    ctx.font = "bold 13px sans-serif";
    ctx.textAlign = "center"; ctx.textBaseline = "middle";
    for (var i = 0; i < 4; i++) {
      var dx = c[0] - cp[i][0], dy = c[1] - cp[i][1], d = Math.hypot(dx, dy) || 1;
      ctx.fillText(NAMES[i], cp[i][0] + 20 * dx / d + 8 * dy / d, cp[i][1] + 20 * dy / d - 8 * dx / d);
    }

    // contact forces: world-frame (lt, ln) at each corner, tail at the corner
    var shownForces = [];
    if (s.f) {
      ctx.strokeStyle = COLORS.force; ctx.fillStyle = COLORS.force; ctx.lineWidth = 2.5;
      for (var i = 0; i < 4; i++) {
        var lt = s.f[2 * i], ln = s.f[2 * i + 1];
        var tip = [cp[i][0] + forceScale * scale * lt, cp[i][1] - forceScale * scale * ln];
        arrow(cp[i][0], cp[i][1], tip[0], tip[1]);
        shownForces.push({ name: NAMES[i], lt: lt, ln: ln, tip: { x: tip[0], y: tip[1] } });
      }
    }

    // time and torque
    ctx.textAlign = "left"; ctx.textBaseline = "alphabetic";
    ctx.font = "16px monospace"; ctx.fillStyle = COLORS.text;
    ctx.fillText("t = " + s.t.toFixed(3) + " s", 12, 24);
    ctx.font = "13px monospace";
    ctx.fillText("u = " + (s.u === null || s.u === undefined ? "-" : s.u.toFixed(3) + " N m"), 12, 44);

    drawn = {
      t: s.t, k: s.k, w: s.w,
      corners: cp.map(function (p, i) { return { name: NAMES[i], x: p[0], y: p[1] }; }),
      centre: { x: c[0], y: c[1] },
      wheelAngle: phi, wheelMarker: { x: mx, y: my },
      forces: shownForces
    };
  }

  var slider = document.getElementById("slider"), playButton = document.getElementById("play");
  var speedSelect = document.getElementById("speed"), clock = document.getElementById("clock");
  slider.min = String(t0); slider.max = String(t1);
  document.getElementById("legend").textContent =
    "side L = " + L + "; " + n + " rows, t = " + t0.toFixed(3) + " .. " + t1.toFixed(3) + " s; " +
    (forceScale > 0 ? "green arrows: contact forces at the corners, an arrow of length L is " + (L / forceScale).toPrecision(3) + " N; " : "no contact forces in the file; ") +
    "red spoke: the wheel's absolute angle theta + alpha. Keys: space play/pause, arrows step.";

  var current = t0, playing = false, lastFrame = null, speed = 1;
  function show(t) {
    var s = sample(t);
    current = s.t;
    draw(s);
    slider.value = String(current);
    clock.textContent = "t = " + current.toFixed(3) + " / " + t1.toFixed(3) + " s";
  }
  function tick(now) {
    if (!playing) return;
    if (lastFrame !== null) {
      var next = current + speed * (now - lastFrame) / 1000;
      if (next >= t1) { show(t1); pause(); return; }
      show(next);
    }
    lastFrame = now;
    requestAnimationFrame(tick);
  }
  function play() {
    if (playing) return;
    if (current >= t1) show(t0);
    playing = true; lastFrame = null; playButton.textContent = "Pause";
    requestAnimationFrame(tick);
  }
  function pause() { playing = false; lastFrame = null; playButton.textContent = "Play"; }
  function setSpeed(v) {
    speed = v > 0 && isFinite(v) ? v : 1;
    var best = null;
    Array.prototype.forEach.call(speedSelect.options, function (o) { if (Number(o.value) === speed) best = o; });
    if (!best) { best = document.createElement("option"); best.value = String(speed); best.textContent = speed + "x"; speedSelect.appendChild(best); }
    speedSelect.value = best.value;
  }

  playButton.addEventListener("click", function () { if (playing) pause(); else play(); });
  slider.addEventListener("input", function () { pause(); show(Number(slider.value)); });
  speedSelect.addEventListener("change", function () { setSpeed(Number(speedSelect.value)); });
  document.addEventListener("keydown", function (e) {
    if (e.target === slider && e.key !== " ") return;
    var step = n > 1 ? (t1 - t0) / (n - 1) : 0;
    if (e.key === " ") { e.preventDefault(); if (playing) pause(); else play(); }
    else if (e.key === "ArrowRight") { pause(); show(current + step); }
    else if (e.key === "ArrowLeft") { pause(); show(current - step); }
  });

  window.cubeAnimation = {
    setTime: function (t) { pause(); show(Number(t)); return this.state(); },
    state: function () {
      var rect = canvas.getBoundingClientRect();
      return {
        t: drawn.t, k: drawn.k, w: drawn.w, playing: playing, speed: speed,
        corners: drawn.corners, centre: drawn.centre, wheelAngle: drawn.wheelAngle, wheelMarker: drawn.wheelMarker,
        forces: drawn.forces, forceScale: forceScale,
        scale: scale, origin: { x: ox, y: oy }, L: L,
        // left/top: the drawing area's top-left in the viewport (CSS px, inside the border)
        canvas: { left: rect.left + canvas.clientLeft, top: rect.top + canvas.clientTop, width: CW, height: CH,
                  pixelWidth: canvas.width, pixelHeight: canvas.height },
        devicePixelRatio: dpr, colors: COLORS, t0: t0, t1: t1, rows: n,
        errors: window.cubeAnimationErrors.slice()
      };
    },
    play: play, pause: pause, setSpeed: setSpeed,
    errors: function () { return window.cubeAnimationErrors.slice(); }
  };

  // #t=1.25&paused&speed=2
  var startAt = t0, startPaused = false;
  location.hash.replace(/^#/, "").split("&").forEach(function (part) {
    var kv = part.split("="), key = decodeURIComponent(kv[0] || ""), value = kv.length > 1 ? decodeURIComponent(kv[1]) : "";
    if (key === "t" && value !== "" && isFinite(Number(value))) startAt = Number(value);
    else if (key === "paused") startPaused = true;
    else if (key === "speed" && isFinite(Number(value))) setSpeed(Number(value));
  });
  show(startAt);
  if (!startPaused) play();
})();
</script>
</body>
</html>
"##;
