//! The exploration noise of SPEC 9: after each update, `N(0, sigma_k²)` is added to every entry
//! of `u`, with a standard deviation that decays linearly to zero over the first 30% of the run.

use serde::{Deserialize, Serialize};

/// `sigma_k = sigma_0 · max(0, 1 - k/(decay_fraction·K))` for iteration `k = 0..K-1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseSchedule {
    /// Initial standard deviation `sigma_0` (SPEC: 0.1).
    pub sigma_0: f64,
    /// Fraction of the run over which the noise decays to zero (SPEC: 0.3).
    pub decay_fraction: f64,
    /// Iterations `K` of the run.
    pub iters: usize,
}

impl NoiseSchedule {
    /// SPEC 9's `sigma_0`.
    pub const SIGMA_0: f64 = 0.1;
    /// SPEC 9's decay fraction.
    pub const DECAY_FRACTION: f64 = 0.3;

    /// SPEC 9's schedule for a run of `iters` iterations.
    pub fn spec(iters: usize) -> Self {
        Self { sigma_0: Self::SIGMA_0, decay_fraction: Self::DECAY_FRACTION, iters }
    }

    /// `sigma_k = sigma_0 · max(0, 1 - k/(decay_fraction·K))`.
    pub fn sigma(&self, k: usize) -> f64 {
        let horizon = self.decay_fraction * self.iters as f64;
        if horizon.is_nan() || horizon <= 0.0 {
            return 0.0;
        }
        self.sigma_0 * (1.0 - k as f64 / horizon).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decays_linearly_to_zero_at_thirty_percent() {
        let s = NoiseSchedule::spec(300);
        assert_eq!(s.sigma(0), 0.1);
        assert!((s.sigma(45) - 0.05).abs() < 1e-15);
        assert_eq!(s.sigma(90), 0.0);
        assert_eq!(s.sigma(299), 0.0);
        for k in 1..300 {
            assert!(s.sigma(k) <= s.sigma(k - 1));
        }
    }
}
