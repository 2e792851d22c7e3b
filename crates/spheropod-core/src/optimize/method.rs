//! Interchangeable optimisation methods behind one small ask/tell trait, argmin-style.
//!
//! A [`Method`] asks for a batch of points to be evaluated — forward-only losses
//! ([`Ask::Losses`]) or losses with gradients ([`Ask::Gradients`]) — and is told the results;
//! it asks only for what it uses. It never sees the simulator: [`drive`] owns the loop, sends
//! every ask to a [`Problem`] as one batch call, charges it to the budget (forward-pass
//! equivalents, [`Cost`]), keeps the best design evaluated and the best-so-far curve. A method
//! owns its random generator (the trial's, after the start was drawn), so a trial stays
//! deterministic and single-threaded; an executor stepping several trials in lockstep could
//! concatenate their asks into one batch without any method noticing.

use crate::optimize::problem::{Calls, Cost, Point, Problem};
use crate::sim::Gradient;
use std::ops::ControlFlow;

/// The observer cancelled the trial; nothing of it is kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("trial cancelled")]
pub struct Cancelled;

/// What a method asks for next.
#[derive(Debug, Clone, PartialEq)]
pub enum Ask {
    /// The loss at each point (forward passes).
    Losses(Vec<Point>),
    /// The loss and the gradient at each point.
    Gradients(Vec<Point>),
}

impl Ask {
    /// The points asked for.
    pub fn points(&self) -> &[Point] {
        match self {
            Ask::Losses(p) | Ask::Gradients(p) => p,
        }
    }
    /// The calls the batch makes.
    pub fn calls(&self) -> Calls {
        match self {
            Ask::Losses(p) => Calls { forward: p.len(), gradient: 0 },
            Ask::Gradients(p) => Calls { forward: 0, gradient: p.len() },
        }
    }
}

impl Calls {
    /// The sum of two counts.
    pub fn plus(self, other: Calls) -> Calls {
        Calls { forward: self.forward + other.forward, gradient: self.gradient + other.gradient }
    }
}

/// The answer to an [`Ask`], in the order of its points.
#[derive(Debug, Clone, Copy)]
pub enum Tell<'a> {
    /// The losses asked for.
    Losses(&'a [f64]),
    /// The losses and gradients asked for.
    Gradients(&'a [(f64, Gradient)]),
}

impl Tell<'_> {
    /// The loss of point `i`.
    pub fn loss(&self, i: usize) -> f64 {
        match self {
            Tell::Losses(l) => l[i],
            Tell::Gradients(g) => g[i].0,
        }
    }
}

/// An optimisation method over raw designs.
pub trait Method {
    /// The next batch to evaluate, or `None` when the method is done. A method plans within
    /// the budget it was built with; [`drive`] stops a method whose ask would exceed it.
    fn ask(&mut self) -> Option<Ask>;
    /// The results of the last ask, for its points in order.
    fn tell(&mut self, points: &[Point], told: Tell<'_>);
    /// The method's current iterate: for Adam and SGD the last iterate (the paper's final
    /// design), for the others their incumbent.
    fn current(&self) -> Point;
    /// How many asks the method plans in all (for progress bars).
    fn planned_asks(&self) -> usize;
    /// Updates skipped for a non-finite gradient.
    fn skipped_updates(&self) -> usize {
        0
    }
    /// Whether the last tell skipped an update.
    fn last_skipped(&self) -> bool {
        false
    }
    /// Whether `u` satisfies the method's own constraints (by default every point does).
    /// [`drive`] keeps as the best design the lowest loss among the feasible points
    /// evaluated, and an infeasible point only while no feasible one has been evaluated.
    fn feasible(&self, _u: &Point) -> bool {
        true
    }
}

/// What [`drive`] shows an observer after each tell.
#[derive(Debug, Clone, Copy)]
pub struct Step<'a> {
    /// Ask index, from 0.
    pub k: usize,
    /// Asks planned in all.
    pub planned: usize,
    /// The first loss of the batch (for Adam and SGD: the iterate's loss).
    pub loss: f64,
    /// The first gradient of the batch, if it asked for gradients.
    pub gradient: Option<&'a Gradient>,
    /// Whether the method skipped its update for a non-finite gradient.
    pub skipped: bool,
    /// The method's current iterate after the tell.
    pub raw: &'a Point,
    /// The best loss evaluated so far.
    pub best: f64,
}

