//! One trial of SPEC 9: a seeded start, `K` iterations of (loss and gradient, update,
//! exploration noise), and one last evaluation of the final design.
//!
//! [`run_trial`] is single-threaded and depends only on its [`TrialSpec`] and
//! [`TrialSettings`], so a trial's numbers are bit-identical whatever runs beside it. A panic
//! inside the trial is caught and the trial is returned as failed with its reason.

use crate::model::constants::N_SPHERES;
use crate::model::design::{theta_of, N_MORPHOLOGY, N_PARAMS};
use crate::model::Design;
use crate::optimize::noise::NoiseSchedule;
use crate::optimize::optimizer::{clip_norm, OptimizerKind};
use crate::optimize::seed::TrialSeed;
use crate::sim::{evaluate, loss_and_gradient, Gradient, LossTerms, Metrics, Scenario, SurvivorCriteria};
use crate::study::record::{TrialRecord, TrialStatus};
use rand::distr::{Distribution, Uniform};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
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

/// How every trial of a study is run (SPEC 9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSettings {
    /// The optimiser.
    pub optimizer: OptimizerKind,
    /// Iterations `K`.
    pub iters: usize,
    /// Horizon `T` in control steps.
    pub steps: usize,
    /// Exploration noise `sigma_0` (SPEC: 0.1).
    pub noise_sigma_0: f64,
    /// Fraction of `K` over which the noise decays to zero (SPEC: 0.3).
    pub noise_decay_fraction: f64,
    /// Clip the gradient to this Euclidean norm before each update; `None` (the default): off.
    pub grad_clip: Option<f64>,
    /// The study seed that, with the trial's identity, seeds its generator.
    pub study_seed: u64,
    /// Survivor thresholds of SPEC 10.
    pub survivor: SurvivorCriteria,
    /// Friction regularisation time `tau_f`, s (SPEC: 0.002; see `Scenario::with_friction_time`).
    pub friction_time: f64,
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
        }
    }
    /// The exploration schedule.
    pub fn noise(&self) -> NoiseSchedule {
        NoiseSchedule { sigma_0: self.noise_sigma_0, decay_fraction: self.noise_decay_fraction, iters: self.iters }
    }
}

