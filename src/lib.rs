//! # spheropod
//!
//! Differentiable co-design of small, mass-limited five-sphere legged robots across planetary
//! gravity: the system of "Differentiable Co-Optimization of Mass-Limited Legged Robots Across
//! Variable Gravity", made exact by `SPEC.md`.
//!
//! The modules follow the pipeline:
//!
//! - [`model`]: constants, the design vector and its reparameterisation, the mass model,
//!   the environments (SPEC 1–3, 10).
//! - [`sim`]: the differentiable simulator and its exact reverse pass (SPEC 4–8).
#![warn(missing_docs)]

pub mod math;
pub mod model;
pub mod sim;
