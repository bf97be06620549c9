//! `cube animate`: a self-contained HTML animation of a trajectory of any
//! model, drawn from the model's own geometry.
//!
//! [`animate_run`] reads a run folder (or a `trajectory.csv` directly),
//! finds the run's model and parameters ([`crate::run_info`]), evaluates the
//! model's generated `drawing` function (its outline, wheels, legs: the
//! manifest's `drawing`) and `contact_points` at every row, and embeds the
//! result as JSON in a single HTML page, written atomically. The page needs
//! no network: one canvas shows the ground, the model's shapes (a circle
//! with a spoke at its angle, so a spinning wheel shows), the world-frame
//! contact forces `(lt, ln)` of every contact as arrows scaled to their
//! magnitude, and the time; below it are play/pause, a time slider and a
//! speed control.
//!
//! A model with brakes (`ModelInfo::brakes`) gets the brakes' input indices
//! in the data (`brakes`) and [`BRAKE_JS`] in the page: on every frame where
//! a brake input is nonzero (|u| > 1e-6: the optimizer's brake torque, or
//! the closed loop's commanded capacity), every circle of the drawing is drawn
//! braked (a thick rim in `colors.brake` and a "brake" label; `state()`
//! reports the circle with `braked: true`) and the readout of the inputs marks
//! each brake "brake on" / "brake off". A model without brakes gets neither
//! (its page is as it was).
//!
//! For tests and scripting the page exposes
//! `window.cubeAnimation = { setTime(t), state(), play(), pause(), errors() }`;
//! `state()` returns the time shown, the drawn canvas pixel positions of
//! every contact and of every shape's points (CSS pixels from the canvas's
//! top-left corner) and the world-to-pixel transform (`px = origin.x +
//! scale * x`, `py = origin.y - scale * y`). The URL fragment
//! `#t=1.25&paused` opens it paused at t = 1.25 s (`speed=2` sets the
//! speed). JavaScript errors (`window.onerror`, unhandled rejections,
//! `console.error`) are collected in `window.cubeAnimationErrors`.

use std::path::{Path, PathBuf};

use cube_runtime::csv_table::{CsvError, CsvTable};
use cube_runtime::trajectory::TrajectoryRows;
use cube_runtime::{ModelInfo, ParamValues, ShapeKind};

/// A trajectory as the animation needs it: one entry per CSV row.
#[derive(Debug, Clone, PartialEq)]
pub struct Frames {
    pub t: Vec<f64>,
    /// The coordinates per row.
    pub q: Vec<Vec<f64>>,
    /// Inputs of the interval starting at the row (None where empty).
    pub u: Vec<Option<Vec<f64>>>,
    /// World-frame `(lt, ln)` per contact of the interval starting at the row.
    pub forces: Vec<Option<Vec<f64>>>,
}

/// Reads a `trajectory.csv` of `model` (trajectory-optimizer or closed-loop run).
///
/// The runtime's reader ([`TrajectoryRows`]) finds the columns by name in
/// the header, so extra columns (slacks, velocities, `solve_seconds`, ...)
/// in any position are ignored. `t` and the coordinates are required and
/// finite in every row, with `t` non-decreasing; inputs and forces may be
/// empty (the last row of a run leaves them empty) or absent, but a row
/// gives all of them or none. Errors name the 1-based line.
pub fn read_trajectory_csv(model: &ModelInfo, text: &str) -> Result<Frames, CsvError> {
    to_frames(TrajectoryRows::read(model, text)?)
}

fn to_frames(rows: TrajectoryRows) -> Result<Frames, CsvError> {
    // Only the animation needs time to run forwards without the uniform grid
    // of a transcription (a closed-loop run's rows need not be on one).
    if let Some(k) = (1..rows.t.len()).find(|&k| rows.t[k] < rows.t[k - 1]) {
        return Err(CsvError::at(rows.lines[k], format!("time {} is before the previous row's {}", rows.t[k], rows.t[k - 1])));
    }
    Ok(Frames { t: rows.t, q: rows.coordinates, u: rows.inputs, forces: rows.forces })
}

/// Writes the HTML animation of `input` (a run folder holding
/// `trajectory.csv`, or a CSV file; the model and its parameters come from
/// the folder's `problem.toml` / `config.toml`) to `out_html`, atomically.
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
    let text = cube_runtime::input::read_text(&csv_path, cube_runtime::input::MAX_TRAJECTORY_BYTES)?;
    let table = CsvTable::parse(&text).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let (model, params) = crate::run_info::model_of_run(&dir, &table.columns)?;
    let frames = TrajectoryRows::from_table(model, &table).and_then(to_frames).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let title = run_title(input);
    let html = render_html(&params, &frames, &title)?;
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

