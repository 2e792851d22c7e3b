//! The two optimisers of SPEC 9, over the raw design vector `u`.
//!
//! In the style of argmin, an optimiser asks only for what it uses: both optimisers here are
//! first-order, so [`Optimizer::step`] receives the gradient `dL/du` and nothing else (not the
//! loss, not the simulator). The trial loop ([`crate::optimize::trial`]) owns the iteration,
//! the exploration noise and the handling of non-finite gradients.

use crate::model::design::{N_MORPHOLOGY, N_PARAMS};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A first-order optimiser over the raw design vector.
pub trait Optimizer {
    /// Apply one update to `u` given the (finite) gradient `dL/du`.
    fn step(&mut self, u: &mut [f64; N_PARAMS], grad: &[f64; N_PARAMS]);
    /// Updates applied so far.
    fn steps_taken(&self) -> usize;
}

/// Adam of SPEC 9: step `0.05` on every entry, `beta1 = 0.9`, `beta2 = 0.999`, `eps = 1e-8`,
/// bias-corrected.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Step size `lr`.
    pub step_size: f64,
    /// First-moment decay `beta1`.
    pub beta1: f64,
    /// Second-moment decay `beta2`.
    pub beta2: f64,
    /// `eps`, added to `sqrt(v_hat)`.
    pub eps: f64,
    m: [f64; N_PARAMS],
    v: [f64; N_PARAMS],
    t: usize,
}

impl Adam {
    /// SPEC 9's step size.
    pub const STEP_SIZE: f64 = 0.05;
    /// SPEC 9's `beta1`.
    pub const BETA1: f64 = 0.9;
    /// SPEC 9's `beta2`.
    pub const BETA2: f64 = 0.999;
    /// SPEC 9's `eps`.
    pub const EPS: f64 = 1e-8;

    /// Adam with SPEC 9's constants and zero moments.
    pub fn spec() -> Self {
        Self {
            step_size: Self::STEP_SIZE,
            beta1: Self::BETA1,
            beta2: Self::BETA2,
            eps: Self::EPS,
            m: [0.0; N_PARAMS],
            v: [0.0; N_PARAMS],
            t: 0,
        }
    }
}

impl Optimizer for Adam {
    /// With `t` the number of this update (from 1; skipped updates do not count):
    ///
    /// ```text
    /// m <- beta1·m + (1 - beta1)·g
    /// v <- beta2·v + (1 - beta2)·g²
    /// u <- u - lr · (m / (1 - beta1^t)) / (sqrt(v / (1 - beta2^t)) + eps)
    /// ```
    fn step(&mut self, u: &mut [f64; N_PARAMS], grad: &[f64; N_PARAMS]) {
        self.t += 1;
        let t = self.t as i32;
        let c1 = 1.0 - self.beta1.powi(t);
        let c2 = 1.0 - self.beta2.powi(t);
        for j in 0..N_PARAMS {
            let g = grad[j];
            self.m[j] = self.beta1 * self.m[j] + (1.0 - self.beta1) * g;
            self.v[j] = self.beta2 * self.v[j] + (1.0 - self.beta2) * g * g;
            let m_hat = self.m[j] / c1;
            let v_hat = self.v[j] / c2;
            u[j] -= self.step_size * m_hat / (v_hat.sqrt() + self.eps);
        }
    }
    fn steps_taken(&self) -> usize {
        self.t
    }
}

/// The paper's plain SGD of SPEC 9: `u <- u - eta ∘ dL/du`, with `eta_j = eta_m = 0.02` for the
/// morphology entries 0–7 and `eta_c·alpha_p = 0.015·15` for the phases 8–10.
#[derive(Debug, Clone, PartialEq)]
pub struct Sgd {
    /// Per-entry step `eta`.
    pub eta: [f64; N_PARAMS],
    t: usize,
}

impl Sgd {
    /// Morphology rate `eta_m`.
    pub const ETA_MORPHOLOGY: f64 = 0.02;
    /// Control (phase) rate `eta_c`.
    pub const ETA_CONTROL: f64 = 0.015;
    /// Phase multiplier `alpha_p`.
    pub const PHASE_MULTIPLIER: f64 = 15.0;

    /// SGD with SPEC 9's rates.
    pub fn spec() -> Self {
        let mut eta = [Self::ETA_MORPHOLOGY; N_PARAMS];
        for e in eta.iter_mut().skip(N_MORPHOLOGY) {
            *e = Self::ETA_CONTROL * Self::PHASE_MULTIPLIER;
        }
        Self { eta, t: 0 }
    }
}

impl Optimizer for Sgd {
    /// `u_j <- u_j - eta_j · g_j`.
    fn step(&mut self, u: &mut [f64; N_PARAMS], grad: &[f64; N_PARAMS]) {
        self.t += 1;
        for j in 0..N_PARAMS {
            u[j] -= self.eta[j] * grad[j];
        }
    }
    fn steps_taken(&self) -> usize {
        self.t
    }
}

/// Which method a trial uses; every stored result names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OptimizerKind {
    /// [`Adam`], the default.
    #[default]
    Adam,
    /// [`Sgd`], the paper's protocol.
    Sgd,
    /// Random search in SPEC 9's start distribution ([`crate::optimize::random`]).
    Random,
    /// CMA-ES with its standard settings ([`crate::optimize::cmaes`]).
    Cmaes,
    /// Multi-start Adam ([`crate::optimize::multistart`]).
    Multistart,
}

impl OptimizerKind {
    /// Every method, in the league's order.
    pub const ALL: [OptimizerKind; 5] =
        [OptimizerKind::Adam, OptimizerKind::Sgd, OptimizerKind::Random, OptimizerKind::Cmaes, OptimizerKind::Multistart];

