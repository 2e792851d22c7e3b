//! The figures of SPEC 11, drawn with plotters in the embedded font, each written as PNG and
//! SVG: Fig. 2 best-run morphology, Fig. 3 vestigial legs, Fig. 4 gait classes, Fig. 5 the
//! gradient map, and survival rate, body mass fraction and body radius versus gravity.
//!
//! Every figure renders with whatever the store holds: a missing environment or force cap is
//! an empty panel that says "no data", never an error.

use crate::analysis::gait::GaitClass;
use crate::analysis::gradient::GradientMap;
use crate::analysis::Analysis;
use crate::model::constants::{LEG_NAMES, LEG_SIGN_X, LEG_SIGN_Y, VESTIGIAL_RADIUS};
use crate::model::design::{BODY_RADIUS, LEG_RADIUS, PARAM_NAMES, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH};
use crate::report::font::{self, FAMILY};
use crate::study::TrialRecord;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One figure written to disk.
#[derive(Debug, Clone)]
pub struct FigureFile {
    /// File stem (`fig2_morphology`).
    pub stem: String,
    /// The title, naming the paper's figure where there is one.
    pub title: String,
    /// One or two sentences saying what is drawn.
    pub caption: String,
    /// The PNG.
    pub png: PathBuf,
    /// The SVG.
    pub svg: PathBuf,
}

/// The best run shown in one Fig. 2 panel.
#[derive(Debug, Clone)]
pub struct BestRun<'a> {
    /// The record.
    pub record: &'a TrialRecord,
    /// Whether it survives.
    pub survivor: bool,
}

/// Everything the figures draw.
pub struct FigureData<'a> {
    /// The analyses.
    pub analysis: &'a Analysis,
    /// Force caps to draw (configured and present), ascending.
    pub force_caps: Vec<f64>,
    /// Environments to draw `(name, g)`, by gravity.
    pub environments: Vec<(String, f64)>,
    /// The best run per (environment, force cap) for Fig. 2: `(env, cap, run)`.
    pub best: Vec<(String, f64, Option<BestRun<'a>>)>,
}

type DrawResult = Result<(), String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("drawing failed: {e}")
}

/// The colour of a force cap (Okabe–Ito: 30 vermillion, 60 bluish green, 120 blue).
pub(crate) fn cap_color(cap: f64) -> RGBColor {
    match cap as i64 {
        30 => RGBColor(213, 94, 0),
        60 => RGBColor(0, 158, 115),
        120 => RGBColor(0, 114, 178),
        _ => {
            let k = (cap.to_bits() % 4) as usize;
            [RGBColor(204, 121, 167), RGBColor(230, 159, 0), RGBColor(86, 180, 233), RGBColor(120, 120, 120)][k]
        }
    }
}

/// The colour of a gait class.
pub(crate) fn class_color(c: GaitClass) -> RGBColor {
    match c {
        GaitClass::Aerial => RGBColor(204, 121, 167),
        GaitClass::TrotPace => RGBColor(0, 114, 178),
        GaitClass::Walk => RGBColor(230, 159, 0),
    }
}

/// The colours of the legs FL, FR, BL, BR and of the body (also used by the animations).
pub const LEG_COLORS: [(u8, u8, u8); 4] = [(213, 94, 0), (230, 159, 0), (0, 114, 178), (86, 180, 233)];
/// The body's colour.
pub const BODY_COLOR: (u8, u8, u8) = (96, 96, 120);

fn rgb(c: (u8, u8, u8)) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn font(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK)
}

fn bold(size: u32) -> TextStyle<'static> {
    // `FontDesc::style` keeps the regular face in plotters 0.3.7; name the style up front.
    (FAMILY, size as f64, FontStyle::Bold).into_font().color(&BLACK)
}

fn cap_label(cap: f64) -> String {
    format!("{cap} N/kg")
}

/// Draw a figure twice, to `DIR/STEM.png` and `DIR/STEM.svg`.
macro_rules! save_both {
    ($dir:expr, $stem:expr, $size:expr, $draw:expr) => {{
        let png = $dir.join(format!("{}.png", $stem));
        let svg = $dir.join(format!("{}.svg", $stem));
        // Each drawn to a temporary file beside it and renamed (crate::files): never a partial figure.
        crate::files::write_atomic_with(&png, |tmp| {
            let draw = || -> Result<(), String> {
                let root = BitMapBackend::new(tmp, $size).into_drawing_area();
                root.fill(&WHITE).map_err(err)?;
                $draw(&root)?;
                root.present().map_err(err)
            };
            draw().map_err(|e| format!("{}: cannot draw: {e}", png.display()))
        })?;
        crate::files::write_atomic_with(&svg, |tmp| {
            let draw = || -> Result<(), String> {
                let root = SVGBackend::new(tmp, $size).into_drawing_area();
                root.fill(&WHITE).map_err(err)?;
                $draw(&root)?;
                root.present().map_err(err)
            };
            draw().map_err(|e| format!("{}: cannot draw: {e}", svg.display()))
        })?;
        (png, svg)
    }};
}

