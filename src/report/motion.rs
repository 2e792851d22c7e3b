//! Motion: a design re-simulated and drawn from the side (the ground tilted at the run's slope,
//! as it is in the world) and from above, as an animated GIF (tiny-skia shapes, the embedded font for
//! text, the `gif` crate with a fixed palette) and as compact JSON for the page's canvas
//! player.
//!
//! Both views follow the body; ticks on the ground every 0.25 m along the slope show the
//! climb. A foot drawn with a dark outline is on the ground; thin grey lines are the virtual
//! legs (actuators) from the body to each foot.

use crate::model::constants::{H, LEG_NAMES, N_SPHERES};
use crate::model::Design;
use crate::report::figures::{BODY_COLOR, LEG_COLORS};
use crate::report::font::{self, FAMILY};
use crate::sim::batch::{record_batch, Engine};
use crate::sim::trajectory::Trajectory;
use crate::sim::{Evaluation, Scenario};
use plotters::prelude::*;
use serde::Serialize;
use std::path::Path;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

/// A recorded motion: every substep's positions, kept compactly.
#[derive(Debug, Clone, Serialize)]
pub struct Motion {
    /// A short title (`Earth · 60 N/kg · seed 3`).
    pub title: String,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Force cap, N/kg.
    pub force_cap: f64,
    /// The slope it climbs, degrees (the side view tilts the ground by it).
    pub slope_deg: f64,
    /// The period of its CPG, s (`1/f`; SPEC's 1280 substeps): the cameras average over it.
    pub cpg_period: f64,
    /// Radii (body, FL, FR, BL, BR), m.
    pub radius: [f64; N_SPHERES],
    /// Time between stored frames, s.
    pub dt: f64,
    /// Positions (body, FL, FR, BL, BR) per frame, m.
    pub pos: Vec<[[f32; 3]; N_SPHERES]>,
    /// Per frame, bit `i` set when sphere `i` (0 body, 1..4 legs) touches the ground.
    pub contact: Vec<u8>,
    /// The climb `d_x` of the whole simulation, m.
    pub d_x: f64,
}

/// Simulate `design` in `scenario` through `engine` and keep every `stride`-th substep.
pub fn simulate(design: &Design, scenario: &Scenario, stride: usize, title: String, engine: Engine) -> Motion {
    let stride = stride.max(1);
    let (eval, traj) = record_batch(engine, &[(*design, *scenario)], stride).remove(0);
    motion_of(&eval, &traj, scenario, stride, title)
}

/// The motion of a trajectory recorded every `stride`-th substep, with its evaluation.
pub fn motion_of(eval: &Evaluation, traj: &Trajectory, scenario: &Scenario, stride: usize, title: String) -> Motion {
    let pos = traj.frames.iter().map(|f| f.pos.map(|p| [p.x as f32, p.y as f32, p.z as f32])).collect();
    let contact = traj
        .frames
        .iter()
        .map(|f| f.contact_force.iter().enumerate().fold(0u8, |acc, (i, c)| if c.z > 0.0 { acc | (1 << i) } else { acc }))
        .collect();
    Motion {
        title,
        gravity: scenario.gravity,
        force_cap: scenario.force_cap,
        slope_deg: scenario.world(crate::limits::WorldField::Slope),
        cpg_period: cpg_period(scenario.cpg_frequency),
        radius: traj.radius,
        dt: stride as f64 * H,
        pos,
        contact,
        d_x: eval.terms.d_x,
    }
}

/// GIF frame rate: 20 frames per second, each 96 substeps (96·h = 50 ms: real time).
pub const GIF_STRIDE: usize = 96;
/// GIF frame delay, hundredths of a second.
const GIF_DELAY: u16 = 5;
/// GIF size, pixels.
pub const GIF_SIZE: (u32, u32) = (700, 330);

/// The camera's position along x at frame `k`: the body's x averaged over one CPG period
/// centred on `k`, so the views glide with the robot and its stride stays visible.
fn camera_x(m: &Motion, k: usize) -> f32 {
    smoothed(m, k, 0)
}

