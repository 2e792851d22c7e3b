//! A model's [`Simulator`] from its lane batch: each model supplies one function, the lockstep
//! run of up to `L::WIDTH` cases ([`LaneBatch::run_chunk`]), and this module does the rest
//! once for both: it splits a batch into runs of consecutive cases that share what the lanes
//! of one batch must ([`LaneBatch::shared`]), cuts each run into chunks of the lane width,
//! runs them on the engine asked for (`f64` for [`Engine::Scalar`], the widest lanes of the
//! CPU for [`Engine::Lanes`]) and turns the outputs into what each [`Simulator`] method
//! returns.

use crate::math::Lanes;
use crate::model::constants::N_SPHERES;
use crate::sim::batch::{Case, Engine, Simulator};
use crate::sim::loss::{LossTerms, LossWeights};
use crate::sim::metrics::Metrics;
use crate::sim::output::{Evaluation, Gradient};
use crate::sim::trajectory::{Frame, Trajectory};
use crate::sim::Model;
use crate::simd::{dispatch, WithLanes};
use std::marker::PhantomData;

/// What a lane batch computes besides the loss terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Want {
    /// The SPEC 10 metrics (a forward pass's bookkeeping).
    pub(crate) metrics: bool,
    /// The exact gradient (the states kept, then the model's hand-written reverse pass).
    pub(crate) gradient: bool,
    /// Record every `n`-th substep as a trajectory frame.
    pub(crate) frames: Option<usize>,
}

impl Want {
    /// The loss terms alone: the cheapest forward pass.
    pub(crate) const LOSS: Want = Want { metrics: false, gradient: false, frames: None };
    /// The loss terms and the metrics.
    pub(crate) const EVALUATION: Want = Want { metrics: true, ..Want::LOSS };
    /// The loss terms and the gradient.
    pub(crate) const GRADIENT: Want = Want { gradient: true, ..Want::LOSS };
    /// The loss terms, the metrics and the gradient.
    pub(crate) const BOTH: Want = Want { metrics: true, gradient: true, frames: None };
}

/// One case's results, with what only its model computes (`extra`).
#[derive(Debug, Clone)]
pub(crate) struct Output<X> {
    /// The loss terms.
    pub(crate) terms: LossTerms<f64>,
    /// The metrics, where asked for.
    pub(crate) metrics: Option<Metrics>,
    /// The gradient, where asked for.
    pub(crate) gradient: Option<Gradient>,
    /// The spheres' radii, m.
    pub(crate) radius: [f64; N_SPHERES],
    /// The spheres' masses, kg.
    pub(crate) mass: [f64; N_SPHERES],
    /// The trajectory frames, where asked for.
    pub(crate) frames: Vec<Frame>,
    /// The loss's weights of the case's scenario.
    pub(crate) weights: LossWeights,
    /// What only the model computes.
    pub(crate) extra: X,
}

impl<X> Output<X> {
    /// The evaluation (needs the metrics).
    pub(crate) fn evaluation(&self) -> Evaluation {
        Evaluation::of(self.mass, self.terms, self.metrics.expect("metrics were computed"), &self.weights)
    }
    /// The gradient (needs it computed).
    pub(crate) fn gradient(&self) -> Gradient {
        self.gradient.expect("the gradient was computed")
    }
}

/// A model's lockstep run of a lane batch: what [`Simulated`] needs of a model.
pub(crate) trait LaneBatch: Sync + 'static {
    /// The model it simulates.
    const MODEL: Model;
    /// What only this model computes for a case.
    type Extra;
    /// What the lanes of one batch share, as one comparable key.
    type Shared: PartialEq;
    /// The key of what `case` shares with the other lanes of its batch.
    fn shared(case: &Case) -> Self::Shared;
    /// Run up to `L::WIDTH` cases of one key in lockstep; one output per case, in order. A
    /// short chunk is padded by the model; the padding's outputs are dropped.
    fn run_chunk<L: Lanes>(chunk: &[Case], want: Want) -> Vec<Output<Self::Extra>>;
    /// Panic unless `chunk` is one lane batch of `L`, as [`RunAll`] cuts them: 1 to `L::WIDTH`
    /// cases of one key. Each [`LaneBatch::run_chunk`] checks its chunk with it.
    fn assert_one_batch<L: Lanes>(chunk: &[Case]) {
        assert!(!chunk.is_empty() && chunk.len() <= L::WIDTH, "a lane batch of {} cases for {} lanes", chunk.len(), L::WIDTH);
        assert!(
            chunk.iter().all(|c| Self::shared(c) == Self::shared(&chunk[0])),
            "the cases of one {} batch differ in what its lanes share (its LaneBatch::shared)",
            Self::MODEL
        );
    }
}

/// Run `cases` through lanes `L`, in chunks of its width, each chunk within a run of
/// consecutive cases of one key ([`LaneBatch::shared`]).
pub(crate) struct RunAll<'a, M> {
    cases: &'a [Case],
    want: Want,
    model: PhantomData<M>,
}