/// Draw every figure into `dir` (which must exist).
pub fn write_figures(data: &FigureData, dir: &Path) -> Result<Vec<FigureFile>, super::ReportError> {
    font::register();
    let mut out = Vec::new();
    let mut push = |stem: &str, title: &str, caption: String, files: (PathBuf, PathBuf)| {
        out.push(FigureFile { stem: stem.into(), title: title.into(), caption, png: files.0, svg: files.1 })
    };

    let files = save_both!(dir, "fig2_morphology", (1200, 1290), |root: &DrawingArea<_, Shift>| fig2(root, data));
    push(
        "fig2_morphology",
        "Fig. 2 — Best-run morphology",
        format!(
            "Top-down view of the best run (lowest final loss among survivors) per environment and force cap (Moon, Mars and Earth at \
             30, 60 and 120 N/kg, or the lightest, a middle and the heaviest of a study without them), drawn to scale: \
             body and legs as circles of their radius, legs at (±s_x, ±s_y), x uphill. Crossed hollow circles mark vestigial legs \
             (r < {:.0} cm). A panel marked \"no survivor\" shows the best finished run instead.",
            VESTIGIAL_RADIUS * 100.0
        ),
        files,
    );

    let files = save_both!(dir, "fig3_vestigial", (1100, 700), |root: &DrawingArea<_, Shift>| fig3(root, data));
    push(
        "fig3_vestigial",
        "Fig. 3 — Vestigial legs vs gravity",
        "Fraction of finished runs with at least one vestigial leg (radius < 7 cm), one line per force cap (solid); \
         dashed: the same among survivors."
            .into(),
        files,
    );

    let caps = data.force_caps.len().max(1) as u32;
    let files = save_both!(dir, "fig4_gaits", (1100, 330 * caps + 90), |root: &DrawingArea<_, Shift>| fig4(root, data));
    push(
        "fig4_gaits",
        "Fig. 4 — Gait classes vs gravity",
        "Fraction of survivors in each gait class (from the final phase offsets, SPEC 10 clustering with 45° tolerance), \
         one panel per force cap; n = survivors per environment."
            .into(),
        files,
    );

    let rows = data.environments.len().max(1) as u32;
    let panel_h = 34 * rows + 120;
    let files = save_both!(dir, "fig5_gradient_map", (1180, panel_h * caps + 80), |root: &DrawingArea<_, Shift>| fig5(root, data));
    push(
        "fig5_gradient_map",
        "Fig. 5 — First-iteration gradient map",
        "Physical gradient dL/dθ at the first iteration, mean over seeds, each row divided by the 95th percentile of its \
         absolute values; red negative, blue positive, white near zero (colours clipped at ±1). One map per force cap."
            .into(),
        files,
    );

    let files = save_both!(dir, "survival_rate", (1100, 700), |root: &DrawingArea<_, Shift>| survival(root, data));
    push(
        "survival_rate",
        "Survival rate vs gravity",
        format!(
            "Fraction of trials that survive (d_x > {} m, body on the ground in at most {:.0}% of substeps and never deeper than {} m, \
             no leg overlap above {} m), one line per force cap.",
            data.analysis.criteria.min_d_x,
            100.0 * data.analysis.criteria.max_body_contact_frac,
            data.analysis.criteria.max_body_penetration,
            data.analysis.criteria.max_leg_overlap
        ),
        files,
    );

    let files = save_both!(dir, "body_mass_fraction", (1100, 700), |root: &DrawingArea<_, Shift>| body_mass(root, data));
    push(
        "body_mass_fraction",
        "Body mass fraction vs gravity",
        "Body mass fraction m_b/M among survivors, mean ± standard deviation per force cap (slightly offset in g for legibility); \
         crosses: the paper's Titan and Earth values at 60 and 120 N/kg."
            .into(),
        files,
    );

    let files = save_both!(dir, "body_radius", (1100, 700), |root: &DrawingArea<_, Shift>| body_radius(root, data));
    push(
        "body_radius",
        "Body radius vs gravity",
        "Body radius r_b among survivors, mean ± standard deviation per force cap; crosses: the paper's 60 N/kg values (Titan, Earth)."
            .into(),
        files,
    );
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Fig. 2

fn circle_points(cx: f64, cy: f64, r: f64) -> Vec<(f64, f64)> {
    (0..=72)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 72.0;
            (cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

fn fig2<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult {
    let (title_area, body) = root.split_vertically(60);
    title_area.draw(&Text::new("Fig. 2 — Best-run morphology (top-down, to scale)", (20, 15), bold(28))).map_err(err)?;
    let (envs, caps) = fig2_grid(data);
    let panels = body.split_evenly((caps.len(), envs.len()));
    for (k, panel) in panels.iter().enumerate() {
        let (cap, env) = (caps[k / envs.len()], envs[k % envs.len()].as_str());
        let best = data.best.iter().find(|(e, c, _)| e == env && *c == cap).and_then(|(_, _, b)| b.as_ref());
        morphology_panel(panel, env, cap, best)?;
    }
    Ok(())
}

/// Fig. 2's environments and force caps: SPEC 11's Moon, Mars, Earth when the study has them,
/// else (custom environments) the lightest, a middle and the heaviest it has; SPEC's 30, 60,
/// 120 N/kg unless the study has another cap, then the lowest, a middle and the highest it has.
fn fig2_grid(data: &FigureData) -> (Vec<String>, Vec<f64>) {
    fn ends<T: Clone>(xs: &[T]) -> Vec<T> {
        match xs.len() {
            0..=3 => xs.to_vec(),
            n => vec![xs[0].clone(), xs[n / 2].clone(), xs[n - 1].clone()],
        }
    }
    let spec_envs = ["Moon", "Mars", "Earth"];
    let envs = if spec_envs.iter().all(|e| data.environments.iter().any(|(n, _)| n == e)) || data.environments.is_empty() {
        spec_envs.map(String::from).to_vec()
    } else {
        ends(&data.environments.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>())
    };
    let spec_caps = [30.0, 60.0, 120.0];
    let caps = if data.force_caps.iter().all(|c| spec_caps.contains(c)) { spec_caps.to_vec() } else { ends(&data.force_caps) };
    (envs, caps)
}

fn morphology_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, env: &str, cap: f64, best: Option<&BestRun>) -> DrawResult {
    let header = format!("{env} · {}", cap_label(cap));
    let sub = match best {
        None => String::new(),
        Some(b) => {
            let r = b.record;
            format!(
                "seed {} · d_x {:.2} m · body {:.0}% of mass{} · radii in cm",
                r.seed,
                r.d_x(),
                100.0 * r.body_mass_fraction(),
                if b.survivor { "" } else { " · no survivor" }
            )
        }
    };
    let area = area.titled(&header, bold(20)).map_err(err)?;
    let area = area.titled(if sub.is_empty() { " " } else { sub.as_str() }, font(14).color(&RGBColor(60, 60, 60))).map_err(err)?;
    // Equal scales on both axes: size the ranges to the plotting area's pixels.
    let (margin, x_label, y_label) = (8u32, 34u32, 46u32);
    let (aw, ah) = area.dim_in_pixel();
    let (pw, ph) = ((aw.saturating_sub(2 * margin + y_label)).max(1) as f64, (ah.saturating_sub(2 * margin + x_label)).max(1) as f64);
    let (mut xr, mut yr) = (0.66, 0.66 * ph / pw);
    if yr < 0.62 {
        yr = 0.62;
        xr = yr * pw / ph;
    }
    let fmt = |v: &f64| {
        let s = format!("{v:.1}");
        if s == "-0.0" {
            "0.0".into()
        } else {
            s
        }
    };
    let mut chart = ChartBuilder::on(&area)
        .margin(margin)
        .x_label_area_size(x_label)
        .y_label_area_size(y_label)
        .build_cartesian_2d(-xr..xr, -yr..yr)
        .map_err(err)?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(220, 220, 220))
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&fmt)
        .y_label_formatter(&fmt)
        .label_style(font(13))
        .x_desc("x uphill (m)")
        .y_desc("y (m)")
        .axis_desc_style(font(14))
        .draw()
        .map_err(err)?;
    let plot = chart.plotting_area().strip_coord_spec();
    let (w, h) = plot.dim_in_pixel();
    let Some(b) = best else {
        plot.draw(&Text::new("no data", (w as i32 / 2 - 35, h as i32 / 2), font(20).color(&RGBColor(150, 150, 150)))).map_err(err)?;
        return Ok(());
    };
    let t = &b.record.design_theta;
    let (sx, sy) = (t[STANCE_HALF_LENGTH], t[STANCE_HALF_WIDTH]);
    let yr = yr;
    // Body.
    let body = circle_points(0.0, 0.0, t[BODY_RADIUS]);
    chart.draw_series(std::iter::once(Polygon::new(body.clone(), rgb(BODY_COLOR).mix(0.35).filled()))).map_err(err)?;
    chart.draw_series(std::iter::once(PathElement::new(body, rgb(BODY_COLOR).stroke_width(2)))).map_err(err)?;
    // Legs.
    for i in 0..4 {
        let (cx, cy, r) = (LEG_SIGN_X[i] * sx, LEG_SIGN_Y[i] * sy, t[LEG_RADIUS + i]);
        let color = rgb(LEG_COLORS[i]);
        let ring = circle_points(cx, cy, r);
        let vestigial = r < VESTIGIAL_RADIUS;
        if vestigial {
            chart.draw_series(std::iter::once(PathElement::new(ring, color.stroke_width(2)))).map_err(err)?;
            let d = r.max(0.035) * 0.75;
            for (a, b2) in [((cx - d, cy - d), (cx + d, cy + d)), ((cx - d, cy + d), (cx + d, cy - d))] {
                chart.draw_series(std::iter::once(PathElement::new(vec![a, b2], BLACK.stroke_width(2)))).map_err(err)?;
            }
        } else {
            chart.draw_series(std::iter::once(Polygon::new(ring.clone(), color.mix(0.55).filled()))).map_err(err)?;
            chart.draw_series(std::iter::once(PathElement::new(ring, color.stroke_width(2)))).map_err(err)?;
        }
        let label = format!("{} {:.1}", LEG_NAMES[i], r * 100.0);
        let ly = cy + LEG_SIGN_Y[i] * (r + 0.045);
        let style = font(13).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ));
        chart.draw_series(std::iter::once(Text::new(label, (cx, ly.clamp(-yr + 0.03, yr - 0.03)), style))).map_err(err)?;
    }
    let style = font(13).pos(plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Center,
        plotters::style::text_anchor::VPos::Center,
    ));
    chart.draw_series(std::iter::once(Text::new(format!("body {:.1}", t[BODY_RADIUS] * 100.0), (0.0, 0.0), style))).map_err(err)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Charts against gravity

