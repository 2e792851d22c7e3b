//! Contact loads (SPEC 10): per leg, the mean normal ground force over the trajectory (over
//! the `S` substeps, zero where not in contact), its share of the four legs' total, and the
//! fraction of substeps in contact. The claim to check is that vestigial legs (radius below
//! 0.07 m) carry negligible load.

use crate::analysis::stats::{percentile, Spread};
use crate::analysis::vestigial::vestigial_legs;
use crate::analysis::{cells, Cell};
use crate::model::constants::N_LEGS;
use crate::study::{TrialRecord, TrialStatus};
use serde::Serialize;

/// A vestigial leg's load is *negligible* when, on average over the vestigial legs, its share
/// of the four legs' total mean normal force is below this (our choice: a fifth of the 25% an
/// even split would give).
pub const NEGLIGIBLE_LOAD_SHARE: f64 = 0.05;

/// Each leg's share of the four legs' total mean normal force (all NaN when the total is 0).
pub fn load_shares(record: &TrialRecord) -> [f64; N_LEGS] {
    let f = record.metrics.leg_normal_force_mean;
    let total: f64 = f.iter().sum();
    if total > 0.0 {
        f.map(|x| x / total)
    } else {
        [f64::NAN; N_LEGS]
    }
}

/// Per-leg loads among the survivors of one environment and force cap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactRow {
    /// Environment and force cap.
    pub cell: Cell,
    /// Survivors.
    pub survivors: usize,
    /// Per leg (FL, FR, BL, BR): mean normal ground force, N.
    pub normal_force: [Spread; N_LEGS],
    /// Per leg: share of the four legs' total.
    pub share: [Spread; N_LEGS],
    /// Per leg: fraction of substeps in contact.
    pub contact_frac: [Spread; N_LEGS],
    /// Vestigial legs among these survivors.
    pub vestigial_legs: usize,
    /// Their load share (NaN without vestigial legs).
    pub vestigial_share: Spread,
    /// The other legs' load share.
    pub functional_share: Spread,
}

/// Per-leg loads among survivors, per environment and force cap.
pub fn contact_table(records: &[TrialRecord], survivor: &dyn Fn(&TrialRecord) -> bool) -> Vec<ContactRow> {
    cells(records)
        .into_iter()
        .map(|(cell, group)| {
            let surv: Vec<&&TrialRecord> = group.iter().filter(|r| survivor(r)).collect();
            let per_leg = |f: &dyn Fn(&TrialRecord, usize) -> f64| -> [Spread; N_LEGS] {
                std::array::from_fn(|i| Spread::of(&surv.iter().map(|r| f(r, i)).filter(|v| v.is_finite()).collect::<Vec<_>>()))
            };
            let normal_force = per_leg(&|r, i| r.metrics.leg_normal_force_mean[i]);
            let share = per_leg(&|r, i| load_shares(r)[i]);
            let contact_frac = per_leg(&|r, i| r.metrics.leg_contact_frac[i]);
            let (mut vest, mut func) = (Vec::new(), Vec::new());
            for r in &surv {
                let v = vestigial_legs(r);
                let s = load_shares(r);
                for i in 0..N_LEGS {
                    if s[i].is_finite() {
                        if v[i] {
                            vest.push(s[i]);
                        } else {
                            func.push(s[i]);
                        }
                    }
                }
            }
            ContactRow {
                cell,
                survivors: surv.len(),
                normal_force,
                share,
                contact_frac,
                vestigial_legs: vest.len(),
                vestigial_share: Spread::of(&vest),
                functional_share: Spread::of(&func),
            }
        })
        .collect()
}

/// Vestigial against functional legs, pooled over every environment and force cap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadSummary {
    /// Which trials: `survivors` or `all finished runs`.
    pub population: String,
    /// Vestigial legs pooled.
    pub vestigial_legs: usize,
    /// Functional legs pooled.
    pub functional_legs: usize,
    /// Vestigial legs' share of their robot's total leg load.
    pub vestigial_share: Spread,
    /// 95th percentile of the vestigial legs' share.
    pub vestigial_share_p95: f64,
    /// Functional legs' share.
    pub functional_share: Spread,
    /// Vestigial legs' mean normal force, N.
    pub vestigial_force: Spread,
    /// Functional legs' mean normal force, N.
    pub functional_force: Spread,
    /// Vestigial legs' fraction of substeps in contact.
    pub vestigial_contact_frac: Spread,
    /// Functional legs' fraction of substeps in contact.
    pub functional_contact_frac: Spread,
    /// Vestigial legs' share of their robot's total leg mass (what the load share would be if
    /// each leg carried only what its mass calls for).
    pub vestigial_mass_share: Spread,
    /// `vestigial_share.mean < NEGLIGIBLE_LOAD_SHARE` (None without vestigial legs).
    pub negligible: Option<bool>,
}

