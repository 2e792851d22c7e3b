//! What a simulation reports, under either model: an [`Evaluation`] of a design and the
//! [`Gradient`] of its loss.

use crate::model::constants::N_SPHERES;
use crate::model::design::{N_PARAMS, PARAM_NAMES};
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

impl Evaluation {
    /// Every number it reports, each with its name in words: the loss, its terms, the masses
    /// (for [`first_non_finite`]).
    pub fn numbers(&self) -> impl Iterator<Item = (String, f64)> + '_ {
        std::iter::once(("the loss".to_string(), self.loss))
            .chain(self.terms.numbers())
            .chain(self.masses.iter().enumerate().map(|(j, &m)| (format!("mass {j}"), m)))
    }
}

impl LossTerms<f64> {
    /// The five terms, each with its name in words (`the loss's term d_x`).
    pub fn numbers(&self) -> impl Iterator<Item = (String, f64)> {
        [("d_x", self.d_x), ("z_bar", self.z_bar), ("e_b2", self.e_b2), ("vz2", self.vz2), ("E", self.energy)]
            .into_iter()
            .map(|(name, v)| (format!("the loss's term {name}"), v))
    }
}

/// The first of `numbers` that is not finite, in words (`the loss is NaN`, `dL/du[4] (r_b) is
/// -inf`), if any. Both front ends refuse a run with one (issue 35: a world inside the bounds
/// can make the explicit step unstable, and a NaN or an infinity had been printed, as `NaN`
/// or JSON's `null`, with exit 0).
pub fn first_non_finite(numbers: impl IntoIterator<Item = (String, f64)>) -> Option<String> {
    numbers.into_iter().find(|(_, v)| !v.is_finite()).map(|(name, v)| format!("{name} is {}", crate::number::short(v)))
}

/// The refusal of design `k`'s run, whose number `what` ([`first_non_finite`]) is not
/// finite; each front end adds what it does not give.
pub fn unstable_run(k: usize, what: &str) -> String {
    format!(
        "design {k}: {what}: the explicit step is unstable for this design in this world (docs/MODEL.md §16), so none of the \
         run's numbers can be trusted"
    )
}

/// The gradient of the loss.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gradient {
    /// `dL/du`, over the raw vector the optimiser moves.
    pub raw: [f64; N_PARAMS],
    /// `dL/dtheta`, over the physical design (`raw_j = theta_j · dtheta_j/du_j`).
    pub theta: [f64; N_PARAMS],
}

impl Gradient {
    /// Both gradients' entries, each with its name (`dL/du[4] (r_b)`, `dL/dtheta[4] (r_b)`).
    pub fn numbers(&self) -> impl Iterator<Item = (String, f64)> + '_ {
        let raw = self.raw.iter().enumerate().map(|(j, &v)| (format!("dL/du[{j}] ({})", PARAM_NAMES[j]), v));
        raw.chain(self.theta.iter().enumerate().map(|(j, &v)| (format!("dL/dtheta[{j}] ({})", PARAM_NAMES[j]), v)))
    }
}