struct Series {
    label: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
    /// Error bars `(low, high)` in the y unit (same length as points), if any.
    err: Option<Vec<(f64, f64)>>,
    dashed: bool,
}

struct GravityChart<'a> {
    title: String,
    y_desc: String,
    y_range: (f64, f64),
    percent: bool,
    series: Vec<Series>,
    /// Reference markers (paper): label, colour, points.
    references: Vec<Reference>,
    environments: &'a [(String, f64)],
    /// Per-environment annotations along the bottom (x, text).
    annotations: Vec<(f64, String)>,
}

fn gravity_chart<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, c: &GravityChart) -> DrawResult {
    let (w, _) = area.dim_in_pixel();
    let (area, legend_area) = area.split_horizontally(w.saturating_sub(230));
    let x_max = c.environments.iter().map(|e| e.1).fold(10.0f64, f64::max) + 0.6;
    let mut chart = ChartBuilder::on(&area)
        .caption(&c.title, bold(22))
        .margin(14)
        .margin_right(10)
        .x_label_area_size(56)
        .y_label_area_size(78)
        .build_cartesian_2d(0.0..x_max, c.y_range.0..c.y_range.1)
        .map_err(err)?;
    let percent = c.percent;
    let fmt_y = move |v: &f64| {
        if percent {
            if *v > 1.0001 || *v < -0.0001 {
                String::new()
            } else {
                format!("{:.0}%", v * 100.0)
            }
        } else {
            format!("{v:.0}")
        }
    };
    chart
        .configure_mesh()
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(225, 225, 225))
        .x_desc("gravity g (m/s²)")
        .y_desc(&c.y_desc)
        .label_style(font(16))
        .axis_desc_style(font(18))
        .y_label_formatter(&fmt_y)
        .x_labels(12)
        .draw()
        .map_err(err)?;
    // Environment names along the top, alternating heights (Titan and Moon are close).
    let (y0, y1) = c.y_range;
    for (k, (name, g)) in c.environments.iter().enumerate() {
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(*g, y0), (*g, y1)], RGBColor(205, 205, 205).stroke_width(1))))
            .map_err(err)?;
        let lift = if k % 2 == 0 { 0.012 } else { 0.05 };
        let style = font(13).color(&RGBColor(100, 100, 100)).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ));
        chart.draw_series(std::iter::once(Text::new(name.clone(), (*g, y1 - lift * (y1 - y0)), style))).map_err(err)?;
    }
    for (x, text) in &c.annotations {
        let style = font(12).color(&RGBColor(90, 90, 90)).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Bottom,
        ));
        chart.draw_series(std::iter::once(Text::new(text.clone(), (*x, y0 + 0.01 * (y1 - y0)), style))).map_err(err)?;
    }
    // Legend entries: (label, colour, 0 line / 1 dashed / 2 cross).
    let mut legend: Vec<(String, RGBColor, u8)> = Vec::new();
    for s in &c.series {
        legend.push((s.label.clone(), s.color, u8::from(s.dashed)));
        if s.points.is_empty() {
            continue;
        }
        let color = s.color;
        let style = color.stroke_width(3);
        // A point whose value is not finite (a cell without survivors) breaks the line.
        for run in s.points.split(|p| !p.1.is_finite()).filter(|run| !run.is_empty()) {
            if s.dashed {
                chart.draw_series(DashedLineSeries::new(run.to_vec(), 10, 6, style)).map_err(err)?;
            } else {
                chart.draw_series(LineSeries::new(run.to_vec(), style)).map_err(err)?;
            }
        }
        if let Some(errs) = &s.err {
            for (&(x, _), &(lo, hi)) in s.points.iter().zip(errs) {
                if lo.is_finite() && hi.is_finite() && hi > lo {
                    let cap = 0.07;
                    chart
                        .draw_series([
                            PathElement::new(vec![(x, lo), (x, hi)], color.stroke_width(2)),
                            PathElement::new(vec![(x - cap, lo), (x + cap, lo)], color.stroke_width(2)),
                            PathElement::new(vec![(x - cap, hi), (x + cap, hi)], color.stroke_width(2)),
                        ])
                        .map_err(err)?;
                }
            }
        }
        let marker_fill = if s.dashed { WHITE.filled() } else { color.filled() };
        let shown = || s.points.iter().filter(|p| p.1.is_finite());
        chart.draw_series(shown().map(|&p| Circle::new(p, 5, marker_fill))).map_err(err)?;
        chart.draw_series(shown().map(|&p| Circle::new(p, 5, color.stroke_width(2)))).map_err(err)?;
    }
    for (label, color, pts) in &c.references {
        legend.push((label.clone(), *color, 2));
        let color = *color;
        chart.draw_series(pts.iter().map(|&p| Cross::new(p, 9, color.stroke_width(3)))).map_err(err)?;
    }
    if c.series.iter().all(|s| s.points.is_empty()) {
        let plot = chart.plotting_area().strip_coord_spec();
        let (w, h) = plot.dim_in_pixel();
        plot.draw(&Text::new("no data", (w as i32 / 2 - 40, h as i32 / 2), font(24).color(&RGBColor(150, 150, 150)))).map_err(err)?;
    }
    draw_legend(&legend_area, &legend)
}

