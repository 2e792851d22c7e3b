//! Trials in lockstep: a group of trials, each on its own thread, whose evaluations one
//! [`Batcher`] gathers and runs together through the lanes.
//!
//! Each trial of a group drives its method as usual against a [`SharedProblem`]. A call on
//! that problem sends its points to the group's batcher and waits. The batcher waits until
//! every trial of the group still running has asked, then evaluates all the gradient asks as
//! one batch and all the forward asks as another (`sim::batch`, so `W` designs per lane
//! batch), and answers each trial with its own results. A lane's numbers do not depend on the
//! other lanes, so every trial's numbers equal those of the same trial run alone, on either
//! engine: the group only decides which designs share a SIMD register.
//!
//! The CPU time of each batch is charged to the trials in proportion to the designs each
//! asked for ([`SharedProblem::cpu_seconds`]), so a trial's CPU seconds stay comparable
//! between methods and engines.

use crate::model::Design;
use crate::optimize::cpu::thread_cpu_seconds;
use crate::optimize::problem::{Calls, Point, Problem};
use crate::sim::batch::{loss_and_gradient_batch, loss_batch, Case, Engine};
use crate::sim::{Gradient, Scenario};
use std::sync::mpsc::{channel, Receiver, Sender};

/// What a trial asks the batcher.
enum Request {
    /// Evaluate these cases; reply on the sender.
    Ask { cases: Vec<Case>, gradient: bool, reply: Sender<Answer> },
    /// The trial is finished (its problem was dropped).
    Done,
}

/// The batcher's answer to one ask, and the CPU seconds charged to it.
struct Answer {
    losses: Vec<f64>,
    gradients: Vec<Gradient>,
    cpu_seconds: f64,
}

/// Gathers the asks of a group of trials and evaluates them together.
pub struct Batcher {
    rx: Receiver<Request>,
    tx: Sender<Request>,
    engine: Engine,
}

impl Batcher {
    /// A batcher evaluating through `engine`.
    pub fn new(engine: Engine) -> Self {
        let (tx, rx) = channel();
        Self { rx, tx, engine }
    }

    /// The problem of one trial of the group, in its scenario. Every problem handed out
    /// counts as a live trial until it is dropped.
    pub fn problem(&self, scenario: Scenario) -> SharedProblem {
        SharedProblem { scenario, tx: self.tx.clone(), calls: Calls::default(), cpu_seconds: 0.0 }
    }

    /// Serve `trials` live trials until all are done: evaluate once every live trial waits.
    pub fn serve(self, trials: usize) {
        let Batcher { rx, tx, engine } = self;
        drop(tx);
        let mut live = trials;
        let mut waiting: Vec<(Vec<Case>, bool, Sender<Answer>)> = Vec::new();
        while live > 0 {
            match rx.recv() {
                Ok(Request::Ask { cases, gradient, reply }) => waiting.push((cases, gradient, reply)),
                Ok(Request::Done) => live -= 1,
                // Every problem is gone (a trial thread ended without its drop message).
                Err(_) => break,
            }
            if !waiting.is_empty() && waiting.len() == live {
                evaluate(engine, std::mem::take(&mut waiting));
            }
        }
    }
}

/// Evaluate the waiting asks: the gradient asks as one batch, the forward asks as another.
fn evaluate(engine: Engine, waiting: Vec<(Vec<Case>, bool, Sender<Answer>)>) {
    for want_gradient in [true, false] {
        let asks: Vec<_> = waiting.iter().filter(|(_, g, _)| *g == want_gradient).collect();
        if asks.is_empty() {
            continue;
        }
        let cases: Vec<Case> = asks.iter().flat_map(|(c, _, _)| c.iter().copied()).collect();
        let started = thread_cpu_seconds();
        let (mut losses, mut gradients): (Vec<f64>, Vec<Gradient>) = if want_gradient {
            let out = loss_and_gradient_batch(engine, &cases);
            out.into_iter().zip(&cases).map(|((t, g), c)| (t.loss(&c.1.loss_weights()), g)).unzip()
        } else {
            (loss_batch(engine, &cases).into_iter().zip(&cases).map(|(t, c)| t.loss(&c.1.loss_weights())).collect(), Vec::new())
        };
        let per_case = (thread_cpu_seconds() - started).max(0.0) / cases.len().max(1) as f64;
        for (c, _, reply) in asks.into_iter().rev() {
            let n = c.len();
            let answer = Answer {
                losses: losses.split_off(losses.len() - n),
                gradients: if want_gradient { gradients.split_off(gradients.len() - n) } else { Vec::new() },
                cpu_seconds: per_case * n as f64,
            };
            // A trial that stopped waiting (it panicked) needs no answer.
            let _ = reply.send(answer);
        }
    }
}

