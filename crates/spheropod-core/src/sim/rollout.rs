//! The forward pass: all `S = 4·T` substeps from the initial state, the loss terms of SPEC 8
//! and the metrics of SPEC 10, generic over the scalar.
//!
//! See docs/MODEL.md §7, §8 and §10.2.

use crate::math::Scalar;
use crate::model::constants::{BODY, H_REF, N_SPHERES};
use crate::model::design::N_PARAMS;
use crate::model::Design;
use crate::sim::loss::LossTerms;
use crate::sim::metrics::{Metrics, MetricsAccumulator};
use crate::sim::robot::Robot;
use crate::sim::substep::{substep, State, SubstepRecord, World};
use crate::sim::Scenario;
use serde::{Deserialize, Serialize};

/// What one forward evaluation of a design reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The loss `L`.
    pub loss: f64,
    /// Its five terms.
    pub terms: LossTerms<f64>,
    /// Trajectory metrics.
    pub metrics: Metrics,
    /// Masses in sphere order (body, FL, FR, BL, BR), kg.
    pub masses: [f64; N_SPHERES],
}

impl Evaluation {
    /// The evaluation of a robot from its rollout's loss terms and metrics.
    pub fn of(robot: &Robot<f64>, terms: LossTerms<f64>, metrics: Metrics) -> Self {
        Self { loss: terms.loss(), terms, metrics, masses: robot.mass }
    }
}

/// Run the forward pass of a robot, calling `observe(s, q_s, record_s, q_(s+1))` after every
/// substep, and return the loss terms.
pub fn rollout<T, F>(robot: &Robot<T>, scenario: &Scenario, mut observe: F) -> LossTerms<T>
where
    T: Scalar,
    F: FnMut(usize, &State<T>, &SubstepRecord<T>, &State<T>),
{
    let world = World::of(scenario);
    let substeps = scenario.substeps();
    let q0 = State::initial(robot);
    let zero = T::constant(0.0);
    let (mut z_sum, mut e_sum, mut vz_sum, mut power_sum) = (zero, zero, zero, zero);
    let mut q = q0;
    for s in 0..substeps {
        let (next, record) = substep(robot, &world, s, &q);
        power_sum += record.power();
        z_sum += next.centre_of_mass_height(robot);
        let e = next.pos[BODY].z - H_REF;
        e_sum += e * e;
        vz_sum += next.vel[BODY].z * next.vel[BODY].z;
        observe(s, &q, &record, &next);
        q = next;
    }
    let n = substeps as f64;
    LossTerms {
        d_x: q.centre_of_mass(robot).x - q0.centre_of_mass(robot).x,
        z_bar: z_sum / n,
        e_b2: e_sum / n,
        vz2: vz_sum / n,
        energy: power_sum / n,
    }
}

/// Run the forward pass and also accumulate the SPEC 10 metrics, calling `observe` as
/// [`rollout`] does.
pub fn rollout_with_metrics<T, F>(robot: &Robot<T>, scenario: &Scenario, mut observe: F) -> (LossTerms<T>, Metrics)
where
    T: Scalar,
    F: FnMut(usize, &State<T>, &SubstepRecord<T>, &State<T>),
{
    let mut metrics = MetricsAccumulator::new(robot, &State::initial(robot));
    let terms = rollout(robot, scenario, |s, q, record, next| {
        metrics.observe(robot, record, next);
        observe(s, q, record, next);
    });
    (terms, metrics.finish())
}

/// The loss terms of a raw design vector over any scalar (the dual-number oracle's entry point).
pub fn loss_terms<T: Scalar>(raw: &[T; N_PARAMS], scenario: &Scenario) -> LossTerms<T> {
    rollout(&Robot::from_raw(raw), scenario, |_, _, _, _| {})
}

/// Evaluate a design: loss, terms and metrics, no gradient.
pub fn evaluate(design: &Design, scenario: &Scenario) -> Evaluation {
    let robot = Robot::<f64>::from_raw(&design.raw);
    let (terms, metrics) = rollout_with_metrics(&robot, scenario, |_, _, _, _| {});
    Evaluation::of(&robot, terms, metrics)
}