/// A legend beside a chart: entries `(label, colour, kind)` with kind 0 line, 1 dashed line,
/// 2 cross, 3 filled box.
fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[(String, RGBColor, u8)]) -> DrawResult {
    let mut y = 64;
    for (label, color, kind) in entries {
        let color = *color;
        match kind {
            0 => area.draw(&PathElement::new(vec![(8, y), (40, y)], color.stroke_width(3))).map_err(err)?,
            1 => {
                area.draw(&PathElement::new(vec![(8, y), (18, y)], color.stroke_width(3))).map_err(err)?;
                area.draw(&PathElement::new(vec![(30, y), (40, y)], color.stroke_width(3))).map_err(err)?;
            }
            2 => area.draw(&Cross::new((24, y), 7, color.stroke_width(3))).map_err(err)?,
            _ => area.draw(&Rectangle::new([(12, y - 9), (36, y + 9)], color.filled())).map_err(err)?,
        }
        if *kind < 2 {
            let fill = if *kind == 1 { WHITE.filled() } else { color.filled() };
            area.draw(&Circle::new((24, y), 5, fill)).map_err(err)?;
            area.draw(&Circle::new((24, y), 5, color.stroke_width(2))).map_err(err)?;
        }
        let style = font(15).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Left,
            plotters::style::text_anchor::VPos::Center,
        ));
        area.draw(&Text::new(label.clone(), (48, y), style)).map_err(err)?;
        y += 28;
    }
    Ok(())
}

fn dodge(data: &FigureData, cap: f64) -> f64 {
    let k = data.force_caps.iter().position(|&c| c == cap).unwrap_or(0) as f64;
    let n = data.force_caps.len() as f64;
    (k - (n - 1.0) / 2.0) * 0.1
}

