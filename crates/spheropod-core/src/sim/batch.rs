//! Batched evaluation, the normal case: many designs, each in its own scenario, through the
//! scalar engine or the lane engine ([`Engine`]).
//!
//! Both engines give the same numbers bit for bit; the lanes are faster. These functions run
//! on the calling thread (callers parallelise over batches, e.g. with
//! `par_chunks(lane_width())`); consecutive cases that share the horizon and the friction time
//! go through the lanes together, `W` at a time (`W` from [`lane_width`]).

use crate::model::Design;
use crate::sim::lanes::{run_cases, LaneOutput, Want};
use crate::sim::trajectory::{record, Trajectory};
use crate::sim::{evaluate, evaluate_with_gradient, loss_and_gradient, rigid, Evaluation, Gradient, LossTerms, Model, Scenario};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

pub use crate::sim::lanes::lane_width;

/// Which engine evaluates designs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// One design at a time in `f64` (`sim::rollout`, `sim::adjoint`): the reference.
    Scalar,
    /// `W` designs at a time in SIMD lanes (`sim::lanes`), bit-identical to `Scalar`.
    #[default]
    Lanes,
}

impl Engine {
    /// The engine's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Scalar => "scalar",
            Engine::Lanes => "lanes",
        }
    }
}

impl fmt::Display for Engine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An engine name that is neither `scalar` nor `lanes`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown engine {0:?} (expected scalar or lanes)")]
pub struct UnknownEngine(pub String);

impl FromStr for Engine {
    type Err = UnknownEngine;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "scalar" => Ok(Engine::Scalar),
            "lanes" => Ok(Engine::Lanes),
            _ => Err(UnknownEngine(s.to_string())),
        }
    }
}

/// One design in its scenario.
pub type Case = (Design, Scenario);

/// Run the lanes over runs of consecutive cases that share the horizon and the friction time.
fn through_lanes(cases: &[Case], want: Want) -> Vec<LaneOutput> {
    let mut out = Vec::with_capacity(cases.len());
    let mut start = 0;
    while start < cases.len() {
        let key = |c: &Case| (c.1.steps, c.1.friction_time.to_bits());
        let first = key(&cases[start]);
        let end = cases[start..].iter().position(|c| key(c) != first).map_or(cases.len(), |n| start + n);
        out.extend(run_cases(&cases[start..end], want));
        start = end;
    }
    out
}

/// Whether any case runs the rigid model: then the whole batch is evaluated one case at a
/// time in the scalar engine (the rigid model has no lanes; SPEC cases give the same bits
/// either way). See docs/RIGID.md §10.
fn any_rigid(cases: &[Case]) -> bool {
    cases.iter().any(|c| c.1.model == Model::Rigid)
}

/// Loss, terms and metrics of every case.
pub fn evaluate_batch(engine: Engine, cases: &[Case]) -> Vec<Evaluation> {
    if any_rigid(cases) {
        return cases.iter().map(|(d, s)| if s.model == Model::Rigid { rigid::evaluate(d, s) } else { evaluate(d, s) }).collect();
    }
    match engine {
        Engine::Scalar => cases.iter().map(|(d, s)| evaluate(d, s)).collect(),
        Engine::Lanes => {
            through_lanes(cases, Want { metrics: true, gradient: false, frames: None }).iter().map(LaneOutput::evaluation).collect()
        }
    }
}

/// The loss terms of every case, no metrics: the cheapest forward pass.
pub fn loss_batch(engine: Engine, cases: &[Case]) -> Vec<LossTerms<f64>> {
    if any_rigid(cases) {
        return cases
            .iter()
            .map(|(d, s)| if s.model == Model::Rigid { rigid::loss_terms(d, s) } else { crate::sim::rollout::loss_terms(&d.raw, s) })
            .collect();
    }
    match engine {
        Engine::Scalar => cases.iter().map(|(d, s)| crate::sim::rollout::loss_terms(&d.raw, s)).collect(),
        Engine::Lanes => through_lanes(cases, Want { metrics: false, gradient: false, frames: None }).iter().map(|o| o.terms).collect(),
    }
}