impl<'a, M: LaneBatch> RunAll<'a, M> {
    /// The run of `cases` asking for `want`.
    pub(crate) fn new(cases: &'a [Case], want: Want) -> Self {
        Self { cases, want, model: PhantomData }
    }
}

impl<M: LaneBatch> WithLanes for RunAll<'_, M> {
    type Output = Vec<Output<M::Extra>>;
    #[inline(always)]
    fn with_lanes<L: Lanes>(self) -> Self::Output {
        let cases = self.cases;
        let mut out = Vec::with_capacity(cases.len());
        let mut start = 0;
        while start < cases.len() {
            let first = M::shared(&cases[start]);
            let end = cases[start..].iter().position(|c| M::shared(c) != first).map_or(cases.len(), |n| start + n);
            for chunk in cases[start..end].chunks(L::WIDTH) {
                out.extend(M::run_chunk::<L>(chunk, self.want));
            }
            start = end;
        }
        out
    }
}

/// Run `cases` of model `M` on `engine`: `f64` one at a time, or the widest lanes of this CPU.
pub(crate) fn run<M: LaneBatch>(engine: Engine, cases: &[Case], want: Want) -> Vec<Output<M::Extra>> {
    let op = RunAll::<M>::new(cases, want);
    match engine {
        Engine::Scalar => op.with_lanes::<f64>(),
        Engine::Lanes => dispatch(op),
    }
}

/// The [`Simulator`] of model `M`, on either engine (the same bits).
#[derive(Debug)]
pub(crate) struct Simulated<M>(PhantomData<M>);

impl<M> Simulated<M> {
    /// The simulator (it holds nothing).
    pub(crate) const NEW: Self = Simulated(PhantomData);
}

impl<M: LaneBatch> Simulator for Simulated<M> {
    fn model(&self) -> Model {
        M::MODEL
    }
    fn evaluate(&self, engine: Engine, cases: &[Case]) -> Vec<Evaluation> {
        run::<M>(engine, cases, Want::EVALUATION).iter().map(Output::evaluation).collect()
    }
    fn loss(&self, engine: Engine, cases: &[Case]) -> Vec<LossTerms<f64>> {
        run::<M>(engine, cases, Want::LOSS).iter().map(|o| o.terms).collect()
    }
    fn loss_and_gradient(&self, engine: Engine, cases: &[Case]) -> Vec<(LossTerms<f64>, Gradient)> {
        run::<M>(engine, cases, Want::GRADIENT).iter().map(|o| (o.terms, o.gradient())).collect()
    }
    fn evaluate_with_gradient(&self, engine: Engine, cases: &[Case]) -> Vec<(Evaluation, Gradient)> {
        run::<M>(engine, cases, Want::BOTH).iter().map(|o| (o.evaluation(), o.gradient())).collect()
    }
    fn record(&self, engine: Engine, cases: &[Case], stride: usize) -> Vec<(Evaluation, Trajectory)> {
        run::<M>(engine, cases, Want { frames: Some(stride.max(1)), ..Want::EVALUATION })
            .into_iter()
            .map(|o| {
                let evaluation = o.evaluation();
                (evaluation, Trajectory { radius: o.radius, masses: o.mass, frames: o.frames })
            })
            .collect()
    }
}

/// Checks that each model's unit tests run on its own lane batch.
#[cfg(test)]
pub(crate) mod check {
    use super::*;
    use crate::simd::{at_width, WIDTHS};

    /// Every lane width the code has (8, 4, 2 and 1; a width the CPU lacks is emulated by the
    /// array lanes) gives the scalar engine's `bits` for every case of `cases`: the loss alone,
    /// the loss with metrics and gradient, and the metrics with frames, in batches of 1, 3 and
    /// all the cases (so full and partial chunks).
    pub(crate) fn every_lane_width_equals_the_scalar_engine<M: LaneBatch>(cases: &[Case], bits: impl Fn(&Output<M::Extra>) -> Vec<u64>) {
        let steps = cases[0].1.steps;
        for want in [Want::LOSS, Want::BOTH, Want { frames: Some(7), ..Want::EVALUATION }] {
            let scalar: Vec<Vec<u64>> = RunAll::<M>::new(cases, want).with_lanes::<f64>().iter().map(&bits).collect();
            for width in WIDTHS {
                for n in [1, 3, cases.len()] {
                    let lanes = at_width(width, RunAll::<M>::new(&cases[..n], want)).unwrap();
                    assert_eq!(lanes.len(), n);
                    for (k, o) in lanes.iter().enumerate() {
                        assert_eq!(bits(o), scalar[k], "{:?}: width {width}, case {k}, {want:?}, {steps} steps", M::MODEL);
                    }
                }
            }
        }
    }
}
