//! `spheropod optimize` (one trial, SPEC 9), `spheropod study` (the study of SPEC 10 into a
//! SQLite store, resumable and shardable) and `spheropod merge` (combine shard stores).

use super::{CliResult, Failure};
use crate::optimize::{FinalDesign, Iteration, OptimizerKind, TrialSettings, TrialSpec};
use crate::parse;
use crate::study::config::{environment_name_for, Overrides, Shard, StudyConfig};
use crate::study::runner::{run_study, RunOptions, StudyProgress};
use crate::study::store::{code_version, merge as merge_stores, Store, Summary};
use crate::study::{TrialRecord, TrialStatus};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use serde_json::json;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

fn parse_optimizer(text: &str) -> Result<OptimizerKind, crate::optimize::UnknownName> {
    text.parse()
}

/// A shard `K/N`, its text shown short in the message ([`super::short_config_error`]).
fn parse_shard(text: &str) -> Result<Shard, crate::study::config::ConfigError> {
    text.parse().map_err(super::short_config_error)
}

fn parse_final_design(text: &str) -> Result<FinalDesign, crate::optimize::UnknownName> {
    text.parse()
}

/// Arguments of `spheropod optimize`: the trial's conditions, then the trial settings of
/// [`TrialFlags`], each with [`TrialSettings::default`]'s value as its default where it has a
/// plain one (`show_trial_default`).
#[derive(Args, Debug)]
#[command(mut_args = show_trial_default)]
pub struct OptimizeArgs {
    /// The engine: lanes (trials in lockstep groups of the SIMD width, several designs per
    /// core) or scalar (one design at a time); both give the same numbers bit for bit.
    #[arg(long, value_name = "ENGINE", default_value_t)]
    pub engine: crate::sim::Engine,
    /// The gravity and the force cap.
    #[command(flatten)]
    pub conditions: super::simulate::Conditions,
    /// Seed index; with the same study seed, K and T this is trial (environment, cap, N) of the study.
    #[arg(long, value_name = "N", value_parser = parse::seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// The trial settings given as flags (the study's own).
    #[command(flatten)]
    pub trial: TrialFlags,
    /// Write the run as JSON to this file (otherwise the JSON goes to stdout).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// `spheropod optimize`'s default of a trial flag: [`TrialSettings::default`]'s value, for
/// the flags whose default is one value (`--iters` is the optimiser's own, `--budget` and
/// `--grad-clip` have none), shown in `--help`. The run takes the same value without it.
fn show_trial_default(arg: clap::Arg) -> clap::Arg {
    let d = TrialSettings::default();
    let shown = match arg.get_id().as_str() {
        "optimizer" => d.optimizer.name().to_string(),
        "final_design" => d.final_design.name().to_string(),
        "steps" => d.steps.to_string(),
        "study_seed" => d.study_seed.to_string(),
        "friction_time" => d.friction_time.to_string(),
        "model" => d.model.name().to_string(),
        "controller" => d.controller.name().to_string(),
        "slope_deg" => d.slope_deg.to_string(),
        "mu" => d.mu.to_string(),
        "total_mass" => d.total_mass.to_string(),
        "density_ratio" => d.density_ratio.to_string(),
        "kp" => d.kp.to_string(),
        "kd" => d.kd.to_string(),
        "h_ref" => d.h_ref.to_string(),
        "contact_stiffness" => d.contact_stiffness.to_string(),
        "contact_damping" => d.contact_damping.to_string(),
        "cpg_frequency" => d.cpg_frequency.to_string(),
        "weight_height" => d.weight_height.to_string(),
        "weight_posture" => d.weight_posture.to_string(),
        "weight_bounce" => d.weight_bounce.to_string(),
        "weight_energy" => d.weight_energy.to_string(),
        _ => return arg,
    };
    // Shown in the help, not set as the flag's value: a flag not given is absent, so that a
    // world file's key is not overridden by a default.
    let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
    arg.help(format!("{help} [default: {shown}]"))
}

/// Arguments of `spheropod study`.
#[derive(Args, Debug)]
pub struct StudyArgs {
    /// The engine: lanes (trials in lockstep groups of the SIMD width, several designs per
    /// core) or scalar (one design at a time); both give the same numbers bit for bit.
    #[arg(long, value_name = "ENGINE", default_value_t)]
    pub engine: crate::sim::Engine,
    /// Print the configuration (built-in default, file and flags applied) as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// The store (default results/spheropod.sqlite; with --shard K/N, results/spheropod-shard-K-of-N.sqlite).
    #[arg(long, value_name = "PATH")]
    pub db: Option<PathBuf>,
    /// The study's configuration: its file and the flags over it.
    #[command(flatten)]
    pub study: StudyFlags,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "J", value_parser = parse::jobs, allow_hyphen_values = true)]
    pub jobs: Option<usize>,
    /// Run only the K-th of N deterministic parts of the study (K from 1), into its own store.
    #[arg(long, value_name = "K/N", value_parser = parse_shard, allow_hyphen_values = true)]
    pub shard: Option<Shard>,
}

