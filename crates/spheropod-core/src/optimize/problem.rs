//! What a method optimises: a [`Problem`] evaluates a *batch* of raw designs, forward only
//! ([`Problem::loss_batch`]) or with the exact gradient ([`Problem::loss_and_gradient_batch`]).
//!
//! Every evaluation inside a trial goes through these two calls, so that an engine that
//! evaluates several designs per call (SIMD lanes) or an executor that steps several trials in
//! lockstep (concatenating their asks) can stand in without touching a method. [`SimProblem`]
//! evaluates on the calling thread through an engine (`sim::batch`: the lanes by default, or
//! the scalar engine); `optimize::lockstep` steps several trials together.
//!
//! A problem also counts its calls: [`Calls`] turns them into the budget's one currency,
//! forward-pass equivalents, with a gradient at its measured cost ([`Cost`]).

use crate::model::design::N_PARAMS;
use crate::model::Design;
use crate::sim::batch::{loss_and_gradient_batch, loss_batch, Case, Engine};
use crate::sim::{Gradient, Scenario};
use serde::{Deserialize, Serialize};

/// A raw design vector `u`.
pub type Point = [f64; N_PARAMS];

/// A batch evaluator of the loss over raw designs.
pub trait Problem {
    /// The loss at every point (forward passes only).
    fn loss_batch(&mut self, points: &[Point]) -> Vec<f64>;
    /// The loss and its exact gradient at every point.
    fn loss_and_gradient_batch(&mut self, points: &[Point]) -> Vec<(f64, Gradient)>;
    /// The calls made so far.
    fn calls(&self) -> Calls;
    /// CPU seconds spent on other threads evaluating for this problem (a lockstep group's
    /// batcher, `optimize::lockstep`); a problem that evaluates on the caller's thread
    /// returns 0, its time being the caller's.
    fn cpu_seconds(&self) -> f64 {
        0.0
    }
}

/// Calls made to a problem: designs evaluated forward only, and with a gradient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Calls {
    /// Designs evaluated forward only.
    pub forward: usize,
    /// Designs evaluated with loss and gradient.
    pub gradient: usize,
}

impl Calls {
    /// Forward-pass equivalents under `cost`.
    pub fn fpe(&self, cost: &Cost) -> f64 {
        self.forward as f64 + cost.gradient * self.gradient as f64
    }
}

/// The price list of the budget, in forward passes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    /// One loss + gradient, in forward passes (the configuration's `gradient_cost`).
    pub gradient: f64,
}

impl Cost {
    /// The measured cost of a loss + gradient: 4.5 forward passes, on the engine every problem
    /// uses by default (the lanes) and with both cores busy, as in a study. The league's own
    /// CPU seconds give it: Adam's CPU time per gradient over random search's per forward pass
    /// (docs/LEAGUE.md). A single design on a quiet core gives a lower ratio, 3.8
    /// (`cargo bench --bench gradient -- engines`: 0.69 ms for a loss + gradient, 0.182 ms for
    /// a loss-only forward pass, the one a problem's `loss_batch` makes); with both cores busy
    /// the gradient's memory traffic costs more (0.85 ms a gradient in
    /// `loss_and_gradient_64_parallel`). Stores keep the price they were made with in their
    /// configuration (`gradient_cost`; before the lanes it was 2.24).
    pub const GRADIENT: f64 = 4.5;
    /// The measured cost of a loss + gradient under the rigid model (docs/RIGID.md), in the
    /// rigid model's own forward passes, on the lanes with both cores busy, measured the same
    /// way as SPEC's (docs/RIGID.md §11, "The gradient's price").
    pub const RIGID_GRADIENT: f64 = 3.5;
    /// SPEC's measured price list.
    pub fn measured() -> Self {
        Self::of(crate::sim::Model::Spec)
    }
    /// The measured price list of a model: equal compute means equal CPU time under each.
    pub fn of(model: crate::sim::Model) -> Self {
        match model {
            crate::sim::Model::Spec => Self { gradient: Self::GRADIENT },
            crate::sim::Model::Rigid => Self { gradient: Self::RIGID_GRADIENT },
        }
    }
}