    /// The name stored with every result: `adam`, `sgd`, `random`, `cmaes` or `multistart`.
    pub fn name(self) -> &'static str {
        match self {
            OptimizerKind::Adam => "adam",
            OptimizerKind::Sgd => "sgd",
            OptimizerKind::Random => "random",
            OptimizerKind::Cmaes => "cmaes",
            OptimizerKind::Multistart => "multistart",
        }
    }
    /// SPEC 9's default iteration count `K`: 300 for Adam, 1000 for SGD. The other methods
    /// take 300 too: without an explicit budget they get `K` Adam iterations' worth
    /// (`K` × the gradient's cost in forward passes).
    pub fn default_iters(self) -> usize {
        match self {
            OptimizerKind::Sgd => 1000,
            _ => 300,
        }
    }
    /// Whether this is one of SPEC 9's first-order descents (Adam, SGD), which have an
    /// iterate of their own and may keep the last one as the final design.
    pub fn is_descent(self) -> bool {
        matches!(self, OptimizerKind::Adam | OptimizerKind::Sgd)
    }
    /// A fresh first-order optimiser of this kind with SPEC 9's constants (`None` for the
    /// methods that are not descents).
    pub fn build(self) -> Option<Box<dyn Optimizer + Send>> {
        match self {
            OptimizerKind::Adam => Some(Box::new(Adam::spec())),
            OptimizerKind::Sgd => Some(Box::new(Sgd::spec())),
            _ => None,
        }
    }
}

impl fmt::Display for OptimizerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is no method or no final design: the optimisers' error type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum UnknownName {
    /// Not `adam`, `sgd`, `random`, `cmaes` or `multistart`.
    #[error("unknown optimizer '{}' (use adam, sgd, random, cmaes or multistart)", crate::number::shown(.0))]
    Optimizer(String),
    /// Not `last` or `best`.
    #[error("unknown final design '{}' (use last or best)", crate::number::shown(.0))]
    FinalDesign(String),
}

impl FromStr for OptimizerKind {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let t = s.trim().to_ascii_lowercase();
        OptimizerKind::ALL.into_iter().find(|k| k.name() == t).ok_or_else(|| UnknownName::Optimizer(s.to_string()))
    }
}

/// Which design a trial's final evaluation is at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FinalDesign {
    /// Adam's and SGD's last iterate (the paper's protocol, the default for them).
    #[default]
    Last,
    /// The best design the method evaluated (always, for the methods that are not descents).
    Best,
}

impl FinalDesign {
    /// `last` or `best`.
    pub fn name(self) -> &'static str {
        match self {
            FinalDesign::Last => "last",
            FinalDesign::Best => "best",
        }
    }
}

impl FromStr for FinalDesign {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        match s.trim().to_ascii_lowercase().as_str() {
            "last" => Ok(FinalDesign::Last),
            "best" => Ok(FinalDesign::Best),
            _ => Err(UnknownName::FinalDesign(s.to_string())),
        }
    }
}

/// Scale `g` so that its Euclidean norm is at most `max_norm` (optional gradient-norm clipping,
/// off by default): `g <- g · min(1, max_norm / |g|)`.
pub fn clip_norm(grad: &mut [f64; N_PARAMS], max_norm: f64) {
    let norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
    if norm > max_norm {
        let s = max_norm / norm;
        for g in grad.iter_mut() {
            *g *= s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grad() -> [f64; N_PARAMS] {
        [0.3, -1.2, 2.0e-3, 0.0, 5.0, -0.7, 1.0e-9, 0.25, -3.0, 0.6, 1.5]
    }

    #[test]
    fn first_adam_step_moves_every_entry_by_about_the_step() {
        let mut u = [0.0; N_PARAMS];
        let mut adam = Adam::spec();
        adam.step(&mut u, &grad());
        for j in 0..N_PARAMS {
            let g = grad()[j];
            // t = 1: m_hat = g, v_hat = g², so the step is lr·g/(|g| + eps).
            let expect = -0.05 * g / (g.abs() + 1e-8);
            assert!((u[j] - expect).abs() < 1e-15, "entry {j}: {} vs {expect}", u[j]);
        }
        assert_eq!(adam.steps_taken(), 1);
    }

    #[test]
    fn sgd_uses_the_two_rates() {
        let mut u = [1.0; N_PARAMS];
        let mut sgd = Sgd::spec();
        sgd.step(&mut u, &grad());
        for j in 0..N_PARAMS {
            let eta = if j < 8 { 0.02 } else { 0.015 * 15.0 };
            assert_eq!(u[j], 1.0 - eta * grad()[j]);
        }
    }

    #[test]
    fn clipping_caps_the_norm_only() {
        let mut g = [0.0; N_PARAMS];
        g[0] = 3.0;
        g[1] = 4.0;
        clip_norm(&mut g, 1.0);
        assert!((g[0] - 0.6).abs() < 1e-15 && (g[1] - 0.8).abs() < 1e-15);
        let mut small = g;
        clip_norm(&mut small, 10.0);
        assert_eq!(small, g);
    }

    #[test]
    fn names_parse() {
        assert_eq!("ADAM".parse::<OptimizerKind>().unwrap(), OptimizerKind::Adam);
        assert_eq!("sgd".parse::<OptimizerKind>().unwrap().default_iters(), 1000);
        assert!("lbfgs".parse::<OptimizerKind>().is_err());
        for k in OptimizerKind::ALL {
            assert_eq!(k.name().parse::<OptimizerKind>().unwrap(), k);
        }
    }
}
