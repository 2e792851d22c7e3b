//! The robot and its world, as numbers: SPEC 1–5 constants, the design vector and its
//! reparameterisation, the legs' clearance at their foot targets, the mass model, and the gravity environments of the study.
//!
//! See docs/MODEL.md §1–§5 and §10.1.

pub mod clearance;
pub mod constants;
pub mod design;
pub mod design_file;
pub mod environment;
pub mod mass;

pub use design::{Bounds, BoundsError, Design, DesignError, Interval, N_PARAMS, PARAM_NAMES};
pub use design_file::DesignFileProblem;

use std::path::PathBuf;

/// Why a model input (a gravity, a design, a design file) was refused: the model layer's one
/// error type. Every message is one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A gravity given by name that is no named environment (SPEC 10's nine, the destinations)
    /// and no number.
    #[error("unknown environment '{}' (use a number in m/s² or one of: {})", crate::number::shown(&.name.escape_debug().to_string()), environment::environment_list())]
    UnknownEnvironment {
        /// The text given.
        name: String,
    },
    /// A gravity above [`crate::limits::MAX_GRAVITY`].
    #[error("gravity must be at most {} m/s² (the simulator has no finite result far beyond), got {}", crate::number::short(*.max), crate::number::shown(.text))]
    GravityTooHigh {
        /// The text given (trimmed).
        text: String,
        /// The limit, m/s².
        max: f64,
    },
    /// A gravity that is not a positive finite number.
    #[error("gravity must be a positive finite number of m/s², got {}", crate::number::short(*.value))]
    GravityNotPositive {
        /// The value given.
        value: f64,
    },
    /// A design that is not acceptable.
    #[error(transparent)]
    Design(#[from] DesignError),
    /// A design file that could not be read.
    #[error(transparent)]
    File(#[from] crate::files::FileError),
    /// The text of a design file that does not hold designs.
    #[error(transparent)]
    DesignText(#[from] DesignFileProblem),
    /// A design file whose text does not hold designs.
    #[error("{}: {problem}", .path.display())]
    DesignFile {
        /// The file.
        path: PathBuf,
        /// What is wrong in it.
        problem: DesignFileProblem,
    },
}
pub use environment::{Environment, DESTINATIONS, ENVIRONMENTS, FORCE_CAPS};