/// The loss terms and the exact gradient of every case (what an optimiser iteration needs).
pub fn loss_and_gradient_batch(engine: Engine, cases: &[Case]) -> Vec<(LossTerms<f64>, Gradient)> {
    if any_rigid(cases) {
        return cases
            .iter()
            .map(|(d, s)| if s.model == Model::Rigid { rigid::loss_and_gradient(d, s) } else { loss_and_gradient(d, s) })
            .collect();
    }
    match engine {
        Engine::Scalar => cases.iter().map(|(d, s)| loss_and_gradient(d, s)).collect(),
        Engine::Lanes => through_lanes(cases, Want { metrics: false, gradient: true, frames: None })
            .iter()
            .map(|o| (o.terms, o.gradient.expect("gradient was computed")))
            .collect(),
    }
}

/// Loss, terms, metrics and the exact gradient of every case.
pub fn evaluate_with_gradient_batch(engine: Engine, cases: &[Case]) -> Vec<(Evaluation, Gradient)> {
    if any_rigid(cases) {
        return cases
            .iter()
            .map(|(d, s)| if s.model == Model::Rigid { rigid::evaluate_with_gradient(d, s) } else { evaluate_with_gradient(d, s) })
            .collect();
    }
    match engine {
        Engine::Scalar => cases.iter().map(|(d, s)| evaluate_with_gradient(d, s)).collect(),
        Engine::Lanes => through_lanes(cases, Want { metrics: true, gradient: true, frames: None })
            .iter()
            .map(|o| (o.evaluation(), o.gradient.expect("gradient was computed")))
            .collect(),
    }
}

/// Every case evaluated, with its trajectory recorded every `stride` substeps
/// ([`crate::sim::trajectory::record`]).
pub fn record_batch(engine: Engine, cases: &[Case], stride: usize) -> Vec<(Evaluation, Trajectory)> {
    if any_rigid(cases) {
        return cases
            .iter()
            .map(|(d, s)| if s.model == Model::Rigid { rigid::record(d, s, stride) } else { record(d, s, stride) })
            .collect();
    }
    match engine {
        Engine::Scalar => cases.iter().map(|(d, s)| record(d, s, stride)).collect(),
        Engine::Lanes => through_lanes(cases, Want { metrics: true, gradient: false, frames: Some(stride.max(1)) })
            .into_iter()
            .map(|o| {
                let evaluation = o.evaluation();
                (evaluation, Trajectory { radius: o.robot.radius, masses: o.robot.mass, frames: o.frames })
            })
            .collect(),
    }
}

/// The scenario as the problem a caller evaluates: one design, or a batch through an engine.
/// These are [`evaluate`], [`evaluate_batch`] and [`loss_and_gradient_batch`] with every case
/// in this scenario; the numbers are the same bit for bit whichever engine runs them.
///
/// ```
/// use spheropod_core::{Design, Engine, Scenario};
///
/// // The Moon at 60 N/kg, a short horizon of 40 control steps.
/// let moon = Scenario::with_steps(1.62, 60.0, 40);
/// moon.validate().unwrap();
/// let centre = Design::centre();
/// let one = moon.evaluate(&centre);
/// let batch = moon.evaluate_batch(Engine::Lanes, &[centre, centre]);
/// assert_eq!(batch[1].loss.to_bits(), one.loss.to_bits());
/// let (terms, gradient) = moon.loss_and_gradient_batch(Engine::Scalar, &[centre])[0];
/// assert_eq!(terms.d_x.to_bits(), one.terms.d_x.to_bits());
/// assert!(gradient.raw.iter().all(|g| g.is_finite()));
/// ```
impl Scenario {
    /// Loss, terms, metrics and masses of one design (the scalar engine), under this
    /// scenario's model.
    pub fn evaluate(&self, design: &Design) -> Evaluation {
        match self.model {
            Model::Spec => evaluate(design, self),
            Model::Rigid => rigid::evaluate(design, self),
        }
    }
    /// Loss, terms, metrics and masses of every design.
    pub fn evaluate_batch(&self, engine: Engine, designs: &[Design]) -> Vec<Evaluation> {
        evaluate_batch(engine, &self.cases(designs))
    }
    /// The loss terms and the exact gradient of every design.
    pub fn loss_and_gradient_batch(&self, engine: Engine, designs: &[Design]) -> Vec<(LossTerms<f64>, Gradient)> {
        loss_and_gradient_batch(engine, &self.cases(designs))
    }
    fn cases(&self, designs: &[Design]) -> Vec<Case> {
        designs.iter().map(|d| (*d, *self)).collect()
    }
}