/// What a study is, as flags: a configuration file and the flags over it (its cells and its
/// trial settings), declared once for `spheropod study` and `spheropod terrain`.
#[derive(Args, Debug, Clone, Default)]
pub struct StudyFlags {
    /// A TOML configuration (see study --print-config); flags override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Environments, comma-separated names or gravities (e.g. moon,mars,9.81).
    #[arg(long, value_name = "LIST", value_delimiter = ',', allow_hyphen_values = true)]
    pub envs: Option<Vec<String>>,
    /// Force caps, comma-separated N/kg (e.g. 30,120).
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = parse::force_cap, allow_hyphen_values = true)]
    pub caps: Option<Vec<f64>>,
    /// Seeds per environment and force cap (overrides every environment's count).
    #[arg(long, value_name = "N", value_parser = parse::seeds, allow_hyphen_values = true)]
    pub seeds: Option<usize>,
    /// The trial settings given as flags.
    #[command(flatten)]
    pub trial: TrialFlags,
}

impl StudyFlags {
    /// The configuration file's text (if one is given) and the flags' overrides, for
    /// [`StudyConfig::resolve`].
    pub fn source(&self) -> Result<(Option<String>, Overrides), Failure> {
        let toml_text = match &self.config {
            Some(p) => Some(crate::files::read_text_limited(p, "the configuration", crate::files::MAX_INPUT_BYTES)?),
            None => None,
        };
        let (world, trial) = self.trial.with_world_file()?;
        // A world file's gravity and force cap are the study's one environment and cap unless
        // the flags name theirs.
        let world = world.unwrap_or_default();
        let envs = self.envs.clone().or(world.gravity.map(|g| vec![crate::number::short(g).to_string()]));
        let caps = self.caps.clone().or(world.force_cap.map(|a| vec![a]));
        let overrides = Overrides { envs, caps, seeds: self.seeds, trial };
        Ok((toml_text, overrides))
    }

    /// A configuration's refusal as one line, naming the file where one was given.
    pub fn failure(&self, e: crate::study::config::ConfigError) -> Failure {
        match &self.config {
            Some(p) => Failure(format!("{}: {}", p.display(), super::short_config_error(e))),
            None => Failure::from(e),
        }
    }
}

