//! A terrain study's answer: per world (slope, ground), environment and force cap, how many
//! trials survive and what the survivors look like, and per environment, force cap and ground
//! the steepest slope at which any design survives ([`crate::terrain`] runs the studies).
//!
//! Each world is analysed with its own survivor thresholds, exactly as its own report would
//! ([`Analysis::compute`]); the means are over survivors (SPEC 10), NaN without one.

use crate::analysis::Analysis;
use crate::model::constants::N_LEGS;
use crate::model::design::{BODY_RADIUS, LEG_RADIUS};
use crate::sim::SurvivorCriteria;
use crate::study::TrialRecord;
use serde::Serialize;

/// One world's trials.
#[derive(Debug, Clone)]
pub struct World {
    /// Slope, degrees.
    pub slope_deg: f64,
    /// Friction coefficient `mu`.
    pub mu: f64,
    /// Its trials.
    pub records: Vec<TrialRecord>,
    /// Its survivor thresholds.
    pub criteria: SurvivorCriteria,
}

/// One environment and force cap on one world.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TerrainCell {
    /// Slope, degrees.
    pub slope_deg: f64,
    /// Friction coefficient.
    pub mu: f64,
    /// Environment name.
    pub environment: String,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Force cap, N/kg.
    pub force_cap: f64,
    /// Trials.
    pub runs: usize,
    /// Survivors.
    pub survivors: usize,
    /// `survivors / runs`.
    pub survival: f64,
    /// The survivors' mean body mass fraction `m_b / M`.
    pub body_mass_fraction: f64,
    /// The survivors' mean body radius, m.
    pub body_radius: f64,
    /// The survivors' mean leg radius (over their four legs), m.
    pub leg_radius: f64,
}

/// Every cell of every world, by ground, force cap, slope and gravity.
pub fn terrain_cells(worlds: &[World]) -> Vec<TerrainCell> {
    let mut out = Vec::new();
    for w in worlds {
        let a = Analysis::compute(&w.records, &w.criteria);
        for s in &a.survival {
            let survivors: Vec<&TrialRecord> = w
                .records
                .iter()
                .filter(|r| r.environment == s.cell.environment && r.force_cap == s.cell.force_cap && r.gravity == s.cell.gravity)
                .filter(|r| crate::analysis::survivors::is_survivor(r, &w.criteria))
                .collect();
            let mean = |f: &dyn Fn(&TrialRecord) -> f64| {
                if survivors.is_empty() {
                    f64::NAN
                } else {
                    survivors.iter().map(|r| f(r)).sum::<f64>() / survivors.len() as f64
                }
            };
            let morph = a.morphology.iter().find(|m| m.cell == s.cell && m.survivors > 0);
            out.push(TerrainCell {
                slope_deg: w.slope_deg,
                mu: w.mu,
                environment: s.cell.environment.clone(),
                gravity: s.cell.gravity,
                force_cap: s.cell.force_cap,
                runs: s.runs,
                survivors: s.survivors,
                survival: s.rate,
                body_mass_fraction: morph.map_or(f64::NAN, |m| m.body_mass_fraction.mean),
                body_radius: mean(&|r| r.design_theta[BODY_RADIUS]),
                leg_radius: mean(&|r| r.design_theta[LEG_RADIUS..LEG_RADIUS + N_LEGS].iter().sum::<f64>() / N_LEGS as f64),
            });
        }
    }
    out.sort_by(|a, b| {
        a.mu.total_cmp(&b.mu)
            .then(a.force_cap.total_cmp(&b.force_cap))
            .then(a.slope_deg.total_cmp(&b.slope_deg))
            .then(a.gravity.total_cmp(&b.gravity))
            .then(a.environment.cmp(&b.environment))
    });
    out
}

/// How steep a slope anything climbs, for one environment, force cap and ground.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClimbLimit {
    /// Environment name.
    pub environment: String,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Force cap, N/kg.
    pub force_cap: f64,
    /// Friction coefficient.
    pub mu: f64,
    /// The gentlest swept slope with a survivor, degrees (`None`: no slope has one).
    pub gentlest: Option<f64>,
    /// The steepest swept slope with a survivor, degrees (`None`: no slope has one).
    pub steepest: Option<f64>,
    /// The gentlest swept slope above it, where (as at every steeper one) no design survives:
    /// the slope above which none climbs (`None`: it climbs on the steepest slope swept).
    pub none_from: Option<f64>,
}

