//! Trajectory metrics for the post-hoc analyses (SPEC 10).
//!
//! A sphere is *in contact* in substep `s` when its contact force is non-zero there; "ever"
//! ranges over every state `q_0..q_S`; a mean is over the `S` substeps (zero where not in
//! contact).
//!
//! See docs/MODEL.md §10.2 (metrics) and §10.3 (survivors).

use crate::math::Scalar;
use crate::model::constants::{BODY, N_LEGS};
use crate::sim::robot::Robot;
use crate::sim::substep::{State, SubstepRecord};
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

/// Accumulates [`Metrics`] over a rollout.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    substeps: usize,
    body_contacts: usize,
    body_pen_max: f64,
    leg_overlap_max: f64,
    flights: usize,
    leg_contacts: [usize; N_LEGS],
    leg_normal_sum: [f64; N_LEGS],
}

impl MetricsAccumulator {
    /// Start from the initial state.
    pub fn new<T: Scalar>(robot: &Robot<T>, q0: &State<T>) -> Self {
        let mut acc = Self {
            substeps: 0,
            body_contacts: 0,
            body_pen_max: 0.0,
            leg_overlap_max: f64::NEG_INFINITY,
            flights: 0,
            leg_contacts: [0; N_LEGS],
            leg_normal_sum: [0.0; N_LEGS],
        };
        acc.observe_state(robot, q0);
        acc
    }

    /// Take in the state `q_(s+1)` reached by one substep, with that substep's record.
    pub(crate) fn observe<T: Scalar>(&mut self, robot: &Robot<T>, record: &SubstepRecord<T>, next: &State<T>) {
        self.substeps += 1;
        if record.contact[BODY].in_contact() {
            self.body_contacts += 1;
        }
        let mut any_foot = false;
        for i in 0..N_LEGS {
            let c = &record.contact[1 + i];
            if c.in_contact() {
                any_foot = true;
                self.leg_contacts[i] += 1;
                self.leg_normal_sum[i] += c.force.z.value();
            }
        }
        if !any_foot {
            self.flights += 1;
        }
        self.observe_state(robot, next);
    }

    fn observe_state<T: Scalar>(&mut self, robot: &Robot<T>, q: &State<T>) {
        let pen = robot.radius[BODY].value() - q.pos[BODY].z.value();
        self.body_pen_max = self.body_pen_max.max(pen);
        for a in 1..=N_LEGS {
            for b in a + 1..=N_LEGS {
                // The overlap r_a + r_b - d beats the running maximum only if d < reach; the
                // square root is taken only then (it is most of this function's cost).
                let reach = robot.radius[a].value() + robot.radius[b].value() - self.leg_overlap_max;
                let delta = q.pos[a].value() - q.pos[b].value();
                let d2 = delta.dot(delta);
                if reach > 0.0 && d2 <= reach * reach {
                    let overlap = robot.radius[a].value() + robot.radius[b].value() - d2.sqrt();
                    self.leg_overlap_max = self.leg_overlap_max.max(overlap);
                }
            }
        }
    }

    /// The metrics of the substeps seen so far.
    pub fn finish(&self) -> Metrics {
        let n = self.substeps.max(1) as f64;
        Metrics {
            body_contact_frac: self.body_contacts as f64 / n,
            body_pen_max: self.body_pen_max,
            leg_overlap_max: self.leg_overlap_max,
            flight_frac: self.flights as f64 / n,
            leg_contact_frac: self.leg_contacts.map(|c| c as f64 / n),
            leg_normal_force_mean: self.leg_normal_sum.map(|f| f / n),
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