/// The flags of the trial settings, declared once for `spheropod optimize` and `spheropod
/// study`, under their keys in the configuration (a serde view of [`TrialSettings`]): the
/// overrides of the study's file, or of [`TrialSettings::default`] for one trial
/// ([`TrialFlags::settings`]). Each value is read by its parser in [`crate::parse`].
#[derive(Args, Debug, Clone, Default, PartialEq, Serialize)]
pub struct TrialFlags {
    /// multistart (default, the league's winner), adam (SPEC 9's, K = 300), sgd (the paper's
    /// protocol, K = 1000), random or cmaes; every method but sgd gets the budget of 300 Adam
    /// iterations unless --budget or --iters says otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "NAME", value_parser = parse_optimizer)]
    pub optimizer: Option<OptimizerKind>,
    /// Budget per trial in forward-pass equivalents (a loss + gradient costs gradient_cost =
    /// 4.5); default K x 4.5 (under the rigid model a gradient costs 3.5).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "FPE", value_parser = parse::budget, allow_hyphen_values = true)]
    pub budget: Option<f64>,
    /// Adam's and SGD's final design: last (iterate, the paper's protocol; default) or best (evaluated).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "WHICH", value_parser = parse_final_design)]
    pub final_design: Option<FinalDesign>,
    /// Iterations K per trial (default: the optimiser's own).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "K", value_parser = parse::iters, allow_hyphen_values = true)]
    pub iters: Option<usize>,
    /// Control steps T per rollout (4 substeps each).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "T", value_parser = parse::steps, allow_hyphen_values = true)]
    pub steps: Option<usize>,
    /// Clip the gradient's Euclidean norm to C before each update (off by default).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "C", value_parser = parse::grad_clip, allow_hyphen_values = true)]
    pub grad_clip: Option<f64>,
    /// The study seed that, with (environment, force cap, seed), seeds each trial's generator.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "S", value_parser = parse::study_seed, allow_hyphen_values = true)]
    pub study_seed: Option<u64>,
    /// Friction regularisation time tau_f in s (default SPEC's 0.002). Not SPEC's model when
    /// changed: SPEC's friction lets every robot creep down the slope at M·g·sin(25°)·tau_f/(leg
    /// mass); 0.000520833 (= h) is the smallest value without overshoot.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "TAU", value_parser = parse::friction_time, allow_hyphen_values = true)]
    pub friction_time: Option<f64>,
    /// The model: spec (SPEC's, the default) or rigid (docs/RIGID.md), on either engine.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "MODEL")]
    pub model: Option<crate::sim::Model>,
    /// What drives the legs: cpg (SPEC's open-loop CPG, the default), posture (the rigid
    /// model's levelling reflex over it, docs/RIGID.md §14) or traction (the rigid model's
    /// traction-aware virtual-model controller, docs/RIGID.md §16); the last two need
    /// --model rigid.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[arg(long, value_name = "CONTROLLER")]
    pub controller: Option<crate::sim::Controller>,
    /// The world and the mass budget (`slope_deg`, `mu`, `total_mass`, `density_ratio`).
    #[serde(flatten)]
    #[command(flatten)]
    pub world: super::simulate::WorldFlags,
    /// The bounds of the morphology parameters (`[bounds]`, the parameters given).
    #[serde(skip_serializing_if = "super::simulate::BoundFlags::is_empty")]
    #[command(flatten)]
    pub bounds: super::simulate::BoundFlags,
}

impl TrialFlags {
    /// The settings given, under their keys in the study's TOML: the trial part of
    /// [`Overrides`].
    pub fn overrides(&self) -> Result<toml::Table, Failure> {
        Ok(self.with_world_file()?.1)
    }

    /// The world file (if given) and the settings given: the world file's, then the flags'
    /// over them.
    pub fn with_world_file(&self) -> Result<(Option<crate::study::world_file::WorldFile>, toml::Table), Failure> {
        let (file, mut table) = self.world.overrides()?;
        crate::study::config::merge_over(&mut table, toml::Table::try_from(self).map_err(|e| Failure(e.to_string()))?);
        Ok((file, table))
    }

    /// One trial's settings: [`TrialSettings::default`] under these flags, read as a study
    /// reads them over its file ([`crate::study::config::trial_settings`]), and checked.
    pub fn settings(&self) -> Result<TrialSettings, Failure> {
        Ok(crate::study::config::trial_settings(&self.overrides()?)?)
    }
}

/// Arguments of `spheropod merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The combined store (created if missing).
    #[arg(value_name = "OUT")]
    pub out: PathBuf,
    /// The stores to combine, typically the shards of one study.
    #[arg(value_name = "IN", required = true)]
    pub inputs: Vec<PathBuf>,
}

fn spinner_style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("=> ")
}

