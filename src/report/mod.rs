//! The report of a study (SPEC 10–12): figures as PNG and SVG, tables as CSV and Markdown, one
//! self-contained `index.html`, and animations of the best runs.
//!
//! - [`font`]: the embedded font every figure uses.
//! - [`figures`]: Fig. 2–5 and survival, body mass fraction and body radius versus gravity.
//! - [`tables`]: every table, as CSV and for `summary.md` and the page.
//! - [`motion`]: re-simulated runs as animated GIFs and as data for the page's player.
//! - [`html`]: the page.
//! - [`baseline`]: another study's survival, body mass, gaits and findings beside this one's.
//! - [`compare`]: several studies side by side, with bootstrap intervals over seeds.
//! - [`terrain`]: a terrain study's heat maps and climb limits.
//!
//! [`write_report`] takes plain data ([`ReportInput`]: records, thresholds, the configured
//! cells, the configuration text and code version), so it works on any set of records; the
//! `spheropod report` command fills it from a study store.
//!
//! Layout of the output directory:
//!
//! ```text
//! DIR/index.html          the page (figures embedded)
//! DIR/summary.md          tables and findings in Markdown
//! DIR/figures/*.png|svg   the figures
//! DIR/tables/*.csv        the tables
//! DIR/motion/*.gif        the best run of each environment and force cap
//! ```

pub mod baseline;
pub mod compare;
pub mod figures;
pub mod font;
pub mod html;
pub mod motion;
pub mod tables;
pub mod terrain;
pub mod text;

use crate::analysis::coverage::{coverage, Coverage, ExpectedCell};
use crate::analysis::findings::{findings, Finding};
use crate::analysis::survivors::best_run;
use crate::analysis::Analysis;
use crate::model::Design;
use crate::sim::{Scenario, SurvivorCriteria};
use crate::study::TrialRecord;
use figures::{BestRun, FigureData, FigureFile};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Why a report (or an animation) could not be written: the report layer's error type. Every
/// message is one line and names the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReportError {
    /// An output file could not be written.
    #[error(transparent)]
    File(#[from] crate::files::FileError),
    /// An output directory could not be made.
    #[error("{}: cannot create directory: {detail}", .path.display())]
    Directory {
        /// The directory.
        path: PathBuf,
        /// The operating system's reason.
        detail: String,
    },
    /// A figure, frame or animation could not be drawn or encoded (the drawing library's
    /// message, naming the file where there is one).
    #[error("{0}")]
    Render(String),
}

impl From<String> for ReportError {
    fn from(message: String) -> Self {
        ReportError::Render(message)
    }
}

impl From<&str> for ReportError {
    fn from(message: &str) -> Self {
        ReportError::Render(message.to_string())
    }
}

/// What a report is made from.
#[derive(Debug, Clone)]
pub struct ReportInput {
    /// The trials.
    pub records: Vec<TrialRecord>,
    /// The survivor thresholds (the study's configuration).
    pub criteria: SurvivorCriteria,
    /// The (environment, force cap, seeds) cells the configuration asks for; empty: unknown.
    pub expected: Vec<ExpectedCell>,
    /// The configuration, as text (TOML).
    pub configuration: String,
    /// Provenance lines: store path, the code version that made it, dates.
    pub provenance: Vec<(String, String)>,
    /// Animate the best runs (GIFs and the page's player).
    pub motion: bool,
    /// The study's trial settings, with whose model, controller, friction time and world the
    /// best runs are re-simulated ([`crate::optimize::trial::TrialSettings::scenario_for`]).
    pub settings: crate::optimize::trial::TrialSettings,
    /// The engine that re-simulates the best runs (the same frames either way).
    pub engine: crate::sim::Engine,
    /// Another study to show beside this one ([`baseline`]), if any.
    pub baseline: Option<baseline::Baseline>,
}

