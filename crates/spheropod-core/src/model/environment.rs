//! The gravity environments and force caps of the study (SPEC 10), the named destinations
//! beyond them, and how a user names them.
//!
//! The table of every named gravity, with its source, is docs/MODEL.md §10.1.

use crate::model::ModelError;
use serde::{Deserialize, Serialize};

/// One gravity environment: one of the paper's nine ([`ENVIRONMENTS`]) or a named destination
/// ([`DESTINATIONS`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Environment {
    /// Name as in SPEC 10 (`Titan`, `Moon`, `g2.5`, ...) or the body's (`Europa`).
    pub name: &'static str,
    /// Gravity magnitude `g`, m/s².
    pub gravity: f64,
    /// Seeds per force cap: in the default study for the nine, when a study names it for a
    /// destination ([`DESTINATION_SEEDS`]).
    pub seeds: usize,
}

/// The nine environments of SPEC 10, in increasing gravity: the default study, unchanged.
pub const ENVIRONMENTS: [Environment; 9] = [
    Environment { name: "Titan", gravity: 1.35, seeds: 20 },
    Environment { name: "Moon", gravity: 1.62, seeds: 20 },
    Environment { name: "g2.5", gravity: 2.50, seeds: 20 },
    Environment { name: "Mars", gravity: 3.71, seeds: 20 },
    Environment { name: "g5.0", gravity: 5.00, seeds: 20 },
    Environment { name: "g6.5", gravity: 6.50, seeds: 50 },
    Environment { name: "g8.0", gravity: 8.00, seeds: 50 },
    Environment { name: "Venus", gravity: 8.87, seeds: 50 },
    Environment { name: "Earth", gravity: 9.81, seeds: 50 },
];

/// Seeds per force cap of a destination in a study that names it (`--envs europa`): 20, as
/// the paper gives its environments up to 5 m/s² (all seven destinations are below 4 m/s²)
/// and as a study gives a custom gravity.
pub const DESTINATION_SEEDS: usize = 20;

/// Enceladus (Saturn II): 0.113 m/s², `GM / R²` with `GM = 7.21037 km³/s²` and mean radius
/// `R = 252.10 km` of JPL's Planetary Satellite Physical Parameters
/// (<https://ssd.jpl.nasa.gov/sats/phys_par/>), 0.11345, rounded to 0.113.
pub const ENCELADUS: Environment = Environment { name: "Enceladus", gravity: 0.113, seeds: DESTINATION_SEEDS };

/// Ceres (dwarf planet): 0.28 m/s², `GM / R²` with `GM = 62.6284 km³/s²` and radius
/// `R = 469.7 km` of JPL's Small-Body Database
/// (<https://ssd.jpl.nasa.gov/tools/sbdb_lookup.html#/?sstr=1>), 0.2839, rounded to two
/// digits, 0.28.
pub const CERES: Environment = Environment { name: "Ceres", gravity: 0.28, seeds: DESTINATION_SEEDS };

/// Pluto (dwarf planet): 0.62 m/s², the surface gravity of NASA's Pluto Fact Sheet
/// (<https://nssdc.gsfc.nasa.gov/planetary/factsheet/plutofact.html>), as given there.
pub const PLUTO: Environment = Environment { name: "Pluto", gravity: 0.62, seeds: DESTINATION_SEEDS };

/// Callisto (Jupiter IV): 1.235 m/s². `GM / R²` with `GM = 7179.2834 km³/s²` and mean radius
/// `R = 2410.30 ± 1.50 km` of JPL's Planetary Satellite Physical Parameters
/// (<https://ssd.jpl.nasa.gov/sats/phys_par/>) is 1.2358 (1.2342 to 1.2373 over the radius's
/// uncertainty); 1.235 is the commonly quoted value, within that range, kept as given.
pub const CALLISTO: Environment = Environment { name: "Callisto", gravity: 1.235, seeds: DESTINATION_SEEDS };

/// Europa (Jupiter II): 1.315 m/s², `GM / R²` with `GM = 3202.7121 km³/s²` and mean radius
/// `R = 1560.80 km` of JPL's Planetary Satellite Physical Parameters
/// (<https://ssd.jpl.nasa.gov/sats/phys_par/>), 1.3147, rounded to 1.315.
pub const EUROPA: Environment = Environment { name: "Europa", gravity: 1.315, seeds: DESTINATION_SEEDS };

/// Io (Jupiter I): 1.796 m/s², `GM / R²` with `GM = 5959.9155 km³/s²` and mean radius
/// `R = 1821.49 km` of JPL's Planetary Satellite Physical Parameters
/// (<https://ssd.jpl.nasa.gov/sats/phys_par/>), 1.7963, rounded to 1.796.
pub const IO: Environment = Environment { name: "Io", gravity: 1.796, seeds: DESTINATION_SEEDS };

/// Mercury: 3.70 m/s², the (equatorial) surface gravity of NASA's Mercury Fact Sheet
/// (<https://nssdc.gsfc.nasa.gov/planetary/factsheet/mercuryfact.html>), as given there.
pub const MERCURY: Environment = Environment { name: "Mercury", gravity: 3.70, seeds: DESTINATION_SEEDS };

/// The named destinations beyond the paper's nine, in increasing gravity: gravities a user
/// may name (`--gravity europa`, `--envs europa,moon`), never in the default study.
pub const DESTINATIONS: [Environment; 7] = [ENCELADUS, CERES, PLUTO, CALLISTO, EUROPA, IO, MERCURY];

/// The force caps `a_max` of the study, N/kg.
pub const FORCE_CAPS: [f64; 3] = [30.0, 60.0, 120.0];

/// Every named environment: the paper's nine, then the destinations.
pub fn named_environments() -> impl Iterator<Item = &'static Environment> {
    ENVIRONMENTS.iter().chain(DESTINATIONS.iter())
}

