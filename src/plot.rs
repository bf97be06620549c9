//! `cube plot`: figures of a run folder's `trajectory.csv`, as PNG and SVG,
//! drawn with `plotters` (no Python).
//!
//! Figures, from the run's model's names (its manifest): `inputs` (one panel
//! per input; a brake's panel says so: its torque in a trajectory-optimization
//! run, its commanded capacity in a closed loop), `forces` (every contact's
//! tangential and normal force, two panels), `states` (every coordinate, and
//! its rate below it) and, for closed-loop runs (a `solve_seconds` column),
//! `solve_time` (per-step controller time in ms).
//!
//! Fonts: pure Rust, no fontconfig or font-kit. A TrueType file is read at
//! run time — `$CUBE_PLOT_FONT` if set, else DejaVu Sans from Debian's
//! `fonts-dejavu-core` (`/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf`) or
//! a few other usual places — and registered with plotters' `ab_glyph`
//! feature for text metrics; the PNG glyphs are rasterized with `ab_glyph` by
//! `GlyphText` (correct side bearings). The SVGs name the `sans-serif`
//! family and leave the glyphs to the viewer.
//!
//! The reader is deliberately tolerant: any extra columns are ignored, empty
//! cells (the trajectory optimizer's last row, the closed loop's rows between
//! controller steps) are skipped, and a malformed line is reported by number.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ab_glyph::FontRef;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle, RGBColor};

use cube_runtime::csv_table::CsvTable;
use cube_runtime::run_folder;
use cube_runtime::ModelInfo;

/// Environment variable naming a TrueType font file to use instead of the defaults.
pub const FONT_ENV: &str = "CUBE_PLOT_FONT";

/// Where a sans-serif TrueType font is looked for, in order (after `$CUBE_PLOT_FONT`).
pub const FONT_CANDIDATES: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
];

/// A trajectory CSV as columns of optional numbers (empty cell = `None`).
/// A run's CSV as the figures read it: every value that cannot be drawn
/// (non-finite, or beyond [`PLOTTABLE`]) is a gap, like an empty cell.
#[derive(Debug, Clone)]
pub struct TrajectoryTable(CsvTable);

impl TrajectoryTable {
    /// The columns of `model`'s CSV (t, states, inputs, forces) must be
    /// present and `t` drawable in every row; `what` names the source in
    /// error messages.
    fn from_table(model: &ModelInfo, mut table: CsvTable, what: &str) -> Result<Self, String> {
        let in_source = |e: String| format!("{what}: {e}");
        table.require(&cube_runtime::trajectory::csv_columns(model, false)).map_err(|e| in_source(e.to_string()))?;
        if let Some(row) = table.column("t").and_then(|t| t.iter().position(|v| !v.is_some_and(plottable))) {
            return Err(in_source(format!("line {}: the time t is empty, not finite or beyond +-{PLOTTABLE:e}", table.row_lines[row])));
        }
        for v in table.values.iter_mut().flatten() {
            *v = v.filter(|&x| plottable(x));
        }
        Ok(Self(table))
    }

    fn has(&self, name: &str) -> bool {
        self.0.index(name).is_some()
    }

    fn column(&self, name: &str) -> Option<&[Option<f64>]> {
        self.0.column(name)
    }

    fn times(&self) -> Vec<f64> {
        self.column("t").unwrap().iter().map(|v| v.unwrap_or(f64::NAN)).collect()
    }

    /// (t, value) polylines of a column, split where a cell is empty.
    fn segments(&self, name: &str, scale: f64) -> Vec<Vec<(f64, f64)>> {
        self.polylines(name, |t, k, v, line| line.push((t[k], v * scale)))
    }

    /// Zero-order-hold polylines: the value of row k holds until row k + 1's
    /// time (u and forces belong to the interval starting at their row).
    fn steps(&self, name: &str) -> Vec<Vec<(f64, f64)>> {
        self.polylines(name, |t, k, v, line| {
            line.push((t[k], v));
            if let Some(&next) = t.get(k + 1) {
                line.push((next, v));
            }
        })
    }