/// The JSON document of one trial: `spheropod optimize`'s output.
pub fn trial_json(record: &TrialRecord, settings: &TrialSettings) -> serde_json::Value {
    let (status, failure) = match &record.status {
        TrialStatus::Done => ("done", None),
        TrialStatus::Failed(why) => ("failed", Some(why.clone())),
    };
    let reasons = record.verdict(&settings.survivor).reasons;
    let mut v = json!({
        "environment": record.environment,
        "gravity": record.gravity,
        "force_cap": record.force_cap,
        "seed": record.seed,
        "study_seed": settings.study_seed,
        "optimizer": record.optimizer,
        "iters": record.iters,
        "final_design": record.final_design,
        "budget": settings.budget_fpe(),
        "budget_spent": record.budget_spent,
        "forward_calls": record.forward_calls,
        "gradient_calls": record.gradient_calls,
        "cpu_seconds": record.cpu_seconds,
        "best_curve": record.best_curve,
        "steps": record.steps,
        "grad_clip": settings.grad_clip,
        "friction_time": settings.friction_time,
        "code_version": code_version(),
        "status": status,
        "failure": failure,
        "initial": { "raw": record.initial_raw, "theta": settings.bounds.theta_of(&record.initial_raw) },
        "final": { "raw": record.design_raw, "theta": record.design_theta },
        "loss_curve": record.loss_curve,
        "first_gradient": { "raw": record.first_grad_raw, "theta": record.first_grad_theta },
        "final_loss": record.final_loss,
        "terms": record.terms,
        "metrics": record.metrics,
        "masses": record.masses,
        "body_mass_fraction": record.body_mass_fraction(),
        "survivor": record.survivor,
        "survivor_criteria": settings.survivor,
        "survivor_reasons": reasons,
        "skipped_updates": record.skipped_updates,
        "seconds": record.seconds,
    });
    if settings.model != crate::sim::Model::Spec {
        v["model"] = json!(settings.model.name());
    }
    if !settings.controller.is_cpg() {
        v["controller"] = json!(settings.controller.name());
    }
    if !settings.bounds.is_spec() {
        v["bounds"] = json!(settings.bounds);
    }
    for field in crate::limits::WorldField::ALL {
        if settings.world(field) != field.spec() {
            v[field.key()] = json!(settings.world(field));
        }
    }
    v
}

/// `spheropod optimize`: one trial of SPEC 9 with a progress bar over iterations.
pub fn optimize(args: OptimizeArgs) -> CliResult {
    // The world file read once: its settings and its gravity and force cap.
    let (world, trial) = args.trial.with_world_file()?;
    let settings = crate::study::config::trial_settings(&trial)?;
    let (gravity, force_cap) = args.conditions.resolve(world.as_ref())?;
    let spec = TrialSpec { environment: environment_name_for(gravity), gravity, force_cap, seed: args.seed };
    spec.scenario(&settings).validate()?;
    if let Some(out) = &args.out {
        // Fail before the run, not after it, and leave no empty file behind.
        crate::files::check_writable(out)?;
    }
    let bar = ProgressBar::new(0);
    bar.set_style(spinner_style("{prefix} [{bar:30}] {pos}/{len} iterations, loss {msg} (ETA {eta})"));
    bar.set_prefix(format!("{} {} N/kg seed {} {}", spec.environment, spec.force_cap, spec.seed, settings.optimizer));
    let mut observer = |it: &Iteration<'_>| {
        bar.set_length(it.iters as u64);
        bar.set_message(format!("{:.4}", it.loss));
        bar.inc(1);
        ControlFlow::Continue(())
    };
    let mut problem = crate::optimize::SimProblem::with_engine(spec.scenario(&settings), args.engine);
    let record = crate::optimize::trial::run_trial_on(&spec, &settings, &mut observer, &mut problem).map_err(|e| Failure(e.to_string()))?;
    bar.finish_and_clear();
    let doc = trial_json(&record, &settings);
    let text = serde_json::to_string_pretty(&doc).expect("JSON");
    match &args.out {
        Some(out) => {
            crate::files::write_atomic(out, (text + "\n").as_bytes())?;
            let first = record.loss_curve.first().copied().unwrap_or(f64::NAN);
            let verdict = match &record.status {
                TrialStatus::Failed(why) => format!("FAILED: {why}"),
                TrialStatus::Done if record.survivor => "survivor".to_string(),
                TrialStatus::Done => format!(
                    "not a survivor: {}",
                    doc["survivor_reasons"]
                        .as_array()
                        .map(|r| r.iter().filter_map(|x| x.as_str()).collect::<Vec<_>>().join("; "))
                        .unwrap_or_default()
                ),
            };
            println!(
                "{} g={} a_max={} seed {} {} {} T={}: loss {first:.4} -> {:.4} ({} design), d_x {:.3} m, {verdict}; {} skipped updates; {:.0} of {} forward-pass equivalents; wrote {}",
                spec.environment, spec.gravity, spec.force_cap, spec.seed, settings.optimizer,
                if settings.optimizer.is_descent() { format!("K={}", settings.descent_iters()) } else { "-".to_string() },
                settings.steps, record.final_loss, record.final_design, record.terms.d_x, record.skipped_updates,
                record.budget_spent, settings.budget_fpe(), out.display()
            );
        }
        None => println!("{text}"),
    }
    Ok(())
}

