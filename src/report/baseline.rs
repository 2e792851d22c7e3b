//! A second study beside the report's own (`spheropod report --baseline STORE`): survival and
//! the survivors' body mass per environment and force cap, the gait classes and how far the
//! phases moved per force cap, and the paper's findings, for both studies side by side. It is
//! how the default study (multi-start Adam) is read against SPEC's Adam on the same starts
//! (docs/RESULTS.md), and works for any two stores (another optimiser, model or friction).
//!
//! Each study is analysed with its own survivor thresholds; the cells are the union of both
//! studies' cells, a cell missing from one shown as empty there.

use crate::analysis::findings::{findings, Finding};
use crate::analysis::gait::{circular_distance, GaitClass};
use crate::analysis::stats::percentile;
use crate::analysis::{Analysis, Cell};
use crate::model::design::PHASE;
use crate::model::Design;
use crate::report::tables::{Table, Value};
use crate::sim::SurvivorCriteria;
use crate::study::{TrialRecord, TrialStatus};

/// The study to compare with.
#[derive(Debug, Clone)]
pub struct Baseline {
    /// How the tables name it (e.g. `adam`, or the store's file name).
    pub label: String,
    /// Its trials.
    pub records: Vec<TrialRecord>,
    /// Its survivor thresholds (its configuration's).
    pub criteria: SurvivorCriteria,
}

/// The comparison tables, in the order the report shows them: findings, survival and body
/// mass per cell, gaits and phases per force cap. `ours` are the report's own records and
/// thresholds, `our_findings` its findings.
pub fn baseline_tables(records: &[TrialRecord], criteria: &SurvivorCriteria, our_findings: &[Finding], base: &Baseline) -> Vec<Table> {
    let ours = Analysis::compute(records, criteria);
    let theirs = Analysis::compute(&base.records, &base.criteria);
    let their_findings = findings(&theirs);
    vec![
        findings_table(our_findings, &their_findings, &base.label),
        cells_table(&ours, &theirs, &base.label),
        gaits_table(records, &ours, &base.records, &theirs, &base.label),
    ]
}

fn text(s: impl Into<String>) -> Value {
    Value::Text(s.into())
}

fn findings_table(ours: &[Finding], theirs: &[Finding], label: &str) -> Table {
    let mut rows = Vec::new();
    for f in ours {
        let other = theirs.iter().find(|o| o.claim == f.claim);
        rows.push(vec![
            text(&f.topic),
            text(&f.claim),
            text(f.verdict.label()),
            text(other.map_or("not checked", |o| o.verdict.label())),
            text(&f.ours),
            text(other.map_or(String::new(), |o| o.ours.clone())),
        ]);
    }
    let agree = |fs: &[Finding]| fs.iter().filter(|f| f.verdict.label() == "agrees").count();
    Table {
        file: "baseline_findings.csv".into(),
        title: format!("The paper's findings, beside {label}"),
        note: format!(
            "The verdicts of this study and of {label}, each computed from its own numbers by the same rules: {} of {} agree here, {} of {} there.",
            agree(ours),
            ours.len(),
            agree(theirs),
            theirs.len()
        ),
        headers: ["topic", "claim", "verdict", &format!("verdict, {label}"), "ours", &format!("{label}'s")]
            .map(String::from)
            .to_vec(),
        rows,
        shown: true,
    }
}

/// Every cell of either study, by force cap, then gravity.
fn union_cells(a: &Analysis, b: &Analysis) -> Vec<Cell> {
    let mut cells: Vec<Cell> = a.survival.iter().chain(&b.survival).map(|r| r.cell.clone()).collect();
    cells.sort_by(|x, y| x.force_cap.total_cmp(&y.force_cap).then(x.gravity.total_cmp(&y.gravity)).then(x.environment.cmp(&y.environment)));
    cells.dedup();
    cells
}