/// What [`write_report`] wrote.
#[derive(Debug, Clone)]
pub struct ReportOutcome {
    /// The output directory.
    pub dir: PathBuf,
    /// `index.html`.
    pub index: PathBuf,
    /// The figures.
    pub figures: Vec<FigureFile>,
    /// The GIFs, by run id.
    pub gifs: Vec<(String, PathBuf)>,
    /// The coverage of the configuration.
    pub coverage: Coverage,
    /// The findings.
    pub findings: Vec<Finding>,
    /// Trials and survivors analysed.
    pub trials: usize,
    /// Survivors.
    pub survivors: usize,
}

/// Frames per second of the page's player (every 32nd substep).
const PLAYER_EVERY: usize = 32;

fn union_sorted(mut a: Vec<f64>, b: impl IntoIterator<Item = f64>) -> Vec<f64> {
    a.extend(b);
    a.sort_by(f64::total_cmp);
    a.dedup();
    a
}

fn file_id(env: &str, cap: f64) -> String {
    text::file_stem(env, cap)
}

pub(crate) fn mkdir(p: &Path) -> Result<(), ReportError> {
    std::fs::create_dir_all(p).map_err(|e| ReportError::Directory { path: p.to_path_buf(), detail: e.to_string() })
}

pub(crate) fn write(p: &Path, text: &str) -> Result<(), ReportError> {
    Ok(crate::files::write_atomic(p, text.as_bytes())?)
}

/// The Markdown of a page of tables and figures ([`html::tables_page`]'s): the title, the
/// provenance as a list, every shown table under its title and note, every figure.
pub(crate) fn tables_markdown(title: &str, provenance: &[(String, String)], tables: &[tables::Table], figures: &[FigureFile]) -> String {
    let mut md = format!("# {}\n\n", text::markdown(title));
    for (k, v) in provenance {
        md.push_str(&format!("- {}: {}\n", text::markdown(k), text::markdown(v)));
    }
    for t in tables.iter().filter(|t| t.shown) {
        md.push_str(&format!("\n## {}\n\n{}\n\n{}", text::markdown(&t.title), text::markdown(&t.note), t.to_markdown()));
    }
    for f in figures {
        md.push_str(&format!("\n## {}\n\n![{}](figures/{}.png)\n\n{}\n", f.title, f.title, f.stem, f.caption));
    }
    md
}

/// A Markdown code fence longer than any run of backticks in `body`, so the body cannot close it.
fn fence(body: &str) -> String {
    let longest = body.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    "`".repeat(longest.max(2) + 1)
}

/// The best runs, re-simulated through `engine`, a lane batch at a time:
/// `(id, record, survivor, motion)`.
fn best_motions<'a>(
    records: &'a [TrialRecord],
    cells: &[(String, f64)],
    criteria: &SurvivorCriteria,
    settings: &crate::optimize::trial::TrialSettings,
    engine: crate::sim::Engine,
) -> Vec<(String, &'a TrialRecord, bool, motion::Motion)> {
    let picks: Vec<(String, &TrialRecord, bool, Design, Scenario, String)> = cells
        .iter()
        .filter_map(|(env, cap)| best_run(records, env, *cap, criteria).map(|(r, s)| (file_id(env, *cap), r, s)))
        .filter_map(|(id, r, survivor)| {
            // A run whose physics is out of bounds (a store written by something else) has no
            // finite motion to show.
            let physical = crate::limits::check_gravity(r.gravity).is_ok()
                && crate::limits::check_force_cap(r.force_cap).is_ok()
                && crate::limits::check_count(r.steps, crate::limits::MAX_STEPS).is_ok();
            if !physical {
                return None;
            }
            let design = Design::from_raw(r.design_raw).ok()?;
            let scenario = settings.scenario_for(r.gravity, r.force_cap, r.steps);
            let title = format!(
                "{} · {} N/kg · seed {} ({}, d_x {:.2} m)",
                r.environment,
                r.force_cap,
                r.seed,
                if survivor { "best survivor" } else { "best run, no survivor" },
                r.d_x()
            );
            Some((id, r, survivor, design, scenario, title))
        })
        .collect();
    crate::parallel::in_lane_batches(&picks, |chunk| {
        let cases: Vec<_> = chunk.iter().map(|(_, _, _, d, s, _)| (*d, *s)).collect();
        let recorded = crate::sim::batch::record_batch(engine, &cases, 1);
        chunk
            .iter()
            .zip(recorded)
            .map(|((id, r, survivor, _, scenario, title), (eval, traj))| {
                (id.clone(), *r, *survivor, motion::motion_of(&eval, &traj, scenario, 1, title.clone()))
            })
            .collect()
    })
}

