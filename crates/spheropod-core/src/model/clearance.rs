//! Leg clearance: how far apart two legs' spheres stay when each sits at its CPG foot target
//! (docs/MODEL.md §5.1), over one CPG period. A design-only quantity, computed without
//! simulating.
//!
//! ```text
//! clearance(theta) = min over leg pairs i < j and over samples s of one period of
//!                    |o_i(s) - o_j(s)| - r_i - r_j
//! ```
//!
//! with `o_i` the target offset of §5.1 (the body centre drops out of the difference). A
//! negative clearance is an overlap of the targets. The legs track their targets with a PD
//! law, so the simulated overlap (SPEC 10's `leg_overlap_max`, the survivor filter's limb
//! self-collision check) follows it closely: over the 640 trials of the optimiser league the
//! correlation of `-clearance` with the simulated overlap is 0.997, and the simulated overlap
//! exceeds `-clearance` by at most about 0.04 m in 95% of them (docs/LEAGUE.md). SPEC's model
//! has no contact between spheres, so the loss never sees an overlap: an optimiser that wants
//! designs whose legs do not pass through each other must ask for clearance itself
//! (`optimize::multistart`).

use crate::model::constants::{CPG_PERIOD_SUBSTEPS, H, H_REF, LEG_SIGN_X, LEG_SIGN_Y, N_LEGS, OMEGA, SLOPE_ANGLE};
use crate::model::design::{LEG_RADIUS, N_PARAMS, PHASE, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH, STRIDE_AMPLITUDE};

/// Samples of the CPG period: every 8th substep of its 1280 (the foot moves at most
/// `A·omega·8·h ≈ 0.01 m` between two samples).
pub const CLEARANCE_SAMPLES: usize = CPG_PERIOD_SUBSTEPS / 8;

/// The leg clearance of the physical design `theta` (m) on SPEC's slope: the smallest gap
/// between two legs' spheres placed at their foot targets, over [`CLEARANCE_SAMPLES`] instants
/// of one period. Negative when two targets overlap; NaN if `theta` holds a NaN.
pub fn leg_clearance(theta: &[f64; N_PARAMS]) -> f64 {
    leg_clearance_on(theta, SLOPE_ANGLE)
}

/// [`leg_clearance`] on a slope of `alpha` radians, which tilts the foot paths (§5.1's
/// `A·sin(alpha)`, `A·cos(alpha)`).
pub fn leg_clearance_on(theta: &[f64; N_PARAMS], alpha: f64) -> f64 {
    let r: [f64; N_LEGS] = std::array::from_fn(|i| theta[LEG_RADIUS + i]);
    let (s_x, s_y, a) = (theta[STANCE_HALF_LENGTH], theta[STANCE_HALF_WIDTH], theta[STRIDE_AMPLITUDE]);
    let phases = [0.0, theta[PHASE], theta[PHASE + 1], theta[PHASE + 2]];
    let (ax, az) = (a * alpha.sin(), a * alpha.cos());
    // psi_i = t_k + phi_i by the angle-addition formulas over one table of sin/cos t_k, so a
    // design costs 8 sin/cos and 6 square roots (an optimiser checks thousands of draws).
    let (sin_phi, cos_phi): ([f64; N_LEGS], [f64; N_LEGS]) =
        (std::array::from_fn(|i| phases[i].sin()), std::array::from_fn(|i| phases[i].cos()));
    let table = sample_angles();
    // The smallest squared distance of each pair of targets; y offsets are constant.
    let mut d2_min = [[f64::INFINITY; N_LEGS]; N_LEGS];
    for &(sin_t, cos_t) in table.iter() {
        let o: [[f64; 2]; N_LEGS] = std::array::from_fn(|i| {
            let sin_psi = sin_t * cos_phi[i] + cos_t * sin_phi[i];
            let cos_psi = cos_t * cos_phi[i] - sin_t * sin_phi[i];
            // h_ref is the same for every leg and cancels in each pair's dz: SPEC's serves any.
            [LEG_SIGN_X[i] * s_x + ax * sin_psi, r[i] - H_REF + az * cos_psi]
        });
        for i in 0..N_LEGS {
            for j in i + 1..N_LEGS {
                let (dx, dz) = (o[i][0] - o[j][0], o[i][1] - o[j][1]);
                let dy = (LEG_SIGN_Y[i] - LEG_SIGN_Y[j]) * s_y;
                let d2 = dx * dx + dy * dy + dz * dz;
                // `min` would drop a NaN; keep it, so that a NaN design is never "clear".
                d2_min[i][j] = if d2.is_nan() { f64::NAN } else { d2_min[i][j].min(d2) };
            }
        }
    }
    let mut worst = f64::INFINITY;
    for i in 0..N_LEGS {
        for j in i + 1..N_LEGS {
            let gap = d2_min[i][j].sqrt() - r[i] - r[j];
            if gap.is_nan() {
                return f64::NAN;
            }
            worst = worst.min(gap);
        }
    }
    worst
}

