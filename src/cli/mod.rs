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

impl From<spheropod::study::StoreError> for Failure {
    /// The store's one-line message, with the hint of the flag to change where there is one.
    fn from(e: spheropod::study::StoreError) -> Self {
        use spheropod::study::StoreError::*;
        let hint = match &e {
            Locked(_) => "; wait for it to finish or use another --db",
            ConfigMismatch { .. } => " (use another --db, or the store's configuration)",
            ShardMismatch { .. } => " (use the same --shard, or another --db)",
            _ => "",
        };
        Failure(format!("{e}{hint}").replace('\n', " "))
    }
}

/// Every layer's error becomes its one-line message.
macro_rules! failure_from {
    ($($t:ty),*) => {$(
        impl From<$t> for Failure {
            fn from(e: $t) -> Self {
                Failure(e.to_string().replace('\n', " "))
            }
        }
    )*};
}

failure_from!(
    spheropod::files::FileError,
    spheropod::model::ModelError,
    spheropod::sim::ScenarioError,
    spheropod::study::config::ConfigError,
    spheropod::report::ReportError
);

/// The result of a command handler.
pub type CliResult = Result<(), Failure>;

/// clap parser for a gravity: a positive number in m/s² or an environment name of SPEC 10.
pub(crate) fn parse_gravity(text: &str) -> Result<f64, String> {
    spheropod::model::environment::parse_gravity(text).map_err(|e| e.to_string())
}

/// clap parser for a force cap: a positive finite number of N/kg, at most
/// [`MAX_FORCE_CAP`](spheropod::limits::MAX_FORCE_CAP).
pub(crate) fn parse_force_cap(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(a) if a.is_finite() && a > 0.0 && a <= spheropod::limits::MAX_FORCE_CAP => Ok(a),
        Ok(a) if a > spheropod::limits::MAX_FORCE_CAP => {
            Err(format!("force cap must be at most {} N/kg, got {}", spheropod::limits::MAX_FORCE_CAP, text.trim()))
        }
        Ok(a) => Err(format!("force cap must be a positive finite number of N/kg, got {a}")),
        Err(_) => Err(format!("force cap must be a number of N/kg, got '{text}'")),
    }
}

/// clap parser for a friction regularisation time: at least h/2 (the explicit step's stability).
pub(crate) fn parse_friction_time(text: &str) -> Result<f64, String> {
    let t = text.trim().parse::<f64>().map_err(|_| format!("friction time must be a number of seconds, got '{text}'"))?;
    spheropod::sim::check_friction_time(t).map_err(|e| format!("friction time {e}"))?;
    Ok(t)
}

/// clap parser for a whole number from 1 to `MAX` (steps, iterations, seeds, jobs, stride).
pub(crate) fn parse_positive_at_most<const MAX: usize>(text: &str) -> Result<usize, String> {
    let t = text.trim();
    match t.parse::<u128>() {
        Ok(n) if n >= 1 && n <= MAX as u128 => Ok(n as usize),
        Ok(0) => Err("must be at least 1, got 0".into()),
        Ok(n) => Err(format!("must be at most {MAX}, got {n}")),
        Err(_) if t.starts_with('-') && t[1..].chars().all(|c| c.is_ascii_digit()) && t.len() > 1 => {
            Err(format!("must be at least 1, got {t}"))
        }
        Err(_) if !t.is_empty() && t.chars().all(|c| c.is_ascii_digit()) => Err(format!("must be at most {MAX}, got {t}")),
        Err(_) => Err(format!("must be a whole number, got '{text}'")),
    }
}

/// Control steps `T`: 1 to [`MAX_STEPS`](spheropod::limits::MAX_STEPS).
pub(crate) fn parse_steps(text: &str) -> Result<usize, String> {
    parse_positive_at_most::<{ spheropod::limits::MAX_STEPS }>(text)
}

/// Iterations `K`: 1 to [`MAX_ITERS`](spheropod::limits::MAX_ITERS).
pub(crate) fn parse_iters(text: &str) -> Result<usize, String> {
    parse_positive_at_most::<{ spheropod::limits::MAX_ITERS }>(text)
}

/// Seeds per environment and force cap: 1 to [`MAX_SEEDS`](spheropod::limits::MAX_SEEDS).
pub(crate) fn parse_seeds(text: &str) -> Result<usize, String> {
    parse_positive_at_most::<{ spheropod::limits::MAX_SEEDS }>(text)
}

/// Worker threads: 1 to [`MAX_JOBS`](spheropod::limits::MAX_JOBS).
pub(crate) fn parse_jobs(text: &str) -> Result<usize, String> {
    parse_positive_at_most::<{ spheropod::limits::MAX_JOBS }>(text)
}

/// A trajectory's stride in substeps: 1 to the substeps of the longest rollout.
pub(crate) fn parse_stride(text: &str) -> Result<usize, String> {
    parse_positive_at_most::<{ 4 * spheropod::limits::MAX_STEPS }>(text)
}