    /// Polylines of a column, broken at every empty cell; `points` adds the
    /// vertices of row `k` (times `t`, value `v`) to the current line.
    fn polylines(&self, name: &str, points: impl Fn(&[f64], usize, f64, &mut Vec<(f64, f64)>)) -> Vec<Vec<(f64, f64)>> {
        let t = self.times();
        let col = self.column(name).unwrap_or(&[]);
        let mut out = vec![];
        let mut line = vec![];
        for (k, v) in col.iter().enumerate() {
            match v {
                Some(v) => points(&t, k, *v, &mut line),
                None if !line.is_empty() => out.push(std::mem::take(&mut line)),
                None => {}
            }
        }
        if !line.is_empty() {
            out.push(line);
        }
        out
    }

    /// The present values of a column.
    fn present(&self, name: &str) -> Vec<f64> {
        self.column(name).unwrap_or(&[]).iter().flatten().copied().collect()
    }
}


/// The loaded faces: regular, and bold when the family ships it beside the regular file.
#[derive(Clone)]
struct Faces {
    normal: FontRef<'static>,
    bold: Option<FontRef<'static>>,
}

static FONT: OnceLock<Result<Faces, String>> = OnceLock::new();

fn leak_font(path: &Path) -> Option<(&'static [u8], FontRef<'static>)> {
    let bytes = std::fs::read(path).ok()?;
    // plotters' font table wants 'static bytes: the font lives for the process.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    let font = FontRef::try_from_slice(bytes).ok()?;
    Some((bytes, font))
}

fn faces() -> Result<Faces, String> {
    FONT.get_or_init(|| {
        let mut tried = vec![];
        let env = std::env::var_os(FONT_ENV).map(PathBuf::from);
        let candidates = env.iter().cloned().chain(FONT_CANDIDATES.iter().map(PathBuf::from));
        for path in candidates {
            let Some((bytes, normal)) = leak_font(&path) else {
                tried.push(path.display().to_string());
                continue;
            };
            if register_font("sans-serif", FontStyle::Normal, bytes).is_err() {
                tried.push(format!("{} (not a TrueType/OpenType font)", path.display()));
                continue;
            }
            let name = path.to_string_lossy();
            let bold_path = name.replace("DejaVuSans.ttf", "DejaVuSans-Bold.ttf").replace("-Regular.ttf", "-Bold.ttf").replace("FreeSans.ttf", "FreeSansBold.ttf");
            let bold = (bold_path != name).then(|| leak_font(Path::new(&bold_path))).flatten().map(|(b, f)| {
                let _ = register_font("sans-serif", FontStyle::Bold, b);
                f
            });
            return Ok(Faces { normal, bold });
        }
        Err(format!(
            "no font for the figures' text: tried {}; install Debian's fonts-dejavu-core or set {FONT_ENV} to a .ttf file",
            tried.join(", ")
        ))
    })
    .clone()
}


