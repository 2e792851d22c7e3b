//! The first-iteration gradient map (SPEC 10, paper Fig. 5): for every trial the physical
//! gradient `dL/dtheta` at the first iteration; per force cap, a table of environments × 11
//! parameters holding the mean over seeds, each row divided by the 95th percentile of that
//! row's absolute values.

use crate::analysis::stats::percentile;
use crate::analysis::{environments, force_caps};
use crate::model::design::N_PARAMS;
use crate::study::TrialRecord;
use serde::Serialize;

/// One environment's row of a gradient map.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GradientRow {
    /// Environment name.
    pub environment: String,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Seeds averaged (trials with a finite first gradient).
    pub seeds: usize,
    /// Trials left out for a non-finite first gradient.
    pub non_finite: usize,
    /// Mean over seeds of `dL/dtheta` at the first iteration, in SPEC order.
    pub mean: [f64; N_PARAMS],
    /// The 95th percentile of `|mean|` over the 11 entries (linear interpolation).
    pub scale: f64,
    /// `mean / scale` (all zero when `scale` is 0; NaN without seeds).
    pub normalized: [f64; N_PARAMS],
}

/// The gradient map of one force cap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GradientMap {
    /// Force cap, N/kg.
    pub force_cap: f64,
    /// One row per environment present, by increasing gravity.
    pub rows: Vec<GradientRow>,
}

/// Normalise a row by the 95th percentile of its absolute values (SPEC 10). Returns the
/// scale and the normalised row; a zero scale leaves the row at zero.
pub(crate) fn normalize_row(mean: &[f64; N_PARAMS]) -> (f64, [f64; N_PARAMS]) {
    let abs: Vec<f64> = mean.iter().map(|v| v.abs()).collect();
    let scale = percentile(&abs, 0.95);
    let normalized = if scale > 0.0 { mean.map(|v| v / scale) } else { mean.map(|v| if v.is_nan() { v } else { 0.0 }) };
    (scale, normalized)
}

/// The gradient maps, one per force cap present, rows for every environment present at that
/// cap.
pub fn gradient_maps(records: &[TrialRecord]) -> Vec<GradientMap> {
    force_caps(records)
        .into_iter()
        .map(|cap| {
            let rows = environments(records)
                .into_iter()
                .filter_map(|(env, g)| {
                    let group: Vec<&TrialRecord> =
                        records.iter().filter(|r| r.force_cap == cap && r.gravity == g && r.environment == env).collect();
                    if group.is_empty() {
                        return None;
                    }
                    let finite: Vec<&&TrialRecord> = group.iter().filter(|r| r.first_grad_theta.iter().all(|v| v.is_finite())).collect();
                    let n = finite.len();
                    let mean: [f64; N_PARAMS] = std::array::from_fn(|j| {
                        if n == 0 {
                            f64::NAN
                        } else {
                            finite.iter().map(|r| r.first_grad_theta[j]).sum::<f64>() / n as f64
                        }
                    });
                    let (scale, normalized) = normalize_row(&mean);
                    Some(GradientRow { environment: env, gravity: g, seeds: n, non_finite: group.len() - n, mean, scale, normalized })
                })
                .collect();
            GradientMap { force_cap: cap, rows }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};

    #[test]
    fn rows_are_seed_means_over_their_95th_percentile() {
        let t = theta([0.1; 4], 0.2, [0.0; 3]);
        let mut a = record("Moon", 1.62, 60.0, 0, t);
        let mut b = record("Moon", 1.62, 60.0, 1, t);
        let mut c = record("Moon", 1.62, 60.0, 2, t);
        a.first_grad_theta = std::array::from_fn(|j| j as f64);
        b.first_grad_theta = std::array::from_fn(|j| -(j as f64) * 3.0);
        c.first_grad_theta[4] = f64::NAN;
        let e = record("Earth", 9.81, 60.0, 0, t);
        let maps = gradient_maps(&[e, a, b, c]);
        assert_eq!(maps.len(), 1);
        let rows = &maps[0].rows;
        assert_eq!(rows[0].environment, "Moon");
        assert_eq!((rows[0].seeds, rows[0].non_finite), (2, 1));
        // mean_j = -j; |mean| = 0..10; p95 = 9.5.
        assert_eq!(rows[0].mean[3], -3.0);
        assert!((rows[0].scale - 9.5).abs() < 1e-12);
        assert!((rows[0].normalized[10] + 10.0 / 9.5).abs() < 1e-12);
        // An all-zero row stays zero.
        assert_eq!(rows[1].scale, 0.0);
        assert!(rows[1].normalized.iter().all(|&v| v == 0.0));
    }
}