/// The study's progress bar over trials: ETA and survivors so far.
struct Bar {
    bar: ProgressBar,
}

impl StudyProgress for Bar {
    fn start(&mut self, planned: usize, already: &Summary, _to_run: usize) {
        self.bar.set_length(planned as u64);
        self.bar.set_position((already.done + already.failed) as u64);
        self.bar.reset_eta();
        self.bar.set_message(message(already));
    }
    fn trial_stored(&mut self, _record: &TrialRecord, summary: &Summary) {
        self.bar.inc(1);
        self.bar.set_message(message(summary));
    }
    fn finish(&mut self) {
        self.bar.finish_and_clear();
    }
}

fn message(s: &Summary) -> String {
    let mut m = format!("{} survivors", s.survivors);
    if s.failed > 0 {
        m.push_str(&format!(", {} failed", s.failed));
    }
    m
}

/// The study's store when `--db` is not given (and the store `spheropod report` reads).
pub const DEFAULT_DB: &str = "results/spheropod.sqlite";

fn default_db(shard: Option<Shard>) -> PathBuf {
    match shard {
        Some(s) => PathBuf::from(format!("results/spheropod-shard-{}-of-{}.sqlite", s.index, s.count)),
        None => PathBuf::from(DEFAULT_DB),
    }
}

fn minutes(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 60.0 {
        format!("{s:.1} s")
    } else {
        format!("{}m{:02.0}s", (s / 60.0).floor(), s % 60.0)
    }
}

/// `spheropod study`: run (or resume) the study into its store.
pub fn study(args: StudyArgs) -> CliResult {
    let config = study_config(&args)?;
    if args.print_config {
        print!("{}", config.to_toml());
        return Ok(());
    }
    let db = args.db.clone().unwrap_or_else(|| default_db(args.shard));
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let mut store = Store::open_for_study(&db, &config, args.shard)?;
    warn_of_another_version(&store, &db);
    let stop = install_interrupt_handler();

    let share = match args.shard {
        Some(s) => s.select(config.trials()).len(),
        None => config.trial_count(),
    };
    let already = store.summary()?;
    announce(&config, &args, share, already.done + already.failed, jobs, &db);
    let bar = ProgressBar::new(share as u64);
    bar.set_style(spinner_style("[{elapsed_precise}] [{bar:30}] {pos}/{len} trials, {msg} (ETA {eta})"));
    bar.enable_steady_tick(Duration::from_millis(500));
    let mut progress = Bar { bar };
    let options = RunOptions { jobs, shard: args.shard, stop: &stop, engine: args.engine };
    let report = run_study(&mut store, &options, &mut progress)?;
    let line = outcome_line(&report, &db);
    if report.interrupted {
        return Err(Failure(format!("interrupted: {line}; run the same command again to resume")));
    }
    println!("{line}");
    Ok(())
}

/// The study's configuration: the default, then `--config`'s file, then the flags.
fn study_config(args: &StudyArgs) -> Result<StudyConfig, Failure> {
    let (toml_text, overrides) = args.study.source()?;
    StudyConfig::resolve(toml_text.as_deref(), &overrides).map_err(|e| args.study.failure(e))
}

/// Warn when the store was started by another version of the code and holds trials.
fn warn_of_another_version(store: &Store, db: &Path) {
    let here = code_version();
    if store.code_version() != here && store.summary().map(|s| s.done + s.failed > 0).unwrap_or(false) {
        eprintln!(
            "warning: {} was started by {}; this is {} (each row records the version that ran it)",
            db.display(),
            store.code_version(),
            here
        );
    }
}

