//! What a simulation reports, under either model: an [`Evaluation`] of a design and the
//! [`Gradient`] of its loss.

use crate::model::constants::N_SPHERES;
use crate::model::design::N_PARAMS;
use crate::sim::loss::{LossTerms, LossWeights};
use crate::sim::metrics::Metrics;
use serde::{Deserialize, Serialize};

/// What one forward evaluation of a design reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The loss `L`.
    pub loss: f64,
    /// Its five terms.
    pub terms: LossTerms<f64>,
    /// Trajectory metrics.
    pub metrics: Metrics,
    /// Masses in sphere order (body, FL, FR, BL, BR), kg.
    pub masses: [f64; N_SPHERES],
}

impl Evaluation {
    /// The evaluation of a robot of these masses from its rollout's loss terms and metrics,
    /// its loss weighed by `weights` (its scenario's, `Scenario::loss_weights`).
    pub fn of(masses: [f64; N_SPHERES], terms: LossTerms<f64>, metrics: Metrics, weights: &LossWeights) -> Self {
        Self { loss: terms.loss(weights), terms, metrics, masses }
    }
}

/// The gradient of the loss.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gradient {
    /// `dL/du`, over the raw vector the optimiser moves.
    pub raw: [f64; N_PARAMS],
    /// `dL/dtheta`, over the physical design (`raw_j = theta_j · dtheta_j/du_j`).
    pub theta: [f64; N_PARAMS],
}