impl TrialSpec {
    /// The trial's scenario under `settings`.
    pub fn scenario(&self, settings: &TrialSettings) -> Scenario {
        Scenario::with_steps(self.gravity, self.force_cap, settings.steps).with_friction_time(settings.friction_time)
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

/// What an observer sees after each iteration.
#[derive(Debug, Clone, Copy)]
pub struct Iteration<'a> {
    /// Iteration index `k`, from 0.
    pub k: usize,
    /// Iterations `K` in all.
    pub iters: usize,
    /// The loss at this iteration, before its update.
    pub loss: f64,
    /// The gradient at this iteration, before its update.
    pub gradient: &'a Gradient,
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

/// The observer cancelled the trial; nothing of it is kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("trial cancelled")]
pub struct Cancelled;

/// SPEC 9's start: `u_0..u_7 ~ Uniform(-1.5, 1.5)`, then `u_8..u_10 ~ Uniform(0, 2·pi)`, drawn
/// in that order from the trial's generator.
pub fn initial_raw(rng: &mut ChaCha8Rng) -> [f64; N_PARAMS] {
    let morphology = Uniform::new(-1.5, 1.5).expect("valid range");
    let phase = Uniform::new(0.0, std::f64::consts::TAU).expect("valid range");
    let mut u = [0.0; N_PARAMS];
    for (j, x) in u.iter_mut().enumerate() {
        *x = if j < N_MORPHOLOGY { morphology.sample(rng) } else { phase.sample(rng) };
    }
    u
}

/// Metrics with every entry NaN, for a trial that never reached its final evaluation.
fn nan_metrics() -> Metrics {
    Metrics {
        body_contact_frac: f64::NAN,
        body_pen_max: f64::NAN,
        leg_overlap_max: f64::NAN,
        flight_frac: f64::NAN,
        leg_contact_frac: [f64::NAN; 4],
        leg_normal_force_mean: [f64::NAN; 4],
    }
}

/// The progress of a trial so far, kept outside the panic boundary.
struct Progress {
    initial: [f64; N_PARAMS],
    raw: [f64; N_PARAMS],
    loss_curve: Vec<f64>,
    first_grad: Gradient,
    skipped: usize,
}

impl Progress {
    fn record(&self, spec: &TrialSpec, settings: &TrialSettings, status: TrialStatus, seconds: f64) -> TrialRecord {
        TrialRecord {
            environment: spec.environment.clone(),
            gravity: spec.gravity,
            force_cap: spec.force_cap,
            seed: spec.seed,
            optimizer: settings.optimizer.name().to_string(),
            iters: settings.iters,
            steps: settings.steps,
            status,
            initial_raw: self.initial,
            design_raw: self.raw,
            design_theta: theta_of(&self.raw),
            masses: [f64::NAN; N_SPHERES],
            final_loss: f64::NAN,
            terms: LossTerms { d_x: f64::NAN, z_bar: f64::NAN, e_b2: f64::NAN, vz2: f64::NAN, energy: f64::NAN },
            metrics: nan_metrics(),
            survivor: false,
            loss_curve: self.loss_curve.clone(),
            first_grad_raw: self.first_grad.raw,
            first_grad_theta: self.first_grad.theta,
            skipped_updates: self.skipped,
            seconds,
        }
    }
}

/// A record for a trial that failed before it could be run at all (its reason stored).
pub fn failed_record(spec: &TrialSpec, settings: &TrialSettings, reason: String) -> TrialRecord {
    let p = Progress {
        initial: [f64::NAN; N_PARAMS],
        raw: [f64::NAN; N_PARAMS],
        loss_curve: Vec::new(),
        first_grad: Gradient { raw: [f64::NAN; N_PARAMS], theta: [f64::NAN; N_PARAMS] },
        skipped: 0,
    };
    p.record(spec, settings, TrialStatus::Failed(reason), 0.0)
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
/// For `k = 0..K-1`: evaluate the loss and `dL/du` at `u` (the loss goes to the loss curve,
/// the first gradient is kept); if the gradient is finite, optionally clip its norm and apply
/// one optimiser update, otherwise skip the update and count it; then add `N(0, sigma_k²)` to
/// every entry of `u` with `sigma_k = sigma_0·max(0, 1 - k/(0.3·K))`. The result is the design
/// after the last iteration, evaluated once more: that evaluation gives the final loss, terms,
/// metrics and the survivor verdict. A non-finite final loss or a panic makes the trial
/// [`TrialStatus::Failed`] with its reason. Returns [`Cancelled`] only if the observer asks.
pub fn run_trial(
    spec: &TrialSpec,
    settings: &TrialSettings,
    observer: &mut dyn TrialObserver,
) -> Result<TrialRecord, Cancelled> {
    let started = Instant::now();
    let mut rng = spec.rng(settings);
    let initial = initial_raw(&mut rng);
    let mut progress = Progress {
        initial,
        raw: initial,
        loss_curve: Vec::with_capacity(settings.iters),
        first_grad: Gradient { raw: [f64::NAN; N_PARAMS], theta: [f64::NAN; N_PARAMS] },
        skipped: 0,
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| optimise(spec, settings, observer, &mut rng, &mut progress)));
    let seconds = started.elapsed().as_secs_f64();
    match outcome {
        Ok(Ok(mut record)) => {
            record.seconds = seconds;
            Ok(record)
        }
        Ok(Err(Cancelled)) => Err(Cancelled),
        Err(payload) => {
            let reason = format!("panicked: {}", panic_message(payload.as_ref()).replace('\n', " "));
            Ok(progress.record(spec, settings, TrialStatus::Failed(reason), seconds))
        }
    }
}

fn optimise(
    spec: &TrialSpec,
    settings: &TrialSettings,
    observer: &mut dyn TrialObserver,
    rng: &mut ChaCha8Rng,
    p: &mut Progress,
) -> Result<TrialRecord, Cancelled> {
    let scenario = spec.scenario(settings);
    if let Err(e) = scenario.validate() {
        return Ok(p.record(spec, settings, TrialStatus::Failed(e), 0.0));
    }
    let noise = settings.noise();
    let mut optimizer = settings.optimizer.build();
    for k in 0..settings.iters {
        let design = Design { raw: p.raw };
        let (terms, gradient) = loss_and_gradient(&design, &scenario);
        let loss = terms.loss();
        p.loss_curve.push(loss);
        if k == 0 {
            p.first_grad = gradient;
        }
        let finite = gradient.raw.iter().all(|g| g.is_finite());
        if finite {
            let mut g = gradient.raw;
            if let Some(max_norm) = settings.grad_clip {
                clip_norm(&mut g, max_norm);
            }
            optimizer.step(&mut p.raw, &g);
        } else {
            p.skipped += 1;
        }
        let sigma = noise.sigma(k);
        if sigma > 0.0 {
            for x in p.raw.iter_mut() {
                let z: f64 = StandardNormal.sample(rng);
                *x += sigma * z;
            }
        }
        let it = Iteration { k, iters: settings.iters, loss, gradient: &gradient, skipped: !finite, raw: &p.raw };
        if observer.iteration(&it).is_break() {
            return Err(Cancelled);
        }
    }
    let design = match Design::from_raw(p.raw) {
        Ok(d) => d,
        Err(e) => return Ok(p.record(spec, settings, TrialStatus::Failed(format!("final design is invalid: {e}")), 0.0)),
    };
    let evaluation = evaluate(&design, &scenario);
    let status = if evaluation.loss.is_finite() {
        TrialStatus::Done
    } else {
        TrialStatus::Failed(format!("final loss is not finite ({})", evaluation.loss))
    };
    let mut record = p.record(spec, settings, status.clone(), 0.0);
    record.masses = evaluation.masses;
    record.final_loss = evaluation.loss;
    record.terms = evaluation.terms;
    record.metrics = evaluation.metrics;
    record.survivor = status == TrialStatus::Done && settings.survivor.judge(evaluation.terms.d_x, &evaluation.metrics).survivor;
    Ok(record)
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
    fn start_is_in_spec_ranges_and_seeded() {
        let s = short(OptimizerKind::Adam);
        let a = initial_raw(&mut spec().rng(&s));
        let b = initial_raw(&mut spec().rng(&s));
        assert_eq!(a, b);
        for (j, &u) in a.iter().enumerate() {
            if j < 8 {
                assert!((-1.5..1.5).contains(&u));
            } else {
                assert!((0.0..std::f64::consts::TAU).contains(&u));
            }
        }
        let other = TrialSpec { seed: 3, ..spec() };
        assert_ne!(initial_raw(&mut other.rng(&s)), a);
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
}