/// `(sin t_k, cos t_k)` of the sample instants `t_k = k·8·omega·h`, computed once.
fn sample_angles() -> &'static [(f64, f64); CLEARANCE_SAMPLES] {
    static TABLE: std::sync::OnceLock<[(f64, f64); CLEARANCE_SAMPLES]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        // 8·omega·h = 2·pi/160 of SPEC's omega: samples of the phase over one period. The
        // foot paths as functions of the phase do not depend on the CPG's frequency (only
        // their speed does, which the clearance does not see): SPEC's serves any frequency.
        let step = (CPG_PERIOD_SUBSTEPS / CLEARANCE_SAMPLES) as f64 * OMEGA * H;
        std::array::from_fn(|k| ((k as f64 * step).sin(), (k as f64 * step).cos()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Design;

    fn theta(r: [f64; 4], s_x: f64, s_y: f64, a: f64, phi: [f64; 3]) -> [f64; N_PARAMS] {
        [r[0], r[1], r[2], r[3], 0.2, s_x, s_y, a, phi[0], phi[1], phi[2]]
    }

    #[test]
    fn in_phase_legs_keep_their_stance_gap() {
        // All phases equal: the targets keep their stance offsets, so the closest pair is the
        // front or hind pair across the width, 2 s_y apart, or the side pairs 2 s_x apart.
        let t = theta([0.05; 4], 0.30, 0.20, 0.1, [0.0; 3]);
        assert!((leg_clearance(&t) - (0.40 - 0.10)).abs() < 1e-12);
        let t = theta([0.05; 4], 0.15, 0.30, 0.1, [0.0; 3]);
        assert!((leg_clearance(&t) - (0.30 - 0.10)).abs() < 1e-12);
    }

    #[test]
    fn big_legs_on_a_narrow_stance_overlap() {
        let t = theta([0.2; 4], 0.3, 0.12, 0.05, [0.0; 3]);
        let c = leg_clearance(&t);
        assert!((c - (0.24 - 0.4)).abs() < 1e-12, "{c}");
    }

    #[test]
    fn antiphase_swing_brings_side_legs_closer() {
        // FL and BL in antiphase along x: their gap shrinks by up to 2·A·sin(alpha) in x (and
        // they separate in z), so the clearance is below the in-phase 2 s_x.
        let in_phase = theta([0.05; 4], 0.16, 0.35, 0.25, [0.0, 0.0, 0.0]);
        let anti = theta([0.05; 4], 0.16, 0.35, 0.25, [0.0, std::f64::consts::PI, std::f64::consts::PI]);
        let (c0, c1) = (leg_clearance(&in_phase), leg_clearance(&anti));
        assert!(c1 < c0 - 0.05, "{c0} {c1}");
        // And never below the bound 2 s_x - 2 A sin(alpha) - r_FL - r_BL.
        assert!(c1 >= 0.32 - 2.0 * 0.25 * SLOPE_ANGLE.sin() - 0.1 - 1e-12, "{c1}");
    }

    #[test]
    fn equals_the_direct_formula() {
        // sin/cos of t_k + phi_i evaluated directly, for random designs, on SPEC's slope and
        // on others.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for n in 0..200 {
            let alpha = [SLOPE_ANGLE, 0.0, -0.3, 1.2][n % 4];
            let raw: [f64; N_PARAMS] =
                std::array::from_fn(|j| if j < 8 { rng.random_range(-2.0..2.0) } else { rng.random_range(-7.0..7.0) });
            let t = Design { raw }.theta_spec();
            let mut worst = f64::INFINITY;
            for k in 0..CLEARANCE_SAMPLES {
                let tk = (k * 8) as f64 * OMEGA * H;
                let ph = [0.0, t[8], t[9], t[10]];
                let o: Vec<[f64; 3]> = (0..4)
                    .map(|i| {
                        let psi = tk + ph[i];
                        [
                            LEG_SIGN_X[i] * t[5] + t[7] * alpha.sin() * psi.sin(),
                            LEG_SIGN_Y[i] * t[6],
                            t[i] - H_REF + t[7] * alpha.cos() * psi.cos(),
                        ]
                    })
                    .collect();
                for i in 0..4 {
                    for j in i + 1..4 {
                        let d = ((o[i][0] - o[j][0]).powi(2) + (o[i][1] - o[j][1]).powi(2) + (o[i][2] - o[j][2]).powi(2)).sqrt();
                        worst = worst.min(d - t[i] - t[j]);
                    }
                }
            }
            assert!((leg_clearance_on(&t, alpha) - worst).abs() < 1e-12, "{} {worst}", leg_clearance_on(&t, alpha));
            if alpha == SLOPE_ANGLE {
                assert_eq!(leg_clearance(&t).to_bits(), leg_clearance_on(&t, alpha).to_bits());
            }
        }
    }

    #[test]
    fn nan_is_never_clear() {
        let mut t = Design { raw: [0.0; N_PARAMS] }.theta_spec();
        t[PHASE + 1] = f64::NAN;
        assert!(leg_clearance(&t).is_nan());
    }
}