fn cells_table(ours: &Analysis, theirs: &Analysis, label: &str) -> Table {
    let mut rows = Vec::new();
    for cell in union_cells(ours, theirs) {
        let survival = |a: &Analysis| a.survival.iter().find(|r| r.cell == cell).map(|r| (r.runs, r.survivors));
        let morph = |a: &Analysis| {
            a.morphology.iter().find(|r| r.cell == cell && r.survivors > 0).map(|r| (r.body_mass_fraction.mean, r.body_radius.mean))
        };
        let count = |v: Option<(usize, usize)>, pick: fn((usize, usize)) -> usize| v.map_or(text("–"), |v| Value::Count(pick(v)));
        let (s_ours, s_theirs) = (survival(ours), survival(theirs));
        let (m_ours, m_theirs) = (morph(ours), morph(theirs));
        rows.push(vec![
            text(&cell.environment),
            Value::gravity(cell.gravity),
            Value::Num(cell.force_cap, 0),
            count(s_ours, |v| v.0),
            count(s_ours, |v| v.1),
            count(s_theirs, |v| v.0),
            count(s_theirs, |v| v.1),
            m_ours.map_or(text("–"), |m| Value::Frac(m.0)),
            m_theirs.map_or(text("–"), |m| Value::Frac(m.0)),
            m_ours.map_or(text("–"), |m| Value::Num(m.1, 3)),
            m_theirs.map_or(text("–"), |m| Value::Num(m.1, 3)),
        ]);
    }
    Table {
        file: "baseline_cells.csv".into(),
        title: format!("Survival and body mass, beside {label}"),
        note: format!(
            "Per environment and force cap: trials and survivors of this study and of {label}, and the survivors' mean body mass fraction and body radius (– without survivors)."
        ),
        headers: [
            "environment",
            "g (m/s²)",
            "force cap (N/kg)",
            "trials",
            "survivors",
            &format!("trials, {label}"),
            &format!("survivors, {label}"),
            "body mass fraction",
            &format!("body mass fraction, {label}"),
            "r_b (m)",
            &format!("r_b (m), {label}"),
        ]
        .map(String::from)
        .to_vec(),
        rows,
        shown: true,
    }
}

/// The median over finished runs of the circular distance between a phase's start and its
/// final value (each of the three free phases counted), in radians; NaN without runs.
pub fn median_phase_change(records: &[TrialRecord]) -> f64 {
    let mut d: Vec<f64> = Vec::new();
    for r in records.iter().filter(|r| r.status == TrialStatus::Done) {
        // Only the phases are read, and they are their raw entries whatever the bounds.
        let start = Design { raw: r.initial_raw }.theta_spec();
        d.extend((PHASE..PHASE + 3).map(|j| circular_distance(r.design_theta[j], start[j])));
    }
    d.retain(|x| x.is_finite());
    percentile(&d, 0.5)
}

