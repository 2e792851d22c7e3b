//! Gait classes from the final phase offsets (SPEC 10), and how the trajectory's airborne
//! fraction agrees with them.
//!
//! The classifier is SPEC 10's, exactly as written: the four phases `(0, phi_FR, phi_BL,
//! phi_BR)` taken mod 2·pi are placed on the circle; the circle is cut at every gap between
//! neighbouring phases wider than the tolerance of 45°; each arc between cuts is a cluster
//! (single linkage on the circle; four points on a circle always leave one gap of at least
//! 90°, so there is always a cut). One cluster is a *pronk* (aerial). Two clusters of two whose
//! circular means are at least 180° − 45° apart are a *trot* (diagonal pairs FL+BR, FR+BL) or a
//! *pace* (lateral pairs FL+BL, FR+BR), both of the class *trot/pace*, or a *bound* (front/hind
//! pairs FL+FR, BL+BR, class *aerial*). Anything else is a *walk*.

use crate::analysis::stats::{ratio, Spread};
use crate::analysis::{cells, Cell};
use crate::model::design::PHASE;
use crate::study::TrialRecord;
use serde::Serialize;
use std::f64::consts::PI;

/// The clustering tolerance of SPEC 10, degrees.
pub const GAIT_TOLERANCE_DEG: f64 = 45.0;

/// A survivor "has a flight phase" when no foot is on the ground in at least this fraction of
/// substeps (our choice; SPEC 10 asks only that the airborne fraction be compared with the
/// class). 5% of 4.17 s is about 0.2 s, a third of a gait cycle.
pub const FLIGHT_THRESHOLD: f64 = 0.05;

/// The phase pattern found by the classifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum GaitPattern {
    /// All four phases in one cluster.
    Pronk,
    /// Front pair and hind pair in antiphase.
    Bound,
    /// Diagonal pairs in antiphase.
    Trot,
    /// Lateral pairs in antiphase.
    Pace,
    /// Anything else.
    Walk,
}

/// The paper's three gait classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum GaitClass {
    /// Pronk or bound: phase clustering with simultaneous flight phases.
    Aerial,
    /// Diagonal or lateral pairs in antiphase.
    TrotPace,
    /// Sequential ground contacts.
    Walk,
}

impl GaitPattern {
    /// Every pattern, in display order.
    pub const ALL: [GaitPattern; 5] = [GaitPattern::Pronk, GaitPattern::Bound, GaitPattern::Trot, GaitPattern::Pace, GaitPattern::Walk];

    /// The paper's class of this pattern.
    pub fn class(self) -> GaitClass {
        match self {
            GaitPattern::Pronk | GaitPattern::Bound => GaitClass::Aerial,
            GaitPattern::Trot | GaitPattern::Pace => GaitClass::TrotPace,
            GaitPattern::Walk => GaitClass::Walk,
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            GaitPattern::Pronk => "pronk",
            GaitPattern::Bound => "bound",
            GaitPattern::Trot => "trot",
            GaitPattern::Pace => "pace",
            GaitPattern::Walk => "walk",
        }
    }
}

impl GaitClass {
    /// Every class, in display order.
    pub const ALL: [GaitClass; 3] = [GaitClass::Aerial, GaitClass::TrotPace, GaitClass::Walk];

    /// Name as in the paper.
    pub fn name(self) -> &'static str {
        match self {
            GaitClass::Aerial => "aerial",
            GaitClass::TrotPace => "trot/pace",
            GaitClass::Walk => "walk",
        }
    }

    /// Position in [`GaitClass::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The four leg phases `(0, phi_FR, phi_BL, phi_BR)` of a physical design, each mod 2·pi.
pub(crate) fn leg_phases(theta: &[f64]) -> [f64; 4] {
    let wrap = |p: f64| p.rem_euclid(2.0 * PI);
    [0.0, wrap(theta[PHASE]), wrap(theta[PHASE + 1]), wrap(theta[PHASE + 2])]
}