/// One trial's view of the group: a [`Problem`] whose calls the [`Batcher`] evaluates.
pub struct SharedProblem {
    scenario: Scenario,
    tx: Sender<Request>,
    calls: Calls,
    cpu_seconds: f64,
}

impl SharedProblem {
    fn ask(&mut self, points: &[Point], gradient: bool) -> Answer {
        let (reply, answer) = channel();
        let cases = points.iter().map(|u| (Design { raw: *u }, self.scenario)).collect();
        self.tx.send(Request::Ask { cases, gradient, reply }).expect("the group's batcher is serving");
        let answer = answer.recv().expect("the group's batcher answers every ask");
        self.cpu_seconds += answer.cpu_seconds;
        answer
    }
}

impl Problem for SharedProblem {
    fn loss_batch(&mut self, points: &[Point]) -> Vec<f64> {
        self.calls.forward += points.len();
        self.ask(points, false).losses
    }
    fn loss_and_gradient_batch(&mut self, points: &[Point]) -> Vec<(f64, Gradient)> {
        self.calls.gradient += points.len();
        let a = self.ask(points, true);
        a.losses.into_iter().zip(a.gradients).collect()
    }
    fn calls(&self) -> Calls {
        self.calls
    }
    fn cpu_seconds(&self) -> f64 {
        self.cpu_seconds
    }
}

impl Drop for SharedProblem {
    fn drop(&mut self) {
        let _ = self.tx.send(Request::Done);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::batch::Engine;

    #[test]
    fn a_group_answers_each_trial_with_its_own_numbers() {
        let scenarios = [Scenario::with_steps(1.62, 60.0, 40), Scenario::with_steps(9.81, 30.0, 40), Scenario::with_steps(3.71, 120.0, 40)];
        let points: Vec<Point> = (0..3).map(|k| std::array::from_fn(|j| 0.1 * (k * 11 + j) as f64 - 1.0)).collect();
        let batcher = Batcher::new(Engine::Lanes);
        let problems: Vec<SharedProblem> = scenarios.iter().map(|s| batcher.problem(*s)).collect();
        let results = std::thread::scope(|scope| {
            let handles: Vec<_> = problems
                .into_iter()
                .enumerate()
                .map(|(k, mut p)| {
                    let u = points[k];
                    scope.spawn(move || {
                        // Different asks per trial: trial 1 asks twice, trial 2 asks forward only.
                        let g = p.loss_and_gradient_batch(&[u]);
                        let f = p.loss_batch(&[u, u]);
                        (g, f, p.calls())
                    })
                })
                .collect();
            batcher.serve(3);
            handles.into_iter().map(|h| h.join().unwrap()).collect::<Vec<_>>()
        });
        for (k, (g, f, calls)) in results.iter().enumerate() {
            let (terms, grad) = scenarios[k].loss_and_gradient(&Design { raw: points[k] });
            let w = scenarios[k].loss_weights();
            assert_eq!(g[0].0.to_bits(), terms.loss(&w).to_bits());
            assert_eq!(g[0].1, grad);
            assert_eq!(f[0].to_bits(), terms.loss(&w).to_bits());
            assert_eq!(f.len(), 2);
            assert_eq!(*calls, Calls { forward: 2, gradient: 1 });
        }
    }
}
