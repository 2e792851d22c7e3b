//! The differentiable five-sphere simulator (SPEC 4–8).
//!
//! - [`robot`]: the physical robot a design describes (radii, masses, stance, gait).
//! - [`substep`]: one semi-implicit Euler substep — CPG targets, PD actuators under the force
//!   cap, ground contact — written once, generic over the scalar.
//! - [`rollout`]: the forward pass over all substeps, accumulating the loss and the metrics.
//! - [`adjoint`]: the hand-written reverse pass, giving the exact gradient `dL/du`.
//! - [`loss`], [`metrics`], [`trajectory`]: what a rollout reports.

pub mod adjoint;
pub mod loss;
pub mod metrics;
pub mod robot;
pub mod rollout;
pub mod substep;
pub mod trajectory;

pub use adjoint::{evaluate_with_gradient, loss_and_gradient, Gradient};
pub use loss::LossTerms;
pub use metrics::{Metrics, SurvivorCriteria, Verdict};
pub use robot::Robot;
pub use rollout::{evaluate, Evaluation};

use serde::{Deserialize, Serialize};

/// The conditions a design is simulated in: gravity, force cap and horizon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// Gravity magnitude `g`, m/s².
    pub gravity: f64,
    /// Force cap `a_max`, N/kg.
    pub force_cap: f64,
    /// Control steps `T` (each of 4 substeps).
    pub steps: usize,
}

impl Scenario {
    /// A scenario at the full horizon `T = 2000`.
    pub fn new(gravity: f64, force_cap: f64) -> Self {
        Self { gravity, force_cap, steps: crate::model::constants::STEPS }
    }
    /// The number of substeps `S = 4·T`.
    pub fn substeps(&self) -> usize {
        self.steps * crate::model::constants::SUBSTEPS_PER_STEP
    }
    /// Check that gravity and force cap are positive and finite and the horizon is non-empty.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.gravity.is_finite() && self.gravity > 0.0) {
            return Err(format!("gravity must be positive and finite, got {}", self.gravity));
        }
        if !(self.force_cap.is_finite() && self.force_cap > 0.0) {
            return Err(format!("force cap must be positive and finite, got {}", self.force_cap));
        }
        if self.steps == 0 {
            return Err("steps must be at least 1".into());
        }
        Ok(())
    }
}
