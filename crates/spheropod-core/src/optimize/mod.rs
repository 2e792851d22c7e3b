//! Co-optimisation of one design (SPEC 9): the methods, the exploration noise, each trial's
//! seeded generator, and the trial loop.
//!
//! - [`problem`]: the batch evaluator every method's evaluations go through ([`Problem`],
//!   today [`SimProblem`]), and the budget's currency ([`Cost`], forward-pass equivalents).
//! - [`method`]: the ask/tell [`Method`] trait and [`drive`], which runs a method within its
//!   budget, keeps the best design evaluated and the best-so-far curve.
//! - [`descent`] (Adam and SGD with SPEC 9's noise), [`random`], [`cmaes`], [`multistart`]:
//!   the methods.
//! - [`optimizer`]: [`Adam`] (the default) and the paper's [`Sgd`], as small structs behind the
//!   [`Optimizer`] trait, which asks only for the gradient.
//! - [`noise`]: the linearly decaying exploration noise `sigma_k`.
//! - [`seed`]: the stable hash from a trial's identity to its generator.
//! - [`trial`]: [`run_trial`], with an observer hook for progress and cancellation.
//! - [`record`]: a trial's outcome ([`TrialRecord`]), which the study stores.

pub mod cmaes;
pub mod descent;
pub mod lockstep;
pub mod method;
pub mod multistart;
pub mod noise;
pub mod optimizer;
pub mod problem;
pub mod random;
pub mod record;
pub mod seed;
pub mod trial;

pub use noise::NoiseSchedule;
pub use method::{drive, Ask, Method, Outcome, Step, Tell};
pub use optimizer::{clip_norm, Adam, FinalDesign, Optimizer, OptimizerKind, Sgd, UnknownName};
pub use problem::{Calls, Cost, FnProblem, Point, Problem, SimProblem};
pub use record::{TrialRecord, TrialStatus};
pub use trial::{run_trial, Cancelled, Iteration, TrialObserver, TrialSettings, TrialSpec, Unobserved};
