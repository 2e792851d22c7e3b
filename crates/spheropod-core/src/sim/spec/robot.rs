//! The physical robot of a design: what SPEC's simulator reads from `theta` (SPEC 2–3, 5).

use crate::math::{Lanes, Real, Scalar};
use crate::model::constants::{Gains, H, N_LEGS, N_SPHERES};
use crate::model::design::{Bounds, BODY_RADIUS, LEG_RADIUS, N_PARAMS, PHASE, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH, STRIDE_AMPLITUDE};
use crate::model::mass::{masses, MassBudget};

/// The robot a design describes, in sphere order (body, FL, FR, BL, BR) where indexed by sphere;
/// `Robot<L>` of lanes holds one robot per lane.
#[derive(Debug, Clone, Copy)]
pub struct Robot<T> {
    /// Radii `r_b, r_FL, r_FR, r_BL, r_BR`, m.
    pub radius: [T; N_SPHERES],
    /// Masses `m_b, m_FL, m_FR, m_BL, m_BR`, kg (summing to the budget's total mass).
    pub mass: [T; N_SPHERES],
    /// The mass model's budget the masses share out (one for all the lanes).
    pub budget: MassBudget,
    /// The legs' PD gains and the reference height (one for all the lanes).
    pub gains: Gains,
    /// Stance half-length `s_x`, m.
    pub stance_half_length: T,
    /// Stance half-width `s_y`, m.
    pub stance_half_width: T,
    /// Stride amplitude `A`, m.
    pub stride_amplitude: T,
    /// `1/m_j`, precomputed (the simulator multiplies by it instead of dividing by `m_j`).
    pub inv_mass: [T; N_SPHERES],
    /// Per leg, `beta_i = h·Kd/m_i` of the linearly implicit damping (SPEC 5).
    pub beta: [T; N_LEGS],
    /// Per leg, `1/(1 + beta_i)`.
    pub inv_one_plus_beta: [T; N_LEGS],
    /// Phase offsets `phi_FL = 0, phi_FR, phi_BL, phi_BR`, rad.
    pub phase: [T; N_LEGS],
    /// `sin(phi_i)`, precomputed.
    pub sin_phase: [T; N_LEGS],
    /// `cos(phi_i)`, precomputed.
    pub cos_phase: [T; N_LEGS],
}

impl<T: Scalar> Robot<T> {
    /// The robot of a raw design vector `u`, with SPEC's bounds, mass budget and gains.
    pub fn from_raw(raw: &[T; N_PARAMS]) -> Self {
        Self::from_raw_with(raw, &Bounds::SPEC, &MassBudget::SPEC, &Gains::SPEC)
    }
    /// The robot of a raw design vector `u` mapped through `bounds`, with the mass budget
    /// `budget` and the gains `gains`.
    pub fn from_raw_with(raw: &[T; N_PARAMS], bounds: &Bounds, budget: &MassBudget, gains: &Gains) -> Self {
        Self::from_theta_with(&bounds.theta_of(raw), budget, gains)
    }
}

impl<T: Real> Robot<T> {
    /// The robot of a physical design `theta`, with SPEC's mass budget.
    pub fn from_theta(theta: &[T; N_PARAMS]) -> Self {
        Self::from_theta_with(theta, &MassBudget::SPEC, &Gains::SPEC)
    }
    /// The robot of a physical design `theta` with the mass budget `budget` and the gains `gains`.
    pub fn from_theta_with(theta: &[T; N_PARAMS], budget: &MassBudget, gains: &Gains) -> Self {
        let radius: [T; N_SPHERES] = std::array::from_fn(|j| if j == 0 { theta[BODY_RADIUS] } else { theta[LEG_RADIUS + j - 1] });
        let phase: [T; N_LEGS] = std::array::from_fn(|i| if i == 0 { T::splat(0.0) } else { theta[PHASE + i - 1] });
        let mass = masses(&radius, budget);
        let one = T::splat(1.0);
        let inv_mass: [T; N_SPHERES] = std::array::from_fn(|j| one / mass[j]);
        let beta: [T; N_LEGS] = std::array::from_fn(|i| inv_mass[1 + i] * (H * gains.kd));
        Self {
            radius,
            mass,
            budget: *budget,
            gains: *gains,
            inv_mass,
            beta,
            inv_one_plus_beta: std::array::from_fn(|i| one / (beta[i] + 1.0)),
            stance_half_length: theta[STANCE_HALF_LENGTH],
            stance_half_width: theta[STANCE_HALF_WIDTH],
            stride_amplitude: theta[STRIDE_AMPLITUDE],
            phase,
            sin_phase: std::array::from_fn(|i| phase[i].sin()),
            cos_phase: std::array::from_fn(|i| phase[i].cos()),
        }
    }
}

impl<L: Lanes> Robot<L> {
    /// The robots of the lanes, one per lane (`robots.len() == L::WIDTH`), field by field.
    ///
    /// # Panics
    /// If the robots' mass budgets differ (the lanes of a batch share one).
    pub fn gather(robots: &[Robot<f64>]) -> Self {
        debug_assert_eq!(robots.len(), L::WIDTH);
        assert!(
            robots.iter().all(|r| (r.budget, r.gains) == (robots[0].budget, robots[0].gains)),
            "the lanes of one batch share the mass budget and the gains"
        );
        let lanes = |f: &dyn Fn(&Robot<f64>) -> f64| L::from_fn(|k| f(&robots[k]));
        Self {
            radius: std::array::from_fn(|j| lanes(&|r| r.radius[j])),
            mass: std::array::from_fn(|j| lanes(&|r| r.mass[j])),
            budget: robots[0].budget,
            gains: robots[0].gains,
            inv_mass: std::array::from_fn(|j| lanes(&|r| r.inv_mass[j])),
            beta: std::array::from_fn(|i| lanes(&|r| r.beta[i])),
            inv_one_plus_beta: std::array::from_fn(|i| lanes(&|r| r.inv_one_plus_beta[i])),
            stance_half_length: lanes(&|r| r.stance_half_length),
            stance_half_width: lanes(&|r| r.stance_half_width),
            stride_amplitude: lanes(&|r| r.stride_amplitude),
            phase: std::array::from_fn(|i| lanes(&|r| r.phase[i])),
            sin_phase: std::array::from_fn(|i| lanes(&|r| r.sin_phase[i])),
            cos_phase: std::array::from_fn(|i| lanes(&|r| r.cos_phase[i])),
        }
    }
}