/// The circular mean of angles, radians in `[0, 2·pi)`.
fn circular_mean(angles: impl Iterator<Item = f64>) -> f64 {
    let (s, c) = angles.fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
    s.atan2(c).rem_euclid(2.0 * PI)
}

/// The angular distance between two angles, radians in `[0, pi]`.
pub(crate) fn circular_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

/// Single-linkage clusters of the four leg phases on the circle (SPEC 10): sort the phases,
/// cut at every gap between neighbours (including the wrap-around gap) wider than
/// `tolerance` radians, and return each arc between cuts as the leg indices it holds
/// (0 = FL, 1 = FR, 2 = BL, 3 = BR), in circle order.
pub(crate) fn phase_clusters(phases: &[f64; 4], tolerance: f64) -> Vec<Vec<usize>> {
    let p: Vec<f64> = phases.iter().map(|a| a.rem_euclid(2.0 * PI)).collect();
    let mut order: Vec<usize> = (0..4).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]).then(a.cmp(&b)));
    // gap[k]: from order[k] to the next point counter-clockwise.
    let gap = |k: usize| {
        let (a, b) = (p[order[k]], p[order[(k + 1) % 4]]);
        if k == 3 {
            b + 2.0 * PI - a
        } else {
            b - a
        }
    };
    let cuts: Vec<bool> = (0..4).map(|k| gap(k) > tolerance).collect();
    // Four gaps sum to 2·pi, so one is at least pi/2 > pi/4: there is always a cut. With a
    // larger tolerance there may be none; then all phases form one cluster.
    let Some(first_cut) = cuts.iter().position(|&c| c) else {
        return vec![order.clone()];
    };
    let mut clusters = Vec::new();
    let mut current = Vec::new();
    for step in 1..=4 {
        let k = (first_cut + step) % 4;
        current.push(order[k]);
        if cuts[k] {
            clusters.push(std::mem::take(&mut current));
        }
    }
    clusters
}

/// Classify the leg phases `(0, phi_FR, phi_BL, phi_BR)` (radians, any range) by SPEC 10 with
/// the tolerance `tolerance_deg` (SPEC: 45°).
pub(crate) fn classify_phases(phases: &[f64; 4], tolerance_deg: f64) -> GaitPattern {
    let tol = tolerance_deg.to_radians();
    let clusters = phase_clusters(phases, tol);
    if clusters.len() == 1 {
        return GaitPattern::Pronk;
    }
    if clusters.len() == 2 && clusters.iter().all(|c| c.len() == 2) {
        let mean = |c: &Vec<usize>| circular_mean(c.iter().map(|&i| phases[i]));
        let separation = circular_distance(mean(&clusters[0]), mean(&clusters[1]));
        if separation >= PI - tol {
            let with_fl = clusters.iter().find(|c| c.contains(&0)).expect("FL is in a cluster");
            let partner = if with_fl[0] == 0 { with_fl[1] } else { with_fl[0] };
            return match partner {
                3 => GaitPattern::Trot,
                2 => GaitPattern::Pace,
                _ => GaitPattern::Bound,
            };
        }
    }
    GaitPattern::Walk
}

/// The gait pattern of a trial's final design (SPEC 10, 45° tolerance).
pub fn gait_of(record: &TrialRecord) -> GaitPattern {
    classify_phases(&leg_phases(&record.design_theta), GAIT_TOLERANCE_DEG)
}

/// Gait classes among the survivors of one environment and force cap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GaitRow {
    /// Environment and force cap.
    pub cell: Cell,
    /// Survivors.
    pub survivors: usize,
    /// Survivors per pattern, in [`GaitPattern::ALL`] order.
    pub pattern_counts: [usize; 5],
    /// Survivors per class, in [`GaitClass::ALL`] order.
    pub class_counts: [usize; 3],
    /// Fraction of survivors per class (NaN without survivors).
    pub class_fractions: [f64; 3],
}