fn fig3<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult {
    let mut series = Vec::new();
    for &cap in &data.force_caps {
        let rows: Vec<_> = data.analysis.vestigial.iter().filter(|r| r.cell.force_cap == cap).collect();
        let all: Vec<(f64, f64)> = rows.iter().filter(|r| r.runs > 0).map(|r| (r.cell.gravity, r.fraction_runs)).collect();
        let surv: Vec<(f64, f64)> = rows.iter().filter(|r| r.survivors > 0).map(|r| (r.cell.gravity, r.fraction_survivors)).collect();
        series.push(Series {
            label: format!("{} · all runs", cap_label(cap)),
            color: cap_color(cap),
            points: all,
            err: None,
            dashed: false,
        });
        series.push(Series {
            label: format!("{} · survivors", cap_label(cap)),
            color: cap_color(cap),
            points: surv,
            err: None,
            dashed: true,
        });
    }
    gravity_chart(
        root,
        &GravityChart {
            title: "Fig. 3 — Fraction of runs with vestigial legs (r < 7 cm)".into(),
            y_desc: "runs with ≥ 1 vestigial leg".into(),
            y_range: (0.0, 1.2),
            percent: true,
            series,
            references: vec![],
            environments: &data.environments,
            annotations: vec![],
        },
    )
}

fn fig4<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult {
    let (title_area, body) = root.split_vertically(50);
    title_area.draw(&Text::new("Fig. 4 — Gait classes among survivors vs gravity", (20, 12), bold(26))).map_err(err)?;
    if data.force_caps.is_empty() {
        body.draw(&Text::new("no data", (500, 100), font(24))).map_err(err)?;
        return Ok(());
    }
    let panels = body.split_evenly((data.force_caps.len(), 1));
    for (panel, &cap) in panels.iter().zip(&data.force_caps) {
        let (w, _) = panel.dim_in_pixel();
        let (area, legend_area) = panel.split_horizontally(w.saturating_sub(230));
        let rows: Vec<_> = data.analysis.gaits.iter().filter(|r| r.cell.force_cap == cap).collect();
        let x_max = data.environments.iter().map(|e| e.1).fold(10.0f64, f64::max) + 0.6;
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("{} — share of survivors per gait class (n = survivors)", cap_label(cap)), bold(20))
            .margin(12)
            .margin_right(10)
            .x_label_area_size(50)
            .y_label_area_size(78)
            .build_cartesian_2d(0.0..x_max, 0.0..1.27)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(225, 225, 225))
            .x_desc("gravity g (m/s²)")
            .y_desc("survivors")
            .label_style(font(15))
            .axis_desc_style(font(17))
            .y_label_formatter(&|v: &f64| if *v > 1.0001 { String::new() } else { format!("{:.0}%", v * 100.0) })
            .x_labels(12)
            .draw()
            .map_err(err)?;
        let top =
            plotters::style::text_anchor::Pos::new(plotters::style::text_anchor::HPos::Center, plotters::style::text_anchor::VPos::Bottom);
        for (k, (env, g)) in data.environments.iter().enumerate() {
            let row = rows.iter().find(|r| &r.cell.environment == env && r.cell.gravity == *g);
            let half = 0.11;
            let label_y = if k % 2 == 0 { 1.15 } else { 1.085 };
            chart
                .draw_series(std::iter::once(Text::new(
                    env.clone(),
                    (*g, label_y + 0.045),
                    font(13).color(&RGBColor(100, 100, 100)).pos(top),
                )))
                .map_err(err)?;
            let Some(row) = row else { continue };
            chart.draw_series(std::iter::once(Text::new(format!("{}", row.survivors), (*g, 1.015), font(13).pos(top)))).map_err(err)?;
            if row.survivors == 0 {
                continue;
            }
            let mut y = 0.0;
            for class in GaitClass::ALL {
                let f = row.class_fractions[class.index()];
                if f > 0.0 {
                    chart
                        .draw_series(std::iter::once(Rectangle::new([(*g - half, y), (*g + half, y + f)], class_color(class).filled())))
                        .map_err(err)?;
                    chart
                        .draw_series(std::iter::once(Rectangle::new([(*g - half, y), (*g + half, y + f)], WHITE.stroke_width(1))))
                        .map_err(err)?;
                }
                y += f;
            }
        }
        let legend: Vec<(String, RGBColor, u8)> = GaitClass::ALL.iter().map(|&c| (c.name().to_string(), class_color(c), 3)).collect();
        draw_legend(&legend_area, &legend)?;
    }
    Ok(())
}

fn survival<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult {
    let top = data.analysis.survival.iter().map(|r| r.rate).filter(|r| r.is_finite()).fold(0.0f64, f64::max);
    let y_top = if top <= 0.4 { 0.5 } else { 1.2 };
    let series = data
        .force_caps
        .iter()
        .map(|&cap| Series {
            label: cap_label(cap),
            color: cap_color(cap),
            points: data
                .analysis
                .survival
                .iter()
                .filter(|r| r.cell.force_cap == cap && r.runs > 0)
                .map(|r| (r.cell.gravity, r.rate))
                .collect(),
            err: None,
            dashed: false,
        })
        .collect();
    gravity_chart(
        root,
        &GravityChart {
            title: "Survival rate vs gravity".into(),
            y_desc: "trials that survive".into(),
            y_range: (0.0, y_top),
            percent: true,
            series,
            references: vec![],
            environments: &data.environments,
            annotations: vec![],
        },
    )
}

/// A reference marker of the paper: label, colour, points.
type Reference = (String, RGBColor, Vec<(f64, f64)>);