/// The simulator as a [`Problem`]: one scenario, evaluated on the calling thread through an
/// engine (`sim::batch`: the lanes take `W` points of a batch at once).
#[derive(Debug, Clone)]
pub struct SimProblem {
    scenario: Scenario,
    engine: Engine,
    calls: Calls,
}

impl SimProblem {
    /// The problem of one scenario, evaluated through the default engine (the lanes).
    pub fn new(scenario: Scenario) -> Self {
        Self::with_engine(scenario, Engine::default())
    }
    /// The problem of one scenario, evaluated through `engine`.
    pub fn with_engine(scenario: Scenario, engine: Engine) -> Self {
        Self { scenario, engine, calls: Calls::default() }
    }
    fn cases(&self, points: &[Point]) -> Vec<Case> {
        points.iter().map(|u| (Design { raw: *u }, self.scenario)).collect()
    }
}

impl Problem for SimProblem {
    fn loss_batch(&mut self, points: &[Point]) -> Vec<f64> {
        self.calls.forward += points.len();
        let w = self.scenario.loss_weights();
        loss_batch(self.engine, &self.cases(points)).into_iter().map(|t| t.loss(&w)).collect()
    }
    fn loss_and_gradient_batch(&mut self, points: &[Point]) -> Vec<(f64, Gradient)> {
        self.calls.gradient += points.len();
        let w = self.scenario.loss_weights();
        loss_and_gradient_batch(self.engine, &self.cases(points)).into_iter().map(|(t, g)| (t.loss(&w), g)).collect()
    }
    fn calls(&self) -> Calls {
        self.calls
    }
}

/// A known function as a [`Problem`] (tests, and checking a method against published behaviour):
/// `f` gives the loss, `grad` its gradient (the `theta` part of the returned gradient is a copy
/// of `raw`).
pub struct FnProblem<F, G> {
    f: F,
    grad: G,
    calls: Calls,
}

impl<F: FnMut(&Point) -> f64, G: FnMut(&Point) -> Point> FnProblem<F, G> {
    /// A problem of `f` and its gradient `grad`.
    pub fn new(f: F, grad: G) -> Self {
        Self { f, grad, calls: Calls::default() }
    }
}

impl<F: FnMut(&Point) -> f64, G: FnMut(&Point) -> Point> Problem for FnProblem<F, G> {
    fn loss_batch(&mut self, points: &[Point]) -> Vec<f64> {
        self.calls.forward += points.len();
        points.iter().map(|u| (self.f)(u)).collect()
    }
    fn loss_and_gradient_batch(&mut self, points: &[Point]) -> Vec<(f64, Gradient)> {
        self.calls.gradient += points.len();
        points
            .iter()
            .map(|u| {
                let g = (self.grad)(u);
                ((self.f)(u), Gradient { raw: g, theta: g })
            })
            .collect()
    }
    fn calls(&self) -> Calls {
        self.calls
    }
}

/// Standard test functions of `N_PARAMS` variables, with their gradients.
pub mod functions {
    use super::Point;
    use crate::model::design::N_PARAMS;

    /// `sum x_j²`, minimum 0 at 0.
    pub fn sphere(x: &Point) -> f64 {
        x.iter().map(|v| v * v).sum()
    }
    /// The gradient of [`sphere`].
    pub fn sphere_grad(x: &Point) -> Point {
        std::array::from_fn(|j| 2.0 * x[j])
    }
    /// Rosenbrock, `sum 100(x_{j+1} - x_j²)² + (1 - x_j)²`, minimum 0 at `(1, ..., 1)`.
    pub fn rosenbrock(x: &Point) -> f64 {
        (0..N_PARAMS - 1).map(|j| 100.0 * (x[j + 1] - x[j] * x[j]).powi(2) + (1.0 - x[j]).powi(2)).sum()
    }
    /// The gradient of [`rosenbrock`].
    pub fn rosenbrock_grad(x: &Point) -> Point {
        let mut g = [0.0; N_PARAMS];
        for j in 0..N_PARAMS - 1 {
            let d = x[j + 1] - x[j] * x[j];
            g[j] += -400.0 * x[j] * d - 2.0 * (1.0 - x[j]);
            g[j + 1] += 200.0 * d;
        }
        g
    }
}
