//! # spheropod-core
//!
//! The numbers of spheropod, with no storage, plotting or command-line dependencies: the
//! five-sphere robot model, its differentiable simulator with the exact reverse pass (scalar,
//! and in SIMD lanes), and the optimisers of one co-design trial. Section numbers ("SPEC n")
//! follow docs/MODEL.md.
//!
//! - [`model`]: constants, the design vector and its reparameterisation, the mass model,
//!   the environments (SPEC 1–3, 10).
//! - [`sim`]: the differentiable simulator and its exact reverse pass (SPEC 4–8), scalar and in
//!   SIMD lanes ([`simd`]).
//! - [`optimize`]: one trial of co-optimisation: Adam or the paper's SGD (SPEC 9), random
//!   search, CMA-ES or multi-start Adam, behind one ask/tell trait and a batch problem.
//! - [`files`]: inputs read with a size limit, outputs written atomically.
//! - [`limits`]: the bounds on every count, size and physical input, and their checks.
//! - [`parse`]: the text of every setting, read and checked (the command line's value parsers).
//! - [`number`]: how a message writes a number (short and exact) and a user's text.
//! - [`math`]: the small vector algebra the simulator is written in.
//!
//! The few types a caller needs are re-exported here:
//!
//! ```
//! use spheropod_core::{run_trial, OptimizerKind, TrialSettings, TrialSpec, TrialStatus, Unobserved};
//!
//! // One short trial of Adam on the Moon at 60 N/kg: 3 iterations over 30 control steps.
//! let spec = TrialSpec { environment: "Moon".into(), gravity: 1.62, force_cap: 60.0, seed: 0 };
//! let settings = TrialSettings { iters: 3, steps: 30, ..TrialSettings::spec(OptimizerKind::Adam) };
//! let record = run_trial(&spec, &settings, &mut Unobserved).unwrap();
//! assert_eq!(record.status, TrialStatus::Done);
//! assert_eq!(record.loss_curve.len(), 3);
//! ```
#![warn(missing_docs)]

pub mod files;
pub mod limits;
pub mod math;
pub mod model;
pub mod number;
pub mod optimize;
pub mod parse;
pub mod sim;
pub mod simd;

pub use model::{Design, DesignError, ModelError};
pub use optimize::{
    drive, run_trial, Method, OptimizerKind, Problem, SimProblem, TrialObserver, TrialRecord, TrialSettings, TrialSpec, TrialStatus,
    Unobserved,
};
pub use sim::{Engine, Evaluation, Gradient, Scenario, ScenarioError, SurvivorCriteria};
