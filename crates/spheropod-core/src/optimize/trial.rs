//! One trial of SPEC 9: a seeded start, a method run within its budget (for Adam and SGD,
//! `K` iterations of loss and gradient, update, exploration noise), and one last evaluation of
//! the final design: the method's best evaluated design, or Adam's or SGD's last iterate.
//!
//! [`run_trial`] is single-threaded and depends only on its [`TrialSpec`] and
//! [`TrialSettings`], so a trial's numbers are bit-identical whatever runs beside it. A panic
//! inside the trial is caught and the trial is returned as failed with its reason.

use crate::model::constants::N_SPHERES;
use crate::model::design::{N_MORPHOLOGY, N_PARAMS};
use crate::model::Design;
use crate::optimize::cmaes::Cmaes;
use crate::optimize::cpu::thread_cpu_seconds;
use crate::optimize::descent::Descent;
use crate::optimize::method::{drive, Cancelled, Method, Outcome, Step};
use crate::optimize::multistart::{MultiStart, MultiStartParams};
use crate::optimize::noise::NoiseSchedule;
use crate::optimize::optimizer::{FinalDesign, OptimizerKind};
use crate::optimize::problem::{Calls, Cost, Point, Problem, SimProblem};
use crate::optimize::random::RandomSearch;
use crate::optimize::record::{verdict, TrialRecord, TrialStatus};
use crate::optimize::seed::TrialSeed;
use crate::optimize::start::initial_raw;
use crate::sim::{Gradient, LossTerms, Metrics, Scenario, SurvivorCriteria};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

/// Which trial: the environment, the force cap and the seed index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSpec {
    /// Environment name (`Titan`, ..., `Earth`, or a custom name).
    pub environment: String,
    /// Gravity `g`, m/s².
    pub gravity: f64,
    /// Force cap `a_max`, N/kg.
    pub force_cap: f64,
    /// Seed index within (environment, force cap), from 0.
    pub seed: u64,
}