/// Write the whole report into `out` (created if needed).
pub fn write_report(input: &ReportInput, out: &Path) -> Result<ReportOutcome, ReportError> {
    let input = &cleaned(input);
    let records = &input.records;
    let fig_dir = out.join("figures");
    let tab_dir = out.join("tables");
    for d in [out, &fig_dir, &tab_dir] {
        mkdir(d)?;
    }
    let analysis = Analysis::compute(records, &input.criteria);
    let found = findings(&analysis);
    let cover = coverage(records, &input.expected);
    let (force_caps, environments) = drawn_cells(input);

    let best = best_runs(input, &environments, &force_caps);
    let data = FigureData { analysis: &analysis, force_caps: force_caps.clone(), environments: environments.clone(), best };
    let figs = figures::write_figures(&data, &fig_dir)?;

    let mut tables = tables::all_tables(records, &analysis, &found);
    if let Some(base) = &input.baseline {
        tables.extend(baseline::baseline_tables(records, &input.criteria, &found, base));
    }
    for t in &tables {
        t.write_csv(&tab_dir)?;
    }

    let (gifs, runs) =
        if input.motion { write_motions(input, &out.join("motion"), &environments, &force_caps)? } else { (Vec::new(), Vec::new()) };

    write(&out.join("summary.md"), &summary_markdown(input, &cover, &figs, &gifs, &tables))?;

    let page = html::Page {
        title: "spheropod — study report".into(),
        provenance: input.provenance.clone(),
        configuration: input.configuration.clone(),
        coverage: &cover,
        findings: &found,
        figures: &figs,
        tables: &tables,
        runs: &runs,
        gifs: gifs.iter().map(|(id, _)| (id.clone(), format!("motion/{id}.gif"))).collect(),
        tables_dir: "tables".into(),
        figures_dir: "figures".into(),
    };
    let text =
        html::render(&page, &|f: &FigureFile| std::fs::read(&f.png).map_err(|e| ReportError::Render(format!("{}: {e}", f.png.display()))))?;
    let index = out.join("index.html");
    write(&index, &text)?;

    let survivors = analysis.survival.iter().map(|r| r.survivors).sum();
    Ok(ReportOutcome {
        dir: out.to_path_buf(),
        index,
        figures: figs,
        gifs,
        coverage: cover,
        findings: found,
        trials: records.len(),
        survivors,
    })
}

/// The input with the text that came from a store or a configuration cleaned of control
/// characters once (for SVG, CSV, Markdown and the terminal); each format then escapes it its
/// own way.
fn cleaned(input: &ReportInput) -> ReportInput {
    let mut input = input.clone();
    for r in &mut input.records {
        r.environment = text::clean(&r.environment);
    }
    for c in &mut input.expected {
        c.environment = text::clean(&c.environment);
    }
    for (k, v) in &mut input.provenance {
        *k = text::clean(k);
        *v = text::clean(v);
    }
    // Line by line: the configuration's own line breaks stay, any other control character goes.
    input.configuration = input.configuration.lines().map(text::clean).collect::<Vec<_>>().join("\n");
    input
}

/// What to draw: the configured force caps and environments, and any others present.
fn drawn_cells(input: &ReportInput) -> (Vec<f64>, Vec<(String, f64)>) {
    let records = &input.records;
    let force_caps = union_sorted(input.expected.iter().map(|c| c.force_cap).collect(), records.iter().map(|r| r.force_cap));
    let mut environments: Vec<(String, f64)> = input.expected.iter().map(|c| (c.environment.clone(), c.gravity)).collect();
    environments.extend(crate::analysis::environments(records));
    environments.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    environments.dedup();
    (force_caps, environments)
}

