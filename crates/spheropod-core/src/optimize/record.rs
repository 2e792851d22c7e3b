//! One finished trial as plain data: the outcome of [`crate::optimize::run_trial`], built once
//! when the trial ends. The study's store maps it to rows; the analyses read it.
//!
//! The analyses work on `&[TrialRecord]`, never on a database, so they test on synthetic
//! records.

use crate::model::constants::N_SPHERES;
use crate::model::design::N_PARAMS;
use crate::sim::{LossTerms, Metrics, SurvivorCriteria, Verdict};
use serde::{Deserialize, Serialize};

/// How a trial ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TrialStatus {
    /// The trial ran to the end and its final design was evaluated.
    Done,
    /// The trial ended with a non-finite loss or a panic; the reason says which.
    Failed(String),
}

/// One finished trial of the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Environment name as in SPEC 10 (`Titan`, ..., `Earth`), or a custom name.
    pub environment: String,
    /// Gravity `g`, m/s².
    pub gravity: f64,
    /// Force cap `a_max`, N/kg.
    pub force_cap: f64,
    /// Seed index within (environment, force cap), from 0.
    pub seed: u64,
    /// The method: `adam`, `sgd`, `random`, `cmaes` or `multistart`.
    pub optimizer: String,
    /// Iterations `K` (Adam, SGD: the iterations run, `floor(budget / gradient_cost)` under a
    /// budget; the other methods: the configuration's `iters`).
    pub iters: usize,
    /// Horizon `T` (control steps).
    pub steps: usize,
    /// How the trial ended.
    pub status: TrialStatus,
    /// The starting raw design `u`.
    pub initial_raw: [f64; N_PARAMS],
    /// The final raw design `u`.
    pub design_raw: [f64; N_PARAMS],
    /// The final physical design `theta`.
    pub design_theta: [f64; N_PARAMS],
    /// Masses of the final design (body, FL, FR, BL, BR), kg.
    pub masses: [f64; N_SPHERES],
    /// The mass budget `M` the masses share out, kg (the trial's `total_mass`: SPEC's 12 in a
    /// record written before it was a setting).
    #[serde(default = "crate::sim::spec_total_mass")]
    pub total_mass: f64,
    /// The final design's loss.
    pub final_loss: f64,
    /// The final design's loss terms.
    pub terms: LossTerms<f64>,
    /// The final design's trajectory metrics.
    pub metrics: Metrics,
    /// Whether the final design survives (SPEC 10, with the study's thresholds).
    pub survivor: bool,
    /// The loss at each iteration `k = 0..K-1` (before that iteration's update).
    pub loss_curve: Vec<f64>,
    /// `dL/du` at the first iteration.
    pub first_grad_raw: [f64; N_PARAMS],
    /// `dL/dtheta` at the first iteration (the gradient map of SPEC 10).
    pub first_grad_theta: [f64; N_PARAMS],
    /// Updates skipped for a non-finite gradient.
    pub skipped_updates: usize,
    /// Wall time of the trial, s.
    pub seconds: f64,
    /// Which design the final evaluation is at: `last` (Adam's or SGD's last iterate) or
    /// `best` (the best design the method evaluated).
    pub final_design: String,
    /// Designs the method evaluated forward only (the final evaluation not counted).
    pub forward_calls: usize,
    /// Designs the method evaluated with loss and gradient.
    pub gradient_calls: usize,
    /// The budget spent, forward-pass equivalents (`forward_calls + gradient_cost · gradient_calls`).
    pub budget_spent: f64,
    /// CPU time of the trial's thread, s.
    pub cpu_seconds: f64,
    /// The best-so-far curve: `(forward-pass equivalents spent, best loss so far)` at every
    /// improvement.
    pub best_curve: Vec<(f64, f64)>,
}

/// The survivor verdict of a trial (SPEC 10): a failed trial never survives, its one reason
/// being its failure; a finished trial is judged by `criteria` on its final trajectory. The one
/// place that decides; [`TrialRecord::survivor`] is this verdict under the study's thresholds.
pub fn verdict(status: &TrialStatus, criteria: &SurvivorCriteria, d_x: f64, metrics: &Metrics) -> Verdict {
    match status {
        TrialStatus::Done => criteria.judge(d_x, metrics),
        TrialStatus::Failed(why) => Verdict { survivor: false, reasons: vec![format!("trial failed: {why}")] },
    }
}

impl TrialRecord {
    /// The record's survivor verdict under `criteria` (see [`verdict`]).
    pub fn verdict(&self, criteria: &SurvivorCriteria) -> Verdict {
        verdict(&self.status, criteria, self.d_x(), &self.metrics)
    }
    /// Whether the record survives under `criteria`.
    pub fn survives(&self, criteria: &SurvivorCriteria) -> bool {
        self.verdict(criteria).survivor
    }
    /// The final design's displacement `d_x`, m.
    pub fn d_x(&self) -> f64 {
        self.terms.d_x
    }
    /// Body mass fraction `m_b / M`, of the trial's budget `M`.
    pub fn body_mass_fraction(&self) -> f64 {
        self.masses[0] / self.total_mass
    }
}