/// Gait classes among survivors, per environment and force cap. `survivor` says which records
/// survive (the study's thresholds).
pub fn gait_table(records: &[TrialRecord], survivor: &dyn Fn(&TrialRecord) -> bool) -> Vec<GaitRow> {
    cells(records)
        .into_iter()
        .map(|(cell, group)| {
            let mut pattern_counts = [0; 5];
            let mut class_counts = [0; 3];
            let mut survivors = 0;
            for r in group.iter().filter(|r| survivor(r)) {
                survivors += 1;
                let g = gait_of(r);
                pattern_counts[GaitPattern::ALL.iter().position(|&p| p == g).unwrap()] += 1;
                class_counts[g.class().index()] += 1;
            }
            let class_fractions = class_counts.map(|c| ratio(c, survivors));
            GaitRow { cell, survivors, pattern_counts, class_counts, class_fractions }
        })
        .collect()
}

/// How the airborne fraction measured on the trajectory agrees with the phase-based class,
/// for one force cap (or `None`: all caps together), over survivors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AirborneAgreement {
    /// Force cap, N/kg, or `None` for all caps together.
    pub force_cap: Option<f64>,
    /// Per class (in [`GaitClass::ALL`] order): the fraction of time with no foot on the
    /// ground among that class's survivors.
    pub flight_frac: [Spread; 3],
    /// Per class: survivors with a flight phase (`flight_frac >= FLIGHT_THRESHOLD`).
    pub with_flight: [usize; 3],
    /// Per class: survivors.
    pub survivors: [usize; 3],
    /// Fraction of survivors where "aerial class" and "has a flight phase" agree (both true or
    /// both false).
    pub agreement: f64,
}

/// The airborne fraction per gait class and its agreement with the class, per force cap and
/// for all caps together (last).
pub fn airborne_agreement(records: &[TrialRecord], survivor: &dyn Fn(&TrialRecord) -> bool) -> Vec<AirborneAgreement> {
    let mut caps: Vec<f64> = records.iter().map(|r| r.force_cap).collect();
    caps.sort_by(f64::total_cmp);
    caps.dedup();
    let mut out: Vec<AirborneAgreement> = caps.iter().map(|&a| agreement_of(records, Some(a), survivor)).collect();
    out.push(agreement_of(records, None, survivor));
    out
}