/// The period `1/f` in seconds of a CPG of frequency `f` in Hz: SPEC's 1280 substeps·h at
/// SPEC's frequency (its bits as before), `1/f` at any other.
pub fn cpg_period(frequency: f64) -> f64 {
    if frequency == crate::model::constants::CPG_FREQUENCY {
        crate::model::constants::CPG_PERIOD_SUBSTEPS as f64 * H
    } else {
        1.0 / frequency
    }
}

/// The body's coordinate `c` averaged over one CPG period centred on frame `k`.
fn smoothed(m: &Motion, k: usize, c: usize) -> f32 {
    let half = ((0.5 * m.cpg_period / m.dt).round() as usize).max(1);
    let lo = k.saturating_sub(half);
    let hi = (k + half).min(m.pos.len() - 1);
    let sum: f32 = m.pos[lo..=hi].iter().map(|p| p[0][c]).sum();
    sum / (hi - lo + 1) as f32
}
/// Pixels per metre in both views.
const SCALE: f32 = 165.0;

/// Greys in the palette after the colour cube.
const GREYS: i32 = 39;
/// The palette index that means "unchanged from the previous frame" (transparent).
const UNCHANGED: u8 = 255;

fn grey(k: i32) -> i32 {
    (k * 255 + (GREYS - 1) / 2) / (GREYS - 1)
}

/// The fixed palette: the 6×6×6 colour cube, 39 greys, and the transparent index 255.
fn palette() -> Vec<[u8; 3]> {
    let mut p = Vec::with_capacity(256);
    for r in 0..6u8 {
        for g in 0..6u8 {
            for b in 0..6u8 {
                p.push([r * 51, g * 51, b * 51]);
            }
        }
    }
    for k in 0..GREYS {
        let v = grey(k) as u8;
        p.push([v, v, v]);
    }
    p.push([255, 0, 255]);
    p
}

fn quantize(rgb: &[u8], out: &mut Vec<u8>) {
    out.clear();
    for px in rgb.chunks_exact(3) {
        let (r, g, b) = (px[0] as i32, px[1] as i32, px[2] as i32);
        let q = |v: i32| ((v + 25) / 51).clamp(0, 5);
        let (qr, qg, qb) = (q(r), q(g), q(b));
        let cube_err = (r - qr * 51).pow(2) + (g - qg * 51).pow(2) + (b - qb * 51).pow(2);
        let mean = (r + g + b) / 3;
        let k = ((mean * (GREYS - 1) + 127) / 255).clamp(0, GREYS - 1);
        let gv = grey(k);
        let gray_err = (r - gv).pow(2) + (g - gv).pow(2) + (b - gv).pow(2);
        out.push(if gray_err < cube_err { 216 + k as u8 } else { (qr * 36 + qg * 6 + qb) as u8 });
    }
}

fn paint(c: (u8, u8, u8), alpha: u8) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(c.0, c.1, c.2, alpha));
    p.anti_alias = true;
    p
}

fn circle(pm: &mut Pixmap, x: f32, y: f32, r: f32, fill: (u8, u8, u8), fill_alpha: u8, outline: Option<((u8, u8, u8), f32)>) {
    if let Some(path) = PathBuilder::from_circle(x, y, r.max(1.0)) {
        pm.fill_path(&path, &paint(fill, fill_alpha), FillRule::Winding, Transform::identity(), None);
        if let Some((c, w)) = outline {
            pm.stroke_path(&path, &paint(c, 255), &Stroke { width: w, ..Stroke::default() }, Transform::identity(), None);
        }
    }
}

fn line(pm: &mut Pixmap, a: (f32, f32), b: (f32, f32), c: (u8, u8, u8), w: f32) {
    let mut pb = PathBuilder::new();
    pb.move_to(a.0, a.1);
    pb.line_to(b.0, b.1);
    if let Some(path) = pb.finish() {
        pm.stroke_path(&path, &paint(c, 255), &Stroke { width: w, ..Stroke::default() }, Transform::identity(), None);
    }
}

