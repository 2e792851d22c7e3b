//! The optimiser league: every method on the same starts with the same budget, one study store
//! per method, then a table and a figure of best-so-far loss against budget.
//!
//! A league is a set of ordinary studies that differ only in `optimizer`: same environments,
//! force caps, seeds and study seed (so every trial starts from the same seeded design for
//! every method), the same budget in forward-pass equivalents. Each store resumes, shards and
//! merges like any study; [`summarize`] and [`write_outputs`] read the records.

use crate::analysis::stats::Spread;
use crate::optimize::OptimizerKind;
use crate::report::font::{self, FAMILY};
use crate::report::ReportError;
use crate::study::config::{Overrides, StudyConfig};
use crate::study::{TrialRecord, TrialStatus};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What a league runs.
#[derive(Debug, Clone, PartialEq)]
pub struct League {
    /// The methods, in table order.
    pub methods: Vec<OptimizerKind>,
    /// Environment names or gravities.
    pub envs: Vec<String>,
    /// Force caps, N/kg.
    pub caps: Vec<f64>,
    /// Seeds per environment and force cap.
    pub seeds: usize,
    /// Budget per trial, forward-pass equivalents.
    pub budget: f64,
    /// The study seed (the league's starts).
    pub study_seed: u64,
    /// Horizon, control steps.
    pub steps: Option<usize>,
    /// The model every trial simulates (its gradient at that model's price).
    pub model: crate::sim::Model,
    /// What drives the legs (SPEC's CPG unless the posture controller, docs/RIGID.md §14).
    pub controller: crate::sim::Controller,
    /// The bounds of the morphology parameters (SPEC's unless given).
    pub bounds: crate::model::Bounds,
    /// The world's fields other than SPEC's (slope, friction coefficient, mass budget).
    pub world: Vec<(crate::limits::WorldField, f64)>,
}

impl League {
    /// The reduced study of SPEC 9 (Moon, Mars, g6.5, Earth) at 30 and 60 N/kg, 16 seeds,
    /// every method, 1350 forward-pass equivalents (300 Adam iterations at 4.5, the study's default
    /// Adam), study seed 1.
    pub fn reduced() -> Self {
        Self {
            methods: vec![OptimizerKind::Adam, OptimizerKind::Sgd, OptimizerKind::Random, OptimizerKind::Cmaes, OptimizerKind::Multistart],
            envs: ["moon", "mars", "g6.5", "earth"].map(String::from).to_vec(),
            caps: vec![30.0, 60.0],
            seeds: 16,
            budget: 1350.0,
            study_seed: 1,
            steps: None,
            model: crate::sim::Model::Spec,
            controller: crate::sim::Controller::Cpg,
            bounds: crate::model::Bounds::SPEC,
            world: Vec::new(),
        }
    }

    /// The study configuration of one method.
    pub fn config(&self, method: OptimizerKind) -> Result<StudyConfig, crate::study::config::ConfigError> {
        let mut o =
            Overrides { envs: Some(self.envs.clone()), caps: Some(self.caps.clone()), seeds: Some(self.seeds), ..Overrides::default() }
                .with("optimizer", method)
                .with("budget", self.budget)
                .with("study_seed", self.study_seed);
        if let Some(steps) = self.steps {
            o = o.with("steps", steps);
        }
        if self.model != crate::sim::Model::Spec {
            o = o.with("model", self.model);
        }
        if !self.controller.is_cpg() {
            o = o.with("controller", self.controller);
        }
        if !self.bounds.is_spec() {
            o = o.with("bounds", self.bounds);
        }
        for &(field, value) in &self.world {
            o = o.with(field.key(), value);
        }
        StudyConfig::resolve(None, &o)
    }

    /// The study configuration of every method, in table order, all checked before any runs
    /// (a budget that one method cannot take refuses the league, not its last store); a method
    /// listed twice is refused like an environment or a force cap listed twice.
    pub fn configs(&self) -> Result<Vec<(OptimizerKind, StudyConfig)>, crate::study::config::ConfigError> {
        for (i, m) in self.methods.iter().enumerate() {
            if self.methods[..i].contains(m) {
                return Err(crate::study::config::invalid("methods", format!("method {m} is listed twice in methods")));
            }
        }
        self.methods.iter().map(|&m| Ok((m, self.config(m)?))).collect()
    }

