//! Studies over terrain: the same study on several slopes and grounds, one study store per
//! world, then heat maps of survival and of the survivors' morphology against slope and
//! gravity, and the steepest slope at which anything climbs.
//!
//! A terrain study is a set of ordinary studies that differ only in the world's `slope_deg`
//! and `mu` (docs/MODEL.md §16): the same environments, force caps, seeds, study seed and trial
//! settings, so every trial of a cell starts from the same seeded design on every slope and the
//! worlds are compared on paired starts. Each store resumes, shards, merges and reports like any
//! study; [`crate::analysis::terrain`] reads the records, and
//! [`crate::report::terrain::write_terrain`] writes the tables, figures and page.

use crate::limits::{WorldField, MAX_WORK};
use crate::number::short;
use crate::study::config::{invalid, ConfigError, Overrides, StudyConfig};
use std::path::{Path, PathBuf};

/// The slopes a terrain study sweeps by default, degrees: flat ground, a gentle slope, SPEC's
/// 25° and a steep one.
pub const DEFAULT_SLOPES: [f64; 4] = [0.0, 10.0, 25.0, 35.0];

/// One world of a terrain study: a slope of one ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// Slope, degrees.
    pub slope_deg: f64,
    /// Friction coefficient `mu`.
    pub mu: f64,
}

/// The worlds of a terrain study: every slope on every ground.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    /// Slopes, degrees, in the order given.
    pub slopes: Vec<f64>,
    /// Friction coefficients `mu`, in the order given.
    pub mus: Vec<f64>,
}

impl Default for Terrain {
    /// [`DEFAULT_SLOPES`] on SPEC's ground (`mu` = 0.9).
    fn default() -> Self {
        Terrain { slopes: DEFAULT_SLOPES.to_vec(), mus: vec![WorldField::Mu.spec()] }
    }
}

impl Terrain {
    /// Every world, slopes within each ground, after checking that each value is in its
    /// field's bounds and none is listed twice.
    pub fn worlds(&self) -> Result<Vec<Surface>, ConfigError> {
        for (field, values, key) in [(WorldField::Slope, &self.slopes, "slopes"), (WorldField::Mu, &self.mus, "mus")] {
            if values.is_empty() {
                return Err(invalid(key, format!("{key} must list at least one value")));
            }
            for (i, &v) in values.iter().enumerate() {
                field.check(v).map_err(|e| invalid(key, format!("{key}: {e}")))?;
                if values[..i].contains(&v) {
                    return Err(invalid(key, format!("{} {v} is listed twice in {key}", field.words())));
                }
            }
        }
        Ok(self.mus.iter().flat_map(|&mu| self.slopes.iter().map(move |&slope_deg| Surface { slope_deg, mu })).collect())
    }

    /// The study configuration of one world: the default, `toml`'s file and `overrides`, with
    /// the world's slope and `mu` in place of theirs.
    pub fn config(toml: Option<&str>, overrides: &Overrides, surface: Surface) -> Result<StudyConfig, ConfigError> {
        let o = overrides.clone().with(WorldField::Slope.key(), surface.slope_deg).with(WorldField::Mu.key(), surface.mu);
        StudyConfig::resolve(toml, &o)
    }

    /// Every world's configuration, all checked before any runs; and the worlds' work
    /// together held to the one limit of any study ([`MAX_WORK`]): a terrain study runs its
    /// worlds one after another, as one study would.
    pub fn configs(&self, toml: Option<&str>, overrides: &Overrides) -> Result<Vec<(Surface, StudyConfig)>, ConfigError> {
        let configs: Vec<(Surface, StudyConfig)> =
            self.worlds()?.into_iter().map(|w| Ok((w, Self::config(toml, overrides, w)?))).collect::<Result<_, ConfigError>>()?;
        let work: f64 = configs.iter().map(|(_, c)| c.work()).sum();
        if work > MAX_WORK {
            return Err(invalid(
                "work",
                format!(
                    "the terrain study asks for {work:.3e} step-iterations ({} worlds: {} slopes x {} grounds, each {:.3e}), more than \
                     the limit of {MAX_WORK:.1e} that any study obeys (100 times SPEC's full study); give fewer --slopes or --mus, or \
                     lower iters, budget, steps or seeds",
                    configs.len(),
                    self.slopes.len(),
                    self.mus.len(),
                    configs.first().map_or(0.0, |(_, c)| c.work())
                ),
            ));
        }
        Ok(configs)
    }

    /// The store of one world in `dir`: `slope-25-mu-0.9.sqlite`, the numbers written short and
    /// exact ([`crate::number::short`]: as Rust prints them from 1e-6 to 1e21, `1e-300` below),
    /// so two worlds never share a file and no name is too long for one.
    pub fn store_path(dir: &Path, surface: Surface) -> PathBuf {
        dir.join(format!("slope-{}-mu-{}.sqlite", short(surface.slope_deg), short(surface.mu)))
    }

