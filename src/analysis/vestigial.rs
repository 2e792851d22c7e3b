//! Vestigial legs (SPEC 10): a leg whose radius is below 0.07 m. Per environment and force
//! cap: the fraction of runs (all finished runs, and survivors) with at least one vestigial
//! leg, and how many legs.

use crate::analysis::stats::ratio;
use crate::analysis::{cells, Cell};
use crate::model::constants::{N_LEGS, VESTIGIAL_RADIUS};
use crate::model::design::LEG_RADIUS;
use crate::study::{TrialRecord, TrialStatus};
use serde::Serialize;

/// Which legs (FL, FR, BL, BR) of a final design are vestigial: radius below 0.07 m.
pub fn vestigial_legs(record: &TrialRecord) -> [bool; N_LEGS] {
    std::array::from_fn(|i| record.design_theta[LEG_RADIUS + i] < VESTIGIAL_RADIUS)
}

/// How many legs of a final design are vestigial.
pub fn vestigial_count(record: &TrialRecord) -> usize {
    vestigial_legs(record).iter().filter(|&&v| v).count()
}

/// Vestigial legs in one environment at one force cap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VestigialRow {
    /// Environment and force cap.
    pub cell: Cell,
    /// Finished runs.
    pub runs: usize,
    /// Finished runs with at least one vestigial leg.
    pub runs_with_vestigial: usize,
    /// `runs_with_vestigial / runs`.
    pub fraction_runs: f64,
    /// Survivors.
    pub survivors: usize,
    /// Survivors with at least one vestigial leg.
    pub survivors_with_vestigial: usize,
    /// `survivors_with_vestigial / survivors`.
    pub fraction_survivors: f64,
    /// Finished runs with 0, 1, 2, 3, 4 vestigial legs.
    pub legs_histogram_runs: [usize; N_LEGS + 1],
    /// Survivors with 0, 1, 2, 3, 4 vestigial legs.
    pub legs_histogram_survivors: [usize; N_LEGS + 1],
    /// Per leg (FL, FR, BL, BR): finished runs in which that leg is vestigial.
    pub per_leg_runs: [usize; N_LEGS],
}

/// Vestigial legs per environment and force cap.
pub fn vestigial_table(records: &[TrialRecord], survivor: &dyn Fn(&TrialRecord) -> bool) -> Vec<VestigialRow> {
    cells(records)
        .into_iter()
        .map(|(cell, group)| {
            let mut row = VestigialRow {
                cell,
                runs: 0,
                runs_with_vestigial: 0,
                fraction_runs: f64::NAN,
                survivors: 0,
                survivors_with_vestigial: 0,
                fraction_survivors: f64::NAN,
                legs_histogram_runs: [0; N_LEGS + 1],
                legs_histogram_survivors: [0; N_LEGS + 1],
                per_leg_runs: [0; N_LEGS],
            };
            for r in group.iter().filter(|r| r.status == TrialStatus::Done) {
                let legs = vestigial_legs(r);
                let n = legs.iter().filter(|&&v| v).count();
                row.runs += 1;
                row.legs_histogram_runs[n] += 1;
                row.runs_with_vestigial += usize::from(n > 0);
                for i in 0..N_LEGS {
                    row.per_leg_runs[i] += usize::from(legs[i]);
                }
                if survivor(r) {
                    row.survivors += 1;
                    row.legs_histogram_survivors[n] += 1;
                    row.survivors_with_vestigial += usize::from(n > 0);
                }
            }
            row.fraction_runs = ratio(row.runs_with_vestigial, row.runs);
            row.fraction_survivors = ratio(row.survivors_with_vestigial, row.survivors);
            row
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};
    use crate::study::TrialStatus;

    #[test]
    fn counts_runs_survivors_and_legs() {
        let t = |legs| theta(legs, 0.2, [180.0, 180.0, 0.0]);
        let none = record("Earth", 9.81, 30.0, 0, t([0.1, 0.1, 0.1, 0.1]));
        let one = record("Earth", 9.81, 30.0, 1, t([0.069, 0.1, 0.1, 0.1]));
        let mut two_dead = record("Earth", 9.81, 30.0, 2, t([0.1, 0.05, 0.04, 0.1]));
        two_dead.terms.d_x = 0.1;
        let edge = record("Earth", 9.81, 30.0, 3, t([0.0700001, 0.1, 0.1, 0.1]));
        let mut failed = record("Earth", 9.81, 30.0, 4, t([0.04; 4]));
        failed.status = TrialStatus::Failed("panic".into());
        let recs = vec![none, one, two_dead, edge, failed];
        let crit = crate::sim::SurvivorCriteria::default();
        let rows = vestigial_table(&recs, &|r| crate::analysis::survivors::is_survivor(r, &crit));
        let row = &rows[0];
        assert_eq!(row.runs, 4, "failed trials have no final design");
        assert_eq!(row.runs_with_vestigial, 2);
        assert_eq!(row.fraction_runs, 0.5);
        assert_eq!((row.survivors, row.survivors_with_vestigial), (3, 1));
        assert!((row.fraction_survivors - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(row.legs_histogram_runs, [2, 1, 1, 0, 0]);
        assert_eq!(row.legs_histogram_survivors, [2, 1, 0, 0, 0]);
        assert_eq!(row.per_leg_runs, [1, 1, 1, 0]);
        assert_eq!(vestigial_count(&recs[2]), 2);
    }
}
