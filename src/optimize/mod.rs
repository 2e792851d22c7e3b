//! Co-optimisation of one design (SPEC 9): the two optimisers, the exploration noise, each
//! trial's seeded generator, and the trial loop.
//!
//! - [`optimizer`]: [`Adam`] (the default) and the paper's [`Sgd`], as small structs behind the
//!   [`Optimizer`] trait, which asks only for the gradient.
//! - [`noise`]: the linearly decaying exploration noise `sigma_k`.
//! - [`seed`]: the stable hash from a trial's identity to its generator.
//! - [`trial`]: [`run_trial`], with an observer hook for progress and cancellation.

pub mod noise;
pub mod optimizer;
pub mod seed;
pub mod trial;

pub use noise::NoiseSchedule;
pub use optimizer::{clip_norm, Adam, Optimizer, OptimizerKind, Sgd};
pub use trial::{run_trial, Cancelled, Iteration, TrialObserver, TrialSettings, TrialSpec, Unobserved};
