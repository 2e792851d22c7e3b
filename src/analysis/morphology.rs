//! Body mass fraction `m_b / M` and body radius `r_b` among survivors (SPEC 10): mean and
//! spread per environment and force cap.

use crate::analysis::stats::Spread;
use crate::analysis::{cells, Cell};
use crate::model::design::BODY_RADIUS;
use crate::study::{TrialRecord, TrialStatus};
use serde::Serialize;

/// Body mass fraction and body radius in one environment at one force cap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MorphologyRow {
    /// Environment and force cap.
    pub cell: Cell,
    /// Survivors.
    pub survivors: usize,
    /// Body mass fraction `m_b / M` among survivors.
    pub body_mass_fraction: Spread,
    /// Body radius `r_b` among survivors, m.
    pub body_radius: Spread,
    /// Body mass fraction among all finished trials (context for cells with few survivors).
    pub body_mass_fraction_all: Spread,
}

/// Body mass fraction and body radius per environment and force cap.
pub fn morphology_table(records: &[TrialRecord], survivor: &dyn Fn(&TrialRecord) -> bool) -> Vec<MorphologyRow> {
    cells(records)
        .into_iter()
        .map(|(cell, group)| {
            let surv: Vec<&&TrialRecord> = group.iter().filter(|r| survivor(r)).collect();
            let bmf: Vec<f64> = surv.iter().map(|r| r.body_mass_fraction()).collect();
            let rb: Vec<f64> = surv.iter().map(|r| r.design_theta[BODY_RADIUS]).collect();
            let all: Vec<f64> = group.iter().filter(|r| r.status == TrialStatus::Done).map(|r| r.body_mass_fraction()).collect();
            MorphologyRow {
                cell,
                survivors: surv.len(),
                body_mass_fraction: Spread::of(&bmf),
                body_radius: Spread::of(&rb),
                body_mass_fraction_all: Spread::of(&all),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};
    use crate::model::constants::TOTAL_MASS;

    #[test]
    fn means_over_survivors_only() {
        let a = record("Mars", 3.71, 30.0, 0, theta([0.1; 4], 0.25, [0.0; 3]));
        let b = record("Mars", 3.71, 30.0, 1, theta([0.1; 4], 0.15, [0.0; 3]));
        let mut c = record("Mars", 3.71, 30.0, 2, theta([0.1; 4], 0.29, [0.0; 3]));
        c.terms.d_x = 0.0;
        let recs = vec![a.clone(), b.clone(), c];
        let crit = crate::sim::SurvivorCriteria::default();
        let rows = morphology_table(&recs, &|r| crate::analysis::survivors::is_survivor(r, &crit));
        let row = &rows[0];
        assert_eq!(row.survivors, 2);
        assert!((row.body_radius.mean - 0.20).abs() < 1e-12);
        let expect = (a.masses[0] + b.masses[0]) / (2.0 * TOTAL_MASS);
        assert!((row.body_mass_fraction.mean - expect).abs() < 1e-12);
        assert_eq!(row.body_mass_fraction_all.n, 3);
    }
}