/// World (x along the slope, z normal to it) to a side-view pixel, camera on `(cx, cz)` in the
/// slope frame drawn at `(px, py)`.
fn side_px(slope: (f32, f32), x: f32, z: f32, cam: (f32, f32), centre: (f32, f32)) -> (f32, f32) {
    let (s, c) = slope;
    let world = |x: f32, z: f32| (x * c - z * s, x * s + z * c);
    let (wx, wz) = world(x, z);
    let (cx, cz) = world(cam.0, cam.1);
    (centre.0 + SCALE * (wx - cx), centre.1 - SCALE * (wz - cz))
}

fn draw_side(pm: &mut Pixmap, m: &Motion, k: usize) {
    let (w, h) = (pm.width() as f32, pm.height() as f32);
    let p = &m.pos[k];
    let slope = (m.slope_deg.to_radians() as f32).sin_cos();
    // Height: the body's, averaged over a period, but never below h_ref (a hopping robot
    // stays in view, a resting one keeps the ground in place).
    let cam = (camera_x(m, k), smoothed(m, k, 2).max(0.32));
    let centre = (w / 2.0, h * 0.5);
    // Ground: the slope line and the region below it.
    let (x0, x1) = (cam.0 - 3.0, cam.0 + 3.0);
    let mut pb = PathBuilder::new();
    let a = side_px(slope, x0, 0.0, cam, centre);
    let b = side_px(slope, x1, 0.0, cam, centre);
    pb.move_to(a.0, a.1);
    pb.line_to(b.0, b.1);
    pb.line_to(b.0, h + 400.0);
    pb.line_to(a.0, h + 400.0);
    pb.close();
    if let Some(path) = pb.finish() {
        pm.fill_path(&path, &paint((204, 204, 204), 255), FillRule::Winding, Transform::identity(), None);
    }
    line(pm, a, b, (102, 102, 102), 2.0);
    let first = (x0 / 0.25).ceil() as i32;
    for t in first..=(x1 / 0.25).floor() as i32 {
        let x = t as f32 * 0.25;
        let len = if t % 4 == 0 { 0.05 } else { 0.025 };
        line(pm, side_px(slope, x, 0.0, cam, centre), side_px(slope, x, -len, cam, centre), (102, 102, 102), 1.5);
    }
    // Far legs (left, y > 0) first, then the body, then the near legs.
    let order: Vec<usize> = {
        let mut legs: Vec<usize> = (1..N_SPHERES).collect();
        legs.sort_by(|&i, &j| p[j][1].total_cmp(&p[i][1]));
        let mut o: Vec<usize> = legs.iter().copied().filter(|&i| p[i][1] > p[0][1]).collect();
        o.push(0);
        o.extend(legs.iter().copied().filter(|&i| p[i][1] <= p[0][1]));
        o
    };
    let body_px = side_px(slope, p[0][0], p[0][2], cam, centre);
    for i in 1..N_SPHERES {
        line(pm, body_px, side_px(slope, p[i][0], p[i][2], cam, centre), (153, 153, 153), 1.5);
    }
    for &i in &order {
        let (x, y) = side_px(slope, p[i][0], p[i][2], cam, centre);
        let r = SCALE * m.radius[i] as f32;
        let in_contact = m.contact[k] & (1 << i) != 0;
        let color = if i == 0 { BODY_COLOR } else { LEG_COLORS[i - 1] };
        let outline = if in_contact { Some(((0, 0, 0), 2.5)) } else { Some((color, 1.5)) };
        circle(pm, x, y, r, color, if i == 0 { 200 } else { 230 }, outline);
    }
}

