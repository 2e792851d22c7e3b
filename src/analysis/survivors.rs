//! Survivors (SPEC 10): a finished trial whose final design climbs `d_x > 0.5 m`, whose body
//! never drags (in ground contact in at most 10% of substeps, penetration never above 0.01 m),
//! and whose legs never collide (no two leg spheres ever overlap by more than 0.01 m). The
//! thresholds are the study's configuration (`SurvivorCriteria`), stated in the report.

use crate::analysis::stats::ratio;
use crate::analysis::{cells, Cell};
use crate::sim::SurvivorCriteria;
use crate::study::{TrialRecord, TrialStatus};
use serde::Serialize;

/// Whether a record survives under `criteria`: it finished (a failed trial never survives)
/// and its final trajectory passes every criterion of SPEC 10.
pub fn is_survivor(record: &TrialRecord, criteria: &SurvivorCriteria) -> bool {
    record.survives(criteria)
}

/// Survival in one environment at one force cap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurvivalRow {
    /// Environment and force cap.
    pub cell: Cell,
    /// Trials stored.
    pub runs: usize,
    /// Trials that ended with a non-finite loss or a panic.
    pub failed: usize,
    /// Survivors.
    pub survivors: usize,
    /// `survivors / runs`.
    pub rate: f64,
    /// Finished trials that climbed no more than `min_d_x`.
    pub too_short: usize,
    /// Finished trials whose body was on the ground too often.
    pub body_dragged: usize,
    /// Finished trials whose body sank too deep.
    pub body_sank: usize,
    /// Finished trials whose legs collided.
    pub legs_collided: usize,
    /// Records whose stored survivor flag differs from the verdict under `criteria` (nonzero
    /// only if the thresholds differ from the ones the study used).
    pub flag_disagreements: usize,
}

/// Survival per environment and force cap. A trial can fail several criteria; each is counted.
pub fn survival_table(records: &[TrialRecord], criteria: &SurvivorCriteria) -> Vec<SurvivalRow> {
    cells(records)
        .into_iter()
        .map(|(cell, group)| {
            let mut row = SurvivalRow {
                cell,
                runs: group.len(),
                failed: 0,
                survivors: 0,
                rate: f64::NAN,
                too_short: 0,
                body_dragged: 0,
                body_sank: 0,
                legs_collided: 0,
                flag_disagreements: 0,
            };
            for r in &group {
                let survives = is_survivor(r, criteria);
                if survives {
                    row.survivors += 1;
                }
                if survives != r.survivor {
                    row.flag_disagreements += 1;
                }
                if r.status != TrialStatus::Done {
                    row.failed += 1;
                    continue;
                }
                let m = &r.metrics;
                row.too_short += usize::from(!(r.d_x() > criteria.min_d_x));
                row.body_dragged += usize::from(!(m.body_contact_frac <= criteria.max_body_contact_frac));
                row.body_sank += usize::from(!(m.body_pen_max <= criteria.max_body_penetration));
                row.legs_collided += usize::from(!(m.leg_overlap_max <= criteria.max_leg_overlap));
            }
            row.rate = ratio(row.survivors, row.runs);
            row
        })
        .collect()
}

/// The best run of one environment at one force cap: the survivor with the lowest final loss,
/// or, without survivors, the finished trial with the lowest final loss. Returns the record and
/// whether it survives; `None` when no finished trial with a finite loss is stored.
pub fn best_run<'a>(
    records: &'a [TrialRecord],
    environment: &str,
    force_cap: f64,
    criteria: &SurvivorCriteria,
) -> Option<(&'a TrialRecord, bool)> {
    let candidates = || {
        records.iter().filter(move |r| {
            r.environment == environment && r.force_cap == force_cap && r.status == TrialStatus::Done && r.final_loss.is_finite()
        })
    };
    let lowest =
        |it: &mut dyn Iterator<Item = &'a TrialRecord>| it.min_by(|a, b| a.final_loss.total_cmp(&b.final_loss).then(a.seed.cmp(&b.seed)));
    if let Some(r) = lowest(&mut candidates().filter(|r| is_survivor(r, criteria))) {
        return Some((r, true));
    }
    lowest(&mut candidates()).map(|r| (r, false))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};

    #[test]
    fn survivors_follow_the_thresholds() {
        let t = theta([0.1; 4], 0.2, [180.0, 180.0, 0.0]);
        let good = record("Moon", 1.62, 60.0, 0, t);
        let mut short = record("Moon", 1.62, 60.0, 1, t);
        short.terms.d_x = 0.5;
        let mut dragged = record("Moon", 1.62, 60.0, 2, t);
        dragged.metrics.body_contact_frac = 0.2;
        dragged.metrics.leg_overlap_max = 0.02;
        let mut failed = record("Moon", 1.62, 60.0, 3, t);
        failed.status = TrialStatus::Failed("non-finite loss".into());
        let earth = record("Earth", 9.81, 60.0, 0, t);
        let records = vec![earth, good, short, dragged, failed];
        let c = SurvivorCriteria::default();
        let table = survival_table(&records, &c);
        assert_eq!(table.len(), 2);
        assert_eq!(table[0].cell.environment, "Moon", "sorted by gravity");
        let moon = &table[0];
        assert_eq!((moon.runs, moon.survivors, moon.failed), (4, 1, 1));
        assert_eq!(moon.rate, 0.25);
        assert_eq!((moon.too_short, moon.body_dragged, moon.body_sank, moon.legs_collided), (1, 1, 0, 1));
        // The synthetic records all claim to survive: three disagree with the verdict.
        assert_eq!(moon.flag_disagreements, 3);
        // Looser thresholds let the short one through.
        let loose = SurvivorCriteria { min_d_x: 0.4, ..c };
        assert_eq!(survival_table(&records, &loose)[0].survivors, 2);
    }

    #[test]
    fn best_run_prefers_survivors() {
        let t = theta([0.1; 4], 0.2, [180.0, 180.0, 0.0]);
        let mut a = record("Mars", 3.71, 30.0, 0, t);
        a.final_loss = -2.0;
        let mut b = record("Mars", 3.71, 30.0, 1, t);
        b.final_loss = -5.0;
        b.metrics.body_contact_frac = 0.5;
        let c = SurvivorCriteria::default();
        let recs = vec![a, b];
        let (best, survives) = best_run(&recs, "Mars", 30.0, &c).unwrap();
        assert_eq!((best.seed, survives), (0, true));
        let (best, survives) = best_run(&recs[1..], "Mars", 30.0, &c).unwrap();
        assert_eq!((best.seed, survives), (1, false));
        assert!(best_run(&recs, "Mars", 60.0, &c).is_none());
    }
}
