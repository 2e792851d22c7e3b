//! The gravity environments and force caps of the study (SPEC 10), and how a user names them.
//!
//! See docs/MODEL.md §10.1.

use crate::model::ModelError;
use serde::{Deserialize, Serialize};

/// One gravity environment of the study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Environment {
    /// Name as in SPEC 10 (`Titan`, `Moon`, `g2.5`, ...).
    pub name: &'static str,
    /// Gravity magnitude `g`, m/s².
    pub gravity: f64,
    /// Seeds per force cap in the default study.
    pub seeds: usize,
}

/// The nine environments of SPEC 10, in increasing gravity.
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

/// The force caps `a_max` of the study, N/kg.
pub const FORCE_CAPS: [f64; 3] = [30.0, 60.0, 120.0];

/// The environment with this name, any case.
pub fn environment_named(name: &str) -> Option<&'static Environment> {
    ENVIRONMENTS.iter().find(|e| e.name.eq_ignore_ascii_case(name.trim()))
}

/// The environment whose gravity is exactly `g`, if any.
pub fn environment_with_gravity(g: f64) -> Option<&'static Environment> {
    ENVIRONMENTS.iter().find(|e| e.gravity == g)
}

/// A gravity given by a user: a positive finite number in m/s², or an environment name.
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

/// The environments' names in lower case, comma-separated (for messages).
pub(crate) fn environment_list() -> String {
    ENVIRONMENTS.iter().map(|e| e.name.to_lowercase()).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_case_insensitive() {
        assert_eq!(parse_gravity("EARTH").unwrap(), 9.81);
        assert_eq!(parse_gravity("g2.5").unwrap(), 2.5);
        assert_eq!(parse_gravity("3.71").unwrap(), 3.71);
        assert!(parse_gravity("pluto").is_err());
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
}