/// The model's drawing and contact points at every row (the page
/// interpolates them linearly between rows).
pub fn geometry(params: &ParamValues, frames: &Frames) -> Result<(Vec<Vec<f64>>, Vec<Vec<f64>>), String> {
    let model = params.model();
    let p = params.as_slice();
    let mut points = model.evaluator("contact_points").map_err(|e| e.to_string())?;
    let mut drawing = if model.drawing.is_empty() { None } else { Some(model.evaluator("drawing").map_err(|e| e.to_string())?) };
    let n_draw: usize = model.drawing.iter().map(|s| s.len()).sum();
    let mut draw_rows = vec![];
    let mut point_rows = vec![];
    for q in &frames.q {
        let mut pts = vec![0.0; 2 * model.dims.n_contacts];
        points.eval(&[q, p], &mut [&mut pts]).map_err(|e| e.to_string())?;
        point_rows.push(pts);
        let mut d = vec![0.0; n_draw];
        if let Some(ev) = drawing.as_mut() {
            ev.eval(&[q, p], &mut [&mut d]).map_err(|e| e.to_string())?;
        }
        draw_rows.push(d);
    }
    Ok((draw_rows, point_rows))
}

/// The page: data as JSON in a `<script type="application/json">`, made
/// safe for embedding (`<`, `>`, `&` escaped as `\u00XX`, valid in JSON).
pub fn render_html(params: &ParamValues, frames: &Frames, title: &str) -> Result<String, String> {
    let model = params.model();
    let (draw, points) = geometry(params, frames)?;
    if draw.iter().chain(&points).flatten().any(|v| !v.is_finite()) {
        return Err("the model's drawing is not finite at some row".into());
    }
    // The size of the drawing at the first row: arrows and margins scale with it.
    let extent = |vals: &[f64]| {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for c in vals.chunks(2) {
            for k in 0..c.len() {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
        }
        (hi[0] - lo[0]).max(hi[1] - lo[1])
    };
    // Contacts alone can be one point (a foot): the drawing counts too.
    let drawn_points: Vec<f64> = model
        .drawing
        .iter()
        .filter(|s| s.kind != ShapeKind::Circle)
        .flat_map(|s| draw[0][s.offset..s.offset + 2 * s.points].iter().copied())
        .collect();
    let size = extent(&points[0]).max(extent(&drawn_points)).max(1e-3);
    let shapes: Vec<serde_json::Value> = model
        .drawing
        .iter()
        .map(|s| {
            let kind = match s.kind {
                ShapeKind::Polygon => "polygon",
                ShapeKind::Line => "line",
                ShapeKind::Circle => "circle",
            };
            serde_json::json!({"name": s.name, "kind": kind, "points": s.points, "offset": s.offset})
        })
        .collect();
    let mut data = serde_json::json!({
        "title": title,
        "model": model.name,
        "size": size,
        "t": frames.t,
        "shapes": shapes,
        "draw": draw,
        "contacts": model.contact_names,
        "points": points,
        "inputs": model.input_names,
        "u": frames.u,
        "f": frames.forces,
    });
    let brake_js = if model.brakes.is_empty() {
        ""
    } else {
        data["brakes"] = model.brakes.iter().map(|b| b.input).collect();
        BRAKE_JS
    };
    let json = serde_json::to_string(&data)
        .map_err(|e| e.to_string())?
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026");
    Ok(PAGE.replace("__BRAKES__\n", brake_js).replace("__TITLE__", &html_escape(title)).replace("__DATA__", &json))
}

/// The page's code for models with brakes (in place of `__BRAKES__`): wraps
/// `draw` to draw the braked circles over the frame and mark the brakes in
/// the readout of the inputs.
pub const BRAKE_JS: &str = r##"  // Brakes: on a frame where a brake input is nonzero, every circle gets a
  // thick rim and a "brake" label; the readout says which brakes are on.
  COLORS.brake = "#e8101c";
  var BRAKES = D.brakes, drawUnbraked = draw;
  function braking(s, i) { return !!s.u && Math.abs(s.u[i]) > 1e-6; }
  document.getElementById("legend").textContent += " Red rim and \"brake\": a brake (" +
    BRAKES.map(function (i) { return D.inputs[i]; }).join(", ") + ") is on.";
  draw = function (s) {
    drawUnbraked(s);
    ctx.font = "13px monospace"; ctx.textAlign = "left"; ctx.textBaseline = "alphabetic";
    BRAKES.forEach(function (i) {
      var shown = D.inputs[i] + " = " + (s.u ? s.u[i].toFixed(3) : "-");
      ctx.fillStyle = braking(s, i) ? COLORS.brake : "#777777";
      ctx.fillText(braking(s, i) ? "brake on" : "brake off", 22 + ctx.measureText(shown).width, 44 + 18 * i);
    });
    if (!BRAKES.some(function (i) { return braking(s, i); })) return;
    drawn.shapes.forEach(function (sh) {
      if (sh.kind !== "circle") return;
      var c = sh.points[0];
      ctx.beginPath(); ctx.arc(c.x, c.y, sh.radius + 2, 0, 2 * Math.PI);
      ctx.strokeStyle = COLORS.brake; ctx.lineWidth = 5; ctx.stroke();
      ctx.font = "bold 12px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "bottom";
      ctx.fillStyle = COLORS.brake; ctx.fillText("brake", c.x, c.y - sh.radius - 6);
      sh.braked = true;
    });
  };
"##;

const PAGE: &str = r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="generator" content="inertia-cube animate">
<title>animation: __TITLE__</title>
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
<h1>animation: __TITLE__</h1>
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
  var n = D.t.length, L = D.size, NAMES = D.contacts, nc = NAMES.length;
  var COLORS = { background: "#eef3fa", ground: "#cdbf9f", groundLine: "#5b4a2c", cube: "#6f98cf", edge: "#1f3550",
                 wheel: "#f2c14e", spoke: "#b3261e", force: "#1b8a3a", text: "#222222" };
  var CW = 960, CH = 540;
  var canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
  var dpr = window.devicePixelRatio || 1;
  canvas.style.width = CW + "px";
  canvas.style.height = CH + "px";
  canvas.width = Math.round(CW * dpr);
  canvas.height = Math.round(CH * dpr);

  // Arrow scale: the largest force of the run is drawn 0.8 size long.
  var fmax = 0;
  D.f.forEach(function (f) {
    if (!f) return;
    for (var i = 0; i < nc; i++) fmax = Math.max(fmax, Math.hypot(f[2 * i], f[2 * i + 1]));
  });
  var forceScale = fmax > 0 ? 0.8 * L / fmax : 0; // world length per newton

  // A fixed view holding every shape, contact and arrow tip of the run and the ground.
  var xmin = Infinity, xmax = -Infinity, ymin = 0, ymax = -Infinity;
  function grow(x, y) { xmin = Math.min(xmin, x); xmax = Math.max(xmax, x); ymin = Math.min(ymin, y); ymax = Math.max(ymax, y); }
  for (var k = 0; k < n; k++) {
    var p = D.points[k], d = D.draw[k], f = D.f[k];
    for (var i = 0; i < nc; i++) {
      grow(p[2 * i], p[2 * i + 1]);
      if (f) grow(p[2 * i] + forceScale * f[2 * i], p[2 * i + 1] + forceScale * f[2 * i + 1]);
    }
    D.shapes.forEach(function (s) {
      for (var j = 0; j < s.points; j++) {
        var x = d[s.offset + 2 * j], y = d[s.offset + 2 * j + 1];
        if (s.kind === "circle") { var r = d[s.offset + 2]; grow(x - r, y - r); grow(x + r, y + r); } else grow(x, y);
      }
    });
  }
  var pad = 0.25 * L;
  xmin -= pad; xmax += pad; ymax += pad; ymin -= 0.35 * L;
  var scale = Math.min(CW / (xmax - xmin), CH / (ymax - ymin));
  var ox = CW / 2 - scale * (xmin + xmax) / 2, oy = CH / 2 + scale * (ymin + ymax) / 2;
  function P(x, y) { return [ox + scale * x, oy - scale * y]; }

  var t0 = D.t[0], t1 = D.t[n - 1];
  function sample(t) {
    t = Math.min(Math.max(t, t0), t1);
    if (n === 1) return { t: t, k: 0, w: 0, draw: D.draw[0], points: D.points[0], u: D.u[0], f: D.f[0] };
    var lo = 0, hi = n - 2; // the interval [t_k, t_k+1] holding t
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (D.t[mid] <= t) lo = mid; else hi = mid - 1; }
    var dt = D.t[lo + 1] - D.t[lo];
    var w = dt > 0 ? Math.min(Math.max((t - D.t[lo]) / dt, 0), 1) : 0;
    function lerp(v) { return v[lo].map(function (a, i) { return a + w * (v[lo + 1][i] - a); }); }
    // u and forces belong to the interval starting at knot k.
    return { t: t, k: lo, w: w, draw: lerp(D.draw), points: lerp(D.points), u: D.u[lo], f: D.f[lo] };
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

  function drawCircle(c, r, phi) {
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
    return { x: mx, y: my };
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

    // the model's shapes, in the manifest's order
    var shown = [], centroid = null;
    D.shapes.forEach(function (sh) {
      var pts = [];
      for (var j = 0; j < sh.points; j++) pts.push(P(s.draw[sh.offset + 2 * j], s.draw[sh.offset + 2 * j + 1]));
      var out = { name: sh.name, kind: sh.kind, points: pts.map(function (q) { return { x: q[0], y: q[1] }; }) };
      if (sh.kind === "polygon") {
        ctx.beginPath();
        ctx.moveTo(pts[0][0], pts[0][1]);
        for (var i = 1; i < pts.length; i++) ctx.lineTo(pts[i][0], pts[i][1]);
        ctx.closePath();
        ctx.fillStyle = COLORS.cube; ctx.fill();
        ctx.strokeStyle = COLORS.edge; ctx.lineWidth = 2; ctx.lineJoin = "miter"; ctx.stroke();
        if (!centroid) centroid = pts.reduce(function (a, q) { return [a[0] + q[0] / pts.length, a[1] + q[1] / pts.length]; }, [0, 0]);
      } else if (sh.kind === "line") {
        ctx.beginPath(); ctx.moveTo(pts[0][0], pts[0][1]); ctx.lineTo(pts[1][0], pts[1][1]);
        ctx.strokeStyle = COLORS.edge; ctx.lineWidth = 5; ctx.lineCap = "round"; ctx.stroke(); ctx.lineCap = "butt";
      } else {
        var r = s.draw[sh.offset + 2] * scale, phi = s.draw[sh.offset + 3];
        out.radius = r; out.angle = phi; out.marker = drawCircle(pts[0], r, phi);
      }
      shown.push(out);
    });

    // contact labels, towards the body, and the world-frame contact forces (lt, ln), tails at the contacts
    var cp = [];
    for (var i = 0; i < nc; i++) cp.push(P(s.points[2 * i], s.points[2 * i + 1]));
    var centre = centroid || cp.reduce(function (a, q) { return [a[0] + q[0] / nc, a[1] + q[1] / nc]; }, [0, 0]);
    ctx.fillStyle = COLORS.text;
    ctx.font = "bold 13px sans-serif";
    ctx.textAlign = "center"; ctx.textBaseline = "middle";
    for (var i = 0; i < nc; i++) {
      var dx = centre[0] - cp[i][0], dy = centre[1] - cp[i][1], d = Math.hypot(dx, dy) || 1;
      ctx.fillText(NAMES[i], cp[i][0] + 20 * dx / d + 8 * dy / d, cp[i][1] + 20 * dy / d - 8 * dx / d);
    }
    var shownForces = [];
    if (s.f) {
      ctx.strokeStyle = COLORS.force; ctx.fillStyle = COLORS.force; ctx.lineWidth = 2.5;
      for (var i = 0; i < nc; i++) {
        var lt = s.f[2 * i], ln = s.f[2 * i + 1];
        var tip = [cp[i][0] + forceScale * scale * lt, cp[i][1] - forceScale * scale * ln];
        arrow(cp[i][0], cp[i][1], tip[0], tip[1]);
        shownForces.push({ name: NAMES[i], lt: lt, ln: ln, tip: { x: tip[0], y: tip[1] } });
      }
    }

    // time and inputs
    ctx.textAlign = "left"; ctx.textBaseline = "alphabetic";
    ctx.font = "16px monospace"; ctx.fillStyle = COLORS.text;
    ctx.fillText("t = " + s.t.toFixed(3) + " s", 12, 24);
    ctx.font = "13px monospace";
    D.inputs.forEach(function (name, i) {
      ctx.fillText(name + " = " + (s.u ? s.u[i].toFixed(3) : "-"), 12, 44 + 18 * i);
    });

    drawn = {
      t: s.t, k: s.k, w: s.w,
      contacts: cp.map(function (q, i) { return { name: NAMES[i], x: q[0], y: q[1] }; }),
      centre: { x: centre[0], y: centre[1] },
      shapes: shown,
      forces: shownForces
    };
  }

  var slider = document.getElementById("slider"), playButton = document.getElementById("play");
  var speedSelect = document.getElementById("speed"), clock = document.getElementById("clock");
  slider.min = String(t0); slider.max = String(t1);
  document.getElementById("legend").textContent =
    "model " + D.model + "; " + n + " rows, t = " + t0.toFixed(3) + " .. " + t1.toFixed(3) + " s; " +
    (forceScale > 0 ? "green arrows: contact forces, an arrow of length " + L.toPrecision(3) + " m is " + (L / forceScale).toPrecision(3) + " N; " : "no contact forces in the file; ") +
    "red spokes: the angles of the model's wheels. Keys: space play/pause, arrows step.";
__BRAKES__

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
        t: drawn.t, k: drawn.k, w: drawn.w, playing: playing, speed: speed, model: D.model,
        contacts: drawn.contacts, centre: drawn.centre, shapes: drawn.shapes,
        forces: drawn.forces, forceScale: forceScale,
        scale: scale, origin: { x: ox, y: oy }, size: L,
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
