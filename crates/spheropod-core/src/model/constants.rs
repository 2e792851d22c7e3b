//! Every physical and numerical constant of the model, named as in the specification, in one place.
//!
//! See docs/MODEL.md §1–§8: each constant's "SPEC n" is §n there.

use crate::math::Vec3f;
use std::f64::consts::PI;

/// Total robot mass `M`, kg (SPEC 2).
pub const TOTAL_MASS: f64 = 12.0;
/// Body-to-leg density ratio `rho_b / rho_l` (SPEC 2).
pub const DENSITY_RATIO: f64 = 4.5;

/// Slope angle `alpha` in degrees (SPEC 1).
pub const SLOPE_ANGLE_DEG: f64 = 25.0;
/// Slope angle `alpha` in radians ([`slope_angle`] of [`SLOPE_ANGLE_DEG`]).
pub const SLOPE_ANGLE: f64 = SLOPE_ANGLE_DEG * (PI / 180.0);

/// A slope angle in radians from degrees, `alpha = deg·(pi/180)` (the operations of
/// [`SLOPE_ANGLE`], so SPEC's 25° gives its bits).
pub fn slope_angle(slope_deg: f64) -> f64 {
    slope_deg * (PI / 180.0)
}

/// Control steps `T` of the full horizon (SPEC 4).
pub const STEPS: usize = 2000;
/// Control step `dt`, s.
pub const DT: f64 = 1.0 / 480.0;
/// Substeps per control step.
pub const SUBSTEPS_PER_STEP: usize = 4;
/// Substep `h = dt / 4`, s.
pub const H: f64 = DT / SUBSTEPS_PER_STEP as f64;

/// CPG frequency `f`, Hz (SPEC 5).
pub const CPG_FREQUENCY: f64 = 1.5;
/// CPG angular frequency `omega = 2·pi·f` rad/s (SPEC 5; [`cpg_omega`] of [`CPG_FREQUENCY`]).
pub const OMEGA: f64 = 2.0 * PI * CPG_FREQUENCY;
/// The CPG's angular frequency `omega = 2·pi·f` in rad/s of a frequency `f` in Hz (the
/// operations of [`OMEGA`], so SPEC's 1.5 Hz gives its bits).
pub fn cpg_omega(frequency: f64) -> f64 {
    2.0 * PI * frequency
}
/// Number of substeps in one CPG period at SPEC's frequency (`2·pi / (omega·h)` = 1280 exactly).
pub const CPG_PERIOD_SUBSTEPS: usize = 1280;
/// Actuator stiffness `Kp`, N/m.
pub const KP: f64 = 1500.0;
/// Actuator damping `Kd`, N·s/m.
pub const KD: f64 = 120.0;
/// Reference body height `h_ref`, m.
pub const H_REF: f64 = 0.34;

/// The legs' PD gains, the reference height and the CPG's frequency a robot is built with:
/// SPEC's [`KP`], [`KD`], [`H_REF`] and [`CPG_FREQUENCY`] unless a scenario changes them
/// (`Scenario::gains`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Position gain `Kp`, N/m.
    pub kp: f64,
    /// Velocity gain `Kd`, N·s/m.
    pub kd: f64,
    /// Reference height `h_ref`, m.
    pub h_ref: f64,
    /// The CPG's frequency `f`, Hz.
    pub cpg_frequency: f64,
}

impl Gains {
    /// SPEC 5's gains, reference height and frequency.
    pub const SPEC: Gains = Gains { kp: KP, kd: KD, h_ref: H_REF, cpg_frequency: CPG_FREQUENCY };
    /// The CPG's angular frequency `omega = 2·pi·f`, rad/s ([`cpg_omega`]).
    #[inline(always)]
    pub fn omega(&self) -> f64 {
        cpg_omega(self.cpg_frequency)
    }
}

impl Default for Gains {
    fn default() -> Self {
        Self::SPEC
    }
}