/// The best run of every environment and force cap (Fig. 2's panels).
fn best_runs<'a>(input: &'a ReportInput, environments: &[(String, f64)], force_caps: &[f64]) -> Vec<(String, f64, Option<BestRun<'a>>)> {
    let mut best = Vec::new();
    for (env, _) in environments {
        for &cap in force_caps {
            let b = best_run(&input.records, env, cap, &input.criteria).map(|(record, survivor)| BestRun { record, survivor });
            best.push((env.clone(), cap, b));
        }
    }
    best
}

/// The GIFs written: `(run id, path)`.
type Gifs = Vec<(String, PathBuf)>;

/// The best runs re-simulated and written as GIFs into `dir`, and their data for the page's
/// player.
fn write_motions(
    input: &ReportInput,
    dir: &Path,
    environments: &[(String, f64)],
    force_caps: &[f64],
) -> Result<(Gifs, Vec<motion::PlayerRun>), ReportError> {
    mkdir(dir)?;
    let cells: Vec<(String, f64)> = force_caps.iter().flat_map(|&cap| environments.iter().map(move |(e, _)| (e.clone(), cap))).collect();
    let motions = best_motions(&input.records, &cells, &input.criteria, &input.settings, input.engine);
    let written: Vec<Result<(String, PathBuf), ReportError>> = motions
        .par_iter()
        .map(|(id, _, _, m)| {
            let path = dir.join(format!("{id}.gif"));
            motion::write_gif(m, &path).map(|_| (id.clone(), path))
        })
        .collect();
    let mut gifs = Vec::new();
    for w in written {
        gifs.push(w?);
    }
    let runs = motions.iter().map(|(id, _, _, m)| motion::player_run(id.clone(), m, PLAYER_EVERY)).collect();
    Ok((gifs, runs))
}

/// The text of `summary.md`.
fn summary_markdown(
    input: &ReportInput,
    cover: &Coverage,
    figs: &[FigureFile],
    gifs: &[(String, PathBuf)],
    tables: &[tables::Table],
) -> String {
    let mut md = String::from("# spheropod study report\n\n");
    for (k, v) in &input.provenance {
        md.push_str(&format!("- **{}**: {}\n", text::markdown(k), text::markdown(v)));
    }
    md.push('\n');
    let lines = cover.describe();
    if lines.is_empty() {
        md.push_str(&format!("Complete: all {} trials of the configuration are in the store.\n\n", cover.expected_trials));
    } else {
        md.push_str("**Partial store** — this report shows what is there.\n\n");
        md.push_str(&tables::coverage_markdown(cover));
        md.push('\n');
    }
    md.push_str(&format!(
        "Survivor thresholds: d_x > {} m; body on the ground in at most {:.0}% of substeps; body penetration at most {} m; \
         leg overlap at most {} m.\n\n",
        input.criteria.min_d_x,
        100.0 * input.criteria.max_body_contact_frac,
        input.criteria.max_body_penetration,
        input.criteria.max_leg_overlap
    ));
    md.push_str("## Figures\n\n");
    for f in figs {
        md.push_str(&format!(
            "- [{}](figures/{}.png) ([SVG](figures/{}.svg)): {}\n",
            text::markdown(&f.title),
            f.stem,
            f.stem,
            text::markdown(&f.caption)
        ));
    }
    if !gifs.is_empty() {
        md.push_str("\nAnimations of the best run per environment and force cap: ");
        md.push_str(&gifs.iter().map(|(id, _)| format!("[{}](motion/{id}.gif)", text::markdown(id))).collect::<Vec<_>>().join(", "));
        md.push('\n');
    }
    for t in tables.iter().filter(|t| t.shown) {
        md.push_str(&format!(
            "\n## {}\n\n{} ([CSV](tables/{}))\n\n{}",
            text::markdown(&t.title),
            text::markdown(&t.note),
            t.file,
            t.to_markdown()
        ));
    }
    let configuration = input.configuration.trim_end();
    let f = fence(configuration);
    md.push_str(&format!("\n## Configuration\n\n{f}toml\n{configuration}\n{f}\n"));
    md
}