mod glyph_text {
    use ab_glyph::{Font, GlyphId, PxScale, ScaleFont};
    use plotters::prelude::DrawingBackend;
    use plotters::style::text_anchor::{HPos, VPos};
    use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontStyle as BackendFontStyle};

    use super::Faces;

    /// A raster backend whose text is laid out glyph by glyph with each glyph's
    /// own bounds (plotters 0.3.7's ab_glyph renderer drops the left side
    /// bearings, which spaces letters unevenly: "han dover 8. 00"). Everything
    /// else is passed through; text boxes are plotters' own (`layout_box`), so
    /// the chart layout is unchanged.
    pub(super) struct GlyphText<B> {
        pub(super) inner: B,
        pub(super) faces: Faces,
    }

    impl<B: DrawingBackend> DrawingBackend for GlyphText<B> {
        type ErrorType = B::ErrorType;

        fn get_size(&self) -> (u32, u32) {
            self.inner.get_size()
        }
        fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.ensure_prepared()
        }
        fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.present()
        }
        fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_pixel(point, color)
        }
        fn draw_line<S: BackendStyle>(&mut self, from: BackendCoord, to: BackendCoord, style: &S) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_line(from, to, style)
        }
        fn draw_rect<S: BackendStyle>(&mut self, ul: BackendCoord, br: BackendCoord, style: &S, fill: bool) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_rect(ul, br, style, fill)
        }
        fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, path: I, style: &S) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            // plotters fills a wide line as one polygon around the whole path.
            // Where the path turns back on itself (a pulse a pixel or two wide:
            // up and straight down again) the polygon overlaps itself, the
            // overlap cancels and the pulse is lost. So an opaque wide line is
            // drawn in runs broken at every turn of 90 degrees or more (between
            // distinct pixels), with a round join there.
            let w = style.stroke_width();
            if w <= 1 || style.color().alpha < 1.0 {
                return self.inner.draw_path(path, style);
            }
            let mut points: Vec<BackendCoord> = path.into_iter().collect();
            points.dedup();
            let mut start = 0;
            for i in 1..points.len() {
                let last = i + 1 == points.len();
                let (a, b, c) = (points[i - 1], points[i], points[(i + 1).min(points.len() - 1)]);
                let turns_back = !last && i64::from(b.0 - a.0) * i64::from(c.0 - b.0) + i64::from(b.1 - a.1) * i64::from(c.1 - b.1) <= 0;
                if last || turns_back {
                    self.inner.draw_path(points[start..=i].iter().copied(), style)?;
                    start = i;
                }
                if turns_back {
                    self.inner.draw_circle(b, w / 2, &style.color(), true)?;
                }
            }
            Ok(())
        }
        fn draw_circle<S: BackendStyle>(&mut self, center: BackendCoord, radius: u32, style: &S, fill: bool) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_circle(center, radius, style, fill)
        }
        fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, vert: I, style: &S) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.fill_polygon(vert, style)
        }
        fn blit_bitmap(&mut self, pos: BackendCoord, size: (u32, u32), src: &[u8]) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.blit_bitmap(pos, size, src)
        }

        fn draw_text<TStyle: BackendTextStyle>(&mut self, text: &str, style: &TStyle, pos: BackendCoord) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            let color = style.color();
            if color.alpha == 0.0 {
                return Ok(());
            }
            let ((min_x, min_y), (max_x, max_y)) = style.layout_box(text).map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
            let (width, height) = (max_x - min_x, max_y - min_y);
            let dx = match style.anchor().h_pos {
                HPos::Left => 0,
                HPos::Right => -width,
                HPos::Center => -width / 2,
            };
            let dy = match style.anchor().v_pos {
                VPos::Top => 0,
                VPos::Center => -height / 2,
                VPos::Bottom => -height,
            };
            let face = match style.style() {
                BackendFontStyle::Bold => self.faces.bold.as_ref().unwrap_or(&self.faces.normal),
                _ => &self.faces.normal,
            };
            let scale = PxScale::from(style.size() as f32);
            let scaled = face.as_scaled(scale);
            // Capital letters centred in the box: baseline at (box height + cap height) / 2.
            let cap = face
                .outline_glyph(face.glyph_id('H').with_scale(scale))
                .map_or(0.7 * scaled.ascent(), |g| g.px_bounds().height());
            let baseline = 0.5 * (height as f32 + cap);
            let trans = style.transform();
            let (w, h) = self.get_size();
            let mut caret = 0.0f32;
            let mut prev: Option<GlyphId> = None;
            let mut pixels = vec![];
            for c in text.chars() {
                let id = face.glyph_id(c);
                if let Some(p) = prev {
                    caret += scaled.kern(p, id);
                }
                prev = Some(id);
                let glyph = id.with_scale_and_position(scale, ab_glyph::point(caret, baseline));
                if let Some(outline) = face.outline_glyph(glyph) {
                    let b = outline.px_bounds();
                    outline.draw(|gx, gy, coverage| {
                        if coverage > 0.0 {
                            pixels.push((b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32, coverage));
                        }
                    });
                }
                caret += scaled.h_advance(id);
            }
            for (x, y, coverage) in pixels {
                let (x, y) = trans.transform(x + dx, y + dy);
                let (x, y) = (pos.0 + x, pos.1 + y);
                if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                    let c = BackendColor { alpha: color.alpha * coverage.min(1.0) as f64, rgb: color.rgb };
                    self.inner.draw_pixel((x, y), c)?;
                }
            }
            Ok(())
        }
    }
}
use glyph_text::GlyphText;

// ---------------------------------------------------------------- figures

const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),  // blue
    RGBColor(214, 39, 40),   // red
    RGBColor(44, 160, 44),   // green
    RGBColor(148, 103, 189), // purple
];
const GREY: RGBColor = RGBColor(110, 110, 110);
const ORANGE: RGBColor = RGBColor(255, 127, 14);

