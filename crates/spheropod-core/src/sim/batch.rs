//! Batched evaluation, the normal case: many designs, each in its own scenario, through the
//! [`Simulator`] of the scenario's model, on the engine asked for ([`Engine`]).
//!
//! Both engines give the same numbers bit for bit; the lanes are faster. These functions run
//! on the calling thread (callers parallelise over batches, e.g. with
//! `crate::simd::lane_width()`-sized chunks). A batch that mixes models is split by model, and
//! each part runs on the engine asked for; the outputs come back in the order of the cases.

use crate::model::Design;
use crate::sim::lane_batch::Simulated;
use crate::sim::output::{Evaluation, Gradient};
use crate::sim::trajectory::Trajectory;
use crate::sim::{LossTerms, Model, Scenario};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

pub use crate::simd::lane_width;

/// Which engine evaluates designs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// One design at a time in `f64`: the reference.
    Scalar,
    /// `W` designs at a time in SIMD lanes, bit-identical to `Scalar`.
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
#[error("unknown engine \"{}\" (expected scalar or lanes)", crate::number::shown(&.0.escape_debug().to_string()))]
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

/// A model's simulator: what it computes for a batch of cases, all of its own model, on an
/// engine. Reach one through [`Model::simulator`], or through the functions below, which
/// split a batch by model; each refuses (panics on) a case of another model, so no scenario
/// is ever simulated under the wrong one.
pub trait Simulator: Sync {
    /// The model it simulates.
    fn model(&self) -> Model;
    /// Loss, terms, metrics and masses of every case.
    fn evaluate(&self, engine: Engine, cases: &[Case]) -> Vec<Evaluation>;
    /// The loss terms of every case, no metrics: the cheapest forward pass.
    fn loss(&self, engine: Engine, cases: &[Case]) -> Vec<LossTerms<f64>>;
    /// The loss terms and the exact gradient of every case (what an optimiser iteration needs).
    fn loss_and_gradient(&self, engine: Engine, cases: &[Case]) -> Vec<(LossTerms<f64>, Gradient)>;
    /// Loss, terms, metrics and the exact gradient of every case.
    fn evaluate_with_gradient(&self, engine: Engine, cases: &[Case]) -> Vec<(Evaluation, Gradient)>;
    /// Every case evaluated, with its trajectory recorded every `stride` substeps (`stride >= 1`).
    fn record(&self, engine: Engine, cases: &[Case], stride: usize) -> Vec<(Evaluation, Trajectory)>;
}

impl Model {
    /// This model's simulator.
    pub fn simulator(self) -> &'static dyn Simulator {
        match self {
            Model::Spec => &Simulated::<crate::sim::spec::Spec>::NEW,
            Model::Rigid => &Simulated::<crate::sim::rigid::Rigid>::NEW,
        }
    }
}

/// Run `f` on each model's part of `cases` through that model's simulator, and put the outputs
/// back in the order of the cases. A batch of one model (the normal case) is passed whole.
fn by_model<T>(cases: &[Case], f: impl Fn(&dyn Simulator, &[Case]) -> Vec<T>) -> Vec<T> {
    let Some(first) = cases.first().map(|c| c.1.model) else {
        return Vec::new();
    };
    if cases.iter().all(|c| c.1.model == first) {
        return f(first.simulator(), cases);
    }
    let mut out: Vec<Option<T>> = (0..cases.len()).map(|_| None).collect();
    for model in [Model::Spec, Model::Rigid] {
        let index: Vec<usize> = (0..cases.len()).filter(|&k| cases[k].1.model == model).collect();
        if index.is_empty() {
            continue;
        }
        let part: Vec<Case> = index.iter().map(|&k| cases[k]).collect();
        for (k, o) in index.into_iter().zip(f(model.simulator(), &part)) {
            out[k] = Some(o);
        }
    }
    out.into_iter().map(|o| o.expect("every case belongs to one model")).collect()
}

/// Loss, terms and metrics of every case.
pub fn evaluate_batch(engine: Engine, cases: &[Case]) -> Vec<Evaluation> {
    by_model(cases, |sim, part| sim.evaluate(engine, part))
}

