//! Trajectory metrics for the post-hoc analyses, and the survivor verdict (SPEC 10), the same
//! for both models: each model's rollout feeds [`MetricsAccumulator`] its ground contacts.
//!
//! A sphere is *in contact* in substep `s` when its contact force is non-zero there; "ever"
//! ranges over every state `q_0..q_S`; a mean is over the `S` substeps (zero where not in
//! contact).
//!
//! See docs/MODEL.md §10.2 (metrics) and §10.3 (survivors).

use crate::math::{Lanes, Vec3};
use crate::model::constants::{BODY, N_LEGS, N_SPHERES};
use serde::{Deserialize, Serialize};

/// What later analyses need from one trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Fraction of substeps with the body in ground contact.
    pub body_contact_frac: f64,
    /// Deepest body penetration `r_b - z_b` ever, m (0 if it never touched).
    pub body_pen_max: f64,
    /// Largest leg–leg overlap `r_i + r_j - |p_i - p_j|` ever (negative: always apart), m.
    pub leg_overlap_max: f64,
    /// Fraction of substeps with no foot on the ground.
    pub flight_frac: f64,
    /// Per leg (FL, FR, BL, BR): fraction of substeps in contact.
    pub leg_contact_frac: [f64; N_LEGS],
    /// Per leg: mean normal ground force over the substeps, N.
    pub leg_normal_force_mean: [f64; N_LEGS],
}

/// Accumulates [`Metrics`] over a rollout of either model, in lanes (counts are exact small
/// integers in `f64` lanes; each lane's numbers are those of one lane alone).
#[derive(Debug, Clone, Copy)]
pub struct MetricsAccumulator<L: Lanes> {
    substeps: usize,
    radius: [L; N_SPHERES],
    body_contacts: L,
    body_pen_max: L,
    leg_overlap_max: L,
    flights: L,
    leg_contacts: [L; N_LEGS],
    leg_normal_sum: [L; N_LEGS],
}

impl<L: Lanes> MetricsAccumulator<L> {
    /// Start from the initial positions of spheres of these radii.
    #[inline(always)]
    pub fn new(radius: &[L; N_SPHERES], q0: &[Vec3<L>; N_SPHERES]) -> Self {
        let zero = L::splat(0.0);
        let mut acc = Self {
            substeps: 0,
            radius: *radius,
            body_contacts: zero,
            body_pen_max: zero,
            leg_overlap_max: L::splat(f64::NEG_INFINITY),
            flights: zero,
            leg_contacts: [zero; N_LEGS],
            leg_normal_sum: [zero; N_LEGS],
        };
        acc.observe_positions(q0);
        acc
    }

    /// Take in one substep: which spheres were in ground contact (body, FL, FR, BL, BR), the
    /// legs' normal ground forces, and the positions `q_(s+1)` it reached.
    #[inline(always)]
    pub fn observe(&mut self, in_contact: &[L::Mask; N_SPHERES], leg_normal: &[L; N_LEGS], next: &[Vec3<L>; N_SPHERES]) {
        self.substeps += 1;
        self.body_contacts += L::indicator(in_contact[BODY]);
        let mut any_foot = in_contact[1];
        for i in 0..N_LEGS {
            let c = in_contact[1 + i];
            any_foot = L::or(any_foot, c);
            self.leg_contacts[i] += L::indicator(c);
            self.leg_normal_sum[i] = L::select(c, self.leg_normal_sum[i] + leg_normal[i], self.leg_normal_sum[i]);
        }
        self.flights += L::indicator(L::not(any_foot));
        self.observe_positions(next);
    }

    /// The body's penetration and the legs' overlaps in one state.
    #[inline(always)]
    fn observe_positions(&mut self, pos: &[Vec3<L>; N_SPHERES]) {
        let r = &self.radius;
        self.body_pen_max = self.body_pen_max.max(r[BODY] - pos[BODY].z);
        let zero = L::splat(0.0);
        for a in 1..=N_LEGS {
            for b in a + 1..=N_LEGS {
                // The overlap r_a + r_b - d beats the running maximum only if d < reach; the
                // square root is taken only where some lane's does (it is most of the cost).
                let reach = r[a] + r[b] - self.leg_overlap_max;
                let delta = pos[a] - pos[b];
                let d2 = delta.dot(delta);
                let beats = L::and(reach.gt(zero), d2.le(reach * reach));
                if L::any(beats) {
                    let overlap = r[a] + r[b] - d2.sqrt();
                    self.leg_overlap_max = L::select(beats, self.leg_overlap_max.max(overlap), self.leg_overlap_max);
                }
            }
        }
    }

