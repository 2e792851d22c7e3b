//! The mass model (SPEC 2): five spheres of two densities sharing a fixed total mass.
//!
//! ```text
//! V(r)  = 4/3·pi·r³
//! rho_l = M / (4.5·V(r_b) + sum_i V(r_i))
//! m_b   = 4.5·rho_l·V(r_b),   m_i = rho_l·V(r_i)
//! ```
//!
//! so the five masses always sum to `M = 12 kg`.
//!
//! See docs/MODEL.md §2.

use crate::math::Lanes;
use crate::model::constants::{DENSITY_RATIO, N_SPHERES, TOTAL_MASS};
use std::f64::consts::PI;

/// Sphere volume `V(r) = 4/3·pi·r³`.
#[inline(always)]
pub(crate) fn sphere_volume<T: Lanes>(r: T) -> T {
    r * r * r * (4.0 / 3.0 * PI)
}

/// Masses in sphere order (body, FL, FR, BL, BR) from radii in the same order (generic over
/// the lanes: both models build their robots with it, in `f64`, dual numbers or taped reals).
pub fn masses<T: Lanes>(radius: &[T; N_SPHERES]) -> [T; N_SPHERES] {
    let volume: [T; N_SPHERES] = std::array::from_fn(|j| sphere_volume(radius[j]));
    let weighted = volume[0] * DENSITY_RATIO + volume[1] + volume[2] + volume[3] + volume[4];
    let leg_density = T::splat(TOTAL_MASS) / weighted;
    std::array::from_fn(|j| if j == 0 { leg_density * volume[0] * DENSITY_RATIO } else { leg_density * volume[j] })
}

/// The Jacobian `J[j][k] = dm_j/dr_k` of [`masses`], by forward-mode dual numbers.
pub(crate) fn mass_jacobian(radius: &[f64; N_SPHERES]) -> [[f64; N_SPHERES]; N_SPHERES] {
    use num_dual::Dual64;
    let mut jac = [[0.0; N_SPHERES]; N_SPHERES];
    for k in 0..N_SPHERES {
        let r: [Dual64; N_SPHERES] = std::array::from_fn(|j| Dual64::new(radius[j], if j == k { 1.0 } else { 0.0 }));
        let m = masses(&r);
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
            let m = masses(&radius);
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
        let m = masses(&[0.2f64, 0.125, 0.125, 0.125, 0.125]);
        assert!((m[0] - 9.860199714693294).abs() < 1e-13);
        assert!((m[1] - 0.5349500713266762).abs() < 1e-13);
    }

    #[test]
    fn jacobian_columns_sum_to_zero() {
        let jac = mass_jacobian(&[0.17, 0.031, 0.16, 0.2, 0.09]);
        for k in 0..N_SPHERES {
            let s: f64 = (0..N_SPHERES).map(|j| jac[j][k]).sum();
            assert!(s.abs() < 1e-12, "{s}");
        }
    }
}