/// The loss terms of every case, no metrics: the cheapest forward pass.
pub fn loss_batch(engine: Engine, cases: &[Case]) -> Vec<LossTerms<f64>> {
    by_model(cases, |sim, part| sim.loss(engine, part))
}

/// The loss terms and the exact gradient of every case (what an optimiser iteration needs).
pub fn loss_and_gradient_batch(engine: Engine, cases: &[Case]) -> Vec<(LossTerms<f64>, Gradient)> {
    by_model(cases, |sim, part| sim.loss_and_gradient(engine, part))
}

/// Loss, terms, metrics and the exact gradient of every case.
pub fn evaluate_with_gradient_batch(engine: Engine, cases: &[Case]) -> Vec<(Evaluation, Gradient)> {
    by_model(cases, |sim, part| sim.evaluate_with_gradient(engine, part))
}

/// Every case evaluated, with its trajectory recorded every `stride` substeps.
pub fn record_batch(engine: Engine, cases: &[Case], stride: usize) -> Vec<(Evaluation, Trajectory)> {
    by_model(cases, |sim, part| sim.record(engine, part, stride))
}

/// The scenario as the problem a caller evaluates: one design, or a batch through an engine.
/// These are [`evaluate_batch`] and its siblings with every case in this scenario; the
/// numbers are the same bit for bit whichever engine runs them.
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
        evaluate_batch(Engine::Scalar, &[(*design, *self)]).remove(0)
    }
    /// The loss terms and the exact gradient of one design (the scalar engine), under this
    /// scenario's model.
    pub fn loss_and_gradient(&self, design: &Design) -> (LossTerms<f64>, Gradient) {
        loss_and_gradient_batch(Engine::Scalar, &[(*design, *self)]).remove(0)
    }
    /// Loss, terms, metrics and the exact gradient of one design (the scalar engine).
    pub fn evaluate_with_gradient(&self, design: &Design) -> (Evaluation, Gradient) {
        evaluate_with_gradient_batch(Engine::Scalar, &[(*design, *self)]).remove(0)
    }
    /// One design evaluated with its trajectory recorded every `stride` substeps.
    pub fn record(&self, design: &Design, stride: usize) -> (Evaluation, Trajectory) {
        record_batch(Engine::Scalar, &[(*design, *self)], stride).remove(0)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// An unknown engine or model is named in a short line, escaped.
    #[test]
    fn unknown_names_are_shown_short_and_escaped() {
        assert_eq!("lane".parse::<Engine>().unwrap_err().to_string(), "unknown engine \"lane\" (expected scalar or lanes)");
        assert_eq!("point".parse::<Model>().unwrap_err(), "unknown model \"point\" (expected spec or rigid)");
        let long = format!("{}\n", "x".repeat(500));
        for e in [long.parse::<Engine>().unwrap_err().to_string(), long.parse::<Model>().unwrap_err()] {
            assert!(e.len() < 160 && !e.contains('\n') && e.contains("characters"), "{e}");
        }
    }

    /// A batch mixing models is split by model, each part on the engine asked for, and the
    /// outputs come back in order, equal to each case alone.
    #[test]
    fn a_mixed_batch_is_split_by_model() {
        let spec = Scenario::with_steps(9.81, 60.0, 5);
        let rigid = spec.with_model(Model::Rigid);
        let d = Design::spread(4);
        let cases = vec![(d[0], spec), (d[1], rigid), (d[2], spec), (d[3], rigid)];
        for engine in [Engine::Scalar, Engine::Lanes] {
            let batch = loss_and_gradient_batch(engine, &cases);
            for (k, c) in cases.iter().enumerate() {
                let alone = c.1.model.simulator().loss_and_gradient(Engine::Scalar, &[*c]).remove(0);
                assert_eq!(batch[k].0.d_x.to_bits(), alone.0.d_x.to_bits(), "{engine}: case {k}");
                assert_eq!(batch[k].1.raw.map(f64::to_bits), alone.1.raw.map(f64::to_bits));
            }
        }
        assert_ne!(evaluate_batch(Engine::Lanes, &cases)[0].loss, evaluate_batch(Engine::Lanes, &cases)[1].loss);
        assert!(evaluate_batch(Engine::Lanes, &[]).is_empty());
    }
}