/// The environment or destination with this name, any case.
pub fn environment_named(name: &str) -> Option<&'static Environment> {
    named_environments().find(|e| e.name.eq_ignore_ascii_case(name.trim()))
}

/// The environment or destination whose gravity is exactly `g`, if any (no two share one).
pub fn environment_with_gravity(g: f64) -> Option<&'static Environment> {
    named_environments().find(|e| e.gravity == g)
}

/// A gravity given by a user: a positive finite number in m/s², or the name (any case) of an
/// environment or a destination.
pub fn parse_gravity(text: &str) -> Result<f64, ModelError> {
    if let Some(env) = environment_named(text) {
        return Ok(env.gravity);
    }
    use crate::limits::{check_gravity, GravityError};
    match text.trim().parse::<f64>() {
        Ok(g) => check_gravity(g).map_err(|e| match e {
            GravityError::TooHigh { max, .. } => ModelError::GravityTooHigh { text: text.trim().to_string(), max },
            GravityError::NotPositive { value } => ModelError::GravityNotPositive { value },
        }),
        Err(_) => Err(ModelError::UnknownEnvironment { name: text.to_string() }),
    }
}

/// The names of the environments and destinations in lower case, comma-separated (for
/// messages).
pub fn environment_list() -> String {
    named_environments().map(|e| e.name.to_lowercase()).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_case_insensitive() {
        assert_eq!(parse_gravity("EARTH").unwrap(), 9.81);
        assert_eq!(parse_gravity("g2.5").unwrap(), 2.5);
        assert_eq!(parse_gravity("3.71").unwrap(), 3.71);
        assert!(parse_gravity("vulcan").is_err());
        assert!(parse_gravity("-1").is_err());
        assert!(parse_gravity("0").is_err());
        assert!(parse_gravity("nan").is_err());
        assert!(parse_gravity("100").is_ok());
        assert!(parse_gravity("1e300").unwrap_err().to_string().contains("at most 100"));
    }

    #[test]
    fn the_study_has_900_trials() {
        let n: usize = ENVIRONMENTS.iter().map(|e| e.seeds).sum::<usize>() * FORCE_CAPS.len();
        assert_eq!(n, 900);
    }

    #[test]
    fn the_default_study_is_the_nine_of_the_paper_with_their_seeds() {
        let nine: Vec<(&str, f64, usize)> = ENVIRONMENTS.iter().map(|e| (e.name, e.gravity, e.seeds)).collect();
        assert_eq!(
            nine,
            [
                ("Titan", 1.35, 20),
                ("Moon", 1.62, 20),
                ("g2.5", 2.5, 20),
                ("Mars", 3.71, 20),
                ("g5.0", 5.0, 20),
                ("g6.5", 6.5, 50),
                ("g8.0", 8.0, 50),
                ("Venus", 8.87, 50),
                ("Earth", 9.81, 50),
            ]
        );
        assert!(DESTINATIONS.iter().all(|d| !ENVIRONMENTS.iter().any(|e| e.name == d.name)));
    }

    #[test]
    fn each_destination_has_its_gravity_and_20_seeds() {
        let seven: Vec<(&str, f64)> = DESTINATIONS.iter().map(|e| (e.name, e.gravity)).collect();
        assert_eq!(
            seven,
            [
                ("Enceladus", 0.113),
                ("Ceres", 0.28),
                ("Pluto", 0.62),
                ("Callisto", 1.235),
                ("Europa", 1.315),
                ("Io", 1.796),
                ("Mercury", 3.70)
            ]
        );
        assert_eq!(DESTINATION_SEEDS, 20);
        assert!(DESTINATIONS.iter().all(|e| e.seeds == DESTINATION_SEEDS));
        assert!(DESTINATIONS.windows(2).all(|w| w[0].gravity < w[1].gravity));
        assert!(DESTINATIONS.iter().all(|e| crate::limits::check_gravity(e.gravity).is_ok()));
    }

    #[test]
    fn destinations_resolve_by_name_in_any_case_and_by_gravity() {
        for e in &DESTINATIONS {
            for text in [e.name.to_string(), e.name.to_lowercase(), e.name.to_uppercase(), format!(" {} ", e.name.to_lowercase())] {
                assert_eq!(parse_gravity(&text), Ok(e.gravity), "{text}");
                assert_eq!(environment_named(&text).map(|f| f.name), Some(e.name));
            }
            assert_eq!(environment_with_gravity(e.gravity).map(|f| f.name), Some(e.name));
        }
        assert_eq!(parse_gravity("EuRoPa"), Ok(1.315));
        assert_eq!(parse_gravity("io"), Ok(1.796));
        // Mercury is 0.01 below Mars, not Mars.
        assert_eq!(environment_with_gravity(3.70).unwrap().name, "Mercury");
        assert_eq!(environment_with_gravity(3.71).unwrap().name, "Mars");
        // No two named environments share a name or a gravity.
        let all: Vec<&Environment> = named_environments().collect();
        for (i, a) in all.iter().enumerate() {
            for b in &all[..i] {
                assert!(!a.name.eq_ignore_ascii_case(b.name) && a.gravity != b.gravity, "{} and {}", a.name, b.name);
            }
        }
    }

    #[test]
    fn an_unknown_name_lists_the_nine_and_the_destinations() {
        let m = parse_gravity("vulcan").unwrap_err().to_string();
        assert_eq!(
            m,
            "unknown environment 'vulcan' (use a number in m/s² or one of: titan, moon, g2.5, mars, g5.0, g6.5, g8.0, venus, earth, \
             enceladus, ceres, pluto, callisto, europa, io, mercury)"
        );
    }
}
