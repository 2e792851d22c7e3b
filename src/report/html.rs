//! `index.html`: one self-contained page (no network, no external files needed) with the
//! figures (PNG embedded as base64 data URIs), the tables, the configuration and code version,
//! the paper's findings beside ours, and a canvas player (play, pause, scrub) for the best run
//! of each environment and force cap, its trajectories inlined as JSON.
//!
//! The page checks itself on load: every image decoded, no script error or `console.error`,
//! the player advances and paints. It writes the verdict into `#selftest` (`data-status` `ok`
//! or `fail`), which the browser test reads.

use crate::analysis::coverage::Coverage;
use crate::analysis::findings::{Finding, Verdict};
use crate::report::figures::FigureFile;
use crate::report::motion::PlayerRun;
use crate::report::tables::Table;
use crate::report::ReportError;
use maud::{html, Markup, PreEscaped, DOCTYPE};

/// Everything the page shows.
pub struct Page<'a> {
    /// Title.
    pub title: String,
    /// Lines about the source: store path, code versions, dates.
    pub provenance: Vec<(String, String)>,
    /// The configuration as TOML.
    pub configuration: String,
    /// What is missing.
    pub coverage: &'a Coverage,
    /// Findings.
    pub findings: &'a [Finding],
    /// Figures (their PNGs are embedded).
    pub figures: &'a [FigureFile],
    /// Tables.
    pub tables: &'a [Table],
    /// Player runs.
    pub runs: &'a [PlayerRun],
    /// Relative paths of the GIFs, by run id.
    pub gifs: Vec<(String, String)>,
    /// Relative directory of the CSVs (`tables`).
    pub tables_dir: String,
    /// Relative directory of the figures (`figures`).
    pub figures_dir: String,
}

