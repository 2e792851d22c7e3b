//! Co-optimisation of one design (SPEC 9): the methods, the exploration noise, each trial's
//! seeded generator, and the trial loop.
//!
//! - [`problem`]: the batch evaluator every method's evaluations go through ([`Problem`],
//!   today [`SimProblem`]), and the budget's currency ([`Cost`], forward-pass equivalents).
//! - [`method`]: the ask/tell [`Method`] trait and [`drive`], which runs a method within its
//!   budget, counts its calls, keeps the best design evaluated and the best-so-far curve.
//! - [`start`]: SPEC 9's start distribution; [`cpu`]: the thread's CPU clock.
//! - [`descent`] (Adam and SGD with SPEC 9's noise), [`random`], [`cmaes`], [`multistart`]:
//!   the methods.
//! - [`optimizer`]: [`Adam`] (the default) and the paper's [`Sgd`], as small structs behind the
//!   [`Optimizer`] trait, which asks only for the gradient.
//! - [`noise`]: the linearly decaying exploration noise `sigma_k`.
//! - [`seed`]: the stable hash from a trial's identity to its generator.
//! - [`trial`]: [`run_trial`], with an observer hook for progress and cancellation.
//!
//! The layers: the methods and `lockstep` use [`method`], [`problem`] and the modules below
//! them, never [`trial`], which builds and runs them.
//!
//! Any [`Method`] runs on any [`Problem`] through [`drive`]: here random search on a
//! [`SimProblem`] (the simulator over one scenario) within a budget of 16 forward passes.
//!
//! ```
//! use rand::SeedableRng;
//! use spheropod_core::optimize::random::RandomSearch;
//! use spheropod_core::optimize::{drive, Cost, Outcome, Problem, SimProblem};
//! use spheropod_core::{Design, Scenario};
//! use std::ops::ControlFlow;
//!
//! let mut problem = SimProblem::new(Scenario::with_steps(3.71, 60.0, 20));
//! let start = Design::centre().raw;
//! let mut method = RandomSearch::new(start, 16, rand_chacha::ChaCha8Rng::seed_from_u64(7));
//! let mut outcome = Outcome::default();
//! drive(&mut method, &mut problem, &Cost::measured(), 16.0, &mut |_| ControlFlow::Continue(()), &mut outcome).unwrap();
//! let (best, _design) = outcome.best.unwrap();
//! assert!(best <= outcome.losses[0], "the start is among the designs evaluated");
//! assert_eq!(problem.calls().forward, 16);
//! ```
//! - [`record`]: a trial's outcome ([`TrialRecord`]), which the study stores.

pub mod cmaes;
pub mod cpu;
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
pub mod start;
pub mod trial;

pub use method::{drive, Ask, Cancelled, Method, Outcome, Step, Tell};
pub use noise::NoiseSchedule;
pub use optimizer::{clip_norm, Adam, FinalDesign, Optimizer, OptimizerKind, Sgd, UnknownName};
pub use problem::{Calls, Cost, FnProblem, Point, Problem, SimProblem};
pub use record::{TrialRecord, TrialStatus};
pub use trial::{run_trial, Iteration, SettingError, TrialObserver, TrialSettings, TrialSpec, Unobserved};