    /// The store of one method in `dir`.
    pub fn store_path(dir: &Path, method: OptimizerKind) -> PathBuf {
        dir.join(format!("{}.sqlite", method.name()))
    }
}

/// One cell of the league's table: a method in one environment and force cap.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// The method.
    pub method: String,
    /// Environment name.
    pub environment: String,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Force cap, N/kg.
    pub force_cap: f64,
    /// Trials (finished or failed).
    pub trials: usize,
    /// Final loss over finished trials.
    pub final_loss: Spread,
    /// Mean `d_x` of the final designs, m.
    pub mean_d_x: f64,
    /// Final designs with `d_x > 0.5` m.
    pub climbers: usize,
    /// Survivors (SPEC 10).
    pub survivors: usize,
    /// Mean CPU seconds per trial.
    pub cpu_seconds: f64,
    /// Mean budget spent, forward-pass equivalents.
    pub budget_spent: f64,
}

/// The table: one cell per (method, environment, force cap), environments by gravity.
pub fn summarize(records: &[(String, Vec<TrialRecord>)]) -> Vec<Cell> {
    let mut cells = Vec::new();
    for (method, rs) in records {
        let mut keys: Vec<(f64, String, f64)> = rs.iter().map(|r| (r.gravity, r.environment.clone(), r.force_cap)).collect();
        keys.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.total_cmp(&b.2)));
        keys.dedup();
        for (g, env, cap) in keys {
            let group: Vec<&TrialRecord> = rs.iter().filter(|r| r.environment == env && r.force_cap == cap).collect();
            let done: Vec<&&TrialRecord> = group.iter().filter(|r| r.status == TrialStatus::Done).collect();
            let losses: Vec<f64> = done.iter().map(|r| r.final_loss).collect();
            let n = done.len().max(1) as f64;
            cells.push(Cell {
                method: method.clone(),
                environment: env,
                gravity: g,
                force_cap: cap,
                trials: group.len(),
                final_loss: Spread::of(&losses),
                mean_d_x: done.iter().map(|r| r.d_x()).sum::<f64>() / n,
                climbers: done.iter().filter(|r| r.d_x() > 0.5).count(),
                survivors: group.iter().filter(|r| r.survivor).count(),
                cpu_seconds: group.iter().map(|r| r.cpu_seconds).filter(|c| c.is_finite()).sum::<f64>() / group.len().max(1) as f64,
                budget_spent: group.iter().map(|r| r.budget_spent).sum::<f64>() / group.len().max(1) as f64,
            });
        }
    }
    cells
}

/// The table as Markdown: one row per environment and force cap, one block of columns per
/// metric, methods side by side; the lowest mean loss of a row in bold.
pub fn table_markdown(cells: &[Cell], methods: &[String]) -> String {
    let mut rows: Vec<(f64, String, f64)> = cells.iter().map(|c| (c.gravity, c.environment.clone(), c.force_cap)).collect();
    rows.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.total_cmp(&b.0)).then(a.1.cmp(&b.1)));
    rows.dedup();
    let find = |m: &str, env: &str, cap: f64| cells.iter().find(|c| c.method == m && c.environment == env && c.force_cap == cap);
    let mut s = String::new();
    let _ = writeln!(s, "| environment | cap | method | trials | final loss, mean ± sd | mean d_x (m) | climbers (d_x > 0.5) | survivors | CPU s / trial | budget spent (fpe) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for (_, env, cap) in &rows {
        let best = methods
            .iter()
            .filter_map(|m| find(m, env, *cap).map(|c| c.final_loss.mean))
            .filter(|v| v.is_finite())
            .fold(f64::INFINITY, f64::min);
        for m in methods {
            let Some(c) = find(m, env, *cap) else { continue };
            let loss = format!("{:+.3} ± {:.3}", c.final_loss.mean, c.final_loss.sd);
            let loss = if c.final_loss.mean == best { format!("**{loss}**") } else { loss };
            let _ = writeln!(
                s,
                "| {env} | {cap} | {m} | {} | {loss} | {:.3} | {} | {} | {:.2} | {:.0} |",
                c.trials, c.mean_d_x, c.climbers, c.survivors, c.cpu_seconds, c.budget_spent
            );
        }
    }
    s
}