struct Series {
    label: String,
    color: RGBColor,
    width: u32,
    segments: Vec<Vec<(f64, f64)>>,
    /// Draw small dots at the samples as well as the line.
    dots: bool,
}

struct Panel {
    title: String,
    y_label: String,
    series: Vec<Series>,
    /// Vertical marker lines (time, label).
    markers: Vec<(f64, String)>,
    /// Start the y axis at zero (durations).
    y_from_zero: bool,
}

struct Figure {
    name: &'static str,
    title: String,
    size: (u32, u32),
    grid: (usize, usize),
    panels: Vec<Panel>,
}

fn data_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo <= hi).then_some((lo, hi))
}

/// A y range with headroom; a constant signal gets a unit-scaled band around it.
fn padded(range: Option<(f64, f64)>) -> (f64, f64) {
    let (lo, hi) = range.unwrap_or((-1.0, 1.0));
    let span = hi - lo;
    if span <= 1e-12 * (1.0 + lo.abs().max(hi.abs())) {
        let d = if lo.abs() > 0.0 { 0.1 * lo.abs() } else { 1.0 };
        return (lo - d, hi + d);
    }
    (lo - 0.06 * span, hi + 0.06 * span)
}

fn tick(v: f64, span: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = span.abs().max(v.abs() * 1e-9);
    if v.abs() >= 1e5 || (v.abs() < 1e-3 && a < 1e-2) {
        return format!("{v:.1e}");
    }
    // Enough decimals for the tick spacing (about span / 8).
    let step = a / 8.0;
    let decimals = if step >= 1.0 { 0 } else { (-step.log10()).ceil().clamp(0.0, 6.0) as usize };
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// One legend entry: a line sample (dashed for markers) and its label.
struct LegendEntry<'a> {
    label: &'a str,
    color: RGBAColor,
    width: u32,
    dashed: bool,
}

/// Draws the legend as one centred row in its own strip above the chart, so
/// it never covers data.
fn draw_legend<DB: DrawingBackend>(strip: &DrawingArea<DB, Shift>, entries: &[LegendEntry]) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    if entries.is_empty() {
        return Ok(());
    }
    let text_style = ("sans-serif", 13).into_font().color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
    let (w, h) = strip.dim_in_pixel();
    let (sample, gap_in, gap_out) = (24i32, 6i32, 18i32);
    let widths: Vec<i32> = entries
        .iter()
        .map(|e| strip.estimate_text_size(e.label, &text_style).map(|(tw, _)| tw as i32))
        .collect::<Result<_, _>>()?;
    let total: i32 = widths.iter().map(|tw| sample + gap_in + tw).sum::<i32>() + gap_out * (entries.len() as i32 - 1);
    let mut x = ((w as i32 - total) / 2).max(4);
    let y = h as i32 / 2;
    for (e, tw) in entries.iter().zip(&widths) {
        let style = ShapeStyle { color: e.color, filled: false, stroke_width: e.width };
        if e.dashed {
            for k in 0..3 {
                let x0 = x + k * 9;
                strip.draw(&PathElement::new(vec![(x0, y), (x0 + 5, y)], style))?;
            }
        } else {
            strip.draw(&PathElement::new(vec![(x, y), (x + sample, y)], style))?;
        }
        strip.draw(&Text::new(e.label.to_string(), (x + sample + gap_in, y), text_style.clone()))?;
        x += sample + gap_in + tw + gap_out;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel, t_range: (f64, f64)) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| format!("drawing {}: {e}", panel.title);
    let mut y = padded(data_range(panel.series.iter().flat_map(|s| s.segments.iter().flatten().map(|p| p.1))));
    if panel.y_from_zero {
        y.0 = 0.0;
    }
    let x = t_range;
    let titled = area.margin(10, 0, 0, 0).titled(&panel.title, ("sans-serif", 16)).map_err(err)?;
    let (strip, plot_area) = titled.split_vertically(20);
    let mut legend: Vec<LegendEntry> = panel
        .series
        .iter()
        .filter(|s| !s.label.is_empty())
        .map(|s| LegendEntry { label: &s.label, color: s.color.to_rgba(), width: s.width.max(2), dashed: false })
        .collect();
    legend.extend(panel.markers.iter().map(|(_, l)| LegendEntry { label: l, color: BLACK.mix(0.55), width: 2, dashed: true }));
    // Indent the legend row to the plotting area (right of the y labels).
    let (strip_left, strip_right) = strip.split_horizontally(62);
    let _ = strip_left;
    draw_legend(&strip_right, &legend).map_err(err)?;

    let (pw, ph) = plot_area.dim_in_pixel();
    let mut chart = ChartBuilder::on(&plot_area)
        .margin_top(6)
        .margin_right(16)
        .margin_left(4)
        .margin_bottom(2)
        .x_label_area_size(38)
        .y_label_area_size(62)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(err)?;
    let (xs, ys) = (x.1 - x.0, y.1 - y.0);
    let xfmt = move |v: &f64| tick(*v, xs);
    let yfmt = move |v: &f64| tick(*v, ys);
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(&panel.y_label)
        .x_labels((pw / 75).clamp(4, 14) as usize)
        .y_labels((ph / 40).clamp(4, 12) as usize)
        .max_light_lines(2)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(243, 243, 243))
        .bold_line_style(RGBColor(218, 218, 218))
        .draw()
        .map_err(err)?;
    if y.0 < 0.0 && y.1 > 0.0 {
        chart
            .draw_series(LineSeries::new([(x.0, 0.0), (x.1, 0.0)], GREY.mix(0.6).stroke_width(1)))
            .map_err(err)?;
    }
    for (t, _) in &panel.markers {
        let style = BLACK.mix(0.55).stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new([(*t, y.0), (*t, y.1)], 7, 5, style))
            .map_err(err)?;
    }
    // Reverse order: the first legend entry (the main signal) ends up on top.
    for s in panel.series.iter().rev() {
        let style = s.color.stroke_width(s.width);
        for seg in &s.segments {
            if s.dots {
                chart.draw_series(seg.iter().map(|&p| Circle::new(p, 2, s.color.filled()))).map_err(err)?;
            }
            chart.draw_series(LineSeries::new(seg.iter().copied(), style)).map_err(err)?;
        }
    }
    Ok(())
}

