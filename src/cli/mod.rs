//! Command handlers of the `spheropod` binary, one file per command family.

pub mod league;
pub mod report;
pub mod simulate;
pub mod study;

use std::fmt;

/// A failure to report to the user: one line, exit code 2.
#[derive(Debug)]
pub struct Failure(pub String);

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl From<String> for Failure {
    fn from(s: String) -> Self {
        Failure(s.replace('\n', " "))
    }
}

impl From<&str> for Failure {
    fn from(s: &str) -> Self {
        Failure(s.to_string())
    }
}

/// The result of a command handler.
pub type CliResult = Result<(), Failure>;

/// clap parser for a gravity: a positive number in m/s² or an environment name of SPEC 10.
pub fn parse_gravity(text: &str) -> Result<f64, String> {
    spheropod::model::environment::parse_gravity(text)
}

/// clap parser for a force cap: a positive finite number of N/kg.
pub fn parse_force_cap(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(a) if a.is_finite() && a > 0.0 => Ok(a),
        Ok(a) => Err(format!("force cap must be a positive finite number of N/kg, got {a}")),
        Err(_) => Err(format!("force cap must be a number of N/kg, got '{text}'")),
    }
}

/// clap parser for a friction regularisation time: at least h/2 (the explicit step's stability).
pub fn parse_friction_time(text: &str) -> Result<f64, String> {
    let t = text.trim().parse::<f64>().map_err(|_| format!("friction time must be a number of seconds, got '{text}'"))?;
    spheropod::sim::check_friction_time(t).map_err(|e| format!("friction time {e}"))?;
    Ok(t)
}

/// clap parser for a positive whole number (steps, iterations, stride).
pub fn parse_positive(text: &str) -> Result<usize, String> {
    match text.trim().parse::<i64>() {
        Ok(n) if n >= 1 => Ok(n as usize),
        Ok(n) => Err(format!("must be at least 1, got {n}")),
        Err(_) => Err(format!("must be a whole number, got '{text}'")),
    }
}