    /// How messages and the page name a world: `slope 25°, mu 0.9`, the numbers short.
    pub fn describe(surface: Surface) -> String {
        format!("slope {}°, mu {}", short(surface.slope_deg), short(surface.mu))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worlds_are_every_slope_on_every_ground_and_bad_lists_are_refused() {
        let t = Terrain { slopes: vec![0.0, 25.0], mus: vec![0.9, 0.5] };
        let w = |slope_deg, mu| Surface { slope_deg, mu };
        assert_eq!(t.worlds().unwrap(), vec![w(0.0, 0.9), w(25.0, 0.9), w(0.0, 0.5), w(25.0, 0.5)]);
        assert_eq!(Terrain::default().worlds().unwrap().len(), 4);
        let e = Terrain { slopes: vec![10.0, 10.0], mus: vec![0.9] }.worlds().unwrap_err().to_string();
        assert!(e.contains("slope 10 is listed twice in slopes"), "{e}");
        let e = Terrain { slopes: vec![90.0], mus: vec![0.9] }.worlds().unwrap_err().to_string();
        assert!(e.contains("slopes"), "{e}");
        let e = Terrain { slopes: vec![10.0], mus: vec![-0.1] }.worlds().unwrap_err().to_string();
        assert!(e.contains("mus"), "{e}");
        let e = Terrain { slopes: vec![], mus: vec![0.9] }.worlds().unwrap_err().to_string();
        assert!(e.contains("at least one"), "{e}");
    }

    #[test]
    fn each_world_is_the_study_with_its_slope_and_ground() {
        let o = Overrides { envs: Some(vec!["moon".into()]), caps: Some(vec![60.0]), seeds: Some(2), ..Overrides::default() };
        let configs = Terrain { slopes: vec![0.0, 35.0], mus: vec![0.6] }.configs(None, &o).unwrap();
        assert_eq!(configs.len(), 2);
        let (w, c) = &configs[1];
        assert_eq!(*w, Surface { slope_deg: 35.0, mu: 0.6 });
        assert_eq!((c.trial.slope_deg, c.trial.mu), (35.0, 0.6));
        assert_eq!(c.trial_count(), 2);
        // The worlds share everything else, so their starts are paired.
        let (a, b) = (&configs[0].1, &configs[1].1);
        assert_eq!((a.trial.study_seed, a.trial.optimizer, &a.environments), (b.trial.study_seed, b.trial.optimizer, &b.environments));
        let (flat, steep) = (Surface { slope_deg: 0.0, mu: 0.6 }, Surface { slope_deg: 35.0, mu: 0.6 });
        assert_ne!(Terrain::store_path(Path::new("d"), flat), Terrain::store_path(Path::new("d"), steep));
    }

    #[test]
    fn a_store_name_is_short_for_any_world() {
        // Issue 35: `--slopes 1e-300` made a name of 300 zeros, too long for a file name.
        let at = |slope_deg, mu| Terrain::store_path(Path::new(""), Surface { slope_deg, mu }).display().to_string();
        assert_eq!(at(1e-300, 5e-324), "slope-1e-300-mu-5e-324.sqlite");
        assert_eq!(at(-89.99999999999999, 0.1 + 0.2), "slope--89.99999999999999-mu-0.30000000000000004.sqlite");
        // The names of the worlds within 1e-6 to 1e21 are as before, so their stores resume.
        assert_eq!(at(25.0, 0.9), "slope-25-mu-0.9.sqlite");
        assert_eq!(at(0.0, 0.0), "slope-0-mu-0.sqlite");
        assert_eq!(Terrain::describe(Surface { slope_deg: 1e-300, mu: 0.9 }), "slope 1e-300°, mu 0.9");
    }

    #[test]
    fn a_terrain_study_is_held_to_the_work_limit_of_any_study() {
        // Issue 35: 200 slopes of the default study (5.4e8 step-iterations each) were accepted,
        // twice the limit any single study obeys, and began to run.
        let slopes = |n: usize| Terrain { slopes: (0..n).map(|k| -45.0 + 0.4 * k as f64).collect(), mus: vec![0.9] };
        let e = slopes(200).configs(None, &Overrides::default()).unwrap_err();
        let text = e.to_string();
        assert!(text.starts_with("the terrain study asks for 1.080e11 step-iterations (200 worlds: 200 slopes x 1 grounds"), "{text}");
        assert!(text.contains("more than the limit of 5.4e10") && text.contains("--slopes"), "{text}");
        assert!(matches!(e, ConfigError::Invalid { ref field, .. } if field == "work"));
        // A hundred worlds of it are the limit itself, and pass.
        assert_eq!(slopes(100).configs(None, &Overrides::default()).unwrap().len(), 100);
    }
}