fn draw_figure<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure, t_range: (f64, f64)) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| format!("drawing {}: {e}", fig.name);
    root.fill(&WHITE).map_err(err)?;
    let body = root
        .titled(&fig.title, ("sans-serif", 20, FontStyle::Bold).into_font().color(&BLACK))
        .map_err(err)?;
    let areas = body.split_evenly(fig.grid);
    for (area, panel) in areas.iter().zip(&fig.panels) {
        draw_panel(area, panel, t_range)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

fn line(label: &str, color: RGBColor, segments: Vec<Vec<(f64, f64)>>) -> Series {
    Series { label: label.to_string(), color, width: 2, segments, dots: false }
}

fn figures(model: &ModelInfo, table: &TrajectoryTable, run_name: &str, markers: &[(f64, String)]) -> Vec<Figure> {
    let closed_loop = table.has("solve_seconds");
    let kind = if closed_loop { "closed loop" } else { "trajectory optimization" };
    // The optimizer's forces belong to an interval (held); the simulator's are samples.
    let force = |name: &str| if closed_loop { table.segments(name, 1.0) } else { table.steps(name) };
    let mk = |title: &str, y_label: &str, series: Vec<Series>| Panel {
        title: title.to_string(),
        y_label: y_label.to_string(),
        series,
        markers: markers.to_vec(),
        y_from_zero: false,
    };
    let color = |i: usize| COLORS[i % COLORS.len()];
    let nu = model.dims.nu;
    let nq = model.dims.nq;
    let contacts = model.contact_names;
    let mut out = vec![
        Figure {
            name: "inputs",
            title: format!("{run_name}: inputs of {} ({kind})", model.name),
            size: (900, 300 + 200 * nu as u32),
            grid: (nu, 1),
            panels: model
                .input_names
                .iter()
                .enumerate()
                .map(|(i, u)| {
                    // A brake's input is its torque to the optimizer, its commanded capacity to the simulator.
                    let what = match (model.is_brake(i), closed_loop) {
                        (false, _) => "",
                        (true, false) => ": brake torque",
                        (true, true) => ": brake capacity",
                    };
                    mk(&format!("input {u}{what} (held over each interval)"), u, vec![line(u, color(i), table.steps(u))])
                })
                .collect(),
        },
        Figure {
            name: "forces",
            title: format!("{run_name}: contact forces of {} ({kind})", model.name),
            size: (900, 700),
            grid: (2, 1),
            panels: vec![
                mk(
                    "tangential force lt (ground frame)",
                    "lt (N)",
                    contacts.iter().enumerate().map(|(i, c)| line(&format!("lt_{c}"), color(i), force(&format!("lt_{c}")))).collect(),
                ),
                mk(
                    "normal force ln",
                    "ln (N)",
                    contacts.iter().enumerate().map(|(i, c)| line(&format!("ln_{c}"), color(i), force(&format!("ln_{c}")))).collect(),
                ),
            ],
        },
        Figure {
            name: "states",
            title: format!("{run_name}: states of {} ({kind})", model.name),
            size: (300 * nq.max(3) as u32, 700),
            grid: (2, nq),
            panels: model
                .state_names
                .iter()
                .enumerate()
                .map(|(i, name)| {
                    let what = if i < nq { "coordinate" } else { "rate" };
                    mk(&format!("{what} {name}"), name, vec![line(name, color(i % nq), table.segments(name, 1.0))])
                })
                .collect(),
        },
    ];
    if closed_loop {
        let mut ms: Vec<f64> = table.present("solve_seconds").iter().map(|s| s * 1e3).collect();
        ms.sort_by(|a, b| a.total_cmp(b));
        let t = table.times();
        let (t0, t1) = (t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(1.0));
        let mut series = vec![Series {
            label: "solve time per step".into(),
            color: COLORS[0],
            width: 1,
            segments: vec![table
                .column("solve_seconds")
                .unwrap()
                .iter()
                .zip(&t)
                .filter_map(|(v, t)| v.map(|v| (*t, v * 1e3)))
                .collect()],
            dots: true,
        }];
        if !ms.is_empty() {
            let q = |p: f64| ms[((p * (ms.len() - 1) as f64).round() as usize).min(ms.len() - 1)];
            let (median, p99, max) = (q(0.5), q(0.99), ms[ms.len() - 1]);
            series.push(Series {
                label: format!("median {median:.3} ms"),
                color: COLORS[2],
                width: 2,
                segments: vec![vec![(t0, median), (t1, median)]],
                dots: false,
            });
            series.push(Series {
                label: format!("p99 {p99:.3} ms (max {max:.3})"),
                color: ORANGE,
                width: 2,
                segments: vec![vec![(t0, p99), (t1, p99)]],
                dots: false,
            });
        }
        out.push(Figure {
            name: "solve_time",
            title: format!("{run_name}: controller solve time per control step ({} steps)", ms.len()),
            size: (900, 500),
            grid: (1, 1),
            panels: vec![Panel {
                title: "wall time of one controller call".into(),
                y_label: "solve time (ms)".into(),
                series,
                markers: markers.to_vec(),
                y_from_zero: true,
            }],
        });
    }
    out
}

/// Vertical markers from the run's `summary.json`, if any (the MPC swing-up's handover).
fn markers_from_summary(dir: &Path) -> Vec<(f64, String)> {
    let Ok(text) = cube_runtime::input::read_text(&dir.join("summary.json"), cube_runtime::input::MAX_CONFIG_BYTES) else { return vec![] };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return vec![] };
    let mut out = vec![];
    if let Some(t) = v.get("handover_time").and_then(|t| t.as_f64()) {
        out.push((t, format!("handover {t:.2} s")));
    }
    out
}

