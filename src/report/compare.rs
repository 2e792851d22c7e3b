//! Several studies side by side (`spheropod compare`): for each of the paper's findings, its
//! verdict under each study with a 90% bootstrap interval over seeds on every number the rule
//! reads, and survival and body mass per cell, each with its interval
//! ([`crate::analysis::bootstrap`]). It is how SPEC's model, the rigid model with SPEC's CPG
//! and the rigid model with posture control are read against one another (docs/RESULTS.md).
//!
//! Layout of the output directory:
//!
//! ```text
//! DIR/index.html          the page (figures embedded)
//! DIR/compare.md          the same tables in Markdown
//! DIR/figures/*.png|svg   survival and body mass fraction against gravity, every study
//! DIR/tables/*.csv        the tables; compare_numbers.csv and compare_cells.csv in full precision
//! ```

use crate::analysis::bootstrap::{resample, Interval, Judgement, Resampled, Settings, DECISIVE_SHARE, LEVEL};
use crate::analysis::environments;
use crate::analysis::findings::Unit;
use crate::report::figures::{write_comparison_figure, ComparedSeries, FigureFile};
use crate::report::html::tables_page;
use crate::report::tables::{Table, Value};
use crate::report::{mkdir, write, ReportError};
use crate::sim::SurvivorCriteria;
use crate::study::TrialRecord;
use std::path::{Path, PathBuf};

/// One study to compare.
#[derive(Debug, Clone)]
pub struct Study {
    /// How the tables name it (`SPEC`, `rigid, cpg`, ...).
    pub label: String,
    /// Where it came from (the store's path), for the page's provenance.
    pub source: String,
    /// Its trials.
    pub records: Vec<TrialRecord>,
    /// Its survivor thresholds (its configuration's).
    pub criteria: SurvivorCriteria,
}

/// What [`write_comparison`] wrote and found.
#[derive(Debug, Clone)]
pub struct ComparisonOutcome {
    /// The page.
    pub index: PathBuf,
    /// Each study's resampled findings and cells, in the studies' order.
    pub studies: Vec<(String, Resampled)>,
}

fn text(s: impl Into<String>) -> Value {
    Value::Text(s.into())
}

fn show_interval(unit: Unit, value: f64, i: Option<Interval>) -> String {
    match i {
        Some(i) if value.is_finite() => format!("{} [{}, {}]", unit.show(value), unit.show(i.lo), unit.show(i.hi)),
        _ => unit.show(value),
    }
}

/// The claims of every study, the first study's order first.
fn claims(studies: &[(String, Resampled)]) -> Vec<(String, String, String)> {
    let mut out: Vec<(String, String, String)> = Vec::new();
    for (_, r) in studies {
        for f in &r.findings {
            if !out.iter().any(|c| c.1 == f.finding.claim) {
                out.push((f.finding.topic.clone(), f.finding.claim.clone(), f.finding.rule.clone()));
            }
        }
    }
    out
}