/// Vestigial against functional legs over survivors, then over all finished runs.
pub fn load_summary(records: &[TrialRecord], survivor: &dyn Fn(&TrialRecord) -> bool) -> Vec<LoadSummary> {
    let finished = |r: &TrialRecord| r.status == TrialStatus::Done;
    vec![summary_of(records, "survivors", survivor), summary_of(records, "all finished runs", &finished)]
}

fn summary_of(records: &[TrialRecord], population: &str, keep: &dyn Fn(&TrialRecord) -> bool) -> LoadSummary {
    #[derive(Default)]
    struct Side {
        share: Vec<f64>,
        force: Vec<f64>,
        contact: Vec<f64>,
        mass_share: Vec<f64>,
    }
    let (mut vest, mut func) = (Side::default(), Side::default());
    for r in records.iter().filter(|r| keep(r)) {
        let v = vestigial_legs(r);
        let s = load_shares(r);
        let leg_mass: f64 = r.masses[1..].iter().sum();
        for i in 0..N_LEGS {
            let side = if v[i] { &mut vest } else { &mut func };
            if s[i].is_finite() {
                side.share.push(s[i]);
            }
            side.force.push(r.metrics.leg_normal_force_mean[i]);
            side.contact.push(r.metrics.leg_contact_frac[i]);
            side.mass_share.push(r.masses[1 + i] / leg_mass);
        }
    }
    let vestigial_share = Spread::of(&vest.share);
    LoadSummary {
        population: population.to_string(),
        vestigial_legs: vest.force.len(),
        functional_legs: func.force.len(),
        vestigial_share_p95: percentile(&vest.share, 0.95),
        negligible: if vest.share.is_empty() { None } else { Some(vestigial_share.mean < NEGLIGIBLE_LOAD_SHARE) },
        vestigial_share,
        functional_share: Spread::of(&func.share),
        vestigial_force: Spread::of(&vest.force),
        functional_force: Spread::of(&func.force),
        vestigial_contact_frac: Spread::of(&vest.contact),
        functional_contact_frac: Spread::of(&func.contact),
        vestigial_mass_share: Spread::of(&vest.mass_share),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};

    fn crit() -> crate::sim::SurvivorCriteria {
        crate::sim::SurvivorCriteria::default()
    }

    #[test]
    fn shares_sum_to_one_and_split_by_vestigial() {
        let mut a = record("Venus", 8.87, 60.0, 0, theta([0.04, 0.15, 0.15, 0.15], 0.2, [180.0, 180.0, 0.0]));
        a.metrics.leg_normal_force_mean = [0.5, 30.0, 40.0, 29.5];
        a.metrics.leg_contact_frac = [0.1, 0.6, 0.7, 0.6];
        let mut b = record("Venus", 8.87, 60.0, 1, theta([0.12; 4], 0.2, [180.0, 180.0, 0.0]));
        b.metrics.leg_normal_force_mean = [25.0; 4];
        let recs = vec![a.clone(), b];
        let s = load_shares(&a);
        assert!((s.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((s[0] - 0.005).abs() < 1e-12);
        let surv = |r: &TrialRecord| crate::analysis::survivors::is_survivor(r, &crit());
        let rows = contact_table(&recs, &surv);
        let row = &rows[0];
        assert_eq!((row.survivors, row.vestigial_legs), (2, 1));
        assert!((row.vestigial_share.mean - 0.005).abs() < 1e-12);
        assert_eq!(row.functional_share.n, 7);
        assert!((row.share[0].mean - (0.005 + 0.25) / 2.0).abs() < 1e-12);
        assert!((row.contact_frac[0].mean - 0.3).abs() < 1e-12);
        let summary = load_summary(&recs, &surv);
        assert_eq!(summary[0].population, "survivors");
        assert_eq!((summary[0].vestigial_legs, summary[0].functional_legs), (1, 7));
        assert_eq!(summary[0].negligible, Some(true));
        assert!((summary[0].vestigial_force.mean - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_loaded_vestigial_leg_is_not_negligible_and_none_is_no_verdict() {
        let mut a = record("Earth", 9.81, 30.0, 0, theta([0.05, 0.15, 0.15, 0.15], 0.2, [0.0; 3]));
        a.metrics.leg_normal_force_mean = [20.0, 30.0, 30.0, 20.0];
        let surv = |r: &TrialRecord| crate::analysis::survivors::is_survivor(r, &crit());
        assert_eq!(load_summary(&[a], &surv)[0].negligible, Some(false));
        let b = record("Earth", 9.81, 30.0, 0, theta([0.15; 4], 0.2, [0.0; 3]));
        let s = &load_summary(&[b], &surv)[0];
        assert_eq!(s.negligible, None);
        assert!(s.vestigial_share.mean.is_nan());
    }

    #[test]
    fn zero_total_load_gives_no_share() {
        let mut a = record("Moon", 1.62, 30.0, 0, theta([0.05, 0.15, 0.15, 0.15], 0.2, [0.0; 3]));
        a.metrics.leg_normal_force_mean = [0.0; 4];
        assert!(load_shares(&a).iter().all(|s| s.is_nan()));
    }
}
