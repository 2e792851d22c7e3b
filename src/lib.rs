//! # spheropod
//!
//! Differentiable co-design of small, mass-limited five-sphere legged robots across planetary
//! gravity: the system of "Differentiable Co-Optimization of Mass-Limited Legged Robots Across
//! Variable Gravity", made exact by the specification stated in docs/MODEL.md (whose
//! section numbers the "SPEC n" references below follow).
//!
//! The modules follow the pipeline; the first three (and [`files`], [`limits`], [`parse`], [`number`],
//! [`math`], [`simd`]) are the crate `spheropod-core`, re-exported:
//!
//! - [`model`]: constants, the design vector and its reparameterisation, the mass model,
//!   the environments (SPEC 1–3, 10).
//! - [`sim`]: the differentiable simulator and its exact reverse pass (SPEC 4–8), scalar and in
//!   SIMD lanes ([`simd`]).
//! - [`optimize`]: one trial of co-optimisation: Adam or the paper's SGD (SPEC 9), random
//!   search, CMA-ES or multi-start Adam, behind one ask/tell trait and a batch problem.
//! - [`study`]: the 900-trial study, its SQLite store, resumable and shardable (SPEC 10).
//! - [`analysis`]: survivors, mass fractions, vestigial legs, contact loads, gaits, gradient map.
//! - [`report`]: figures, tables, the HTML page and animations (SPEC 11–12).
//! - [`league`]: every optimisation method on the same starts and budget, a table and a figure.
//! - [`terrain`]: one study per slope and ground, compared in heat maps.
//! - [`parallel`]: many designs over all cores, in lane batches.
//! - [`cli`]: the command line, which the binary and the Python package run.
//! - [`arguments`]: the Python package's arguments, read by the command line's parsers and checked.
//! - [`files`]: inputs read with a size limit, outputs written atomically.
//! - [`limits`]: the bounds on every count, size and physical input, and their checks.
//! - [`parse`]: the text of every setting, read and checked (the command line's value parsers).
//! - [`number`]: how a message writes a number: short and exact.
#![warn(missing_docs)]

pub mod analysis;
pub mod arguments;
pub mod cli;
pub mod league;
pub mod parallel;
pub mod report;
pub mod study;
pub mod terrain;

/// The numbers live in the core crate ([`spheropod_core`]); they are re-exported here so that
/// `spheropod::sim::...` and `spheropod::model::...` name the same items.
pub use spheropod_core::{files, limits, math, model, number, optimize, parse, sim, simd};

pub use report::{write_report, ReportError, ReportInput};
pub use spheropod_core::{Design, Engine, Evaluation, OptimizerKind, Scenario, SurvivorCriteria, TrialRecord, TrialSettings, TrialSpec};
pub use study::{run_study, ConfigError, Overrides, RunOptions, Store, StoreError, StudyConfig};