fn paper_refs(data: &FigureData, values: &[(f64, f64, f64)]) -> Vec<Reference> {
    // values: (cap, g, value)
    let mut out: Vec<Reference> = Vec::new();
    for &(cap, g, v) in values {
        if !data.force_caps.contains(&cap) {
            continue;
        }
        let label = format!("paper · {}", cap_label(cap));
        match out.iter_mut().find(|(l, _, _)| *l == label) {
            Some((_, _, pts)) => pts.push((g + dodge(data, cap), v)),
            None => out.push((label, cap_color(cap), vec![(g + dodge(data, cap), v)])),
        }
    }
    out
}

fn body_mass<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult {
    let series = morph_series(data, |r| (r.body_mass_fraction.mean, r.body_mass_fraction.sd));
    gravity_chart(
        root,
        &GravityChart {
            title: "Body mass fraction m_b/M among survivors vs gravity".into(),
            y_desc: "body mass fraction".into(),
            y_range: (0.0, 1.2),
            percent: true,
            series,
            references: paper_refs(data, &[(60.0, 1.35, 0.84), (60.0, 9.81, 0.50), (120.0, 1.35, 0.84), (120.0, 9.81, 0.67)]),
            environments: &data.environments,
            annotations: vec![],
        },
    )
}

fn body_radius<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult {
    let series = morph_series(data, |r| (r.body_radius.mean * 100.0, r.body_radius.sd * 100.0));
    gravity_chart(
        root,
        &GravityChart {
            title: "Body radius r_b among survivors vs gravity".into(),
            y_desc: "body radius r_b (cm)".into(),
            y_range: (8.0, 32.0),
            percent: false,
            series,
            references: paper_refs(data, &[(60.0, 1.35, 26.8), (60.0, 9.81, 18.7)]),
            environments: &data.environments,
            annotations: vec![],
        },
    )
}

