//! The 11-entry design vector and its smooth box reparameterisation (SPEC 3).
//!
//! Optimisation runs over the unconstrained raw vector `u`; the physical design `theta` is
//!
//! ```text
//! theta_j = lo_j + 0.5·(tanh(u_j) + 1)·(hi_j - lo_j)     j = 0..7  (radii, stance, amplitude)
//! theta_j = u_j                                          j = 8..10 (phase offsets)
//! ```
//!
//! and back, strictly inside the bounds, `u_j = atanh(2·(theta_j - lo_j)/(hi_j - lo_j) - 1)`.
//!
//! See docs/MODEL.md §3.

use crate::math::Scalar;
use serde::{Deserialize, Serialize};

/// Number of design parameters.
pub const N_PARAMS: usize = 11;
/// Number of bounded (morphology) parameters, indices 0..8.
pub const N_MORPHOLOGY: usize = 8;

/// Parameter names in SPEC order.
pub const PARAM_NAMES: [&str; N_PARAMS] = ["r_FL", "r_FR", "r_BL", "r_BR", "r_b", "s_x", "s_y", "A", "phi_FR", "phi_BL", "phi_BR"];

/// Index of the first leg radius; leg `i` radius is at `LEG_RADIUS + i`.
pub const LEG_RADIUS: usize = 0;
/// Index of the body radius `r_b`.
pub const BODY_RADIUS: usize = 4;
/// Index of the stance half-length `s_x`.
pub const STANCE_HALF_LENGTH: usize = 5;
/// Index of the stance half-width `s_y`.
pub const STANCE_HALF_WIDTH: usize = 6;
/// Index of the stride amplitude `A`.
pub const STRIDE_AMPLITUDE: usize = 7;
/// Index of the first phase offset `phi_FR` (then `phi_BL`, `phi_BR`; `phi_FL = 0`).
pub const PHASE: usize = 8;

/// Lower and upper bounds `(lo, hi)` of the morphology parameters 0..8 (SPEC 3 table).
pub const BOUNDS: [(f64, f64); N_MORPHOLOGY] =
    [(0.03, 0.22), (0.03, 0.22), (0.03, 0.22), (0.03, 0.22), (0.10, 0.30), (0.15, 0.40), (0.10, 0.35), (0.02, 0.25)];

/// The physical value of raw entry `j` (generic, so dual numbers differentiate it).
#[inline]
pub(crate) fn theta_of_raw<T: Scalar>(j: usize, u: T) -> T {
    if j < N_MORPHOLOGY {
        let (lo, hi) = BOUNDS[j];
        (u.tanh() + 1.0) * 0.5 * (hi - lo) + lo
    } else {
        u
    }
}

/// The physical design `theta` of a raw vector `u` (SPEC 3).
pub fn theta_of<T: Scalar>(raw: &[T; N_PARAMS]) -> [T; N_PARAMS] {
    std::array::from_fn(|j| theta_of_raw(j, raw[j]))
}

/// `dtheta_j/du_j`: `0.5·(1 - tanh²(u_j))·(hi_j - lo_j)` for the bounded entries, 1 for phases.
pub fn dtheta_du(raw: &[f64; N_PARAMS]) -> [f64; N_PARAMS] {
    std::array::from_fn(|j| {
        if j < N_MORPHOLOGY {
            let (lo, hi) = BOUNDS[j];
            let t = raw[j].tanh();
            0.5 * (1.0 - t * t) * (hi - lo)
        } else {
            1.0
        }
    })
}

/// Why a design is not acceptable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// An entry is NaN or infinite.
    #[error("{field} = {} is not a finite number", crate::number::short(*.value))]
    NotFinite {
        /// Field name, e.g. `raw[3]`.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// A physical value lies on or outside its bounds.
    #[error("{field} ({name}) = {} is outside the open interval ({}, {})", crate::number::short(*.value), crate::number::short(*.lo), crate::number::short(*.hi))]
    OutOfBounds {
        /// Field name, e.g. `theta[2]`.
        field: String,
        /// Parameter name, e.g. `r_BL`.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
}

/// One design: the raw (unconstrained) vector `u` in SPEC order.
///
/// ```
/// use spheropod_core::Design;
///
/// let centre = Design::centre();
/// let theta = centre.theta();
/// // A physical design reads back to the same raw vector, up to rounding.
/// let back = Design::from_theta(theta).unwrap();
/// assert!(back.raw.iter().zip(&centre.raw).all(|(a, b)| (a - b).abs() < 1e-9));
/// // Raw entries must be finite.
/// assert!(Design::from_raw([f64::NAN; 11]).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// The raw vector `u`.
    pub raw: [f64; N_PARAMS],
}