fn gaits_table(records: &[TrialRecord], ours: &Analysis, base_records: &[TrialRecord], theirs: &Analysis, label: &str) -> Table {
    let mut caps: Vec<f64> = ours.gaits.iter().chain(&theirs.gaits).map(|g| g.cell.force_cap).collect();
    caps.sort_by(f64::total_cmp);
    caps.dedup();
    // Survivors per class at one cap (None: every cap).
    let classes = |a: &Analysis, cap: Option<f64>| {
        let mut n = [0usize; 3];
        for g in a.gaits.iter().filter(|g| cap.is_none_or(|c| g.cell.force_cap == c)) {
            for (k, c) in g.class_counts.iter().enumerate() {
                n[k] += c;
            }
        }
        n
    };
    let phase = |rs: &[TrialRecord], cap: Option<f64>| {
        let picked: Vec<TrialRecord> = rs.iter().filter(|r| cap.is_none_or(|c| r.force_cap == c)).cloned().collect();
        median_phase_change(&picked)
    };
    let mut rows = Vec::new();
    for cap in caps.iter().map(|&c| Some(c)).chain([None]) {
        let mut row = vec![cap.map_or(text("all"), |c| Value::Num(c, 0))];
        for (a, rs) in [(ours, records), (theirs, base_records)] {
            let n = classes(a, cap);
            let total: usize = n.iter().sum();
            row.push(Value::Count(total));
            for k in [GaitClass::Aerial, GaitClass::TrotPace, GaitClass::Walk] {
                let c = n[k as usize];
                row.push(if total > 0 { Value::Frac(c as f64 / total as f64) } else { text("–") });
            }
            row.push(Value::Num(phase(rs, cap), 2));
        }
        rows.push(row);
    }
    let mut headers: Vec<String> = vec!["force cap (N/kg)".into()];
    for who in ["", &format!(", {label}")] {
        headers.extend(
            ["survivors", "aerial share", "trot/pace share", "walk share", "median phase change (rad)"].map(|h| format!("{h}{who}")),
        );
    }
    Table {
        file: "baseline_gaits.csv".into(),
        title: format!("Gaits and phases, beside {label}"),
        note: format!(
            "Gait classes among survivors, and the median circular distance of a phase from its random start over all finished runs (uniform independent phases give π/2 = 1.57), for this study and for {label}. Four uniformly random phases are classed aerial 6%, trot/pace 3%, walk 91%."
        ),
        headers,
        rows,
        shown: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::record;

    const THETA: [f64; crate::model::N_PARAMS] = [0.1, 0.1, 0.1, 0.1, 0.2, 0.3, 0.2, 0.1, 1.0, 2.0, 3.0];

    #[test]
    fn phase_change_is_circular_and_median() {
        let mut r = record("Moon", 1.62, 60.0, 0, THETA);
        r.initial_raw = Design::from_theta_spec(THETA).unwrap().raw;
        // Moved by 0.5, by 2π - 0.25 (0.25 away) and by 3.0.
        r.design_theta[PHASE] = THETA[PHASE] + 0.5;
        r.design_theta[PHASE + 1] = THETA[PHASE + 1] + std::f64::consts::TAU - 0.25;
        r.design_theta[PHASE + 2] = THETA[PHASE + 2] + 3.0;
        assert!((median_phase_change(std::slice::from_ref(&r)) - 0.5).abs() < 1e-12);
        r.status = TrialStatus::Failed("x".into());
        assert!(median_phase_change(&[r]).is_nan());
    }

    #[test]
    fn cells_of_both_studies_side_by_side() {
        let criteria = SurvivorCriteria::default();
        let ours = vec![record("Moon", 1.62, 60.0, 0, THETA), record("Moon", 1.62, 60.0, 1, THETA)];
        let mut lost = record("Moon", 1.62, 60.0, 0, THETA);
        lost.status = TrialStatus::Failed("x".into());
        let base = Baseline { label: "adam".into(), records: vec![lost, record("Earth", 9.81, 60.0, 0, THETA)], criteria };
        let found = findings(&Analysis::compute(&ours, &criteria));
        let tables = baseline_tables(&ours, &criteria, &found, &base);
        assert_eq!(tables.len(), 3);
        let cells = &tables[1];
        // Moon in both, Earth only in the baseline.
        assert_eq!(cells.rows.len(), 2);
        let moon = &cells.rows[0];
        assert_eq!(moon[0].display(), "Moon");
        assert_eq!(
            (moon[3].display(), moon[4].display(), moon[5].display(), moon[6].display()),
            ("2".into(), "2".into(), "1".into(), "0".into())
        );
        let earth = &cells.rows[1];
        assert_eq!((earth[3].display(), earth[4].display(), earth[6].display()), ("–".into(), "–".into(), "1".into()));
        // Every finding of ours has a row with the baseline's verdict.
        assert_eq!(tables[0].rows.len(), found.len());
        assert!(tables[0].to_markdown().contains("verdict, adam"));
        // The gait table: one row per cap and "all".
        assert_eq!(tables[2].rows.len(), 2);
    }
}