/// How every trial of a study is run (SPEC 9). A study configuration embeds it (its keys sit
/// at the top level of the study's TOML, in this order), and a configuration file or the
/// command line's overrides are this same serde view: any key left out keeps its default
/// ([`TrialSettings::default`], the study's), so a new setting is a new field here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrialSettings {
    /// The study seed that, with the trial's identity, seeds its generator (default 0).
    pub study_seed: u64,
    /// The method: `multistart` (the study's default, the league's winner), `adam` (SPEC 9's),
    /// `sgd` (the paper's), `random` or `cmaes`.
    pub optimizer: OptimizerKind,
    /// The budget per trial in forward-pass equivalents (the final evaluation not counted);
    /// `None`: `K` Adam iterations' worth, `iters × gradient_cost`. For Adam and SGD a budget
    /// sets `K = floor(budget / gradient_cost)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget: Option<f64>,
    /// What one loss + gradient costs in forward passes of the trial's model (measured: 4.5
    /// under SPEC's, `Cost::GRADIENT`; `Cost::RIGID_GRADIENT` under the rigid model).
    pub gradient_cost: f64,
    /// Adam's and SGD's final design: their last iterate (the paper's protocol, the default)
    /// or the best design they evaluated. The other methods always end at their best.
    pub final_design: FinalDesign,
    /// The constants of multi-start Adam (used when `optimizer = "multistart"`).
    pub multistart: MultiStartParams,
    /// Iterations `K`.
    pub iters: usize,
    /// Horizon `T` in control steps (SPEC: 2000).
    pub steps: usize,
    /// Exploration noise `sigma_0` (SPEC: 0.1).
    pub noise_sigma_0: f64,
    /// Fraction of `K` over which the noise decays to zero (SPEC: 0.3).
    pub noise_decay_fraction: f64,
    /// Clip the gradient to this Euclidean norm before each update; `None` (the default): off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grad_clip: Option<f64>,
    /// Survivor thresholds of SPEC 10 (a table may give any of them).
    #[serde(deserialize_with = "survivor_over_default")]
    pub survivor: SurvivorCriteria,
    /// Friction regularisation time `tau_f`, s: SPEC's 0.002, and then absent from the
    /// serialised text (a deliberate departure from SPEC; see `Scenario::with_friction_time`).
    #[serde(skip_serializing_if = "crate::sim::is_spec_friction_time")]
    pub friction_time: f64,
    /// The model every trial simulates: SPEC's (the default) or the rigid model (docs/RIGID.md).
    #[serde(skip_serializing_if = "crate::sim::Model::is_spec")]
    pub model: crate::sim::Model,
    /// What drives the legs: SPEC's open-loop CPG (the default, then absent from the
    /// serialised text) or the rigid model's posture controller (docs/RIGID.md §14).
    #[serde(skip_serializing_if = "crate::sim::Controller::is_cpg")]
    pub controller: crate::sim::Controller,
    /// The bounds of the morphology parameters of every trial: SPEC 3's, and then absent from
    /// the serialised text; in the study's TOML a table `[bounds]` of `name = [lo, hi]`, any of
    /// them (the others SPEC's).
    #[serde(skip_serializing_if = "crate::model::Bounds::is_spec")]
    pub bounds: crate::model::Bounds,
    /// Slope angle `alpha` of every trial, degrees: SPEC's 25, and then absent from the
    /// serialised text (so a study of SPEC's world reads and writes as before).
    #[serde(skip_serializing_if = "crate::sim::is_spec_slope_deg")]
    pub slope_deg: f64,
    /// Friction coefficient `mu` of the ground: SPEC's 0.9, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_mu")]
    pub mu: f64,
    /// Total robot mass `M`, kg: SPEC's 12, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_total_mass")]
    pub total_mass: f64,
    /// Body-to-leg density ratio: SPEC's 4.5, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_density_ratio")]
    pub density_ratio: f64,
    /// The legs' PD position gain `Kp`, N/m: SPEC's 1500, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_kp")]
    pub kp: f64,
    /// The legs' PD velocity gain `Kd`, N·s/m: SPEC's 120, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_kd")]
    pub kd: f64,
    /// The reference height `h_ref`, m: SPEC's 0.34, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_h_ref")]
    pub h_ref: f64,
    /// The ground's contact stiffness per unit mass `K_c`, 1/s²: SPEC's `omega_c²`, and then
    /// absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_contact_stiffness")]
    pub contact_stiffness: f64,
    /// The ground's contact damping per unit mass and depth `D_c`, 1/(s·m): SPEC's
    /// `2·omega_c / 0.002 m`, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_contact_damping")]
    pub contact_damping: f64,
    /// The CPG's frequency `f`, Hz: SPEC's 1.5, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_cpg_frequency")]
    pub cpg_frequency: f64,
    /// The loss's weight `lambda_h` of the mean centre-of-mass height: SPEC's 0.3, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_weight_height")]
    pub weight_height: f64,
    /// The loss's weight `lambda_u` of the posture term: SPEC's 0.4, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_weight_posture")]
    pub weight_posture: f64,
    /// The loss's weight `lambda_v` of the vertical body speed: SPEC's 0.10, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_weight_bounce")]
    pub weight_bounce: f64,
    /// The loss's weight `lambda_E` of the actuator power proxy: SPEC's 0.005, and then absent.
    #[serde(skip_serializing_if = "crate::sim::is_spec_weight_energy")]
    pub weight_energy: f64,
}

