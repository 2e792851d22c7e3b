//! The loss of SPEC 8 and its five terms.
//!
//! ```text
//! L = -d_x - 0.3·z_bar + 0.4·e_b2 + 0.10·vz2 + 0.005·E
//! ```
//!
//! with SPEC's weights ([`LossWeights::SPEC`]); a scenario may give others
//! (`Scenario::loss_weights`), `L = -d_x - lambda_h·z_bar + lambda_u·e_b2 + lambda_v·vz2 +
//! lambda_E·E`.
//!
//! with `d_x = x_CoM(q_S) - x_CoM(q_0)`, and `z_bar`, `e_b2 = mean (z_b - h_ref)²`,
//! `vz2 = mean vz_b²` over the states `q_1..q_S` after each substep, and
//! `E = mean sum_i |F_i|·|v_i|` over the substeps' start states `q_0..q_(S-1)`.
//!
//! See docs/MODEL.md §8.

use crate::math::{Lanes, Real};
use crate::model::constants::{WEIGHT_BOUNCE, WEIGHT_ENERGY, WEIGHT_HEIGHT, WEIGHT_POSTURE};
use serde::{Deserialize, Serialize};

/// The weights of the loss's terms besides the distance's (whose weight is 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossWeights {
    /// `lambda_h`, of the mean centre-of-mass height `z_bar`.
    pub height: f64,
    /// `lambda_u`, of the posture term `e_b2`.
    pub posture: f64,
    /// `lambda_v`, of the mean squared vertical body speed `vz2`.
    pub bounce: f64,
    /// `lambda_E`, of the actuator power proxy `E`.
    pub energy: f64,
}

impl LossWeights {
    /// SPEC 8's weights: 0.3, 0.4, 0.10, 0.005.
    pub const SPEC: LossWeights =
        LossWeights { height: WEIGHT_HEIGHT, posture: WEIGHT_POSTURE, bounce: WEIGHT_BOUNCE, energy: WEIGHT_ENERGY };
}

impl Default for LossWeights {
    fn default() -> Self {
        Self::SPEC
    }
}

/// The five terms of the loss.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossTerms<T> {
    /// Net uphill displacement of the centre of mass, m.
    pub d_x: T,
    /// Mean centre-of-mass height, m.
    pub z_bar: T,
    /// Mean squared body-height error `(z_b - h_ref)²`, m².
    pub e_b2: T,
    /// Mean squared vertical body speed, m²/s².
    pub vz2: T,
    /// Mean actuator power proxy `sum_i |F_i|·|v_i|`, W.
    #[serde(rename = "E")]
    pub energy: T,
}

impl<T: Lanes> LossTerms<T> {
    /// `L = -d_x - lambda_h·z_bar + lambda_u·e_b2 + lambda_v·vz2 + lambda_E·E` with the
    /// weights `w` (both models; SPEC's: `-d_x - 0.3·z_bar + 0.4·e_b2 + 0.10·vz2 + 0.005·E`).
    #[inline(always)]
    pub fn loss(&self, w: &LossWeights) -> T {
        -self.d_x - self.z_bar * w.height + self.e_b2 * w.posture + self.vz2 * w.bounce + self.energy * w.energy
    }

    /// The terms of lane `k`.
    pub fn lane(&self, k: usize) -> LossTerms<f64> {
        LossTerms {
            d_x: self.d_x.lane(k),
            z_bar: self.z_bar.lane(k),
            e_b2: self.e_b2.lane(k),
            vz2: self.vz2.lane(k),
            energy: self.energy.lane(k),
        }
    }
}

impl<T: Real> LossTerms<T> {
    /// The real parts.
    pub fn value(&self) -> LossTerms<f64> {
        LossTerms {
            d_x: self.d_x.value(),
            z_bar: self.z_bar.value(),
            e_b2: self.e_b2.value(),
            vz2: self.vz2.value(),
            energy: self.energy.value(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_weights_weigh_each_term() {
        let t = LossTerms { d_x: 1.0, z_bar: 2.0, e_b2: 3.0, vz2: 4.0, energy: 5.0 };
        assert_eq!(t.loss(&LossWeights::SPEC), -1.0 - 2.0 * 0.3 + 3.0 * 0.4 + 4.0 * 0.10 + 5.0 * 0.005);
        assert_eq!(t.loss(&LossWeights { height: 0.0, posture: 0.0, bounce: 0.0, energy: 0.0 }), -1.0);
        assert_eq!(t.loss(&LossWeights { height: 1.0, posture: 2.0, bounce: 3.0, energy: 4.0 }), -1.0 - 2.0 + 6.0 + 12.0 + 20.0);
    }
}