/// Totals per method over the whole league: `(method, trials, mean final loss, climbers,
/// survivors, mean CPU s per trial)`.
pub fn totals(cells: &[Cell], methods: &[String]) -> Vec<(String, usize, f64, usize, usize, f64)> {
    methods
        .iter()
        .map(|m| {
            let cs: Vec<&Cell> = cells.iter().filter(|c| &c.method == m).collect();
            let trials: usize = cs.iter().map(|c| c.trials).sum();
            let w = |f: &dyn Fn(&Cell) -> f64| cs.iter().map(|c| f(c) * c.trials as f64).sum::<f64>() / trials.max(1) as f64;
            (
                m.clone(),
                trials,
                w(&|c| c.final_loss.mean),
                cs.iter().map(|c| c.climbers).sum(),
                cs.iter().map(|c| c.survivors).sum(),
                w(&|c| c.cpu_seconds),
            )
        })
        .collect()
}

/// The table as CSV.
pub fn table_csv(cells: &[Cell]) -> String {
    let mut s = String::from(
        "method,environment,gravity,force_cap,trials,final_loss_mean,final_loss_sd,mean_d_x,climbers,survivors,cpu_seconds_per_trial,budget_spent\n",
    );
    for c in cells {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            c.method,
            c.environment,
            c.gravity,
            c.force_cap,
            c.trials,
            c.final_loss.mean,
            c.final_loss.sd,
            c.mean_d_x,
            c.climbers,
            c.survivors,
            c.cpu_seconds,
            c.budget_spent
        );
    }
    s
}

/// The mean best-so-far loss of `records` at each budget in `grid` (a trial counts from its
/// first evaluation on; the step function holds its last improvement).
pub fn mean_curve(records: &[&TrialRecord], grid: &[f64]) -> Vec<Option<f64>> {
    grid.iter()
        .map(|&x| {
            let vals: Vec<f64> =
                records.iter().filter_map(|r| r.best_curve.iter().take_while(|(b, _)| *b <= x + 1e-9).last().map(|p| p.1)).collect();
            (vals.len() == records.len() && !vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64)
        })
        .collect()
}

/// Okabe–Ito colours by method.
fn method_color(i: usize) -> RGBColor {
    [
        RGBColor(0, 114, 178),
        RGBColor(230, 159, 0),
        RGBColor(120, 120, 120),
        RGBColor(204, 121, 167),
        RGBColor(0, 158, 115),
        RGBColor(213, 94, 0),
        RGBColor(86, 180, 233),
    ][i % 7]
}

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("drawing failed: {e}")
}