/// Ctrl-C stops the study after the running trials (the flag returned is set); a second
/// Ctrl-C exits at once.
fn install_interrupt_handler() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let presses = Arc::new(AtomicUsize::new(0));
    {
        let stop = stop.clone();
        let presses = presses.clone();
        // A second handler cannot be installed in one process; a failure here only means no
        // graceful Ctrl-C.
        let _ = ctrlc::set_handler(move || {
            stop.store(true, Ordering::SeqCst);
            if presses.fetch_add(1, Ordering::SeqCst) >= 1 {
                eprintln!("\nerror: interrupted twice; exiting now (finished trials are stored)");
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: finishing nothing new; finished trials stay stored (Ctrl-C again to quit at once)");
        });
    }
    stop
}

/// The line on stderr that says what will run.
fn announce(config: &StudyConfig, args: &StudyArgs, share: usize, stored: usize, jobs: usize, db: &Path) {
    eprintln!(
        "study: {} trials ({} environments x {} force caps{}), {} {} T={}; {} stored already, {} to run on {} threads -> {}",
        share,
        config.environments.len(),
        config.force_caps.len(),
        args.shard.map(|s| format!(", shard {s}")).unwrap_or_default(),
        config.trial.optimizer,
        {
            let s = config.trial_settings();
            if config.trial.optimizer.is_descent() {
                format!("K={}", s.descent_iters())
            } else {
                format!("budget {} forward-pass equivalents", s.budget_fpe())
            }
        },
        config.trial.steps,
        stored,
        share.saturating_sub(stored),
        jobs,
        db.display()
    );
}

/// The line that says what ran.
fn outcome_line(report: &crate::study::RunReport, db: &Path) -> String {
    let s = &report.summary;
    let rate = report.trial_iterations as f64 / report.wall.as_secs_f64().max(1e-9);
    format!(
        "{} of {} trials stored in {} ({} run now in {}, {:.0} trial-iterations/s; {} already there); {} survivors, {} failed{}",
        s.done + s.failed,
        report.planned,
        db.display(),
        report.ran,
        minutes(report.wall),
        rate,
        report.already,
        s.survivors,
        s.failed,
        if report.skipped_updates > 0 {
            format!(", {} updates skipped for a non-finite gradient", report.skipped_updates)
        } else {
            String::new()
        },
    )
}

