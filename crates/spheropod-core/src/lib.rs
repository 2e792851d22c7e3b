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
//! - [`limits`]: the bounds on every count, size and physical input.
//! - [`math`]: the small vector algebra the simulator is written in.
#![warn(missing_docs)]

pub mod files;
pub mod limits;
pub mod math;
pub mod model;
pub mod optimize;
pub mod sim;
pub mod simd;