fn draw_top(pm: &mut Pixmap, m: &Motion, k: usize) {
    let (w, h) = (pm.width() as f32, pm.height() as f32);
    let p = &m.pos[k];
    let cam = (camera_x(m, k), 0.0);
    let to_px = |x: f32, y: f32| (w / 2.0 + SCALE * (x - cam.0), h / 2.0 - SCALE * (y - cam.1));
    // Ground grid every 0.25 m.
    let span_x = w / SCALE / 2.0 + 0.3;
    let span_y = h / SCALE / 2.0 + 0.3;
    for t in ((cam.0 - span_x) / 0.25).floor() as i32..=((cam.0 + span_x) / 0.25).ceil() as i32 {
        let x = t as f32 * 0.25;
        let c = if t % 4 == 0 { (153, 153, 153) } else { (204, 204, 204) };
        line(pm, to_px(x, cam.1 - span_y), to_px(x, cam.1 + span_y), c, 1.0);
    }
    for t in ((cam.1 - span_y) / 0.25).floor() as i32..=((cam.1 + span_y) / 0.25).ceil() as i32 {
        let y = t as f32 * 0.25;
        line(pm, to_px(cam.0 - span_x, y), to_px(cam.0 + span_x, y), (204, 204, 204), 1.0);
    }
    let body = to_px(p[0][0], p[0][1]);
    for i in 1..N_SPHERES {
        line(pm, body, to_px(p[i][0], p[i][1]), (153, 153, 153), 1.5);
    }
    // Lowest first.
    let mut order: Vec<usize> = (0..N_SPHERES).collect();
    order.sort_by(|&i, &j| p[i][2].total_cmp(&p[j][2]));
    for &i in &order {
        let (x, y) = to_px(p[i][0], p[i][1]);
        let r = SCALE * m.radius[i] as f32;
        let in_contact = m.contact[k] & (1 << i) != 0;
        let color = if i == 0 { BODY_COLOR } else { LEG_COLORS[i - 1] };
        let outline = if in_contact { Some(((0, 0, 0), 2.5)) } else { Some((color, 1.5)) };
        circle(pm, x, y, r, color, if i == 0 { 170 } else { 230 }, outline);
    }
}

