//! Multi-start Adam (a memetic scheme): evaluate the trial's start with its gradient (so the
//! study's first-iteration gradient map is still at the random start), draw a population from
//! SPEC 9's start distribution (forward passes only), keep the best few, and refine them with
//! Adam in lockstep (one batch of gradients per iteration, no exploration noise), optionally
//! restarting a chain whose loss has stopped improving from the next-best unrefined sample, or
//! screening random phases for each chain's morphology first. The result is the best design
//! evaluated.
//!
//! **Clearance.** SPEC's loss never sees two legs pass through each other (the model has no
//! contact between spheres), yet the survivor filter rejects such a design. With
//! `clearance = c` the method keeps to designs whose legs clear each other at their foot
//! targets by at least `c` metres ([`crate::model::clearance::leg_clearance`], no
//! simulation): the population is drawn from SPEC 9's start distribution conditioned on it
//! (rejection sampling, at most [`MultiStart::MAX_DRAWS`] draws a sample), phase candidates
//! must satisfy it, an Adam step that would leave it is shortened by halving (at most
//! [`MultiStart::BACKTRACKS`] times, else the chain stays), and the result is the best design
//! evaluated among those that satisfy it (the trial's random start is evaluated but may not).
//! `clearance <= -1` turns it off (no design in the bounds has a clearance below -0.44 m).
//!
//! Gradient-informed (the refinement follows the exact gradient) and global (the population
//! covers the start distribution, and restarts leave plateaus). The constants of
//! [`MultiStartParams::default`] were chosen from measurements on study seeds other than the
//! league's (docs/LEAGUE.md).

use crate::model::clearance::leg_clearance_on;
use crate::model::design::{Bounds, N_MORPHOLOGY};
use crate::optimize::method::{improves, Ask, Method, Tell};
use crate::optimize::optimizer::{Adam, Optimizer};
use crate::optimize::problem::{Cost, Point};
use crate::optimize::start::initial_raw;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The constants of multi-start Adam.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MultiStartParams {
    /// Share of the budget spent on the population (forward passes).
    pub sample_fraction: f64,
    /// Chains refined at once (one gradient batch of this size per iteration).
    pub chains: usize,
    /// Adam's step size in the refinement.
    pub step: f64,
    /// A chain whose best loss has not improved by `min_gain` in this many iterations is
    /// restarted from the next-best unrefined sample (0: never).
    pub patience: usize,
    /// The improvement that resets the patience counter.
    pub min_gain: f64,
    /// Before refining, each chain's start keeps its morphology and tries this many phase
    /// triples drawn from `U(0, 2 pi)³` (forward passes, paid from the refinement's share);
    /// the best of them and the start is refined (0: off).
    pub phase_trials: usize,
    /// The leg clearance (m) a design needs ([`crate::model::clearance`]): the population,
    /// the phase candidates, the Adam steps and the result keep to designs whose legs clear
    /// each other by this much at their foot targets; at most -1: off.
    pub clearance: f64,
}

impl Default for MultiStartParams {
    fn default() -> Self {
        Self { sample_fraction: 0.6, chains: 2, step: 0.05, patience: 0, min_gain: 1e-3, phase_trials: 0, clearance: 0.03 }
    }
}

/// A constant of multi-start Adam outside its range: which one, the rule it breaks and the
/// value it has.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} must be {rule}, got {}", crate::number::short(*.value))]
pub struct MultiStartParamError {
    /// The constant's name, as in `[multistart]`.
    pub field: &'static str,
    /// What it must be (`in (0, 1]`, `at least 1`).
    pub rule: &'static str,
    /// The value it has.
    pub value: f64,
}

impl MultiStartParams {
    /// Check the constants.
    pub fn validate(&self) -> Result<(), MultiStartParamError> {
        let check = |ok: bool, field: &'static str, rule: &'static str, value: f64| {
            if ok {
                Ok(())
            } else {
                Err(MultiStartParamError { field, rule, value })
            }
        };
        let p = self;
        check(
            p.sample_fraction.is_finite() && p.sample_fraction > 0.0 && p.sample_fraction <= 1.0,
            "sample_fraction",
            "in (0, 1]",
            p.sample_fraction,
        )?;
        check(p.chains >= 1, "chains", "at least 1", p.chains as f64)?;
        check(p.step.is_finite() && p.step > 0.0, "step", "positive", p.step)?;
        check(p.phase_trials <= 100_000, "phase_trials", "at most 100000", p.phase_trials as f64)?;
        check(p.clearance.is_finite() && p.clearance <= 0.5, "clearance", "a finite number of metres, at most 0.5", p.clearance)?;
        check(p.min_gain.is_finite() && p.min_gain >= 0.0, "min_gain", ">= 0", p.min_gain)
    }
}

