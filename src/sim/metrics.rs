//! Trajectory metrics for the post-hoc analyses (SPEC 10).
//!
//! A sphere is *in contact* in substep `s` when its contact force is non-zero there; "ever"
//! ranges over every state `q_0..q_S`; a mean is over the `S` substeps (zero where not in
//! contact).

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
    pub fn observe<T: Scalar>(&mut self, robot: &Robot<T>, record: &SubstepRecord<T>, next: &State<T>) {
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
                let d = (q.pos[a].value() - q.pos[b].value()).norm();
                let overlap = robot.radius[a].value() + robot.radius[b].value() - d;
                self.leg_overlap_max = self.leg_overlap_max.max(overlap);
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