fn text_overlay(rgb: &mut [u8], size: (u32, u32), lines: &[(String, (i32, i32), u32)]) -> Result<(), String> {
    font::register();
    let root = BitMapBackend::with_buffer(rgb, size).into_drawing_area();
    for (text, pos, px) in lines {
        root.draw(&Text::new(text.as_str(), *pos, (FAMILY, *px).into_font().color(&BLACK))).map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// Render one frame (index `k` into the motion) as RGB, `GIF_SIZE`.
pub fn render_frame(m: &Motion, k: usize) -> Result<Vec<u8>, super::ReportError> {
    let (w, h) = GIF_SIZE;
    let header = 34;
    let half = w / 2;
    let mut pm = Pixmap::new(w, h).ok_or("cannot allocate a frame")?;
    pm.fill(Color::WHITE);
    let mut side = Pixmap::new(half - 4, h - header).ok_or("cannot allocate a frame")?;
    side.fill(Color::WHITE);
    draw_side(&mut side, m, k);
    let mut top = Pixmap::new(half - 4, h - header).ok_or("cannot allocate a frame")?;
    top.fill(Color::from_rgba8(245, 245, 245, 255));
    draw_top(&mut top, m, k);
    let pp = tiny_skia::PixmapPaint::default();
    pm.draw_pixmap(0, header as i32, side.as_ref(), &pp, Transform::identity(), None);
    pm.draw_pixmap(half as i32 + 4, header as i32, top.as_ref(), &pp, Transform::identity(), None);
    // A divider.
    line(&mut pm, (half as f32, header as f32), (half as f32, h as f32), (153, 153, 153), 1.0);
    let mut rgb: Vec<u8> = pm.data().chunks_exact(4).flat_map(|px| [px[0], px[1], px[2]]).collect();
    let t = k as f64 * m.dt;
    let feet: String = (0..4).filter(|i| m.contact[k] & (1 << (i + 1)) != 0).map(|i| LEG_NAMES[i]).collect::<Vec<_>>().join(" ");
    let mut lines = vec![
        (format!("{}   t = {t:.2} s   x = {:+.2} m", m.title, m.pos[k][0][0]), (10, 8), 17),
        ("side (slope at 25°)".to_string(), (8, header as i32 + 6), 13),
        ("top (x uphill →)".to_string(), (half as i32 + 12, header as i32 + 6), 13),
        (
            format!("on the ground: {}", if feet.is_empty() { "none (airborne)".into() } else { feet }),
            (half as i32 + 12, h as i32 - 40),
            13,
        ),
        ("ticks 0.25 m".to_string(), (8, h as i32 - 22), 13),
    ];
    lines.push(("legs:".to_string(), (w as i32 - 190, h as i32 - 22), 13));
    text_overlay(&mut rgb, (w, h), &lines)?;
    // Colour key for the legs, bottom right.
    type KeyLabel = (String, (i32, i32), (u8, u8, u8));
    let key: Vec<KeyLabel> =
        (0..4).map(|i| (LEG_NAMES[i].to_string(), (w as i32 - 150 + 36 * i as i32, h as i32 - 22), LEG_COLORS[i])).collect();
    font::register();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        for (text, pos, c) in &key {
            root.draw(&Text::new(text.as_str(), *pos, (FAMILY, 13.0, FontStyle::Bold).into_font().color(&RGBColor(c.0, c.1, c.2))))
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(rgb)
}

/// Write frame `k` of the motion as a PNG still.
pub fn write_frame_png(m: &Motion, k: usize, path: &Path) -> Result<(), super::ReportError> {
    let (w, h) = GIF_SIZE;
    let rgb = render_frame(m, k.min(m.pos.len().saturating_sub(1)))?;
    let mut pm = Pixmap::new(w, h).ok_or("cannot allocate a frame")?;
    for (dst, src) in pm.data_mut().chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        dst.copy_from_slice(&[src[0], src[1], src[2], 255]);
    }
    let bytes = pm.encode_png().map_err(|e| format!("{}: cannot encode: {e}", path.display()))?;
    Ok(crate::files::write_atomic(path, &bytes)?)
}

/// Write the motion as an animated GIF, 25 frames per second, looping.
pub fn write_gif(m: &Motion, path: &Path) -> Result<(), super::ReportError> {
    if m.pos.is_empty() {
        return Err("the motion has no frames".into());
    }
    let (w, h) = GIF_SIZE;
    let pal: Vec<u8> = palette().into_iter().flatten().collect();
    // Encoded into a temporary file beside `path` and renamed (crate::files): never a partial GIF.
    Ok(crate::files::write_atomic_with(path, |tmp| {
        let file = std::fs::File::create(tmp).map_err(|e| format!("{}: cannot create: {e}", path.display()))?;
        let mut enc =
            gif::Encoder::new(std::io::BufWriter::new(file), w as u16, h as u16, &pal).map_err(|e| format!("{}: {e}", path.display()))?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(|e| format!("{}: {e}", path.display()))?;
        let step = (GIF_STRIDE as f64 * H / m.dt).round().max(1.0) as usize;
        let mut indices = Vec::with_capacity((w * h) as usize);
        let mut previous: Option<Vec<u8>> = None;
        for k in (0..m.pos.len()).step_by(step) {
            let rgb = render_frame(m, k).map_err(|e| e.to_string())?;
            quantize(&rgb, &mut indices);
            // After the first frame, pixels that did not change are transparent: the frame below
            // shows through (disposal "keep"), and long transparent runs compress well.
            let pixels: Vec<u8> = match &previous {
                None => indices.clone(),
                Some(prev) => indices.iter().zip(prev).map(|(&now, &before)| if now == before { UNCHANGED } else { now }).collect(),
            };
            let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, pixels, Some(UNCHANGED));
            frame.delay = GIF_DELAY;
            frame.dispose = gif::DisposalMethod::Keep;
            enc.write_frame(&frame).map_err(|e| format!("{}: {e}", path.display()))?;
            previous = Some(indices.clone());
        }
        // The trailer and the buffer's last bytes, with their errors (a drop would hide them).
        let mut out = enc.into_inner().map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        std::io::Write::flush(&mut out).map_err(|e| format!("{}: cannot write: {e}", path.display()))
    })?)
}

/// One run for the page's player: positions rounded to the millimetre, flattened.
#[derive(Debug, Clone, Serialize)]
pub struct PlayerRun {
    /// Identifier (`Earth-60`), used in the run menu.
    pub id: String,
    /// Title.
    pub title: String,
    /// Radii (body, FL, FR, BL, BR), m.
    pub radius: [f64; N_SPHERES],
    /// Seconds between frames.
    pub dt: f64,
    /// The slope, degrees (the side view tilts the ground by it).
    pub slope_deg: f64,
    /// The CPG's period, s, over which the camera averages: absent at SPEC's (1/1.5 s), which
    /// the page takes then.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    /// Per frame, 15 numbers: x, y, z of body, FL, FR, BL, BR, in mm.
    pub frames: Vec<[i32; 15]>,
    /// Per frame, contact bits (bit 0 body, bits 1..4 legs).
    pub contact: Vec<u8>,
}

/// Sub-sample a motion to `every`-th frame for the player.
pub fn player_run(id: String, m: &Motion, every: usize) -> PlayerRun {
    let every = every.max(1);
    let frames = m
        .pos
        .iter()
        .step_by(every)
        .map(|p| {
            let mut out = [0i32; 15];
            for i in 0..N_SPHERES {
                for c in 0..3 {
                    out[3 * i + c] = (p[i][c] * 1000.0).round() as i32;
                }
            }
            out
        })
        .collect();
    PlayerRun {
        id,
        title: m.title.clone(),
        radius: m.radius,
        dt: m.dt * every as f64,
        slope_deg: m.slope_deg,
        period: (m.cpg_period != cpg_period(crate::model::constants::CPG_FREQUENCY)).then_some(m.cpg_period),
        frames,
        contact: m.contact.iter().step_by(every).copied().collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palette_and_quantizer_agree() {
        let pal = palette();
        assert_eq!(pal.len(), 256);
        let mut idx = Vec::new();
        quantize(&[255, 255, 255, 0, 0, 0, 204, 102, 0, 128, 128, 128], &mut idx);
        assert_eq!(pal[idx[0] as usize], [255, 255, 255]);
        assert_eq!(pal[idx[1] as usize], [0, 0, 0]);
        assert_eq!(pal[idx[2] as usize], [204, 102, 0]);
        let g = pal[idx[3] as usize];
        assert!((g[0] as i32 - 128).abs() <= 4 && g[0] == g[1] && g[1] == g[2], "{g:?}");
    }

    #[test]
    fn a_short_motion_makes_a_gif() {
        let m = simulate(&Design::centre(), &Scenario::with_steps(9.81, 60.0, 100), 4, "centre".into(), Engine::default());
        assert_eq!(m.pos.len(), 100);
        assert!(m.contact.iter().any(|&c| c != 0), "the feet start on the ground");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.gif");
        write_gif(&m, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        write_frame_png(&m, 50, &dir.path().join("m.png")).unwrap();
        if let Some(keep) = std::env::var_os("REPORT_TEST_OUT") {
            let keep = std::path::PathBuf::from(keep);
            std::fs::create_dir_all(&keep).unwrap();
            std::fs::copy(dir.path().join("m.png"), keep.join("motion_frame.png")).unwrap();
        }
        let p = player_run("x".into(), &m, 8);
        assert_eq!(p.frames.len(), 13);
        assert_eq!(p.frames[0][2], 340, "body starts at h_ref = 0.34 m");
    }
}