fn morph_series(data: &FigureData, f: impl Fn(&crate::analysis::morphology::MorphologyRow) -> (f64, f64)) -> Vec<Series> {
    data.force_caps
        .iter()
        .map(|&cap| {
            let rows: Vec<_> = data.analysis.morphology.iter().filter(|r| r.cell.force_cap == cap && r.survivors > 0).collect();
            Series {
                label: format!("{} · mean ± sd", cap_label(cap)),
                color: cap_color(cap),
                points: rows.iter().map(|r| (r.cell.gravity + dodge(data, cap), f(r).0)).collect(),
                err: Some(rows.iter().map(|r| (f(r).0 - f(r).1, f(r).0 + f(r).1)).collect()),
                dashed: false,
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Several studies side by side (`spheropod compare`)

/// One study's estimates for a comparison figure: `(force cap, g, value, low, high)` per cell.
#[derive(Debug, Clone)]
pub struct ComparedSeries {
    /// The study's label.
    pub label: String,
    /// Its cells.
    pub points: Vec<(f64, f64, f64, f64, f64)>,
}

/// The colours of the compared studies, in order (Okabe–Ito: dark grey, vermilion, blue,
/// bluish green, reddish purple).
const STUDY_COLORS: [RGBColor; 5] =
    [RGBColor(60, 60, 60), RGBColor(213, 94, 0), RGBColor(0, 114, 178), RGBColor(0, 158, 115), RGBColor(204, 121, 167)];

/// A figure of one quantity of several studies against gravity, one panel per force cap, one
/// line per study with its 90% interval bars (studies a little apart in g for legibility; a
/// cell whose value is not finite breaks its study's line),
/// written as `DIR/STEM.png` and `DIR/STEM.svg`; the quantity is a fraction.
pub fn write_comparison_figure(
    dir: &Path,
    stem: &str,
    title: &str,
    y_desc: &str,
    series: &[ComparedSeries],
    environments: &[(String, f64)],
) -> Result<(PathBuf, PathBuf), super::ReportError> {
    font::register();
    let mut caps: Vec<f64> = series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).collect();
    caps.sort_by(f64::total_cmp);
    caps.dedup();
    let panels = caps.len().max(1) as u32;
    let files = save_both!(dir, stem, (1100, 440 * panels), |root: &DrawingArea<_, Shift>| {
        let areas = root.split_evenly((panels as usize, 1));
        for (area, &cap) in areas.iter().zip(&caps) {
            let n = series.len().max(1) as f64;
            let chart_series = series
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let dodge = 0.12 * (k as f64 - (n - 1.0) / 2.0);
                    let mut pts: Vec<_> = s.points.iter().filter(|p| p.0 == cap).collect();
                    pts.sort_by(|a, b| a.1.total_cmp(&b.1));
                    Series {
                        label: s.label.clone(),
                        color: STUDY_COLORS[k % STUDY_COLORS.len()],
                        points: pts.iter().map(|p| (p.1 + dodge, p.2)).collect(),
                        err: Some(pts.iter().map(|p| (p.3, p.4)).collect()),
                        dashed: false,
                    }
                })
                .collect();
            gravity_chart(
                area,
                &GravityChart {
                    title: format!("{title}, {}", cap_label(cap)),
                    y_desc: y_desc.into(),
                    y_range: (0.0, 1.2),
                    percent: true,
                    series: chart_series,
                    references: vec![],
                    environments,
                    annotations: vec![],
                },
            )?;
        }
        Ok::<(), String>(())
    });
    Ok(files)
}

// ---------------------------------------------------------------------------------------------
// Terrain studies (`spheropod terrain`)

/// A sequential colour: white at 0, dark blue at 1 (clipped); light grey for NaN.
fn sequential(t: f64) -> RGBColor {
    if !t.is_finite() {
        return RGBColor(225, 225, 225);
    }
    let t = t.clamp(0.0, 1.0);
    let mix = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(mix(255.0, 8.0), mix(255.0, 48.0), mix(255.0, 107.0))
}

/// A quantity of a terrain study drawn as heat maps.
pub struct TerrainQuantity {
    /// The figure's title.
    pub title: &'static str,
    /// The cell's value.
    pub value: fn(&crate::analysis::terrain::TerrainCell) -> f64,
    /// The value in a cell's text.
    pub show: fn(&crate::analysis::terrain::TerrainCell) -> String,
    /// The values of the colour scale's ends (white, dark blue).
    pub range: (f64, f64),
    /// The colour bar's labels at its ends.
    pub range_labels: (&'static str, &'static str),
}

/// Heat maps of one quantity of a terrain study: one panel per ground and force cap, slopes in
/// rows (steepest at the top) and environments in columns (by gravity); a cell without a value
/// (no survivor to average) is grey with `–`. Written as `DIR/STEM.png` and `DIR/STEM.svg`.
pub fn write_terrain_figure(
    dir: &Path,
    stem: &str,
    q: &TerrainQuantity,
    cells: &[crate::analysis::terrain::TerrainCell],
) -> Result<(PathBuf, PathBuf), super::ReportError> {
    font::register();
    let mut panels: Vec<(f64, f64)> = cells.iter().map(|c| (c.mu, c.force_cap)).collect();
    panels.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    panels.dedup();
    let mut slopes: Vec<f64> = cells.iter().map(|c| c.slope_deg).collect();
    slopes.sort_by(|a, b| b.total_cmp(a));
    slopes.dedup();
    let mut envs: Vec<(String, f64)> = cells.iter().map(|c| (c.environment.clone(), c.gravity)).collect();
    envs.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    envs.dedup();
    let (cw, ch, left, top) = (84i32, 40i32, 110i32, 64i32);
    let panel_h = top + ch * slopes.len() as i32 + 40;
    let width = (left + cw * envs.len() as i32 + 150).max(640) as u32;
    let height = (70 + panel_h * panels.len().max(1) as i32) as u32;
    let files = save_both!(dir, stem, (width, height), |root: &DrawingArea<_, Shift>| {
        let (title_area, body) = root.split_vertically(70);
        title_area.draw(&Text::new(q.title, (20, 20), bold(24))).map_err(err)?;
        let areas = body.split_evenly((panels.len().max(1), 1));
        let center =
            plotters::style::text_anchor::Pos::new(plotters::style::text_anchor::HPos::Center, plotters::style::text_anchor::VPos::Center);
        let right =
            plotters::style::text_anchor::Pos::new(plotters::style::text_anchor::HPos::Right, plotters::style::text_anchor::VPos::Center);
        let left_mid =
            plotters::style::text_anchor::Pos::new(plotters::style::text_anchor::HPos::Left, plotters::style::text_anchor::VPos::Center);
        for (area, &(mu, cap)) in areas.iter().zip(&panels) {
            area.draw(&Text::new(format!("{} · mu = {mu}", cap_label(cap)), (20, 8), bold(18))).map_err(err)?;
            for (k, (env, g)) in envs.iter().enumerate() {
                let x = left + k as i32 * cw + cw / 2;
                area.draw(&Text::new(env.clone(), (x, top - 26), font(15).pos(center))).map_err(err)?;
                area.draw(&Text::new(format!("{g}"), (x, top - 10), font(12).color(&RGBColor(100, 100, 100)).pos(center))).map_err(err)?;
            }
            for (r, &slope) in slopes.iter().enumerate() {
                let y = top + r as i32 * ch;
                area.draw(&Text::new(format!("{slope}°"), (left - 10, y + ch / 2), font(15).pos(right))).map_err(err)?;
                for (k, (env, g)) in envs.iter().enumerate() {
                    let x = left + k as i32 * cw;
                    let cell = cells
                        .iter()
                        .find(|c| c.mu == mu && c.force_cap == cap && c.slope_deg == slope && &c.environment == env && c.gravity == *g);
                    let v = cell.map_or(f64::NAN, |c| (q.value)(c));
                    let t = (v - q.range.0) / (q.range.1 - q.range.0);
                    area.draw(&Rectangle::new([(x, y), (x + cw, y + ch)], sequential(t).filled())).map_err(err)?;
                    area.draw(&Rectangle::new([(x, y), (x + cw, y + ch)], WHITE.stroke_width(1))).map_err(err)?;
                    let text = match cell {
                        Some(c) if v.is_finite() => (q.show)(c),
                        Some(_) => "–".into(),
                        None => "".into(),
                    };
                    let color = if v.is_finite() && t > 0.55 { WHITE } else { BLACK };
                    area.draw(&Text::new(text, (x + cw / 2, y + ch / 2), font(13).color(&color).pos(center))).map_err(err)?;
                }
            }
            let y_label = top + ch * slopes.len() as i32 + 16;
            area.draw(&Text::new("slope", (left - 10, top - 26), font(13).color(&RGBColor(90, 90, 90)).pos(right))).map_err(err)?;
            area.draw(&Text::new("environment, g (m/s²)", (left, y_label), font(13).color(&RGBColor(90, 90, 90)).pos(left_mid)))
                .map_err(err)?;
            // Colour bar.
            let bx = left + cw * envs.len() as i32 + 24;
            let bh = (ch * slopes.len() as i32).max(60);
            for s in 0..30 {
                let y0 = top + s * bh / 30;
                let y1 = top + (s + 1) * bh / 30;
                area.draw(&Rectangle::new([(bx, y0), (bx + 18, y1)], sequential(1.0 - s as f64 / 29.0).filled())).map_err(err)?;
            }
            area.draw(&Rectangle::new([(bx, top), (bx + 18, top + bh)], BLACK.stroke_width(1))).map_err(err)?;
            area.draw(&Text::new(q.range_labels.1, (bx + 24, top + 6), font(13).pos(left_mid))).map_err(err)?;
            area.draw(&Text::new(q.range_labels.0, (bx + 24, top + bh - 6), font(13).pos(left_mid))).map_err(err)?;
        }
        Ok::<(), String>(())
    });
    Ok(files)
}

// ---------------------------------------------------------------------------------------------
// Fig. 5

/// The diverging colour of a normalised gradient: white at 0, red towards -1, blue towards +1
/// (clipped at ±1); light grey for NaN.
pub(crate) fn diverging(v: f64) -> RGBColor {
    if !v.is_finite() {
        return RGBColor(215, 215, 215);
    }
    let t = v.clamp(-1.0, 1.0);
    let (end, a) = if t < 0.0 { ((178.0, 24.0, 43.0), -t) } else { ((33.0, 102.0, 172.0), t) };
    let mix = |e: f64| (255.0 + (e - 255.0) * a).round() as u8;
    RGBColor(mix(end.0), mix(end.1), mix(end.2))
}

fn fig5<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &FigureData) -> DrawResult {
    let (title_area, body) = root.split_vertically(60);
    title_area.draw(&Text::new("Fig. 5 — Normalised first-iteration gradient dL/dθ (mean over seeds)", (20, 16), bold(26))).map_err(err)?;
    if data.analysis.gradient_maps.is_empty() {
        body.draw(&Text::new("no data", (500, 100), font(24))).map_err(err)?;
        return Ok(());
    }
    let maps: Vec<&GradientMap> =
        data.force_caps.iter().filter_map(|&c| data.analysis.gradient_maps.iter().find(|m| m.force_cap == c)).collect();
    let panels = body.split_evenly((maps.len().max(1), 1));
    for (panel, map) in panels.iter().zip(maps) {
        heatmap(panel, map, &data.environments)?;
    }
    Ok(())
}