/// `spheropod merge OUT IN...`: combine stores of one configuration.
pub fn merge(args: MergeArgs) -> CliResult {
    let summary = merge_stores(Path::new(&args.out), &args.inputs).map_err(|e| Failure::of_store(e, super::StoreCommand::Merge))?;
    println!(
        "merged {} stores into {}: {} trials copied; it holds {} of the study's {} trials{}",
        args.inputs.len(),
        args.out.display(),
        summary.copied,
        summary.total,
        summary.planned,
        if summary.total < summary.planned { " (run `spheropod study` on it with the same configuration to finish it)" } else { "" }
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory, FromArgMatches};

    /// The field names of `TrialSettings`, as its serde derive declares them (the keys of the
    /// study's TOML): a deserializer that asks for a struct and records its fields.
    fn trial_settings_fields() -> &'static [&'static str] {
        struct Fields(std::cell::Cell<&'static [&'static str]>);
        impl<'de> serde::Deserializer<'de> for &Fields {
            type Error = serde::de::value::Error;
            fn deserialize_any<V: serde::de::Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
                Err(serde::de::Error::custom("not a struct"))
            }
            fn deserialize_struct<V: serde::de::Visitor<'de>>(
                self,
                _: &'static str,
                fields: &'static [&'static str],
                _: V,
            ) -> Result<V::Value, Self::Error> {
                self.0.set(fields);
                Err(serde::de::Error::custom("fields recorded"))
            }
            serde::forward_to_deserialize_any! {
                bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option unit
                unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
            }
        }
        let fields = Fields(std::cell::Cell::new(&[]));
        let _ = <TrialSettings as serde::Deserialize>::deserialize(&fields);
        assert!(!fields.0.get().is_empty(), "TrialSettings is read as a struct");
        fields.0.get()
    }

    /// The settings a configuration file gives but no flag: adding a field to `TrialSettings`
    /// means adding a flag to `TrialFlags` or naming it here.
    const FILE_ONLY: [&str; 5] = ["gradient_cost", "multistart", "noise_sigma_0", "noise_decay_fraction", "survivor"];

    /// The flag of a trial setting: its key with dashes, but `--slope` for `slope_deg` (the key
    /// names its unit, the flag's value name does: `--slope DEG`).
    fn long_flag(key: &str) -> String {
        match key {
            "slope_deg" => "slope".to_string(),
            key => key.replace('_', "-"),
        }
    }

    /// The setting a trial flag sets: its id, but `bounds` for `--bound`.
    fn setting_of(id: &str) -> &str {
        if id == "bound" {
            "bounds"
        } else {
            id
        }
    }

    /// A value of each trial flag other than its default, as typed on the command line.
    fn sample(key: &str) -> &'static str {
        match key {
            "optimizer" => "sgd",
            "budget" => "45",
            "final_design" => "best",
            "iters" => "7",
            "steps" => "17",
            "grad_clip" => "2.5",
            "study_seed" => "5",
            "friction_time" => "0.003",
            "model" => "rigid",
            "controller" => "posture",
            "slope_deg" => "12",
            "mu" => "0.6",
            "total_mass" => "20",
            "density_ratio" => "2",
            "kp" => "2000",
            "kd" => "80",
            "h_ref" => "0.3",
            "contact_stiffness" => "50000",
            "contact_damping" => "100000",
            "cpg_frequency" => "2",
            "weight_height" => "0.5",
            "weight_posture" => "0.2",
            "weight_bounce" => "0.05",
            "weight_energy" => "0.01",
            "bounds" => "r_b=0.12,0.28",
            other => panic!("no sample value for the trial flag {other}: add one here"),
        }
    }

    fn subcommand(name: &str) -> clap::Command {
        super::super::Cli::command().find_subcommand(name).unwrap_or_else(|| panic!("no {name} command")).clone()
    }

    /// The trial settings `spheropod optimize ARGS` runs with.
    fn optimize_settings(args: &[&str]) -> TrialSettings {
        let base = ["optimize", "--gravity", "moon", "--force-cap", "60", "--seed", "0"];
        let matches = subcommand("optimize").try_get_matches_from(base.iter().chain(args)).expect("optimize's flags");
        OptimizeArgs::from_arg_matches(&matches).expect("optimize's arguments").trial.settings().expect("valid settings")
    }

    /// The trial settings `spheropod study ARGS` runs with.
    fn study_settings(args: &[&str]) -> TrialSettings {
        let matches = subcommand("study").try_get_matches_from(["study"].iter().chain(args)).expect("study's flags");
        study_config(&StudyArgs::from_arg_matches(&matches).expect("study's arguments")).expect("a valid study").trial
    }

    /// `settings` under the TOML key `key` (absent: the key is skipped at its default).
    fn value_of(settings: &TrialSettings, key: &str) -> Option<toml::Value> {
        toml::Table::try_from(settings).expect("a table").get(key).cloned()
    }

    #[test]
    fn every_trial_setting_is_a_flag_of_optimize_and_of_study_or_a_file_only_key() {
        let flags = TrialFlags::augment_args(clap::Command::new("flags"));
        // `--world FILE` is no setting but a file of them (tests/world_file.rs).
        // `--bound` (repeatable) sets entries of the setting `bounds`.
        let keys: Vec<&str> = flags.get_arguments().map(|a| a.get_id().as_str()).filter(|&k| k != "world_file").map(setting_of).collect();
        let fields = trial_settings_fields();
        for key in &keys {
            assert!(fields.contains(key), "the flag of {key} is not a TrialSettings field");
            assert!(!FILE_ONLY.contains(key), "{key} is a flag and listed as a file-only setting");
        }
        for field in fields {
            assert!(keys.contains(field) || FILE_ONLY.contains(field), "TrialSettings::{field} has no flag and is not listed as file-only");
        }
        let (optimize, study) = (subcommand("optimize"), subcommand("study"));
        for flag in flags.get_arguments().filter(|a| a.get_id() != "world_file") {
            let key = flag.get_id().as_str();
            let long = if key == "bound" { "bound".to_string() } else { long_flag(key) };
            for command in [&optimize, &study] {
                let arg =
                    command.get_arguments().find(|a| a.get_id() == key).unwrap_or_else(|| panic!("{} has no {key}", command.get_name()));
                let name = command.get_name();
                assert_eq!(arg.get_long(), Some(long.as_str()), "{name}'s flag of {key}");
                assert_eq!(arg.get_long(), flag.get_long(), "{name} --{key}");
                assert_eq!(arg.get_value_names(), flag.get_value_names(), "{name} --{key}'s value name");
                // optimize's help adds the default it shows (`show_trial_default`).
                let (help, own) =
                    (arg.get_help().map(|h| h.to_string()).unwrap_or_default(), flag.get_help().map(|h| h.to_string()).unwrap_or_default());
                assert!(help == own || help.starts_with(&format!("{own} [default: ")), "{name} --{key}'s help: {help}");
            }
        }
    }

    #[test]
    fn the_numbers_the_trial_flags_help_quotes_are_their_owners() {
        use crate::model::constants::{FRICTION_TIME, H};
        let flags = TrialFlags::augment_args(clap::Command::new("flags"));
        let help = |key: &str| {
            let arg = flags.get_arguments().find(|a| a.get_id() == key).unwrap_or_else(|| panic!("no flag {key}"));
            arg.get_help().map(|h| h.to_string()).unwrap_or_default()
        };
        let (adam, sgd) = (OptimizerKind::Adam.default_iters(), OptimizerKind::Sgd.default_iters());
        let (gradient_cost, rigid_cost) = (crate::optimize::Cost::GRADIENT, crate::optimize::Cost::RIGID_GRADIENT);
        for (key, quoted) in [
            ("optimizer", format!("{} (default", TrialSettings::default().optimizer.name())),
            ("optimizer", format!("adam (SPEC 9's, K = {adam})")),
            ("optimizer", format!("sgd (the paper's protocol, K = {sgd})")),
            ("optimizer", format!("the budget of {adam} Adam iterations")),
            ("budget", format!("gradient_cost = {gradient_cost}); default K x {gradient_cost}")),
            ("budget", format!("(under the rigid model a gradient costs {rigid_cost})")),
            ("final_design", format!("{} (iterate, the paper's protocol; default)", TrialSettings::default().final_design.name())),
            ("friction_time", format!("(default SPEC's {FRICTION_TIME})")),
            ("friction_time", format!("{H:.9} (= h)")),
            ("model", format!("{} (SPEC's, the default)", TrialSettings::default().model.name())),
        ] {
            assert!(help(key).contains(&quoted), "--{key}'s help does not say {quoted:?}: {}", help(key));
        }
    }

    #[test]
    fn each_trial_flag_sets_the_same_setting_in_optimize_and_in_study() {
        // Without flags: the study's default settings, and for one trial the same.
        assert_eq!(optimize_settings(&[]), TrialSettings::default());
        assert_eq!(study_settings(&[]), crate::study::StudyConfig::default().trial);
        let flags = TrialFlags::augment_args(clap::Command::new("flags"));
        for flag in flags.get_arguments().filter(|a| a.get_id() != "world_file") {
            let (flag_id, key) = (flag.get_id().as_str(), setting_of(flag.get_id().as_str()));
            let long = if flag_id == "bound" { "bound".to_string() } else { long_flag(key) };
            let mut args = vec![format!("--{long}"), sample(key).to_string()];
            if key == "controller" {
                // the posture controller is the rigid model's
                args.extend(["--model".to_string(), "rigid".to_string()]);
            }
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let (one, many) = (optimize_settings(&args), study_settings(&args));
            assert_ne!(value_of(&one, key), value_of(&TrialSettings::default(), key), "optimize {args:?} changed nothing");
            assert_eq!(value_of(&one, key), value_of(&many, key), "optimize and study read {args:?} differently");
            assert_eq!(one, many, "optimize and study differ after {args:?}");
        }
    }
}