/// The figure: mean best-so-far loss against budget, one panel per environment and force cap
/// (rows: caps, columns: environments by gravity), one line per method.
pub fn draw_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    records: &[(String, Vec<TrialRecord>)],
    budget: f64,
) -> Result<(), String> {
    let mut envs: Vec<(f64, String)> = records.iter().flat_map(|(_, rs)| rs.iter().map(|r| (r.gravity, r.environment.clone()))).collect();
    envs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    envs.dedup();
    let mut caps: Vec<f64> = records.iter().flat_map(|(_, rs)| rs.iter().map(|r| r.force_cap)).collect();
    caps.sort_by(f64::total_cmp);
    caps.dedup();
    let (title, rest) = root.split_vertically(56);
    title
        .draw(&Text::new(
            format!("Best loss evaluated so far vs budget spent (mean over seeds; {budget:.0} forward-pass equivalents per trial)"),
            (16, 14),
            (FAMILY, 24.0, FontStyle::Bold).into_font().color(&BLACK),
        ))
        .map_err(err)?;
    let (w, _) = rest.dim_in_pixel();
    let (plots, legend) = rest.split_horizontally(w.saturating_sub(170));
    let panels = plots.split_evenly((caps.len().max(1), envs.len().max(1)));
    let grid: Vec<f64> = (1..=200).map(|k| budget * k as f64 / 200.0).collect();
    for (k, panel) in panels.iter().enumerate() {
        let (cap, (_, env)) = (caps[k / envs.len()], &envs[k % envs.len()]);
        let mut lines = Vec::new();
        for (i, (m, rs)) in records.iter().enumerate() {
            let group: Vec<&TrialRecord> = rs.iter().filter(|r| &r.environment == env && r.force_cap == cap).collect();
            if group.is_empty() {
                continue;
            }
            let pts: Vec<(f64, f64)> = grid.iter().zip(mean_curve(&group, &grid)).filter_map(|(&x, y)| y.map(|y| (x, y))).collect();
            lines.push((i, m.clone(), pts));
        }
        let ys: Vec<f64> = lines.iter().flat_map(|l| l.2.iter().map(|p| p.1)).filter(|y| y.is_finite()).collect();
        // The y range: from the lowest mean to the highest level after 5% of the budget.
        let lo = ys.iter().cloned().fold(f64::INFINITY, f64::min);
        let tenth: Vec<f64> = lines.iter().filter_map(|l| l.2.iter().find(|p| p.0 >= budget * 0.05).map(|p| p.1)).collect();
        let hi = tenth.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo { (lo, hi) } else { (-1.0, 1.0) };
        let pad = 0.08 * (hi - lo);
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{env} · {cap} N/kg"), (FAMILY, 18.0, FontStyle::Bold).into_font())
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..budget, (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("budget spent (forward passes)")
            .y_desc("best loss so far")
            .x_labels(5)
            .y_labels(6)
            .label_style((FAMILY, 13).into_font())
            .axis_desc_style((FAMILY, 13).into_font())
            .y_label_formatter(&|v| format!("{v:.2}"))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .max_light_lines(1)
            .light_line_style(RGBColor(240, 240, 240))
            .draw()
            .map_err(err)?;
        for (i, _, pts) in &lines {
            // Above the panel's range the line is left out (it enters from the top), not clamped.
            let inside: Vec<(f64, f64)> = pts.iter().copied().skip_while(|&(_, y)| y > hi + pad).collect();
            chart.draw_series(LineSeries::new(inside, method_color(*i).stroke_width(3))).map_err(err)?;
        }
    }
    for (i, (m, _)) in records.iter().enumerate() {
        let y = 60 + 34 * i as i32;
        legend.draw(&PathElement::new(vec![(10, y), (50, y)], method_color(i).stroke_width(4))).map_err(err)?;
        legend.draw(&Text::new(m.clone(), (58, y - 9), (FAMILY, 18).into_font())).map_err(err)?;
    }
    Ok(())
}

/// Write `league.md` (the table), `league.csv` and `league_curves.png|svg` into `out`.
pub fn write_outputs(out: &Path, records: &[(String, Vec<TrialRecord>)], budget: f64, header: &str) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(out).map_err(|e| ReportError::Directory { path: out.to_path_buf(), detail: e.to_string() })?;
    font::register();
    let methods: Vec<String> = records.iter().map(|r| r.0.clone()).collect();
    let cells = summarize(records);
    let mut md = String::new();
    let _ = writeln!(md, "{header}\n");
    let _ = writeln!(md, "| method | trials | mean final loss | climbers | survivors | CPU s / trial |\n|---|---|---|---|---|---|");
    for (m, n, loss, climbers, survivors, cpu) in totals(&cells, &methods) {
        let _ = writeln!(md, "| {m} | {n} | {loss:+.3} | {climbers} | {survivors} | {cpu:.2} |");
    }
    let _ = writeln!(md, "\n{}", table_markdown(&cells, &methods));
    let md_path = out.join("league.md");
    crate::files::write_atomic(&md_path, md.as_bytes())?;
    let csv_path = out.join("league.csv");
    crate::files::write_atomic(&csv_path, table_csv(&cells).as_bytes())?;
    let png = out.join("league_curves.png");
    let svg = out.join("league_curves.svg");
    let mut caps: Vec<f64> = records.iter().flat_map(|(_, rs)| rs.iter().map(|r| r.force_cap)).collect();
    caps.sort_by(f64::total_cmp);
    caps.dedup();
    let size = (1500u32, 60 + 330 * caps.len().max(1) as u32);
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw_curves(&root, records, budget)?;
        root.present().map_err(err)?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw_curves(&root, records, budget)?;
        root.present().map_err(err)?;
    }
    Ok(vec![md_path, csv_path, png, svg])
}