/// Contact natural frequency `omega_c = 2·pi·30` rad/s (SPEC 6).
pub const CONTACT_OMEGA: f64 = 2.0 * PI * 30.0;
/// Contact stiffness per unit mass `K_c = omega_c²`, 1/s².
pub const CONTACT_STIFFNESS: f64 = CONTACT_OMEGA * CONTACT_OMEGA;
/// Hunt–Crossley contact damping per unit mass and depth `D_c = 2·omega_c / 0.002 m`.
pub const CONTACT_DAMPING: f64 = 2.0 * CONTACT_OMEGA / 0.002;
/// Friction coefficient `mu`.
pub const FRICTION_COEFFICIENT: f64 = 0.9;
/// Friction regularisation time `tau_f`, s.
pub const FRICTION_TIME: f64 = 0.002;

/// Leg signs `sx` for FL, FR, BL, BR (front = uphill).
pub const LEG_SIGN_X: [f64; 4] = [1.0, 1.0, -1.0, -1.0];
/// Leg signs `sy` for FL, FR, BL, BR (left = +y).
pub const LEG_SIGN_Y: [f64; 4] = [1.0, -1.0, 1.0, -1.0];
/// Leg names in SPEC order.
pub const LEG_NAMES: [&str; 4] = ["FL", "FR", "BL", "BR"];
/// Number of legs.
pub const N_LEGS: usize = 4;
/// Number of spheres: the body (index 0) and the four legs (indices 1–4).
pub const N_SPHERES: usize = 5;
/// Sphere index of the body.
pub const BODY: usize = 0;

/// Loss weight `lambda_h` of the mean CoM height (SPEC 8).
pub const WEIGHT_HEIGHT: f64 = 0.3;
/// Loss weight `lambda_u` of the body-height error.
pub const WEIGHT_POSTURE: f64 = 0.4;
/// Loss weight `lambda_v` of the vertical body speed.
pub const WEIGHT_BOUNCE: f64 = 0.10;
/// Loss weight `lambda_E` of the actuator power proxy.
pub const WEIGHT_ENERGY: f64 = 0.005;

/// A leg with a radius below this is vestigial, m (SPEC 10).
pub const VESTIGIAL_RADIUS: f64 = 0.07;

/// Gravity vector `g_vec = (-g·sin(alpha), 0, -g·cos(alpha))` in the slope frame (SPEC 1), on
/// SPEC's slope.
pub fn gravity_vector(g: f64) -> Vec3f {
    gravity_on_slope(g, SLOPE_ANGLE)
}

/// Gravity vector `g_vec = (-g·sin(alpha), 0, -g·cos(alpha))` in the frame of a slope of
/// `alpha` radians (positive: the `+x` direction is uphill).
pub fn gravity_on_slope(g: f64, alpha: f64) -> Vec3f {
    Vec3f::new(-g * alpha.sin(), 0.0, -g * alpha.cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substep_and_cpg_period_are_consistent() {
        assert_eq!(H, 1.0 / 1920.0);
        let period = 2.0 * PI / (OMEGA * H);
        assert!((period - CPG_PERIOD_SUBSTEPS as f64).abs() < 1e-9);
    }

    #[test]
    fn specs_frequency_gives_specs_omega() {
        assert_eq!(cpg_omega(CPG_FREQUENCY).to_bits(), OMEGA.to_bits());
        assert_eq!(Gains::SPEC.omega().to_bits(), OMEGA.to_bits());
        assert_eq!(cpg_omega(2.0), 4.0 * PI);
    }

    #[test]
    fn the_slope_in_degrees_is_specs_angle() {
        assert_eq!(slope_angle(SLOPE_ANGLE_DEG).to_bits(), SLOPE_ANGLE.to_bits());
        assert_eq!(gravity_on_slope(3.71, slope_angle(0.0)), Vec3f::new(-0.0, 0.0, -3.71));
    }

    #[test]
    fn gravity_points_down_and_downhill() {
        let g = gravity_vector(9.81);
        assert!(g.x < 0.0 && g.z < 0.0 && g.y == 0.0);
        assert!(((g.x * g.x + g.z * g.z).sqrt() - 9.81).abs() < 1e-12);
    }
}
