//! The loss of SPEC 8 and its five terms.
//!
//! ```text
//! L = -d_x - 0.3·z_bar + 0.4·e_b2 + 0.10·vz2 + 0.005·E
//! ```
//!
//! with `d_x = x_CoM(q_S) - x_CoM(q_0)`, and `z_bar`, `e_b2 = mean (z_b - h_ref)²`,
//! `vz2 = mean vz_b²` over the states `q_1..q_S` after each substep, and
//! `E = mean sum_i |F_i|·|v_i|` over the substeps' start states `q_0..q_(S-1)`.
//!
//! See docs/MODEL.md §8.

use crate::math::{Lanes, Real};
use crate::model::constants::{WEIGHT_BOUNCE, WEIGHT_ENERGY, WEIGHT_HEIGHT, WEIGHT_POSTURE};
use serde::{Deserialize, Serialize};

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
    /// `L = -d_x - 0.3·z_bar + 0.4·e_b2 + 0.10·vz2 + 0.005·E` (both models).
    #[inline(always)]
    pub fn loss(&self) -> T {
        -self.d_x - self.z_bar * WEIGHT_HEIGHT + self.e_b2 * WEIGHT_POSTURE + self.vz2 * WEIGHT_BOUNCE + self.energy * WEIGHT_ENERGY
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