fn agreement_of(records: &[TrialRecord], cap: Option<f64>, survivor: &dyn Fn(&TrialRecord) -> bool) -> AirborneAgreement {
    let mut fracs: [Vec<f64>; 3] = Default::default();
    let mut with_flight = [0; 3];
    let mut agree = 0;
    let mut total = 0;
    for r in records.iter().filter(|r| cap.is_none_or(|a| r.force_cap == a) && survivor(r)) {
        let class = gait_of(r).class();
        let flies = r.metrics.flight_frac >= FLIGHT_THRESHOLD;
        fracs[class.index()].push(r.metrics.flight_frac);
        if flies {
            with_flight[class.index()] += 1;
        }
        if flies == (class == GaitClass::Aerial) {
            agree += 1;
        }
        total += 1;
    }
    AirborneAgreement {
        force_cap: cap,
        survivors: [fracs[0].len(), fracs[1].len(), fracs[2].len()],
        flight_frac: [Spread::of(&fracs[0]), Spread::of(&fracs[1]), Spread::of(&fracs[2])],
        with_flight,
        agreement: ratio(agree, total),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deg(p: [f64; 4]) -> [f64; 4] {
        p.map(f64::to_radians)
    }
    fn class(p: [f64; 4]) -> GaitPattern {
        classify_phases(&deg(p), GAIT_TOLERANCE_DEG)
    }

    #[test]
    fn the_five_patterns() {
        assert_eq!(class([0.0, 0.0, 0.0, 0.0]), GaitPattern::Pronk);
        assert_eq!(class([0.0, 180.0, 180.0, 0.0]), GaitPattern::Trot);
        assert_eq!(class([0.0, 180.0, 0.0, 180.0]), GaitPattern::Pace);
        assert_eq!(class([0.0, 0.0, 180.0, 180.0]), GaitPattern::Bound);
        assert_eq!(class([0.0, 90.0, 180.0, 270.0]), GaitPattern::Walk);
        assert_eq!(GaitPattern::Bound.class(), GaitClass::Aerial);
        assert_eq!(GaitPattern::Pace.class(), GaitClass::TrotPace);
    }

    #[test]
    fn phases_are_taken_mod_two_pi() {
        assert_eq!(class([0.0, 360.0 + 180.0, -180.0, 720.0]), GaitPattern::Trot);
        assert_eq!(class([0.0, 350.0, 10.0, -20.0]), GaitPattern::Pronk, "a cluster across 0°");
    }

    #[test]
    fn pronk_just_inside_and_just_outside_the_tolerance() {
        // A chain of gaps of 44° links all four (single linkage), spanning 132°.
        assert_eq!(class([0.0, 44.0, 88.0, 132.0]), GaitPattern::Pronk);
        // A gap of exactly 45° is not wider than the tolerance: still linked.
        assert_eq!(class([0.0, 45.0, 0.0, 0.0]), GaitPattern::Pronk);
        // A gap of 46° cuts: {FL, BL, BR} and {FR} is neither one cluster nor two pairs.
        assert_eq!(class([0.0, 46.0, 0.0, 0.0]), GaitPattern::Walk);
        assert_eq!(class([0.0, 44.9, 89.8, 134.7]), GaitPattern::Pronk);
        assert_eq!(class([0.0, 45.1, 90.2, 135.3]), GaitPattern::Walk);
    }

    #[test]
    fn pairs_just_inside_and_just_outside_the_tolerance() {
        // Pairs spread by 44° within, means 180° - 22° = 158° apart: trot.
        assert_eq!(class([0.0, 180.0, 180.0, 44.0]), GaitPattern::Trot);
        // Pairs spread by 46°: each pair splits, four clusters: walk.
        assert_eq!(class([0.0, 180.0, 226.0, 46.0]), GaitPattern::Walk);
        // Tight pairs whose means are 136° apart (>= 135°): still antiphase.
        assert_eq!(class([0.0, 136.0, 136.0, 0.0]), GaitPattern::Trot);
        assert_eq!(class([0.0, 0.0, 136.0, 136.0]), GaitPattern::Bound);
        assert_eq!(class([0.0, 224.0, 0.0, 224.0]), GaitPattern::Pace, "136° the other way round");
        // Means 134° apart (< 135°): walk.
        assert_eq!(class([0.0, 134.0, 134.0, 0.0]), GaitPattern::Walk);
        assert_eq!(class([0.0, 0.0, 134.0, 134.0]), GaitPattern::Walk);
        // Either side of 135° = 180° - 45° by a hair.
        assert_eq!(class([0.0, 135.001, 0.0, 135.001]), GaitPattern::Pace);
        assert_eq!(class([0.0, 134.999, 0.0, 134.999]), GaitPattern::Walk);
    }

    #[test]
    fn three_and_one_is_a_walk() {
        assert_eq!(class([0.0, 180.0, 0.0, 0.0]), GaitPattern::Walk);
        assert_eq!(class([0.0, 10.0, 20.0, 180.0]), GaitPattern::Walk);
    }

    #[test]
    fn clusters_are_single_linkage_on_the_circle() {
        let c = phase_clusters(&deg([0.0, 180.0, 200.0, 340.0]), 45f64.to_radians());
        assert_eq!(c.len(), 2);
        let mut sets: Vec<Vec<usize>> = c
            .into_iter()
            .map(|mut v| {
                v.sort();
                v
            })
            .collect();
        sets.sort();
        assert_eq!(sets, vec![vec![0, 3], vec![1, 2]]);
    }
}