/// What a run of a method produced (filled in as it goes, so a panic leaves what was done).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outcome {
    /// Every loss evaluated, in the order asked (for Adam and SGD: one per iteration).
    pub losses: Vec<f64>,
    /// The best (lowest finite) loss evaluated and its design (the first of ties), among the
    /// points the method calls feasible ([`Method::feasible`]) once it has evaluated one.
    pub best: Option<(f64, Point)>,
    /// Whether [`Outcome::best`] is feasible.
    pub best_feasible: bool,
    /// The first gradient evaluated (for Adam and SGD: at the start).
    pub first_gradient: Option<Gradient>,
    /// The best-so-far curve: `(forward-pass equivalents spent, best loss)` after every tell
    /// that improved it (for a method with constraints the curve may rise once, when its
    /// first feasible point replaces a better infeasible one).
    pub curve: Vec<(f64, f64)>,
    /// Calls made.
    pub calls: Calls,
    /// Asks answered.
    pub asks: usize,
    /// The method's last iterate.
    pub last: Option<Point>,
    /// Updates skipped.
    pub skipped: usize,
}

/// Whether a point with `loss` (feasible or not) replaces the incumbent `(loss, feasible)`:
/// a finite loss, and a feasible point before an infeasible one, then the lower loss (ties
/// keep the incumbent). The rule of [`drive`]'s best design, and of any method that keeps an
/// incumbent under the same constraints.
pub fn improves(loss: f64, feasible: bool, incumbent: Option<(f64, bool)>) -> bool {
    loss.is_finite()
        && match incumbent {
            None => true,
            Some((best, best_feasible)) => (feasible && !best_feasible) || (feasible == best_feasible && loss < best),
        }
}

/// Whether spending `calls` stays within `budget` forward-pass equivalents.
pub fn within(calls: Calls, cost: &Cost, budget: f64) -> bool {
    calls.fpe(cost) <= budget * (1.0 + 1e-12) + 1e-9
}

/// Run `method` on `problem` until it is done or its next ask would exceed `budget`
/// (forward-pass equivalents under `cost`), filling `out`. The observer sees every step and
/// may stop the run ([`Cancelled`]).
pub fn drive(
    method: &mut dyn Method,
    problem: &mut dyn Problem,
    cost: &Cost,
    budget: f64,
    observer: &mut dyn FnMut(&Step<'_>) -> ControlFlow<()>,
    out: &mut Outcome,
) -> Result<(), Cancelled> {
    let planned = method.planned_asks();
    while let Some(ask) = method.ask() {
        if !within(out.calls.plus(ask.calls()), cost, budget) {
            break;
        }
        let points = ask.points().to_vec();
        let feasible: Vec<bool> = points.iter().map(|u| method.feasible(u)).collect();
        let mut first_gradient = None;
        let mut improved = false;
        let mut consider = |i: usize, loss: f64, out: &mut Outcome| {
            out.losses.push(loss);
            if improves(loss, feasible[i], out.best.map(|(b, _)| (b, out.best_feasible))) {
                out.best = Some((loss, points[i]));
                out.best_feasible = feasible[i];
                improved = true;
            }
        };
        let first_loss;
        match &ask {
            Ask::Losses(p) => {
                let losses = problem.loss_batch(p);
                assert_eq!(losses.len(), p.len(), "a problem answers every point");
                out.calls.forward += p.len();
                for (i, &l) in losses.iter().enumerate() {
                    consider(i, l, out);
                }
                first_loss = losses.first().copied().unwrap_or(f64::NAN);
                method.tell(&points, Tell::Losses(&losses));
            }
            Ask::Gradients(p) => {
                let results = problem.loss_and_gradient_batch(p);
                assert_eq!(results.len(), p.len(), "a problem answers every point");
                out.calls.gradient += p.len();
                for (i, (l, _)) in results.iter().enumerate() {
                    consider(i, *l, out);
                }
                if out.first_gradient.is_none() {
                    out.first_gradient = results.first().map(|r| r.1);
                }
                first_gradient = results.first().map(|r| r.1);
                first_loss = results.first().map_or(f64::NAN, |r| r.0);
                method.tell(&points, Tell::Gradients(&results));
            }
        }
        if improved {
            let best = out.best.expect("improved").0;
            out.curve.push((out.calls.fpe(cost), best));
        }
        let current = method.current();
        out.last = Some(current);
        out.skipped = method.skipped_updates();
        let step = Step {
            k: out.asks,
            planned,
            loss: first_loss,
            gradient: first_gradient.as_ref(),
            skipped: method.last_skipped(),
            raw: &current,
            best: out.best.map_or(f64::NAN, |b| b.0),
        };
        out.asks += 1;
        if observer(&step).is_break() {
            return Err(Cancelled);
        }
    }
    if out.last.is_none() {
        out.last = Some(method.current());
    }
    Ok(())
}
