//! The mass model (SPEC 2): five spheres of two densities sharing a fixed total mass.
//!
//! ```text
//! V(r)  = 4/3·pi·r³
//! rho_l = M / (k·V(r_b) + sum_i V(r_i))
//! m_b   = k·rho_l·V(r_b),   m_i = rho_l·V(r_i)
//! ```
//!
//! with the budget `M` and the density ratio `k = rho_b / rho_l` of a [`MassBudget`] (SPEC's:
//! `M = 12 kg`, `k = 4.5`), so the five masses always sum to `M`. Every mass is positive for
//! any positive radii, budget and ratio: no budget makes a design's masses invalid, so a
//! budget needs no check against the design bounds beyond its own range
//! ([`crate::limits::WorldField`]).
//!
//! See docs/MODEL.md §2.

use crate::math::Lanes;
use crate::model::constants::{DENSITY_RATIO, N_SPHERES, TOTAL_MASS};
use std::f64::consts::PI;

/// What the mass model shares out: the total mass `M` and the body-to-leg density ratio
/// `k = rho_b / rho_l` (SPEC 2; a scenario's `total_mass` and `density_ratio`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassBudget {
    /// Total robot mass `M`, kg.
    pub total_mass: f64,
    /// Body-to-leg density ratio `k`.
    pub density_ratio: f64,
}

impl MassBudget {
    /// SPEC's budget: 12 kg, density ratio 4.5.
    pub const SPEC: MassBudget = MassBudget { total_mass: TOTAL_MASS, density_ratio: DENSITY_RATIO };
}

impl Default for MassBudget {
    fn default() -> Self {
        Self::SPEC
    }
}

/// Sphere volume `V(r) = 4/3·pi·r³`.
#[inline(always)]
pub(crate) fn sphere_volume<T: Lanes>(r: T) -> T {
    r * r * r * (4.0 / 3.0 * PI)
}

/// Masses in sphere order (body, FL, FR, BL, BR) from radii in the same order, sharing out
/// `budget` (generic over the lanes: both models build their robots with it, in `f64`, dual
/// numbers or taped reals).
pub fn masses<T: Lanes>(radius: &[T; N_SPHERES], budget: &MassBudget) -> [T; N_SPHERES] {
    let k = budget.density_ratio;
    let volume: [T; N_SPHERES] = std::array::from_fn(|j| sphere_volume(radius[j]));
    let weighted = volume[0] * k + volume[1] + volume[2] + volume[3] + volume[4];
    let leg_density = T::splat(budget.total_mass) / weighted;
    std::array::from_fn(|j| if j == 0 { leg_density * volume[0] * k } else { leg_density * volume[j] })
}

/// The Jacobian `J[j][k] = dm_j/dr_k` of [`masses`], by forward-mode dual numbers.
pub(crate) fn mass_jacobian(radius: &[f64; N_SPHERES], budget: &MassBudget) -> [[f64; N_SPHERES]; N_SPHERES] {
    use num_dual::Dual64;
    let mut jac = [[0.0; N_SPHERES]; N_SPHERES];
    for k in 0..N_SPHERES {
        let r: [Dual64; N_SPHERES] = std::array::from_fn(|j| Dual64::new(radius[j], if j == k { 1.0 } else { 0.0 }));
        let m = masses(&r, budget);
        for j in 0..N_SPHERES {
            jac[j][k] = m[j].eps;
        }
    }
    jac
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masses_sum_to_twelve_kilograms() {
        for radius in [
            [0.2, 0.125, 0.125, 0.125, 0.125],
            [0.1, 0.22, 0.22, 0.22, 0.22],
            [0.3, 0.03, 0.03, 0.03, 0.03],
            [0.17, 0.031, 0.16, 0.2, 0.09],
        ] {
            let m = masses(&radius, &MassBudget::SPEC);
            let sum: f64 = m.iter().sum();
            assert!((sum - TOTAL_MASS).abs() < 1e-12, "{sum}");
            // body density is 4.5 times the legs'
            let rho_b = m[0] / sphere_volume(radius[0]);
            let rho_l = m[1] / sphere_volume(radius[1]);
            assert!((rho_b / rho_l - DENSITY_RATIO).abs() < 1e-12);
        }
    }

    #[test]
    fn golden_centre_masses() {
        let m = masses(&[0.2f64, 0.125, 0.125, 0.125, 0.125], &MassBudget::SPEC);
        assert!((m[0] - 9.860199714693294).abs() < 1e-13);
        assert!((m[1] - 0.5349500713266762).abs() < 1e-13);
    }

    #[test]
    fn jacobian_columns_sum_to_zero() {
        for budget in [MassBudget::SPEC, MassBudget { total_mass: 20.0, density_ratio: 1.5 }] {
            let jac = mass_jacobian(&[0.17, 0.031, 0.16, 0.2, 0.09], &budget);
            for k in 0..N_SPHERES {
                let s: f64 = (0..N_SPHERES).map(|j| jac[j][k]).sum();
                assert!(s.abs() < 1e-12, "{s}");
            }
        }
    }

    /// Any budget and ratio in range is shared out in full, at the ratio asked, and every mass
    /// is positive and finite, down to the smallest legs and up to the largest budget.
    #[test]
    fn masses_sum_to_any_budget() {
        use crate::limits::{MAX_DENSITY_RATIO, MAX_TOTAL_MASS};
        for (total_mass, density_ratio) in [(1e-3, 4.5), (0.5, 1.0), (20.0, 4.5), (12.0, 0.01), (MAX_TOTAL_MASS, MAX_DENSITY_RATIO)] {
            let budget = MassBudget { total_mass, density_ratio };
            for radius in [[0.2, 0.125, 0.125, 0.125, 0.125], [0.3, 0.03, 0.03, 0.03, 0.03], [0.1, 0.22, 0.05, 0.22, 0.09]] {
                let m = masses(&radius, &budget);
                let sum: f64 = m.iter().sum();
                assert!((sum - total_mass).abs() <= 1e-12 * total_mass, "{total_mass}: {sum}");
                assert!(m.iter().all(|x| x.is_finite() && *x > 0.0), "{m:?}");
                let ratio = (m[0] / sphere_volume(radius[0])) / (m[1] / sphere_volume(radius[1]));
                assert!((ratio / density_ratio - 1.0).abs() < 1e-12, "{ratio}");
            }
        }
    }
}