/// A trial setting out of its range. The message begins with the field's name, as in the
/// study's TOML ([`SettingError::field`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingError {
    /// `study_seed` above its bound.
    #[error("study_seed {0}")]
    StudySeed(crate::limits::SeedError),
    /// `iters` out of its bounds.
    #[error("iters {0}")]
    Iters(crate::limits::CountError),
    /// `steps` out of its bounds.
    #[error("steps {0}")]
    Steps(crate::limits::CountError),
    /// `gradient_cost` not positive and finite.
    #[error("gradient_cost must be a positive number of forward passes, got {}", crate::number::short(*.0))]
    GradientCost(f64),
    /// `budget` out of its bounds.
    #[error("budget {0}")]
    Budget(crate::limits::BudgetError),
    /// A budget below the price of Adam's or SGD's one iteration.
    #[error("budget {} pays for no {optimizer} iteration (one costs gradient_cost = {})", crate::number::short(*.budget), crate::number::short(*.gradient_cost))]
    NoIteration {
        /// The budget.
        budget: f64,
        /// The descent.
        optimizer: OptimizerKind,
        /// The price of one iteration.
        gradient_cost: f64,
    },
    /// A budget that buys Adam or SGD more iterations than [`crate::limits::MAX_ITERS`]
    /// (`K = floor(budget / gradient_cost)`): the store's readers would refuse its rows.
    #[error(
        "budget {} buys {optimizer} {iters} iterations (budget / gradient_cost = {} / {}), more than the iters limit of {max}",
        crate::number::short(*.budget),
        crate::number::short(*.budget),
        crate::number::short(*.gradient_cost)
    )]
    TooManyIterations {
        /// The budget.
        budget: f64,
        /// The descent.
        optimizer: OptimizerKind,
        /// The iterations it buys.
        iters: usize,
        /// The price of one iteration.
        gradient_cost: f64,
        /// The iters limit.
        max: usize,
    },
    /// `noise_sigma_0` negative or not finite.
    #[error("noise_sigma_0 must be a finite number >= 0, got {}", crate::number::short(*.0))]
    NoiseSigma(f64),
    /// `noise_decay_fraction` not positive.
    #[error("noise_decay_fraction must be positive, got {}", crate::number::short(*.0))]
    NoiseDecay(f64),
    /// `grad_clip` not positive.
    #[error("grad_clip {0}")]
    GradClip(crate::limits::PositiveError),
    /// A constant of `[multistart]` out of its range.
    #[error("multistart.{0}")]
    MultiStart(#[from] crate::optimize::multistart::MultiStartParamError),
    /// `friction_time` below `h/2`.
    #[error("friction_time {0}")]
    FrictionTime(#[from] crate::sim::FrictionTimeError),
    /// A survivor threshold that is not finite.
    #[error("{field} must be finite, got {}", crate::number::short(*.value))]
    Survivor {
        /// The threshold, `survivor.min_d_x` say.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A feedback controller (posture, traction) under SPEC's model.
    #[error("controller {} needs model = \"rigid\": SPEC's point-mass body has no orientation to level", .0.name())]
    ControllerNeedsRigid(crate::sim::Controller),
    /// `slope_deg`, `mu`, `total_mass` or `density_ratio` out of its range.
    #[error("{} {}", .0.field.key(), .0)]
    World(#[from] crate::limits::WorldError),
    /// `bounds` refused (the message names `bounds.r_b` say).
    #[error("{0}")]
    Bounds(#[from] crate::model::BoundsError),
}

impl SettingError {
    /// The field, as in the study's TOML (`iters`, `multistart.chains`, `survivor.min_d_x`).
    pub fn field(&self) -> String {
        match self {
            SettingError::StudySeed(_) => "study_seed".into(),
            SettingError::Iters(_) => "iters".into(),
            SettingError::Steps(_) => "steps".into(),
            SettingError::GradientCost(_) => "gradient_cost".into(),
            SettingError::Budget(_) | SettingError::NoIteration { .. } | SettingError::TooManyIterations { .. } => "budget".into(),
            SettingError::NoiseSigma(_) => "noise_sigma_0".into(),
            SettingError::NoiseDecay(_) => "noise_decay_fraction".into(),
            SettingError::GradClip(_) => "grad_clip".into(),
            SettingError::MultiStart(e) => format!("multistart.{}", e.field),
            SettingError::FrictionTime(_) => "friction_time".into(),
            SettingError::Survivor { field, .. } => field.to_string(),
            SettingError::ControllerNeedsRigid(_) => "controller".into(),
            SettingError::World(e) => e.field.key().into(),
            SettingError::Bounds(e) => format!("bounds.{}", e.name),
        }
    }
}

impl Default for TrialSettings {
    /// The study's settings: multi-start Adam with SPEC 9's (`TrialSettings::spec`).
    fn default() -> Self {
        Self::spec(OptimizerKind::Multistart)
    }
}

/// The survivor thresholds a table gives (any of them, numbers each, read in place so that a
/// wrong type is reported at its line), over SPEC 10's.
fn survivor_over_default<'de, D: serde::Deserializer<'de>>(d: D) -> Result<SurvivorCriteria, D::Error> {
    use serde::de::{value::MapDeserializer, Error};
    let given = std::collections::BTreeMap::<String, f64>::deserialize(d)?;
    let defaults = serde_json::to_value(SurvivorCriteria::default()).map_err(D::Error::custom)?;
    let mut all: std::collections::BTreeMap<String, f64> = serde_json::from_value(defaults).map_err(D::Error::custom)?;
    all.extend(given);
    SurvivorCriteria::deserialize(MapDeserializer::<_, serde::de::value::Error>::new(all.into_iter())).map_err(D::Error::custom)
}

impl TrialSettings {
    /// SPEC 9's settings for an optimiser: its default `K`, the full horizon, SPEC noise,
    /// no clipping, study seed 0 and SPEC 10's survivor thresholds.
    pub fn spec(optimizer: OptimizerKind) -> Self {
        Self {
            optimizer,
            iters: optimizer.default_iters(),
            steps: crate::model::constants::STEPS,
            noise_sigma_0: NoiseSchedule::SIGMA_0,
            noise_decay_fraction: NoiseSchedule::DECAY_FRACTION,
            grad_clip: None,
            study_seed: 0,
            survivor: SurvivorCriteria::default(),
            friction_time: crate::model::constants::FRICTION_TIME,
            budget: None,
            gradient_cost: Cost::GRADIENT,
            final_design: FinalDesign::Last,
            multistart: MultiStartParams::default(),
            model: crate::sim::Model::Spec,
            controller: crate::sim::Controller::Cpg,
            bounds: crate::model::Bounds::SPEC,
            slope_deg: crate::sim::spec_slope_deg(),
            mu: crate::sim::spec_mu(),
            total_mass: crate::sim::spec_total_mass(),
            density_ratio: crate::sim::spec_density_ratio(),
            kp: crate::sim::spec_kp(),
            kd: crate::sim::spec_kd(),
            h_ref: crate::sim::spec_h_ref(),
            contact_stiffness: crate::sim::spec_contact_stiffness(),
            contact_damping: crate::sim::spec_contact_damping(),
            cpg_frequency: crate::sim::spec_cpg_frequency(),
            weight_height: crate::sim::spec_weight_height(),
            weight_posture: crate::sim::spec_weight_posture(),
            weight_bounce: crate::sim::spec_weight_bounce(),
            weight_energy: crate::sim::spec_weight_energy(),
        }
    }
    /// [`TrialSettings::spec`] under `model`, with that model's price of a gradient.
    pub fn for_model(optimizer: OptimizerKind, model: crate::sim::Model) -> Self {
        Self { model, gradient_cost: Cost::of(model).gradient, ..Self::spec(optimizer) }
    }
    /// The exploration schedule (over the descent's iterations).
    pub fn noise(&self) -> NoiseSchedule {
        NoiseSchedule { sigma_0: self.noise_sigma_0, decay_fraction: self.noise_decay_fraction, iters: self.descent_iters() }
    }
    /// The price list of the budget.
    pub fn cost(&self) -> Cost {
        Cost { gradient: self.gradient_cost }
    }
    /// Adam's or SGD's iterations: `K`, or as many as the budget pays for.
    pub fn descent_iters(&self) -> usize {
        match self.budget {
            None => self.iters,
            Some(b) => (b / self.gradient_cost + 1e-9).floor() as usize,
        }
    }
    /// The budget per trial, forward-pass equivalents.
    pub fn budget_fpe(&self) -> f64 {
        match self.budget {
            Some(b) => b,
            None => Calls { forward: 0, gradient: self.iters }.fpe(&self.cost()),
        }
    }
    /// The final design actually used: `best` for every method but Adam and SGD.
    pub fn effective_final_design(&self) -> FinalDesign {
        if self.optimizer.is_descent() {
            self.final_design
        } else {
            FinalDesign::Best
        }
    }
    /// Check every setting against its bounds; the error names the field. The study's
    /// configuration, `spheropod optimize` and Python's `optimize` call this.
    pub fn validate(&self) -> Result<(), SettingError> {
        use crate::limits::{check_budget, check_count, check_grad_clip, check_study_seed, MAX_ITERS, MAX_STEPS};
        check_study_seed(self.study_seed).map_err(SettingError::StudySeed)?;
        check_count(self.iters, MAX_ITERS).map_err(SettingError::Iters)?;
        if !(self.gradient_cost.is_finite() && self.gradient_cost > 0.0) {
            return Err(SettingError::GradientCost(self.gradient_cost));
        }
        if let Some(b) = self.budget {
            check_budget(b).map_err(SettingError::Budget)?;
            if self.optimizer.is_descent() && b < self.gradient_cost {
                return Err(SettingError::NoIteration { budget: b, optimizer: self.optimizer, gradient_cost: self.gradient_cost });
            }
            // The iterations a budget buys are bounded like `iters` itself: one bound for the
            // writers and for the readers of the store (which check every row's `iters`).
            if self.optimizer.is_descent() && self.descent_iters() > MAX_ITERS {
                return Err(SettingError::TooManyIterations {
                    budget: b,
                    optimizer: self.optimizer,
                    iters: self.descent_iters(),
                    gradient_cost: self.gradient_cost,
                    max: MAX_ITERS,
                });
            }
        }
        check_count(self.steps, MAX_STEPS).map_err(SettingError::Steps)?;
        if !(self.noise_sigma_0.is_finite() && self.noise_sigma_0 >= 0.0) {
            return Err(SettingError::NoiseSigma(self.noise_sigma_0));
        }
        if !(self.noise_decay_fraction.is_finite() && self.noise_decay_fraction > 0.0) {
            return Err(SettingError::NoiseDecay(self.noise_decay_fraction));
        }
        if let Some(c) = self.grad_clip {
            check_grad_clip(c).map_err(SettingError::GradClip)?;
        }
        self.multistart.validate()?;
        crate::sim::check_friction_time(self.friction_time)?;
        if !self.controller.drives(self.model) {
            return Err(SettingError::ControllerNeedsRigid(self.controller));
        }
        self.bounds.check()?;
        for field in crate::limits::WorldField::ALL {
            field.check(self.world(field))?;
        }
        let s = &self.survivor;
        for (field, value) in [
            ("survivor.min_d_x", s.min_d_x),
            ("survivor.max_body_contact_frac", s.max_body_contact_frac),
            ("survivor.max_body_penetration", s.max_body_penetration),
            ("survivor.max_leg_overlap", s.max_leg_overlap),
        ] {
            if !value.is_finite() {
                return Err(SettingError::Survivor { field, value });
            }
        }
        Ok(())
    }
    crate::limits::world_field_accessors!();
    /// The scenario these settings simulate at one gravity, force cap and horizon: the model,
    /// the controller, the bounds, the friction time and the world (one owner for a trial's
    /// scenario and for a stored trial's re-simulation).
    pub fn scenario_for(&self, gravity: f64, force_cap: f64, steps: usize) -> Scenario {
        self.world_onto(
            Scenario::with_steps(gravity, force_cap, steps)
                .with_friction_time(self.friction_time)
                .with_model(self.model)
                .with_controller(self.controller)
                .with_bounds(self.bounds),
        )
    }
    /// `scenario` in these settings' world (slope, friction coefficient, mass budget).
    pub fn world_onto(&self, scenario: Scenario) -> Scenario {
        crate::limits::WorldField::ALL.into_iter().fold(scenario, |s, f| s.with_world(f, self.world(f)))
    }
    /// The trial's method, from its start and its generator (after the start was drawn).
    pub fn method(&self, start: Point, rng: ChaCha8Rng) -> Box<dyn Method> {
        let budget = self.budget_fpe();
        match self.optimizer {
            OptimizerKind::Adam | OptimizerKind::Sgd => Box::new(Descent::new(
                self.optimizer.build().expect("a descent"),
                start,
                self.descent_iters(),
                self.noise(),
                self.grad_clip,
                rng,
            )),
            OptimizerKind::Random => Box::new(RandomSearch::new(start, (budget + 1e-9).floor() as usize, rng)),
            OptimizerKind::Cmaes => {
                let sd = std::array::from_fn(|j| if j < N_MORPHOLOGY { 0.3 * 3.0 } else { 0.3 * std::f64::consts::TAU });
                Box::new(Cmaes::new(start, sd, Cmaes::generations_for((budget + 1e-9).floor() as usize), rng))
            }
            OptimizerKind::Multistart => Box::new(
                MultiStart::new(start, budget, &self.cost(), self.multistart, rng)
                    .on_slope(crate::model::constants::slope_angle(self.slope_deg))
                    .within(self.bounds),
            ),
        }
    }
}

impl TrialSpec {
    /// The trial's scenario under `settings`.
    pub fn scenario(&self, settings: &TrialSettings) -> Scenario {
        settings.scenario_for(self.gravity, self.force_cap, settings.steps)
    }
    /// The trial's own generator (SPEC 9), from (study seed, environment, force cap, seed) alone.
    pub fn rng(&self, settings: &TrialSettings) -> ChaCha8Rng {
        TrialSeed {
            study_seed: settings.study_seed,
            environment: &self.environment,
            gravity: self.gravity,
            force_cap: self.force_cap,
            seed: self.seed,
        }
        .rng()
    }
}

/// What an observer sees after each iteration (each answered ask of the method).
#[derive(Debug, Clone, Copy)]
pub struct Iteration<'a> {
    /// Iteration index `k`, from 0.
    pub k: usize,
    /// Iterations `K` in all.
    pub iters: usize,
    /// The loss at this iteration, before its update (a batch: its first loss).
    pub loss: f64,
    /// The gradient at this iteration, before its update (`None` if the method asked for
    /// losses only).
    pub gradient: Option<&'a Gradient>,
    /// The best loss evaluated so far.
    pub best: f64,
    /// Whether the update was skipped for a non-finite gradient.
    pub skipped: bool,
    /// The raw design after the update and the noise.
    pub raw: &'a [f64; N_PARAMS],
}

/// A hook called after every iteration (progress bars, cancellation).
pub trait TrialObserver {
    /// Called after iteration `k`; `ControlFlow::Break` cancels the trial.
    fn iteration(&mut self, it: &Iteration<'_>) -> ControlFlow<()>;
}

impl<F: FnMut(&Iteration<'_>) -> ControlFlow<()>> TrialObserver for F {
    fn iteration(&mut self, it: &Iteration<'_>) -> ControlFlow<()> {
        self(it)
    }
}

/// An observer that watches nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Unobserved;

impl TrialObserver for Unobserved {
    fn iteration(&mut self, _: &Iteration<'_>) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// The final design's evaluation, or NaN everywhere for a trial that never reached it.
struct Final {
    masses: [f64; N_SPHERES],
    loss: f64,
    terms: LossTerms<f64>,
    metrics: Metrics,
}

impl Final {
    fn missing() -> Self {
        Final {
            masses: [f64::NAN; N_SPHERES],
            loss: f64::NAN,
            terms: LossTerms { d_x: f64::NAN, z_bar: f64::NAN, e_b2: f64::NAN, vz2: f64::NAN, energy: f64::NAN },
            metrics: Metrics {
                body_contact_frac: f64::NAN,
                body_pen_max: f64::NAN,
                leg_overlap_max: f64::NAN,
                flight_frac: f64::NAN,
                leg_contact_frac: [f64::NAN; 4],
                leg_normal_force_mean: [f64::NAN; 4],
            },
        }
    }
}

/// The progress of a trial so far, kept outside the panic boundary.
struct Progress {
    initial: [f64; N_PARAMS],
    raw: [f64; N_PARAMS],
    outcome: Outcome,
    cpu_started: f64,
}

impl Progress {
    /// The trial's record, built once from its progress, how it ended and its final evaluation.
    fn record(&self, spec: &TrialSpec, settings: &TrialSettings, status: TrialStatus, last: Final, seconds: f64) -> TrialRecord {
        let survivor = verdict(&status, &settings.survivor, last.terms.d_x, &last.metrics).survivor;
        TrialRecord {
            environment: spec.environment.clone(),
            gravity: spec.gravity,
            force_cap: spec.force_cap,
            seed: spec.seed,
            optimizer: settings.optimizer.name().to_string(),
            iters: if settings.optimizer.is_descent() { settings.descent_iters() } else { settings.iters },
            steps: settings.steps,
            status,
            initial_raw: self.initial,
            design_raw: self.raw,
            design_theta: settings.bounds.theta_of(&self.raw),
            masses: last.masses,
            total_mass: settings.total_mass,
            final_loss: last.loss,
            terms: last.terms,
            metrics: last.metrics,
            survivor,
            loss_curve: self.outcome.losses.clone(),
            first_grad_raw: self.outcome.first_gradient.map_or([f64::NAN; N_PARAMS], |g| g.raw),
            first_grad_theta: self.outcome.first_gradient.map_or([f64::NAN; N_PARAMS], |g| g.theta),
            skipped_updates: self.outcome.skipped,
            seconds,
            final_design: settings.effective_final_design().name().to_string(),
            forward_calls: self.outcome.calls.forward,
            gradient_calls: self.outcome.calls.gradient,
            budget_spent: self.outcome.calls.fpe(&settings.cost()),
            cpu_seconds: (thread_cpu_seconds() - self.cpu_started).max(0.0),
            best_curve: self.outcome.curve.clone(),
        }
    }
}

/// A record for a trial that failed before it could be run at all (its reason stored).
pub fn failed_record(spec: &TrialSpec, settings: &TrialSettings, reason: String) -> TrialRecord {
    let p = Progress {
        initial: [f64::NAN; N_PARAMS],
        raw: [f64::NAN; N_PARAMS],
        outcome: Outcome::default(),
        cpu_started: thread_cpu_seconds(),
    };
    p.record(spec, settings, TrialStatus::Failed(reason), Final::missing(), 0.0)
}

/// The text of a panic's payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Run one trial of SPEC 9.
///
/// The start is drawn from the trial's generator; the method (its settings' optimiser) then
/// runs within the budget, every evaluation through one [`Problem`] (today [`SimProblem`], a
/// loop over the scalar simulator). For Adam and SGD, each iteration `k = 0..K-1` evaluates
/// the loss and `dL/du` at `u` (the loss goes to the loss curve, the first gradient is kept);
/// if the gradient is finite, optionally clips its norm and applies one update, otherwise
/// skips the update and counts it; then adds `N(0, sigma_k²)` to every entry of `u` with
/// `sigma_k = sigma_0·max(0, 1 - k/(0.3·K))`. The final design — Adam's or SGD's last iterate
/// (`final_design = last`), else the best design evaluated — is evaluated once more: that
/// evaluation gives the final loss, terms, metrics and the survivor verdict. A non-finite
/// final loss or a panic makes the trial [`TrialStatus::Failed`] with its reason. Returns
/// [`Cancelled`] only if the observer asks.
pub fn run_trial(spec: &TrialSpec, settings: &TrialSettings, observer: &mut dyn TrialObserver) -> Result<TrialRecord, Cancelled> {
    run_trial_on(spec, settings, observer, &mut SimProblem::new(spec.scenario(settings)))
}

/// [`run_trial`] with its evaluations going to `problem`, which must evaluate the trial's
/// scenario (`spec.scenario(settings)`): a [`SimProblem`] through a chosen engine, or a
/// lockstep group's [`crate::optimize::lockstep::SharedProblem`]. The numbers are the same
/// whichever evaluates them; the record's CPU seconds add the problem's
/// [`Problem::cpu_seconds`] to this thread's.
pub fn run_trial_on(
    spec: &TrialSpec,
    settings: &TrialSettings,
    observer: &mut dyn TrialObserver,
    problem: &mut dyn Problem,
) -> Result<TrialRecord, Cancelled> {
    let started = Instant::now();
    let cpu_started = thread_cpu_seconds();
    let mut rng = spec.rng(settings);
    let initial = initial_raw(&mut rng);
    let mut progress = Progress { initial, raw: initial, outcome: Outcome::default(), cpu_started };
    let outcome = catch_unwind(AssertUnwindSafe(|| optimise(spec, settings, observer, rng, &mut progress, &mut *problem)));
    let seconds = started.elapsed().as_secs_f64();
    match outcome {
        Ok(Ok(mut record)) => {
            record.seconds = seconds;
            record.cpu_seconds = (thread_cpu_seconds() - cpu_started).max(0.0) + problem.cpu_seconds();
            Ok(record)
        }
        Ok(Err(Cancelled)) => Err(Cancelled),
        Err(payload) => {
            let reason = format!("panicked: {}", panic_message(payload.as_ref()).replace('\n', " "));
            progress.raw = progress.outcome.last.unwrap_or(progress.raw);
            Ok(progress.record(spec, settings, TrialStatus::Failed(reason), Final::missing(), seconds))
        }
    }
}

fn optimise(
    spec: &TrialSpec,
    settings: &TrialSettings,
    observer: &mut dyn TrialObserver,
    rng: ChaCha8Rng,
    p: &mut Progress,
    problem: &mut dyn Problem,
) -> Result<TrialRecord, Cancelled> {
    let scenario = spec.scenario(settings);
    if let Err(e) = scenario.validate() {
        return Ok(p.record(spec, settings, TrialStatus::Failed(e.to_string()), Final::missing(), 0.0));
    }
    let mut method = settings.method(p.initial, rng);
    let mut watch = |s: &Step<'_>| {
        let it = Iteration { k: s.k, iters: s.planned, loss: s.loss, gradient: s.gradient, best: s.best, skipped: s.skipped, raw: s.raw };
        observer.iteration(&it)
    };
    let run = drive(method.as_mut(), problem, &settings.cost(), settings.budget_fpe(), &mut watch, &mut p.outcome);
    p.raw = match (settings.effective_final_design(), p.outcome.best) {
        (FinalDesign::Best, Some((_, best))) => best,
        _ => p.outcome.last.unwrap_or(p.initial),
    };
    if run.is_err() {
        return Err(Cancelled);
    }
    debug_assert_eq!(problem.calls(), p.outcome.calls, "every evaluation went through the problem and was counted");
    let design = match Design::from_raw(p.raw) {
        Ok(d) => d,
        Err(e) => return Ok(p.record(spec, settings, TrialStatus::Failed(format!("final design is invalid: {e}")), Final::missing(), 0.0)),
    };
    // Under the scenario's model: the rigid model's final design is judged by the rigid model.
    let evaluation = scenario.evaluate(&design);
    let status = if evaluation.loss.is_finite() {
        TrialStatus::Done
    } else {
        TrialStatus::Failed(format!("final loss is not finite ({})", evaluation.loss))
    };
    let last = Final { masses: evaluation.masses, loss: evaluation.loss, terms: evaluation.terms, metrics: evaluation.metrics };
    Ok(p.record(spec, settings, status, last, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> TrialSpec {
        TrialSpec { environment: "Moon".into(), gravity: 1.62, force_cap: 60.0, seed: 2 }
    }

    fn short(optimizer: OptimizerKind) -> TrialSettings {
        TrialSettings { iters: 4, steps: 30, ..TrialSettings::spec(optimizer) }
    }

    #[test]
    fn trial_is_reproducible_and_complete() {
        let s = short(OptimizerKind::Adam);
        let a = run_trial(&spec(), &s, &mut Unobserved).unwrap();
        let b = run_trial(&spec(), &s, &mut Unobserved).unwrap();
        assert_eq!(a.status, TrialStatus::Done);
        assert_eq!(a.loss_curve.len(), 4);
        assert_eq!(a.loss_curve, b.loss_curve);
        assert_eq!(a.design_raw, b.design_raw);
        assert_eq!(a.final_loss.to_bits(), b.final_loss.to_bits());
        assert_eq!(a.optimizer, "adam");
        assert_eq!(a.skipped_updates, 0);
    }

    #[test]
    fn a_panic_becomes_a_failed_trial() {
        let s = short(OptimizerKind::Sgd);
        let mut boom = |it: &Iteration<'_>| -> ControlFlow<()> {
            if it.k == 1 {
                panic!("injected");
            }
            ControlFlow::Continue(())
        };
        let r = run_trial(&spec(), &s, &mut boom).unwrap();
        assert_eq!(r.status, TrialStatus::Failed("panicked: injected".into()));
        assert_eq!(r.loss_curve.len(), 2);
        assert!(!r.survivor);
    }

    #[test]
    fn an_observer_can_cancel() {
        let s = short(OptimizerKind::Adam);
        let mut stop = |_: &Iteration<'_>| ControlFlow::Break(());
        assert_eq!(run_trial(&spec(), &s, &mut stop), Err(Cancelled));
    }

    #[test]
    fn a_budget_is_bounded_by_the_iterations_it_buys() {
        let at =
            |budget: f64, optimizer: OptimizerKind| TrialSettings { budget: Some(budget), ..TrialSettings::spec(optimizer) }.validate();
        // 450 000 / 4.5 = 100 000 iterations, the limit; 455 000 buys 101 111.
        assert_eq!(at(450_000.0, OptimizerKind::Adam), Ok(()));
        let e = at(455_000.0, OptimizerKind::Adam).unwrap_err();
        assert_eq!(e.field(), "budget");
        assert_eq!(
            e.to_string(),
            "budget 455000 buys adam 101111 iterations (budget / gradient_cost = 455000 / 4.5), more than the iters limit of 100000"
        );
        assert!(at(1e6, OptimizerKind::Sgd).is_err());
        // The other methods record the configuration's iters: any budget within its own bound.
        assert_eq!(at(1e6, OptimizerKind::Random), Ok(()));
        assert_eq!(at(1e6, OptimizerKind::Multistart), Ok(()));
    }
}