struct Chain {
    u: Point,
    /// Whether `u` has the clearance (a chain started from an infeasible point moves freely).
    feasible: bool,
    adam: Adam,
    best: f64,
    since: usize,
}

/// Multi-start Adam.
pub struct MultiStart {
    params: MultiStartParams,
    start: Option<Point>,
    to_sample: usize,
    /// `(loss, point, feasible)` of every population sample.
    samples: Vec<(f64, Point, bool)>,
    sampled: bool,
    next_sample: usize,
    chains: Vec<Chain>,
    /// Phase screening: `(chain, candidates asked)` while it runs.
    screened: bool,
    iterations: usize,
    done_iterations: usize,
    rng: ChaCha8Rng,
    best: Option<(f64, Point)>,
    best_clear: bool,
    fallback: Point,
    planned: usize,
    /// The slope angle, radians, that tilts the foot paths the clearance measures.
    slope: f64,
    /// The bounds through which the clearance maps a raw point to its physical design.
    bounds: Bounds,
}

impl MultiStart {
    /// Points per population ask.
    pub const BATCH: usize = 8;
    /// Draws from the start distribution per population sample before one without the
    /// clearance is taken anyway.
    pub const MAX_DRAWS: usize = 1000;
    /// Halvings of an Adam step that would leave the clearance.
    pub const BACKTRACKS: usize = 8;

    /// Multi-start Adam from the trial's `start` within `budget` forward-pass equivalents.
    pub fn new(start: Point, budget: f64, cost: &Cost, params: MultiStartParams, rng: ChaCha8Rng) -> Self {
        let chains = params.chains.max(1);
        let to_sample = ((budget * params.sample_fraction).floor() as usize).max(chains);
        let screen = params.phase_trials * chains;
        // The start is evaluated with its gradient (the study's first-iteration gradient map),
        // the other samples forward only.
        let left = (budget - (to_sample - 1) as f64 - cost.gradient - screen as f64).max(0.0);
        let iterations = (left / (cost.gradient * chains as f64) + 1e-9).floor() as usize;
        let planned = 1 + (to_sample - 1).div_ceil(Self::BATCH) + usize::from(screen > 0) + iterations;
        Self {
            params: MultiStartParams { chains, ..params },
            start: Some(start),
            to_sample,
            samples: Vec::new(),
            sampled: false,
            next_sample: 0,
            chains: Vec::new(),
            screened: params.phase_trials == 0,
            iterations,
            done_iterations: 0,
            rng,
            best: None,
            best_clear: false,
            fallback: start,
            planned,
            slope: crate::model::constants::SLOPE_ANGLE,
            bounds: Bounds::SPEC,
        }
    }
    /// The same method measuring the clearance on a slope of `alpha` radians (the trial's;
    /// SPEC's unless told).
    pub fn on_slope(self, alpha: f64) -> Self {
        Self { slope: alpha, ..self }
    }
    /// The same method measuring the clearance of the designs within `bounds` (the trial's;
    /// SPEC's unless told).
    pub fn within(self, bounds: Bounds) -> Self {
        Self { bounds, ..self }
    }

    fn adam(&self) -> Adam {
        let mut a = Adam::spec();
        a.step_size = self.params.step;
        a
    }

    fn chain_from_next_sample(&mut self) -> Option<Chain> {
        let (l, u, feasible) = *self.samples.get(self.next_sample)?;
        self.next_sample += 1;
        Some(Chain { u, feasible, adam: self.adam(), best: l, since: 0 })
    }

    /// Whether `u` has the clearance (always, when it is off).
    fn clear(&self, u: &Point) -> bool {
        self.params.clearance <= -1.0 || leg_clearance_on(&self.bounds.theta_of(u), self.slope) >= self.params.clearance
    }

    /// A draw from the start distribution with the clearance (the last of
    /// [`Self::MAX_DRAWS`] draws if none has it).
    fn draw(&mut self) -> Point {
        let mut u = initial_raw(&mut self.rng);
        for _ in 1..Self::MAX_DRAWS {
            if self.clear(&u) {
                break;
            }
            u = initial_raw(&mut self.rng);
        }
        u
    }

    /// One Adam step of chain `i` along `g`, shortened by halving while it would leave the
    /// clearance; the chain stays if no halving keeps it.
    fn step_chain(&mut self, i: usize, g: &Point) {
        let before = self.chains[i].u;
        let c = &mut self.chains[i];
        c.adam.step(&mut c.u, g);
        if !self.chains[i].feasible || self.clear(&self.chains[i].u) {
            return;
        }
        let full: Point = std::array::from_fn(|j| self.chains[i].u[j] - before[j]);
        let mut t = 1.0;
        for _ in 0..Self::BACKTRACKS {
            t *= 0.5;
            let u: Point = std::array::from_fn(|j| before[j] + t * full[j]);
            if self.clear(&u) {
                self.chains[i].u = u;
                return;
            }
        }
        self.chains[i].u = before;
    }
}