/// The climb limit of every environment, force cap and ground of `cells`.
pub fn climb_limits(cells: &[TerrainCell]) -> Vec<ClimbLimit> {
    let mut keys: Vec<(f64, f64, f64, String)> = cells.iter().map(|c| (c.mu, c.force_cap, c.gravity, c.environment.clone())).collect();
    keys.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.total_cmp(&b.2)).then(a.3.cmp(&b.3)));
    keys.dedup();
    keys.into_iter()
        .map(|(mu, cap, g, env)| {
            let mut row: Vec<&TerrainCell> =
                cells.iter().filter(|c| c.mu == mu && c.force_cap == cap && c.gravity == g && c.environment == env).collect();
            row.sort_by(|a, b| a.slope_deg.total_cmp(&b.slope_deg));
            let steepest = row.iter().rev().find(|c| c.survivors > 0).map(|c| c.slope_deg);
            let gentlest = row.iter().find(|c| c.survivors > 0).map(|c| c.slope_deg);
            let none_from = match steepest {
                Some(s) => row.iter().find(|c| c.slope_deg > s).map(|c| c.slope_deg),
                None => row.first().map(|c| c.slope_deg),
            };
            ClimbLimit { environment: env, gravity: g, force_cap: cap, mu, gentlest, steepest, none_from }
        })
        .collect()
}

impl ClimbLimit {
    /// In words: `survivors from 10° to 25°; none at 35° or steeper`, `survivors from 10° to
    /// 35°, the steepest swept`, `no survivor on any slope swept`.
    pub fn describe(&self) -> String {
        use crate::number::short;
        let span = |g: f64, s: f64| {
            if g == s {
                format!("survivors at {}°", short(s))
            } else {
                format!("survivors from {}° to {}°", short(g), short(s))
            }
        };
        match (self.gentlest, self.steepest, self.none_from) {
            (Some(g), Some(s), Some(n)) => format!("{}; none at {}° or steeper", span(g, s), short(n)),
            (Some(g), Some(s), None) => format!("{}, the steepest swept", span(g, s)),
            _ => "no survivor on any slope swept".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};

    fn world(slope: f64, survive: &[(&str, f64, usize)]) -> World {
        let mut records = Vec::new();
        for &(env, g, n) in survive {
            for s in 0..4u64 {
                let mut r = record(env, g, 60.0, s, theta([0.08, 0.10, 0.12, 0.14], 0.2 + 0.01 * slope / 10.0, [0.0; 3]));
                r.survivor = (s as usize) < n;
                if !r.survivor {
                    r.terms.d_x = 0.0;
                }
                records.push(r);
            }
        }
        World { slope_deg: slope, mu: 0.9, records, criteria: SurvivorCriteria::default() }
    }

    #[test]
    fn cells_hold_each_worlds_survivors_and_their_morphology() {
        let worlds = [world(0.0, &[("Moon", 1.62, 4), ("Earth", 9.81, 2)]), world(25.0, &[("Moon", 1.62, 3), ("Earth", 9.81, 0)])];
        let cells = terrain_cells(&worlds);
        assert_eq!(cells.len(), 4);
        let earth_flat = cells.iter().find(|c| c.slope_deg == 0.0 && c.environment == "Earth").unwrap();
        assert_eq!((earth_flat.runs, earth_flat.survivors, earth_flat.survival), (4, 2, 0.5));
        assert!((earth_flat.leg_radius - 0.11).abs() < 1e-12, "{earth_flat:?}");
        assert!((earth_flat.body_radius - 0.2).abs() < 1e-12);
        assert!(earth_flat.body_mass_fraction > 0.0 && earth_flat.body_mass_fraction < 1.0);
        let earth_steep = cells.iter().find(|c| c.slope_deg == 25.0 && c.environment == "Earth").unwrap();
        assert_eq!(earth_steep.survivors, 0);
        assert!(earth_steep.body_mass_fraction.is_nan() && earth_steep.leg_radius.is_nan());
        // Sorted by slope, then gravity.
        assert_eq!((cells[0].slope_deg, cells[0].environment.as_str()), (0.0, "Moon"));
    }

    #[test]
    fn the_limit_is_the_steepest_slope_with_a_survivor() {
        let worlds = [
            world(0.0, &[("Moon", 1.62, 4), ("Earth", 9.81, 1), ("Mars", 3.71, 0)]),
            world(10.0, &[("Moon", 1.62, 4), ("Earth", 9.81, 0), ("Mars", 3.71, 0)]),
            world(25.0, &[("Moon", 1.62, 1), ("Earth", 9.81, 0), ("Mars", 3.71, 0)]),
        ];
        let limits = climb_limits(&terrain_cells(&worlds));
        let of = |env: &str| limits.iter().find(|l| l.environment == env).unwrap();
        assert_eq!((of("Moon").steepest, of("Moon").none_from), (Some(25.0), None));
        assert_eq!((of("Earth").steepest, of("Earth").none_from), (Some(0.0), Some(10.0)));
        assert_eq!((of("Mars").steepest, of("Mars").none_from), (None, Some(0.0)));
        assert_eq!(of("Moon").gentlest, Some(0.0));
        assert_eq!(of("Earth").describe(), "survivors at 0°; none at 10° or steeper");
        assert_eq!(of("Moon").describe(), "survivors from 0° to 25°, the steepest swept");
        assert_eq!(of("Mars").describe(), "no survivor on any slope swept");
        // By gravity: Moon, Mars, Earth.
        assert_eq!(limits.iter().map(|l| l.environment.as_str()).collect::<Vec<_>>(), ["Moon", "Mars", "Earth"]);
    }
}