fn heatmap<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, map: &GradientMap, environments: &[(String, f64)]) -> DrawResult {
    let (left, top, cw, ch) = (232i32, 44i32, 72i32, 34i32);
    area.draw(&Text::new(cap_label(map.force_cap), (20, 8), bold(20))).map_err(err)?;
    area.draw(&Text::new(
        "environment (g in m/s²), n = seeds",
        (left - 8, top - 12),
        font(13).color(&RGBColor(90, 90, 90)).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Right,
            plotters::style::text_anchor::VPos::Center,
        )),
    ))
    .map_err(err)?;
    let center =
        plotters::style::text_anchor::Pos::new(plotters::style::text_anchor::HPos::Center, plotters::style::text_anchor::VPos::Center);
    let right =
        plotters::style::text_anchor::Pos::new(plotters::style::text_anchor::HPos::Right, plotters::style::text_anchor::VPos::Center);
    for (j, name) in PARAM_NAMES.iter().enumerate() {
        let x = left + j as i32 * cw + cw / 2;
        area.draw(&Text::new(name.to_string(), (x, top - 12), font(15).pos(center))).map_err(err)?;
    }
    // A divider between morphology and control columns.
    for (k, (env, g)) in environments.iter().enumerate() {
        let y = top + k as i32 * ch;
        let row = map.rows.iter().find(|r| &r.environment == env && r.gravity == *g);
        let label = match row {
            Some(r) => format!("{env} ({g}) n={}", r.seeds),
            None => format!("{env} ({g}) –"),
        };
        area.draw(&Text::new(label, (left - 8, y + ch / 2), font(14).pos(right))).map_err(err)?;
        for j in 0..PARAM_NAMES.len() {
            let x = left + j as i32 * cw;
            let v = row.map_or(f64::NAN, |r| r.normalized[j]);
            area.draw(&Rectangle::new([(x, y), (x + cw, y + ch)], diverging(v).filled())).map_err(err)?;
            area.draw(&Rectangle::new([(x, y), (x + cw, y + ch)], RGBColor(255, 255, 255).stroke_width(1))).map_err(err)?;
            let text = if v.is_finite() { format!("{v:+.2}") } else { "–".into() };
            let color = if v.is_finite() && v.abs() > 0.6 { WHITE } else { BLACK };
            area.draw(&Text::new(text, (x + cw / 2, y + ch / 2), font(13).color(&color).pos(center))).map_err(err)?;
        }
    }
    let bottom = top + environments.len() as i32 * ch;
    let divider = left + 8 * cw;
    area.draw(&PathElement::new(vec![(divider, top - 4), (divider, bottom + 4)], BLACK.stroke_width(2))).map_err(err)?;
    area.draw(&Text::new("morphology", (left + 4 * cw, bottom + 16), font(14).pos(center))).map_err(err)?;
    area.draw(&Text::new("control (phases)", (left + 9 * cw + cw / 2, bottom + 16), font(14).pos(center))).map_err(err)?;
    // Colour bar.
    let bx = left + 11 * cw + 30;
    let steps = 40;
    let bh = (bottom - top).max(120);
    for s in 0..steps {
        let v = 1.0 - 2.0 * s as f64 / (steps - 1) as f64;
        let y0 = top + s * bh / steps;
        let y1 = top + (s + 1) * bh / steps;
        area.draw(&Rectangle::new([(bx, y0), (bx + 22, y1)], diverging(v).filled())).map_err(err)?;
    }
    area.draw(&Rectangle::new([(bx, top), (bx + 22, top + bh)], BLACK.stroke_width(1))).map_err(err)?;
    let left_mid =
        plotters::style::text_anchor::Pos::new(plotters::style::text_anchor::HPos::Left, plotters::style::text_anchor::VPos::Center);
    for (v, label) in [(1.0, "+1"), (0.0, "0"), (-1.0, "−1")] {
        let y = top + ((1.0 - v) / 2.0 * bh as f64) as i32;
        area.draw(&Text::new(label, (bx + 28, y), font(14).pos(left_mid))).map_err(err)?;
    }
    Ok(())
}
