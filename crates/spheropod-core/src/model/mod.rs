//! The robot and its world, as numbers: SPEC 1–5 constants, the design vector and its
//! reparameterisation, the mass model, and the gravity environments of the study.
//!
//! See docs/MODEL.md §1–§5 and §10.1.

pub mod constants;
pub mod design;
pub mod design_file;
pub mod environment;
pub mod mass;

pub use design::{Design, DesignError, N_PARAMS, PARAM_NAMES};
pub use environment::{Environment, ENVIRONMENTS, FORCE_CAPS};