/// The tables, in the page's order: verdicts, the findings' numbers, survival and body mass
/// per cell (shown), and the numbers and cells in full precision (CSV only).
pub fn comparison_tables(studies: &[(String, Resampled)]) -> Vec<Table> {
    let labels: Vec<&str> = studies.iter().map(|(l, _)| l.as_str()).collect();
    let claims = claims(studies);
    let find = |r: &Resampled, claim: &str| r.findings.iter().find(|f| f.finding.claim == claim).cloned();
    let resamples = studies.first().map_or(0, |s| s.1.settings.resamples);

    let mut verdicts = Vec::new();
    let mut numbers = Vec::new();
    let mut numbers_full = Vec::new();
    for (topic, claim, rule) in &claims {
        let mut row = vec![text(topic), text(claim)];
        for (label, r) in studies {
            match find(r, claim) {
                None => row.push(text("not checked")),
                Some(f) => {
                    row.push(text(f.judgement.label()));
                    numbers.push(vec![
                        text(claim),
                        text(label),
                        text(f.judgement.label()),
                        text(f.finding.verdict.label()),
                        Value::Frac(f.agreeing),
                        Value::Frac(f.differing),
                        text(f.show_numbers()),
                    ]);
                    for n in &f.numbers {
                        numbers_full.push(vec![
                            text(label),
                            text(claim),
                            text(&n.number.name),
                            Value::Num(n.number.value, 4),
                            Value::Num(n.interval.map_or(f64::NAN, |i| i.lo), 4),
                            Value::Num(n.interval.map_or(f64::NAN, |i| i.hi), 4),
                            Value::Count(n.interval.map_or(0, |i| i.replicates)),
                        ]);
                    }
                }
            }
        }
        row.push(text(rule));
        verdicts.push(row);
    }
    let counts = studies
        .iter()
        .map(|(label, r)| {
            let n = |j: Judgement| r.findings.iter().filter(|f| f.judgement == j).count();
            format!(
                "{label}: {} agree, {} differ, {} inconclusive, {} without data",
                n(Judgement::Agrees),
                n(Judgement::Differs),
                n(Judgement::Inconclusive),
                n(Judgement::NoData)
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let mut verdict_headers = vec!["topic".to_string(), "claim".to_string()];
    verdict_headers.extend(labels.iter().map(|l| l.to_string()));
    verdict_headers.push("rule".into());

    // Every cell of any study, by force cap, then gravity.
    let mut cells: Vec<crate::analysis::Cell> = studies.iter().flat_map(|(_, r)| r.cells.iter().map(|c| c.cell.clone())).collect();
    cells.sort_by(|x, y| x.force_cap.total_cmp(&y.force_cap).then(x.gravity.total_cmp(&y.gravity)).then(x.environment.cmp(&y.environment)));
    cells.dedup();
    let mut cell_rows = Vec::new();
    let mut cell_full = Vec::new();
    for cell in &cells {
        let mut row = vec![text(&cell.environment), Value::gravity(cell.gravity), Value::Num(cell.force_cap, 0)];
        for (label, r) in studies {
            match r.cells.iter().find(|c| c.cell == *cell) {
                None => row.extend([text("–"), text("–"), text("–")]),
                Some(c) => {
                    row.push(text(format!("{} of {}", c.survivors, c.runs)));
                    row.push(text(show_interval(Unit::Fraction, c.survival, c.survival_interval)));
                    row.push(text(show_interval(Unit::Fraction, c.body_mass_fraction, c.body_mass_fraction_interval)));
                    cell_full.push(vec![
                        text(label),
                        text(&cell.environment),
                        Value::gravity(cell.gravity),
                        Value::Num(cell.force_cap, 0),
                        Value::Count(c.runs),
                        Value::Count(c.survivors),
                        Value::Num(c.survival, 4),
                        Value::Num(c.survival_interval.map_or(f64::NAN, |i| i.lo), 4),
                        Value::Num(c.survival_interval.map_or(f64::NAN, |i| i.hi), 4),
                        Value::Num(c.body_mass_fraction, 4),
                        Value::Num(c.body_mass_fraction_interval.map_or(f64::NAN, |i| i.lo), 4),
                        Value::Num(c.body_mass_fraction_interval.map_or(f64::NAN, |i| i.hi), 4),
                    ]);
                }
            }
        }
        cell_rows.push(row);
    }
    let mut cell_headers = vec!["environment".to_string(), "g (m/s²)".to_string(), "a_max (N/kg)".to_string()];
    for l in &labels {
        cell_headers.extend([format!("{l}: survivors"), format!("{l}: survival [90%]"), format!("{l}: body mass fraction [90%]")]);
    }
    let level = format!("{:.0}%", 100.0 * LEVEL);
    vec![
        Table {
            file: "compare_verdicts.csv".into(),
            title: "The paper's findings under each study".into(),
            note: format!(
                "Each study's verdict, judged over {resamples} bootstrap replicates of its seeds (resampled within each environment and \
                 force cap): agrees or differs when the rule does so in at least {:.0}% of the replicates (the {level} interval of the \
                 deciding number lies on one side of the threshold), inconclusive otherwise. {counts}.",
                100.0 * DECISIVE_SHARE
            ),
            headers: verdict_headers,
            rows: verdicts,
            shown: true,
        },
        Table {
            file: "compare_findings.csv".into(),
            title: format!("The findings' numbers, with {level} intervals over seeds"),
            note: "Per finding and study: the judgement, the verdict on the study's own seeds, the share of replicates that agree and \
                   that differ, and every number the rule reads as value [5th, 95th percentile of the replicates]."
                .into(),
            headers: [
                "claim",
                "study",
                "judgement",
                "verdict on the study's seeds",
                "replicates agreeing",
                "replicates differing",
                "numbers [90%]",
            ]
            .map(String::from)
            .to_vec(),
            rows: numbers,
            shown: true,
        },
        Table {
            file: "compare_survival.csv".into(),
            title: format!("Survival and body mass per cell, with {level} intervals over seeds"),
            note: "Per environment and force cap and study: survivors of trials, the survival rate and the survivors' mean body mass \
                   fraction m_b/M, each as value [5th, 95th percentile of the replicates]; – without survivors."
                .into(),
            headers: cell_headers,
            rows: cell_rows,
            shown: true,
        },
        Table {
            file: "compare_numbers.csv".into(),
            title: "The findings' numbers, full precision".into(),
            note: "One row per study, finding and number: its value, its interval and the replicates in which it exists.".into(),
            headers: ["study", "claim", "number", "value", "low", "high", "replicates"].map(String::from).to_vec(),
            rows: numbers_full,
            shown: false,
        },
        Table {
            file: "compare_cells.csv".into(),
            title: "Survival and body mass per cell, full precision".into(),
            note: "One row per study and cell.".into(),
            headers: [
                "study",
                "environment",
                "g",
                "a_max",
                "trials",
                "survivors",
                "survival",
                "survival low",
                "survival high",
                "body mass fraction",
                "body mass fraction low",
                "body mass fraction high",
            ]
            .map(String::from)
            .to_vec(),
            rows: cell_full,
            shown: false,
        },
    ]
}

/// A study with the text that came from the user or a store (its label, its source, its
/// environments' names) cleaned of control characters ([`crate::report::text::clean`]).
fn cleaned(s: &Study) -> Study {
    let clean = crate::report::text::clean;
    Study {
        label: clean(&s.label),
        source: clean(&s.source),
        records: s.records.iter().map(|r| TrialRecord { environment: clean(&r.environment), ..r.clone() }).collect(),
        criteria: s.criteria,
    }
}

/// Resample every study (`tick` once per replicate of any study), then write the page, the
/// Markdown, the figures and the tables into `out`.
pub fn write_comparison(
    studies: &[Study],
    settings: Settings,
    out: &Path,
    tick: &(dyn Fn() + Sync),
) -> Result<ComparisonOutcome, ReportError> {
    let fig_dir = out.join("figures");
    let tab_dir = out.join("tables");
    for d in [out, &fig_dir, &tab_dir] {
        mkdir(d)?;
    }
    // The labels, sources and environment names cleaned of control characters once, as
    // `report` cleans its input (for SVG, Markdown, CSV and the terminal).
    let studies: Vec<Study> = studies.iter().map(cleaned).collect();
    let studies = &studies[..];
    let resampled: Vec<(String, Resampled)> =
        studies.iter().map(|s| (s.label.clone(), resample(&s.records, &s.criteria, settings, tick))).collect();
    let tables = comparison_tables(&resampled);
    for t in &tables {
        t.write_csv(&tab_dir)?;
    }
    let all: Vec<TrialRecord> = studies.iter().flat_map(|s| s.records.iter().cloned()).collect();
    let envs = environments(&all);
    let series = |pick: fn(&crate::analysis::bootstrap::JudgedCell) -> (f64, Option<Interval>)| -> Vec<ComparedSeries> {
        resampled
            .iter()
            .map(|(label, r)| ComparedSeries {
                label: label.clone(),
                points: r
                    .cells
                    .iter()
                    .map(|c| {
                        let (v, i) = pick(c);
                        (c.cell.force_cap, c.cell.gravity, v, i.map_or(f64::NAN, |i| i.lo), i.map_or(f64::NAN, |i| i.hi))
                    })
                    .collect(),
            })
            .collect()
    };
    let level = format!("{:.0}%", 100.0 * LEVEL);
    let mut figures = Vec::new();
    let (png, svg) = write_comparison_figure(
        &fig_dir,
        "compare_survival",
        "Survival rate",
        "trials that survive",
        &series(|c| (c.survival, c.survival_interval)),
        &envs,
    )?;
    figures.push(FigureFile {
        stem: "compare_survival".into(),
        title: "Survival rate vs gravity, every study".into(),
        caption: format!("Fraction of trials that survive, one line per study, bars: {level} bootstrap intervals over seeds."),
        png,
        svg,
    });
    let (png, svg) = write_comparison_figure(
        &fig_dir,
        "compare_body_mass",
        "Survivors' body mass fraction",
        "body mass fraction m_b/M",
        &series(|c| (c.body_mass_fraction, c.body_mass_fraction_interval)),
        &envs,
    )?;
    figures.push(FigureFile {
        stem: "compare_body_mass".into(),
        title: "Body mass fraction vs gravity, every study".into(),
        caption: format!(
            "The survivors' mean body mass fraction, one line per study (a cell without survivors has no point and breaks the line), \
             bars: {level} bootstrap intervals over seeds (a cell of one survivor has none)."
        ),
        png,
        svg,
    });

    let provenance: Vec<(String, String)> = studies
        .iter()
        .map(|s| (s.label.clone(), format!("{} ({} trials)", s.source, s.records.len())))
        .chain([
            ("bootstrap".to_string(), format!("{} replicates, seed {}, {level} percentile intervals", settings.resamples, settings.seed)),
            ("made by".to_string(), crate::study::store::code_version()),
        ])
        .collect();

    write(&out.join("compare.md"), &crate::report::tables_markdown("Studies side by side", &provenance, &tables, &figures))?;
    let page = tables_page(
        "spheropod — studies side by side",
        &format!("The paper's findings, survival and body mass under each study, with {level} bootstrap intervals over seeds."),
        &provenance,
        &tables,
        &figures,
    )?;
    let index = out.join("index.html");
    write(&index, &page)?;
    Ok(ComparisonOutcome { index, studies: resampled })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::study;

    #[test]
    fn three_studies_write_every_table_and_figure() {
        let dir = std::env::temp_dir().join(format!("spheropod-compare-{}", std::process::id()));
        let a = study(6);
        let mut b = study(6);
        for r in &mut b {
            r.terms.d_x -= 0.8;
            r.survivor = r.terms.d_x > 0.5 && r.metrics.body_contact_frac <= 0.1;
        }
        let studies: Vec<Study> = [("SPEC", a), ("rigid, cpg", b)]
            .into_iter()
            .map(|(label, records)| Study {
                label: label.into(),
                source: format!("{label}.sqlite"),
                records,
                criteria: SurvivorCriteria::default(),
            })
            .collect();
        let out = write_comparison(&studies, Settings { resamples: 40, seed: 1 }, &dir, &|| {}).unwrap();
        for f in ["index.html", "compare.md", "tables/compare_verdicts.csv", "tables/compare_cells.csv", "figures/compare_survival.png"] {
            assert!(dir.join(f).is_file(), "{f}");
        }
        let md = std::fs::read_to_string(dir.join("compare.md")).unwrap();
        assert!(md.contains("| topic | claim | SPEC | rigid, cpg | rule |"), "{md}");
        // Each study's verdict table column names a judgement per claim.
        let verdicts = std::fs::read_to_string(dir.join("tables/compare_verdicts.csv")).unwrap();
        assert_eq!(verdicts.lines().count(), 1 + out.studies[0].1.findings.len());
        let cells = std::fs::read_to_string(dir.join("tables/compare_cells.csv")).unwrap();
        assert_eq!(cells.lines().count(), 1 + 2 * out.studies[0].1.cells.len());
        std::fs::remove_dir_all(&dir).ok();
    }
}