    /// The metrics of the substeps seen so far, of lane `k`.
    pub fn finish(&self, k: usize) -> Metrics {
        let n = self.substeps.max(1) as f64;
        Metrics {
            body_contact_frac: self.body_contacts.lane(k) / n,
            body_pen_max: self.body_pen_max.lane(k),
            leg_overlap_max: self.leg_overlap_max.lane(k),
            flight_frac: self.flights.lane(k) / n,
            leg_contact_frac: std::array::from_fn(|i| self.leg_contacts[i].lane(k) / n),
            leg_normal_force_mean: std::array::from_fn(|i| self.leg_normal_sum[i].lane(k) / n),
        }
    }
}

/// The survivor thresholds of SPEC 10 (all configurable; the report states the ones used).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurvivorCriteria {
    /// A survivor climbs more than this, m (SPEC: 0.5).
    pub min_d_x: f64,
    /// Body in ground contact in at most this fraction of substeps (SPEC: 0.10).
    pub max_body_contact_frac: f64,
    /// Body penetration never above this, m (SPEC: 0.01).
    pub max_body_penetration: f64,
    /// No two legs ever overlap by more than this, m (SPEC: 0.01).
    pub max_leg_overlap: f64,
}

impl Default for SurvivorCriteria {
    fn default() -> Self {
        Self { min_d_x: 0.5, max_body_contact_frac: 0.10, max_body_penetration: 0.01, max_leg_overlap: 0.01 }
    }
}

/// Whether a trajectory survives, and if not, every reason why not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// All criteria hold.
    pub survivor: bool,
    /// One line per criterion that failed (empty for a survivor).
    pub reasons: Vec<String>,
}

impl SurvivorCriteria {
    /// Judge a trajectory from its net displacement `d_x` and its metrics.
    pub fn judge(&self, d_x: f64, m: &Metrics) -> Verdict {
        let mut reasons = Vec::new();
        if !(d_x > self.min_d_x) {
            reasons.push(format!("climbed d_x = {d_x:.3} m, not more than {} m", self.min_d_x));
        }
        if !(m.body_contact_frac <= self.max_body_contact_frac) {
            reasons.push(format!(
                "body dragged: on the ground in {:.1}% of substeps (limit {:.1}%)",
                100.0 * m.body_contact_frac,
                100.0 * self.max_body_contact_frac
            ));
        }
        if !(m.body_pen_max <= self.max_body_penetration) {
            reasons.push(format!("body sank {:.4} m into the ground (limit {} m)", m.body_pen_max, self.max_body_penetration));
        }
        if !(m.leg_overlap_max <= self.max_leg_overlap) {
            reasons.push(format!("legs collided: overlap {:.4} m (limit {} m)", m.leg_overlap_max, self.max_leg_overlap));
        }
        Verdict { survivor: reasons.is_empty(), reasons }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clean() -> Metrics {
        Metrics {
            body_contact_frac: 0.0,
            body_pen_max: 0.0,
            leg_overlap_max: -0.1,
            flight_frac: 0.2,
            leg_contact_frac: [0.5; 4],
            leg_normal_force_mean: [10.0; 4],
        }
    }

    #[test]
    fn survivor_needs_every_criterion() {
        let c = SurvivorCriteria::default();
        assert!(c.judge(0.6, &clean()).survivor);
        assert!(!c.judge(0.5, &clean()).survivor, "d_x must exceed 0.5 strictly");
        let mut m = clean();
        m.body_contact_frac = 0.11;
        m.leg_overlap_max = 0.02;
        let v = c.judge(0.6, &m);
        assert!(!v.survivor);
        assert_eq!(v.reasons.len(), 2, "{:?}", v.reasons);
        m = clean();
        m.body_pen_max = 0.0101;
        assert!(!c.judge(1.0, &m).survivor);
        assert!(!c.judge(f64::NAN, &clean()).survivor, "NaN never survives");
    }
}