impl Design {
    /// A design from its raw vector; every entry must be finite.
    pub fn from_raw(raw: [f64; N_PARAMS]) -> Result<Self, DesignError> {
        for (j, &u) in raw.iter().enumerate() {
            if !u.is_finite() {
                return Err(DesignError::NotFinite { field: format!("raw[{j}]"), value: u });
            }
        }
        Ok(Self { raw })
    }

    /// A design from physical values, each bounded one strictly inside its bounds.
    pub fn from_theta(theta: [f64; N_PARAMS]) -> Result<Self, DesignError> {
        let mut raw = [0.0; N_PARAMS];
        for (j, &t) in theta.iter().enumerate() {
            if !t.is_finite() {
                return Err(DesignError::NotFinite { field: format!("theta[{j}]"), value: t });
            }
            if j < N_MORPHOLOGY {
                let (lo, hi) = BOUNDS[j];
                let u = (2.0 * (t - lo) / (hi - lo) - 1.0).atanh();
                if !(t > lo && t < hi) || !u.is_finite() {
                    return Err(DesignError::OutOfBounds { field: format!("theta[{j}]"), name: PARAM_NAMES[j], value: t, lo, hi });
                }
                raw[j] = u;
            } else {
                raw[j] = t;
            }
        }
        Ok(Self { raw })
    }

    /// The physical design `theta`.
    pub fn theta(&self) -> [f64; N_PARAMS] {
        theta_of(&self.raw)
    }

    /// The SPEC-3 centre design: every bounded entry at its midpoint (`u = 0`), phases
    /// `(pi, pi, 0)` (a trot).
    pub fn centre() -> Self {
        let pi = std::f64::consts::PI;
        Self { raw: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, pi, pi, 0.0] }
    }

    /// `n` designs spread over the box without a random generator (a golden-ratio sequence per
    /// parameter; raw bounded entries in `[-1.5, 1.5]`, phases in `[0, 6]`): the fixed batch of
    /// the benchmarks and of the lanes' divider count (docs/PERFORMANCE.md).
    pub fn spread(n: usize) -> Vec<Self> {
        (0..n)
            .map(|k| {
                let t = k as f64 + 0.5;
                let raw = std::array::from_fn(|j| {
                    let x = ((t * (j as f64 + 1.0) * 0.618_033_988_7).fract() - 0.5) * 3.0;
                    if j < 8 {
                        x
                    } else {
                        (x + 1.5) * 2.0
                    }
                });
                Self { raw }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_zero_is_midpoint() {
        let t = Design::centre().theta();
        assert_eq!(t[0], 0.125);
        assert_eq!(t[4], 0.2);
        assert_eq!(t[8], std::f64::consts::PI);
    }

    #[test]
    fn theta_round_trips_through_raw() {
        let theta = [0.05, 0.2, 0.1, 0.15, 0.25, 0.3, 0.2, 0.1, 1.0, -2.0, 7.0];
        let d = Design::from_theta(theta).unwrap();
        for (a, b) in d.theta().iter().zip(theta.iter()) {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
    }

    #[test]
    fn theta_on_the_bound_is_refused() {
        let mut theta = Design::centre().theta();
        theta[5] = 0.40;
        let e = Design::from_theta(theta).unwrap_err();
        assert!(matches!(e, DesignError::OutOfBounds { name: "s_x", .. }), "{e}");
        theta[5] = f64::NAN;
        assert!(matches!(Design::from_theta(theta).unwrap_err(), DesignError::NotFinite { .. }));
    }

    #[test]
    fn non_finite_raw_is_refused() {
        let mut raw = [0.0; N_PARAMS];
        raw[3] = f64::INFINITY;
        assert!(Design::from_raw(raw).is_err());
    }

    #[test]
    fn dtheta_du_matches_central_difference() {
        let raw = [0.3, -1.2, 2.0, 0.0, 0.7, -0.4, 1.1, -2.2, 0.5, 1.5, 3.0];
        let d = dtheta_du(&raw);
        for j in 0..N_PARAMS {
            let e = 1e-6;
            let mut a = raw;
            let mut b = raw;
            a[j] += e;
            b[j] -= e;
            let fd = (theta_of(&a)[j] - theta_of(&b)[j]) / (2.0 * e);
            assert!((fd - d[j]).abs() < 1e-8, "{j}: {fd} vs {}", d[j]);
        }
    }
}