/// Plots a run folder (its `trajectory.csv`) or a trajectory CSV file into
/// `out_dir` (default: the run folder, or the CSV's folder) and returns the
/// files written: `torque`, `forces`, `states` and, with a `solve_seconds`
/// column, `solve_time`, each as `.png` and `.svg`. A CSV not named
/// `trajectory.csv` plotted into its own folder gets its stem as a file-name
/// prefix (`reference_torque.png`), so it cannot overwrite the run's figures.
/// An existing file is only replaced when this project wrote it (or
/// `overwrite`), see [`cube_runtime::run_folder::write_owned_file`].
pub fn plot_run(input: &Path, out_dir: Option<&Path>, overwrite: bool) -> Result<Vec<PathBuf>, String> {
    let csv = if input.is_dir() { input.join("trajectory.csv") } else { input.to_path_buf() };
    if !csv.exists() {
        return Err(if input.is_dir() {
            format!("{} has no trajectory.csv (expected a run folder of `cube trajopt` or `cube mpc`)", input.display())
        } else {
            format!("{} does not exist", input.display())
        });
    }
    let run_dir = csv.parent().map(Path::to_path_buf).filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| PathBuf::from("."));
    let text = cube_runtime::input::read_text(&csv, cube_runtime::input::MAX_TRAJECTORY_BYTES)?;
    let raw = CsvTable::parse(&text).map_err(|e| format!("{}: {e}", csv.display()))?;
    let (model, _) = crate::run_info::model_of_run(&run_dir, &raw.columns)?;
    let table = TrajectoryTable::from_table(model, raw, &csv.display().to_string())?;
    let out = out_dir.map(Path::to_path_buf).unwrap_or_else(|| run_dir.clone());
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let faces = faces()?;

    let run_name = std::fs::canonicalize(&run_dir)
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "run".into());
    // Another CSV of a run folder (e.g. the MPC swing-up's reference.csv): name it in
    // the titles and, when writing into that folder, in the file names, so the
    // run's own figures are not overwritten.
    let stem = csv.file_stem().map_or("trajectory".into(), |s| s.to_string_lossy().into_owned());
    let (run_name, prefix) = if stem == "trajectory" {
        (run_name, String::new())
    } else {
        (format!("{run_name}/{stem}"), if out_dir.is_none() { format!("{stem}_") } else { String::new() })
    };
    let t = table.times();
    let t_range = match data_range(t.iter().copied()) {
        Some((a, b)) if b > a => (a, b),
        Some((a, _)) => (a - 0.5, a + 0.5),
        None => (0.0, 1.0),
    };
    let markers = markers_from_summary(&run_dir);
    let figs = figures(model, &table, &run_name, &markers);
    let paths = |fig: &Figure| (out.join(format!("{prefix}{}.png", fig.name)), out.join(format!("{prefix}{}.svg", fig.name)));
    // Every target is checked before anything is drawn.
    for fig in &figs {
        let (png, svg) = paths(fig);
        for f in [&png, &svg] {
            run_folder::check_owned_file(f, overwrite).map_err(|e| e.to_string())?;
        }
    }
    let mut written = vec![];
    for fig in &figs {
        let (png, svg) = paths(fig);
        // plotters encodes PNG only into a file: drawn beside, then moved
        // into place by the owned-file rules.
        let scratch = out.join(format!(".{prefix}{}.drawing-{}.png", fig.name, std::process::id()));
        let raster = GlyphText { inner: BitMapBackend::new(&scratch, fig.size), faces: faces.clone() };
        let drawn = draw_figure(raster.into_drawing_area(), fig, t_range).and_then(|()| std::fs::read(&scratch).map_err(|e| e.to_string()));
        let _ = std::fs::remove_file(&scratch);
        let bytes = drawn.map_err(|e| format!("{}: {e}", png.display()))?;
        run_folder::write_owned_file(&png, &bytes, overwrite).map_err(|e| e.to_string())?;
        written.push(png);
        let mut text = String::new();
        draw_figure(SVGBackend::with_string(&mut text, fig.size).into_drawing_area(), fig, t_range)
            .map_err(|e| format!("{}: {e}", svg.display()))?;
        run_folder::write_owned_file(&svg, text.as_bytes(), overwrite).map_err(|e| e.to_string())?;
        written.push(svg);
    }
    Ok(written)
}

/// One line per file, for the CLI.
pub fn describe(files: &[PathBuf]) -> String {
    let mut s = String::new();
    for f in files {
        let _ = writeln!(s, "  wrote {}", f.display());
    }
    s
}

/// Largest magnitude drawn. Beyond it a value is a gap, like an empty cell:
/// an axis spanning +-1e308 overflows (its span is infinite) and the tick
/// search of plotters never ends.
pub const PLOTTABLE: f64 = 1e100;

fn plottable(x: f64) -> bool {
    x.is_finite() && x.abs() <= PLOTTABLE
}