/// Standard base64 with padding (the `base64` crate).
pub fn base64(bytes: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

pub(crate) const STYLE: &str = r##"
body { font-family: "DejaVu Sans", Verdana, sans-serif; margin: 0 auto; max-width: 1240px; padding: 0 18px 60px; color: #1a1a1a; line-height: 1.45; }
h1 { margin: 22px 0 4px; } h2 { margin-top: 38px; border-bottom: 2px solid #ddd; padding-bottom: 4px; }
nav a { margin-right: 14px; }
table { border-collapse: collapse; margin: 8px 0 4px; font-size: 13px; }
th, td { border: 1px solid #d6d6d6; padding: 3px 7px; text-align: right; vertical-align: top; }
th { background: #f3f3f3; text-align: center; }
td.text { text-align: left; }
.scroll { overflow-x: auto; max-width: 100%; }
.note { color: #444; font-size: 14px; max-width: 980px; }
.agrees { background: #d9f2e1; font-weight: bold; color: #14532d; text-align: center; }
.differs { background: #fbdcdc; font-weight: bold; color: #7f1d1d; text-align: center; }
.nodata { background: #eee; color: #555; text-align: center; }
.inconclusive { background: #fdf0c8; font-weight: bold; color: #6b4e00; text-align: center; }
figure { margin: 24px 0; } figure img { max-width: 100%; border: 1px solid #e4e4e4; }
figcaption { font-size: 14px; color: #333; max-width: 980px; }
.warn { background: #fff4d6; border: 1px solid #e0c060; padding: 8px 12px; }
.ok { background: #e6f5ea; border: 1px solid #8fc79f; padding: 8px 12px; }
pre { background: #f7f7f7; border: 1px solid #e2e2e2; padding: 10px; overflow-x: auto; font-size: 13px; }
#player { border: 1px solid #ccc; padding: 10px; display: inline-block; }
#player canvas { display: block; background: #fff; }
#controls { margin-top: 8px; display: flex; gap: 10px; align-items: center; flex-wrap: wrap; }
#scrub { width: 420px; }
#selftest { font-size: 12px; color: #666; margin-top: 40px; }
"##;

const PLAYER_JS: &str = r##"
"use strict";
(function () {
  var errors = [];
  window.addEventListener("error", function (e) { errors.push(String(e.message || e)); });
  var origError = console.error;
  console.error = function () { errors.push(Array.prototype.join.call(arguments, " ")); origError.apply(console, arguments); };

  var RUNS = JSON.parse(document.getElementById("runs-data").textContent);
  var canvas = document.getElementById("stage");
  var ctx = canvas ? canvas.getContext("2d") : null;
  var menu = document.getElementById("run");
  var playBtn = document.getElementById("play");
  var scrub = document.getElementById("scrub");
  var clock = document.getElementById("clock");
  var LEG = ["FL", "FR", "BL", "BR"];
  var COLORS = ["rgb(96,96,120)", "rgb(213,94,0)", "rgb(230,159,0)", "rgb(0,114,178)", "rgb(86,180,233)"];
  var SCALE = 165;
  var player = { run: null, index: 0, frame: 0, playing: false, t: 0, last: null, camera: [] };
  window.spheropodPlayer = player;

  // The camera: the body's x averaged over one CPG period (the run's period, SPEC's 1/1.5 s
  // when absent) centred on the frame. Its height likewise, never below h_ref.
  function cameraTrack(run, c) {
    var period = run.period || 1 / 1.5;
    var n = run.frames.length, half = Math.max(1, Math.round(0.5 * period / run.dt)), out = new Array(n);
    for (var k = 0; k < n; k++) {
      var lo = Math.max(0, k - half), hi = Math.min(n - 1, k + half), s = 0;
      for (var j = lo; j <= hi; j++) s += run.frames[j][c] / 1000;
      out[k] = s / (hi - lo + 1);
    }
    return out;
  }
  function pos(run, k, i) { var f = run.frames[k]; return [f[3 * i] / 1000, f[3 * i + 1] / 1000, f[3 * i + 2] / 1000]; }
  function inContact(run, k, i) { return (run.contact[k] & (1 << i)) !== 0; }

  function ball(x, y, r, color, contact, alpha) {
    ctx.globalAlpha = alpha; ctx.fillStyle = color;
    ctx.beginPath(); ctx.arc(x, y, Math.max(1, r), 0, 2 * Math.PI); ctx.fill();
    ctx.globalAlpha = 1; ctx.lineWidth = contact ? 2.5 : 1.5; ctx.strokeStyle = contact ? "#000" : color; ctx.stroke();
  }
  function seg(a, b, color, w) { ctx.strokeStyle = color; ctx.lineWidth = w; ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke(); }

  function drawSide(run, k, x0, y0, w, h) {
    ctx.save(); ctx.beginPath(); ctx.rect(x0, y0, w, h); ctx.clip();
    ctx.fillStyle = "#fff"; ctx.fillRect(x0, y0, w, h);
    var slope = run.slope_deg * Math.PI / 180, s = Math.sin(slope), c = Math.cos(slope);
    var b = pos(run, k, 0), cam = [player.camera[k], Math.max(0.32, player.cameraZ[k])];
    var cx = cam[0] * c - cam[1] * s, cz = cam[0] * s + cam[1] * c;
    function px(x, z) { var wx = x * c - z * s, wz = x * s + z * c; return [x0 + w / 2 + SCALE * (wx - cx), y0 + h * 0.5 - SCALE * (wz - cz)]; }
    var a = px(cam[0] - 3, 0), e = px(cam[0] + 3, 0);
    ctx.fillStyle = "#ccc"; ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(e[0], e[1]); ctx.lineTo(e[0], y0 + h + 400); ctx.lineTo(a[0], y0 + h + 400); ctx.closePath(); ctx.fill();
    seg(a, e, "#666", 2);
    for (var t = Math.ceil((cam[0] - 3) / 0.25); t <= Math.floor((cam[0] + 3) / 0.25); t++) {
      var x = t * 0.25; seg(px(x, 0), px(x, t % 4 === 0 ? -0.05 : -0.025), "#666", 1.5);
    }
    var bp = px(b[0], b[2]);
    var legs = [1, 2, 3, 4].sort(function (i, j) { return pos(run, k, j)[1] - pos(run, k, i)[1]; });
    var order = legs.filter(function (i) { return pos(run, k, i)[1] > b[1]; }).concat([0], legs.filter(function (i) { return pos(run, k, i)[1] <= b[1]; }));
    for (var i = 1; i < 5; i++) { var p = pos(run, k, i); seg(bp, px(p[0], p[2]), "#999", 1.5); }
    order.forEach(function (i) { var p = pos(run, k, i), q = px(p[0], p[2]); ball(q[0], q[1], SCALE * run.radius[i], COLORS[i], inContact(run, k, i), i === 0 ? 0.8 : 0.9); });
    ctx.fillStyle = "#000"; ctx.font = "13px sans-serif"; ctx.fillText("side (slope at 25°), ticks 0.25 m", x0 + 8, y0 + 16);
    ctx.restore();
  }

  function drawTop(run, k, x0, y0, w, h) {
    ctx.save(); ctx.beginPath(); ctx.rect(x0, y0, w, h); ctx.clip();
    ctx.fillStyle = "#f5f5f5"; ctx.fillRect(x0, y0, w, h);
    var b = pos(run, k, 0), cam = [player.camera[k], 0];
    function px(x, y) { return [x0 + w / 2 + SCALE * (x - cam[0]), y0 + h / 2 - SCALE * (y - cam[1])]; }
    var sx = w / SCALE / 2 + 0.3, sy = h / SCALE / 2 + 0.3, t;
    for (t = Math.floor((cam[0] - sx) / 0.25); t <= Math.ceil((cam[0] + sx) / 0.25); t++) seg(px(t * 0.25, cam[1] - sy), px(t * 0.25, cam[1] + sy), t % 4 === 0 ? "#999" : "#ccc", 1);
    for (t = Math.floor((cam[1] - sy) / 0.25); t <= Math.ceil((cam[1] + sy) / 0.25); t++) seg(px(cam[0] - sx, t * 0.25), px(cam[0] + sx, t * 0.25), "#ccc", 1);
    var bp = px(b[0], b[1]);
    for (var i = 1; i < 5; i++) { var p = pos(run, k, i); seg(bp, px(p[0], p[1]), "#999", 1.5); }
    var order = [0, 1, 2, 3, 4].sort(function (i, j) { return pos(run, k, i)[2] - pos(run, k, j)[2]; });
    order.forEach(function (i) { var p = pos(run, k, i), q = px(p[0], p[1]); ball(q[0], q[1], SCALE * run.radius[i], COLORS[i], inContact(run, k, i), i === 0 ? 0.67 : 0.9); });
    ctx.fillStyle = "#000"; ctx.font = "13px sans-serif"; ctx.fillText("top (x uphill →)", x0 + 8, y0 + 16);
    ctx.restore();
  }

  function draw() {
    if (!ctx || !player.run) return;
    var run = player.run, k = player.frame, w = canvas.width, h = canvas.height, header = 30;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, w, h);
    drawSide(run, k, 0, header, w / 2 - 3, h - header);
    drawTop(run, k, w / 2 + 3, header, w / 2 - 3, h - header);
    var feet = LEG.filter(function (n, i) { return inContact(run, k, i + 1); });
    ctx.fillStyle = "#000"; ctx.font = "15px sans-serif";
    ctx.fillText(run.title + "   t = " + (k * run.dt).toFixed(2) + " s   on the ground: " + (feet.length ? feet.join(" ") : "none (airborne)"), 8, 20);
    if (scrub) scrub.value = String(k);
    if (clock) clock.textContent = (k * run.dt).toFixed(2) + " s / " + ((run.frames.length - 1) * run.dt).toFixed(2) + " s";
  }

  player.select = function (i) {
    player.index = i; player.run = RUNS[i] || null; player.frame = 0; player.t = 0;
    player.camera = player.run ? cameraTrack(player.run, 0) : [];
    player.cameraZ = player.run ? cameraTrack(player.run, 2) : [];
    if (scrub && player.run) { scrub.max = String(player.run.frames.length - 1); scrub.value = "0"; }
    draw();
  };
  player.tick = function (seconds) {
    if (!player.run) return;
    player.t += seconds;
    var n = player.run.frames.length;
    player.frame = Math.floor(player.t / player.run.dt) % n;
    draw();
  };
  function loop(now) {
    if (!player.playing) return;
    if (player.last !== null) player.tick(Math.min(0.1, (now - player.last) / 1000));
    player.last = now;
    window.requestAnimationFrame(loop);
  }
  player.play = function () {
    if (player.playing || !player.run) return;
    player.playing = true; player.last = null; if (playBtn) playBtn.textContent = "Pause";
    window.requestAnimationFrame(loop);
  };
  player.pause = function () { player.playing = false; if (playBtn) playBtn.textContent = "Play"; };
  player.seek = function (k) { if (!player.run) return; player.frame = Math.max(0, Math.min(player.run.frames.length - 1, k)); player.t = player.frame * player.run.dt; draw(); };

  if (menu) {
    RUNS.forEach(function (r, i) { var o = document.createElement("option"); o.value = String(i); o.textContent = r.title; menu.appendChild(o); });
    menu.addEventListener("change", function () { player.select(parseInt(menu.value, 10)); });
  }
  if (playBtn) playBtn.addEventListener("click", function () { if (player.playing) player.pause(); else player.play(); });
  if (scrub) scrub.addEventListener("input", function () { player.pause(); player.seek(parseInt(scrub.value, 10)); });
  if (RUNS.length) player.select(0);

  function painted() {
    if (!ctx) return false;
    var d = ctx.getImageData(0, 0, canvas.width, canvas.height).data, colored = 0;
    for (var i = 0; i < d.length; i += 16) if (Math.abs(d[i] - d[i + 1]) > 30 || Math.abs(d[i + 1] - d[i + 2]) > 30) colored++;
    return colored > 50;
  }

  function selftest() {
    var out = { images: 0, broken: [], runs: RUNS.length, advanced: null, painted: null, errors: errors };
    Array.prototype.forEach.call(document.images, function (img) {
      out.images++;
      if (!(img.complete && img.naturalWidth > 0)) out.broken.push(img.alt || img.src.slice(0, 60));
    });
    if (RUNS.length) {
      player.select(0);
      player.play();
      var f0 = player.frame;
      for (var i = 0; i < 45; i++) player.tick(1 / 60);
      out.advanced = player.frame > f0;
      out.painted = painted();
      out.frame = player.frame;
      player.pause();
      player.seek(0);
    }
    var ok = out.images > 0 && out.broken.length === 0 && errors.length === 0 && (RUNS.length === 0 || (out.advanced && out.painted));
    var el = document.getElementById("selftest");
    el.setAttribute("data-status", ok ? "ok" : "fail");
    el.textContent = "page self-check: " + (ok ? "ok" : "FAILED") + " " + JSON.stringify(out);
  }
  window.addEventListener("load", function () { window.setTimeout(selftest, 0); });
})();
"##;

/// A page of tables and figures without the study report's player (`spheropod compare`,
/// `spheropod terrain`): the title, a line on what it shows, the provenance, every shown table
/// (each linking its CSV under `tables/`) and every figure, its PNG embedded.
pub(crate) fn tables_page(
    title: &str,
    intro: &str,
    provenance: &[(String, String)],
    tables: &[Table],
    figures: &[FigureFile],
) -> Result<String, ReportError> {
    let images: Vec<(&FigureFile, String)> = figures
        .iter()
        .map(|f| std::fs::read(&f.png).map(|b| (f, base64(&b))).map_err(|e| ReportError::Render(format!("{}: {e}", f.png.display()))))
        .collect::<Result<_, _>>()?;
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { (title) }
                style { (PreEscaped(STYLE)) }
            }
            body {
                h1 { (title) }
                p.note { (intro) }
                table { @for (k, v) in provenance { tr { th { (k) } td.text { (v) } } } }
                @for t in tables.iter().filter(|t| t.shown) { (table_html(t, &format!("tables/{}", t.file))) }
                @for (f, b64) in &images {
                    figure {
                        img src=(format!("data:image/png;base64,{b64}")) alt=(f.title);
                        figcaption { b { (f.title) } " — " (f.caption) " " a href=(format!("figures/{}.svg", f.stem)) { "SVG" } }
                    }
                }
            }
        }
    };
    Ok(page.into_string())
}

/// The style of a cell that is a verdict (`agrees`, `differs`, `inconclusive`, `no data`).
fn verdict_class(v: &crate::report::tables::Value) -> Option<&'static str> {
    match v {
        crate::report::tables::Value::Text(t) => match t.as_str() {
            "agrees" => Some("agrees"),
            "differs" => Some("differs"),
            "inconclusive" => Some("inconclusive"),
            "no data" => Some("nodata"),
            _ => None,
        },
        _ => None,
    }
}

pub(crate) fn table_html(t: &Table, csv_href: &str) -> Markup {
    html! {
        h3 id=(format!("t-{}", t.file.trim_end_matches(".csv"))) { (t.title) }
        p.note { (t.note) " " a href=(csv_href) { "CSV" } }
        div.scroll {
            table {
                tr { @for h in &t.headers { th { (h) } } }
                @for row in &t.rows {
                    tr {
                        @for v in row {
                            @if let Some(class) = verdict_class(v) {
                                td class=(class) { (v.display()) }
                            } @else if matches!(v, crate::report::tables::Value::Text(_)) {
                                td.text { (v.display()) }
                            } @else {
                                td { (v.display()) }
                            }
                        }
                    }
                }
            }
        }
    }
}

fn findings_html(findings: &[Finding]) -> Markup {
    html! {
        div.scroll {
            table {
                tr { th { "topic" } th { "the paper's finding" } th { "paper" } th { "ours" } th { "verdict" } th { "rule" } }
                @for f in findings {
                    @let class = match f.verdict {
                        Verdict::Agrees => "agrees",
                        Verdict::Differs => "differs",
                        Verdict::NoData => "nodata",
                    };
                    tr {
                        td.text { (f.topic) }
                        td.text { (f.claim) }
                        td.text { (f.paper) }
                        td.text { (f.ours) }
                        td class=(class) { (f.verdict.label()) }
                        td.text { (f.rule) }
                    }
                }
            }
        }
    }
}

/// The page's HTML. `png_bytes` gives each figure's PNG (embedded as data URIs).
///
/// Built with `maud`, which escapes every interpolated value for HTML by construction; the
/// only text inserted unescaped is this file's own CSS and JavaScript and the player's JSON,
/// escaped for `<script>` by [`script_json`](crate::report::text::script_json).
pub fn render(page: &Page, png_bytes: &dyn Fn(&FigureFile) -> Result<Vec<u8>, ReportError>) -> Result<String, ReportError> {
    let figures: Vec<(&FigureFile, String)> =
        page.figures.iter().map(|f| png_bytes(f).map(|b| (f, base64(&b)))).collect::<Result<_, _>>()?;
    let lines = page.coverage.describe();
    let json = crate::report::text::script_json(&serde_json::to_string(page.runs).map_err(|e| ReportError::Render(e.to_string()))?);
    let markup = html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { (page.title) }
                style { (PreEscaped(STYLE)) }
            }
            body {
                (header_html(page))
                (status_html(page, &lines))
                h2 #findings { "The paper's findings beside ours" }
                p.note {
                    "Every verdict is computed from the numbers in this store by the rule in its row; the paper's numbers \
                     are quoted from its text (SPEC 12). They are findings to compare with, not targets."
                }
                (findings_html(page.findings))
                (motion_html(page))
                (figures_html(page, &figures))
                (tables_section_html(page))

                h2 #configuration { "Configuration and code version" }
                pre { (page.configuration) }

                div #selftest data-status="pending" { "page self-check: pending" }
                script type="application/json" #runs-data { (PreEscaped(json)) }
                script { (PreEscaped(PLAYER_JS)) }
            }
        }
    };
    Ok(markup.into_string())
}

/// The title, the page's one-line purpose and the navigation.
fn header_html(page: &Page) -> Markup {
    html! {
        h1 { (page.title) }
        p.note {
            "Differentiable co-design of five-sphere legged robots across planetary gravity: the analyses of \
             SPEC 10 on one study store, the figures of SPEC 11, and the paper's findings (SPEC 12) beside ours."
        }
        nav {
            a href="#status" { "Status" }
            a href="#findings" { "Findings" }
            a href="#motion" { "Motion" }
            a href="#figures" { "Figures" }
            a href="#tables" { "Tables" }
            a href="#configuration" { "Configuration" }
        }
    }
}

/// The provenance and whether the store is complete (`lines`: what is missing).
fn status_html(page: &Page, lines: &[String]) -> Markup {
    html! {
        h2 #status { "Status" }
        table {
            @for (k, v) in &page.provenance {
                tr { th { (k) } td.text { (v) } }
            }
        }
        @if lines.is_empty() {
            p.ok { "Complete: all " (page.coverage.expected_trials) " trials of the configuration are in the store." }
        } @else {
            div.warn {
                b { "Partial store." }
                " This report shows what is there."
                ul { @for l in lines { li { (l) } } }
            }
        }
    }
}

/// The player of the best runs and the links to their GIFs.
fn motion_html(page: &Page) -> Markup {
    html! {
        h2 #motion { "Motion: the best run of each environment and force cap" }
        @if page.runs.is_empty() {
            p.note { "No runs to animate." }
        } @else {
            p.note {
                "Re-simulated from the stored final designs. Left: side view with the slope drawn at 25°; right: \
                 top view, x uphill. A foot with a black outline is on the ground; grey lines are the virtual legs. Both views \
                 follow the body."
            }
            div #player {
                canvas #stage width="980" height="400" {}
                div #controls {
                    select #run aria-label="run" {}
                    button #play type="button" { "Play" }
                    input #scrub type="range" min="0" max="0" value="0" aria-label="time";
                    span #clock {}
                }
            }
            @if !page.gifs.is_empty() {
                p.note {
                    "The same runs as animated GIFs: "
                    @for (i, (id, href)) in page.gifs.iter().enumerate() {
                        @if i > 0 { " · " }
                        a href=(href) { (id) }
                    }
                }
            }
        }
    }
}

/// The figures, embedded as PNG data URIs (`figures`: each with its base64 PNG).
fn figures_html(page: &Page, figures: &[(&FigureFile, String)]) -> Markup {
    html! {
        h2 #figures { "Figures" }
        @for (f, b64) in figures {
            figure id=(f.stem) {
                img alt=(f.title) src={ "data:image/png;base64," (b64) };
                figcaption {
                    b { (f.title) "." } " " (f.caption) " "
                    a href={ (page.figures_dir) "/" (f.stem) ".svg" } { "SVG" }
                    " · "
                    a href={ (page.figures_dir) "/" (f.stem) ".png" } { "PNG" }
                }
            }
        }
    }
}

/// The tables: shown in full, or as a link to their CSV.
fn tables_section_html(page: &Page) -> Markup {
    html! {
        h2 #tables { "Tables" }
        @for t in page.tables {
            @if t.shown {
                (table_html(t, &format!("{}/{}", page.tables_dir, t.file)))
            } @else {
                h3 { (t.title) }
                p.note { (t.note) " " a href={ (page.tables_dir) "/" (t.file) } { "CSV" } " (" (t.rows.len()) " rows)." }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_standard() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }

    #[test]
    fn hostile_names_cannot_break_out_of_the_page() {
        use crate::analysis::coverage::Coverage;
        let coverage = Coverage { expected_trials: 1, present_trials: 1, missing_cells: vec![], partial_cells: vec![], unexpected: 0 };
        let evil = "</script><!--<script>alert(1)</script>\"'&\u{2028}";
        let runs = vec![crate::report::motion::PlayerRun {
            id: evil.into(),
            title: evil.into(),
            radius: [0.1; 5],
            dt: 0.1,
            slope_deg: 25.0,
            period: None,
            frames: vec![[0; 15]],
            contact: vec![0],
        }];
        let page = Page {
            title: evil.into(),
            provenance: vec![(evil.into(), evil.into())],
            configuration: evil.into(),
            coverage: &coverage,
            findings: &[],
            figures: &[],
            tables: &[],
            runs: &runs,
            gifs: vec![(evil.into(), "motion/x.gif".into())],
            tables_dir: "tables".into(),
            figures_dir: "figures".into(),
        };
        let h = render(&page, &|_| Ok(Vec::new())).unwrap();
        assert_eq!(h.matches("<script").count(), 2, "only the page's own two scripts");
        assert_eq!(h.matches("</script>").count(), 2);
        assert!(!h.contains("<!--"), "no comment opened");
        assert!(h.contains("&lt;/script&gt;&lt;!--"));
        let data = &h[h.find("runs-data").unwrap()..];
        let data = &data[data.find('>').unwrap() + 1..data.find("</script>").unwrap()];
        let back: serde_json::Value = serde_json::from_str(data).unwrap();
        assert_eq!(back[0]["title"], evil, "the JSON reads back to the same text");
    }
}