impl Method for MultiStart {
    fn ask(&mut self) -> Option<Ask> {
        if let Some(s) = self.start.take() {
            return Some(Ask::Gradients(vec![s]));
        }
        if self.samples.len() < self.to_sample {
            let n = (self.to_sample - self.samples.len()).min(Self::BATCH);
            let points = (0..n).map(|_| self.draw()).collect();
            return Some(Ask::Losses(points));
        }
        if !self.sampled {
            self.sampled = true;
            let key = |l: f64| if l.is_nan() { f64::INFINITY } else { l };
            // Samples with the clearance first, each group by loss.
            self.samples.sort_by(|a, b| (!a.2).cmp(&!b.2).then(key(a.0).total_cmp(&key(b.0))));
            for _ in 0..self.params.chains {
                match self.chain_from_next_sample() {
                    Some(c) => self.chains.push(c),
                    None => break,
                }
            }
        }
        if !self.screened && !self.chains.is_empty() {
            // One batch: for every chain, its start's morphology with fresh phases.
            let phase = rand::distr::Uniform::new(0.0, std::f64::consts::TAU).expect("valid range");
            let mut points = Vec::with_capacity(self.params.phase_trials * self.chains.len());
            for i in 0..self.chains.len() {
                let (start, feasible) = (self.chains[i].u, self.chains[i].feasible);
                for _ in 0..self.params.phase_trials {
                    // Phases with the clearance if the chain has it (the last of MAX_DRAWS).
                    let mut u = start;
                    for _ in 0..Self::MAX_DRAWS {
                        for x in u.iter_mut().skip(N_MORPHOLOGY) {
                            *x = rand::distr::Distribution::sample(&phase, &mut self.rng);
                        }
                        if !feasible || self.clear(&u) {
                            break;
                        }
                    }
                    points.push(u);
                }
            }
            return Some(Ask::Losses(points));
        }
        if self.done_iterations >= self.iterations || self.chains.is_empty() {
            return None;
        }
        Some(Ask::Gradients(self.chains.iter().map(|c| c.u).collect()))
    }

    fn tell(&mut self, points: &[Point], told: Tell<'_>) {
        // Each point's clearance, once; then the incumbent: the lowest loss with the
        // clearance, else the lowest loss (as `drive`).
        let clear: Vec<bool> = points.iter().map(|p| self.clear(p)).collect();
        for (i, p) in points.iter().enumerate() {
            let l = told.loss(i);
            if improves(l, clear[i], self.best.map(|(b, _)| (b, self.best_clear))) {
                self.best = Some((l, *p));
                self.best_clear = clear[i];
            }
        }
        match told {
            Tell::Losses(losses) if !self.sampled => {
                for ((l, p), clear) in losses.iter().zip(points).zip(clear) {
                    self.samples.push((*l, *p, clear));
                }
            }
            Tell::Losses(losses) => {
                // The phase screen: each chain moves to its best candidate if it beats the start.
                self.screened = true;
                let k = self.params.phase_trials;
                for i in 0..self.chains.len() {
                    for j in i * k..(i + 1) * k {
                        let c = &mut self.chains[i];
                        if losses[j].is_finite() && losses[j] < c.best && (clear[j] || !c.feasible) {
                            c.best = losses[j];
                            c.u = points[j];
                            c.feasible = clear[j];
                        }
                    }
                }
            }
            Tell::Gradients(results) if !self.sampled => {
                self.samples.push((results[0].0, points[0], clear[0]));
            }
            Tell::Gradients(results) => {
                self.done_iterations += 1;
                for i in 0..self.chains.len() {
                    let (loss, g) = &results[i];
                    let restart = {
                        let c = &mut self.chains[i];
                        if loss.is_finite() && *loss < c.best - self.params.min_gain {
                            c.best = *loss;
                            c.since = 0;
                        } else {
                            c.since += 1;
                        }
                        self.params.patience > 0 && c.since >= self.params.patience
                    };
                    if g.raw.iter().all(|x| x.is_finite()) {
                        self.step_chain(i, &g.raw);
                    }
                    if restart {
                        if let Some(fresh) = self.chain_from_next_sample() {
                            self.chains[i] = fresh;
                        }
                    }
                }
            }
        }
    }

    fn current(&self) -> Point {
        self.best.map_or(self.fallback, |b| b.1)
    }

    fn planned_asks(&self) -> usize {
        self.planned
    }

    fn feasible(&self, u: &Point) -> bool {
        self.clear(u)
    }
}
