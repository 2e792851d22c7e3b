//! Adam and the paper's SGD as [`Method`]s: SPEC 9's loop, one gradient per iteration, the
//! optimiser's update, then the exploration noise from the trial's generator. The iterates,
//! the noise and the generator's draw order are exactly those of the loop this replaces.

use crate::optimize::method::{Ask, Method, Tell};
use crate::optimize::noise::NoiseSchedule;
use crate::optimize::optimizer::{clip_norm, Optimizer};
use crate::optimize::problem::Point;
use rand::distr::Distribution;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// First-order descent with SPEC 9's exploration noise.
pub struct Descent {
    optimizer: Box<dyn Optimizer + Send>,
    u: Point,
    k: usize,
    iters: usize,
    noise: NoiseSchedule,
    grad_clip: Option<f64>,
    rng: ChaCha8Rng,
    skipped: usize,
    last_skipped: bool,
}

impl Descent {
    /// `iters` iterations of `optimizer` from `start`, with `noise` drawn from `rng`.
    pub fn new(
        optimizer: Box<dyn Optimizer + Send>,
        start: Point,
        iters: usize,
        noise: NoiseSchedule,
        grad_clip: Option<f64>,
        rng: ChaCha8Rng,
    ) -> Self {
        Self { optimizer, u: start, k: 0, iters, noise, grad_clip, rng, skipped: 0, last_skipped: false }
    }
}

impl Method for Descent {
    fn ask(&mut self) -> Option<Ask> {
        (self.k < self.iters).then(|| Ask::Gradients(vec![self.u]))
    }
    /// If the gradient is finite, optionally clip its norm and apply one update, otherwise skip
    /// the update and count it; then add `N(0, sigma_k²)` to every entry.
    fn tell(&mut self, _points: &[Point], told: Tell<'_>) {
        let Tell::Gradients(results) = told else { unreachable!("descent asks for gradients") };
        let gradient = &results[0].1;
        let finite = gradient.raw.iter().all(|g| g.is_finite());
        if finite {
            let mut g = gradient.raw;
            if let Some(max_norm) = self.grad_clip {
                clip_norm(&mut g, max_norm);
            }
            self.optimizer.step(&mut self.u, &g);
        } else {
            self.skipped += 1;
        }
        self.last_skipped = !finite;
        let sigma = self.noise.sigma(self.k);
        if sigma > 0.0 {
            for x in self.u.iter_mut() {
                let z: f64 = StandardNormal.sample(&mut self.rng);
                *x += sigma * z;
            }
        }
        self.k += 1;
    }
    fn current(&self) -> Point {
        self.u
    }
    fn planned_asks(&self) -> usize {
        self.iters
    }
    fn skipped_updates(&self) -> usize {
        self.skipped
    }
    fn last_skipped(&self) -> bool {
        self.last_skipped
    }
}
