//! `spheropod simulate` and `spheropod grad`: evaluate designs from a file, in parallel.

use super::{CliResult, Failure};
use crate::limits::WorldField;
use crate::model::design_file::load_designs;
use crate::model::{Design, PARAM_NAMES};
use crate::number::short;
use crate::optimize::TrialSettings;
use crate::parallel::in_lane_batches;
use crate::parse;
use crate::sim::batch::{evaluate_batch, evaluate_with_gradient_batch, record_batch, Case};
use crate::sim::{Controller, Engine, Evaluation, Gradient, Model, Scenario, SurvivorCriteria, WorldGradient};
use crate::study::world_file::WorldFile;
use clap::Args;
use serde_json::json;
use std::path::{Path, PathBuf};

/// The conditions of a run, `--gravity` and `--force-cap`: `simulate`'s, `grad`'s and
/// `optimize`'s. Each may come instead from a world file (`[world] gravity`, `[robot]
/// force_cap`); a flag wins over the file.
#[derive(Args, Debug, Clone, Copy)]
pub struct Conditions {
    /// Gravity in m/s², or an environment: titan, moon, g2.5, mars, g5.0, g6.5, g8.0, venus, earth;
    /// or a destination: enceladus, ceres, pluto, callisto, europa, io, mercury (required unless
    /// a world file gives it).
    #[arg(long, value_name = "G", value_parser = parse::gravity, allow_hyphen_values = true)]
    pub gravity: Option<f64>,
    /// Force cap a_max, N/kg (required unless a world file gives it).
    #[arg(long, value_name = "A", value_parser = parse::force_cap, allow_hyphen_values = true)]
    pub force_cap: Option<f64>,
}

impl Conditions {
    /// The gravity and the force cap: each flag's, else the world file's; one line saying what
    /// to give when neither has it.
    pub fn resolve(&self, file: Option<&WorldFile>) -> Result<(f64, f64), Failure> {
        let missing = |flag: &str, key: &str| Failure(format!("{flag} is missing: give it, or {key} in a world file (--world FILE)"));
        let gravity = self.gravity.or(file.and_then(|f| f.gravity)).ok_or_else(|| missing("--gravity <G>", "[world] gravity"))?;
        let force_cap = self.force_cap.or(file.and_then(|f| f.force_cap)).ok_or_else(|| missing("--force-cap <A>", "[robot] force_cap"))?;
        Ok((gravity, force_cap))
    }
}

/// The world and the robot's mass budget (issue 20), each SPEC's unless given, declared once:
/// the flags of `simulate`, `grad`, `animate` and `league`, and among the trial settings of
/// `optimize` and `study` ([`super::study::TrialFlags`], under the keys of the study's TOML).
#[derive(Args, Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct WorldFlags {
    /// A world file: TOML with the tables world, robot and task, keyed as the study configuration
    /// (print one with `spheropod world`); the flags override it.
    #[arg(long = "world", value_name = "FILE")]
    #[serde(skip)]
    pub world_file: Option<PathBuf>,
    /// Slope angle in degrees, strictly between -90 and 90 (default SPEC's 25; 0 is flat
    /// ground, a negative angle a descent).
    #[arg(long = "slope", value_name = "DEG", value_parser = parse::slope, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope_deg: Option<f64>,
    /// Friction coefficient mu of the ground, 0 to 10 (default SPEC's 0.9).
    #[arg(long, value_name = "MU", value_parser = parse::mu, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// Total robot mass in kg, the mass model's budget (default SPEC's 12).
    #[arg(long, value_name = "KG", value_parser = parse::total_mass, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub total_mass: Option<f64>,
    /// Body-to-leg density ratio of the mass model (default SPEC's 4.5).
    #[arg(long, value_name = "R", value_parser = parse::density_ratio, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub density_ratio: Option<f64>,
    /// The legs' PD position gain Kp in N/m (default SPEC's 1500).
    #[arg(long, value_name = "N_PER_M", value_parser = parse::kp, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp: Option<f64>,
    /// The legs' PD velocity gain Kd in N·s/m (default SPEC's 120).
    #[arg(long, value_name = "NS_PER_M", value_parser = parse::kd, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kd: Option<f64>,
    /// Reference height h_ref in m: the body's start height, the foot targets' depth below it
    /// and the posture term's target (default SPEC's 0.34).
    #[arg(long, value_name = "M", value_parser = parse::h_ref, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub h_ref: Option<f64>,
    /// The ground's contact stiffness per unit mass K_c in 1/s² (default SPEC's omega_c² =
    /// (2·pi·30)², about 35531).
    #[arg(long, value_name = "PER_S2", value_parser = parse::contact_stiffness, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_stiffness: Option<f64>,
    /// The ground's contact damping per unit mass and depth D_c in 1/(s·m) (default SPEC's
    /// 2·omega_c / 0.002 m, about 188496).
    #[arg(long, value_name = "PER_S_M", value_parser = parse::contact_damping, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_damping: Option<f64>,
    /// The CPG's frequency in Hz (default SPEC's 1.5).
    #[arg(long, value_name = "HZ", value_parser = parse::cpg_frequency, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpg_frequency: Option<f64>,
    /// The loss's weight of the mean centre-of-mass height (default SPEC's 0.3).
    #[arg(long, value_name = "W", value_parser = parse::weight_height, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weight_height: Option<f64>,
    /// The loss's weight of the posture term (default SPEC's 0.4).
    #[arg(long, value_name = "W", value_parser = parse::weight_posture, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weight_posture: Option<f64>,
    /// The loss's weight of the mean squared vertical body speed (default SPEC's 0.1).
    #[arg(long, value_name = "W", value_parser = parse::weight_bounce, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weight_bounce: Option<f64>,
    /// The loss's weight of the actuator power proxy (default SPEC's 0.005).
    #[arg(long, value_name = "W", value_parser = parse::weight_energy, allow_hyphen_values = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weight_energy: Option<f64>,
}

impl WorldFlags {
    /// The fields given, each with its value.
    pub fn given(&self) -> Vec<(WorldField, f64)> {
        let values = [
            self.slope_deg,
            self.mu,
            self.total_mass,
            self.density_ratio,
            self.kp,
            self.kd,
            self.h_ref,
            self.contact_stiffness,
            self.contact_damping,
            self.cpg_frequency,
            self.weight_height,
            self.weight_posture,
            self.weight_bounce,
            self.weight_energy,
        ];
        WorldField::ALL.into_iter().zip(values).filter_map(|(f, v)| v.map(|v| (f, v))).collect()
    }
    /// The world file given, read and checked; its refusal names it.
    pub fn read_file(&self) -> Result<Option<WorldFile>, Failure> {
        let Some(path) = &self.world_file else { return Ok(None) };
        let text = crate::files::read_text_limited(path, "the world file", crate::files::MAX_INPUT_BYTES)?;
        WorldFile::parse(&text).map(Some).map_err(|e| Failure(format!("{}: {e}", path.display())))
    }
    /// The world file (if one is given) and the trial settings it and these flags give, under
    /// the study configuration's keys: the file's, then the flags' over them.
    pub fn overrides(&self) -> Result<(Option<WorldFile>, toml::Table), Failure> {
        let file = self.read_file()?;
        let mut table = file.as_ref().map(|f| f.settings.clone()).unwrap_or_default();
        crate::study::config::merge_over(&mut table, toml::Table::try_from(self).map_err(|e| Failure(e.to_string()))?);
        Ok((file, table))
    }
    /// The world file (if one is given) and the trial settings of one run (`simulate`, `grad`,
    /// `animate --design`, `world`): the file's, these flags' and `--steps` and
    /// `--friction-time` over the default, read and checked as a study reads its settings.
    pub fn settings(&self, steps: Option<usize>, friction_time: Option<f64>) -> Result<(Option<WorldFile>, TrialSettings), Failure> {
        let (file, mut table) = self.overrides()?;
        if let Some(steps) = steps {
            table.insert("steps".into(), toml::Value::Integer(steps as i64));
        }
        if let Some(t) = friction_time {
            table.insert("friction_time".into(), toml::Value::Float(t));
        }
        Ok((file, crate::study::config::trial_settings(&table)?))
    }
}

/// The bounds of the morphology parameters (issue 20), SPEC's unless given: `--bound
/// NAME=LO,HI`, repeatable, on every simulating command (and among the trial settings of
/// `optimize`, `study`, `terrain` and `league`, as the study TOML's `[bounds]` table).
#[derive(Args, Debug, Clone, Default, PartialEq)]
pub struct BoundFlags {
    /// The bounds (lo, hi) in m of one morphology parameter, r_FL, r_FR, r_BL, r_BR, r_b, s_x,
    /// s_y or A, through which a raw design maps to its physical one (repeatable; default
    /// SPEC's: 0.03,0.22 for the leg radii, 0.10,0.30 for r_b, 0.15,0.40 for s_x, 0.10,0.35
    /// for s_y, 0.02,0.25 for A).
    #[arg(long = "bound", value_name = "NAME=LO,HI", value_parser = parse::bound, allow_hyphen_values = true)]
    pub bound: Vec<(usize, crate::model::Interval)>,
}

impl BoundFlags {
    /// `bounds` with the parameters given changed (the last of a parameter given twice).
    pub fn over(&self, bounds: crate::model::Bounds) -> crate::model::Bounds {
        self.bound.iter().fold(bounds, |b, &(j, interval)| b.with(j, interval))
    }
    /// `scenario` with the bounds given (SPEC's where none is given).
    pub fn on(&self, scenario: Scenario) -> Scenario {
        let bounds = self.over(scenario.bounds);
        scenario.with_bounds(bounds)
    }
    /// Whether no bound is given.
    pub fn is_empty(&self) -> bool {
        self.bound.is_empty()
    }
}

impl serde::Serialize for BoundFlags {
    /// The parameters given, as the study TOML's `[bounds]` table: `name = [lo, hi]`.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let given: std::collections::BTreeMap<&str, [f64; 2]> =
            self.bound.iter().map(|&(j, interval)| (PARAM_NAMES[j], interval.into())).collect();
        serde::Serialize::serialize(&given, s)
    }
}

/// The world's fields of a scenario other than SPEC's, as `(key, value)`: what the JSON
/// outputs add, and the table's header names.
pub fn world_changes(scenario: &Scenario) -> Vec<(&'static str, f64)> {
    WorldField::ALL.into_iter().filter(|&f| scenario.world(f) != f.spec()).map(|f| (f.key(), scenario.world(f))).collect()
}

/// Where and how to simulate.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Design file: {"raw": [11 numbers]}, {"theta": [11 numbers]}, or a JSON array of them.
    #[arg(long, value_name = "FILE")]
    pub design: PathBuf,
    /// The gravity and the force cap.
    #[command(flatten)]
    pub conditions: Conditions,
    /// Control steps T, 4 substeps each (default SPEC's 2000, or the world file's steps).
    #[arg(long, value_name = "T", value_parser = parse::steps, allow_hyphen_values = true)]
    pub steps: Option<usize>,
    /// One JSON object per design, one per line, instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Friction regularisation time tau_f in s (default SPEC's 0.002). Not SPEC's model when
    /// changed: SPEC's friction lets every robot creep down the slope at M·g·sin(25°)·tau_f/(leg
    /// mass); 0.000520833 (= h) is the smallest value without overshoot.
    #[arg(long, value_name = "TAU", value_parser = parse::friction_time, allow_hyphen_values = true)]
    pub friction_time: Option<f64>,
    /// The engine: lanes (several designs per core in SIMD lockstep) or scalar (one at a
    /// time); both give the same numbers bit for bit.
    #[arg(long, value_name = "ENGINE", default_value_t)]
    pub engine: Engine,
    /// The model: spec (SPEC's point masses, the default) or rigid (docs/RIGID.md: rotating
    /// body, sphere–sphere contact, friction that holds). Both models run on both engines.
    #[arg(long, value_name = "MODEL", default_value_t)]
    pub model: Model,
    /// What drives the legs: cpg (SPEC's open-loop CPG, the default), posture (the rigid
    /// model's levelling reflex over it, docs/RIGID.md §14) or traction (the rigid model's
    /// traction-aware virtual-model controller, docs/RIGID.md §16); the last two need
    /// --model rigid.
    #[arg(long, value_name = "CONTROLLER", default_value_t)]
    pub controller: Controller,
    /// The world and the mass budget.
    #[command(flatten)]
    pub world: WorldFlags,
    /// The bounds of the morphology parameters.
    #[command(flatten)]
    pub bounds: BoundFlags,
}

/// Arguments of `spheropod simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Where and how to simulate.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Write the trajectory (positions, velocities, forces) as CSV; with several designs,
    /// design k goes to OUT with "-k" before the extension.
    #[arg(long, value_name = "OUT")]
    pub trajectory: Option<PathBuf>,
    /// Record every N-th substep in the trajectory (4 = once per control step).
    #[arg(long, value_name = "N", default_value = "4", value_parser = parse::stride, allow_hyphen_values = true)]
    pub stride: usize,
}

/// Arguments of `spheropod grad`.
#[derive(Args, Debug)]
pub struct GradArgs {
    /// Where and how to simulate.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

fn load(args: &ScenarioArgs) -> Result<(Vec<Design>, Scenario, SurvivorCriteria), Failure> {
    let (scenario, criteria) = run_of(
        &OneRun {
            conditions: args.conditions,
            steps: args.steps,
            friction_time: args.friction_time,
            model: args.model,
            controller: args.controller,
        },
        &args.world,
    )?;
    let scenario = args.bounds.on(scenario);
    scenario.validate()?;
    // A design given as `theta` is converted within the run's bounds.
    let designs = load_designs(&args.design, &scenario.bounds)?;
    Ok((designs, scenario, criteria))
}

/// Arguments of `spheropod world`.
#[derive(Args, Debug)]
pub struct WorldArgs {
    /// The gravity and the force cap, printed if given (or given by the world file).
    #[command(flatten)]
    pub conditions: Conditions,
    /// Control steps T, 4 substeps each.
    #[arg(long, value_name = "T", value_parser = parse::steps, allow_hyphen_values = true)]
    pub steps: Option<usize>,
    /// Friction regularisation time tau_f in s.
    #[arg(long, value_name = "TAU", value_parser = parse::friction_time, allow_hyphen_values = true)]
    pub friction_time: Option<f64>,
    /// The world file and the world's flags over it.
    #[command(flatten)]
    pub world: WorldFlags,
    /// The bounds of the morphology parameters, over the file's `[robot.bounds]` (the file
    /// printed holds them).
    #[command(flatten)]
    pub bounds: BoundFlags,
}

/// `spheropod world`: print the world, the robot and the task (SPEC's, or a world file's with
/// the flags over it) as a world file, every key with its value.
pub fn world(args: WorldArgs) -> CliResult {
    let (file, mut settings) = args.world.settings(args.steps, args.friction_time)?;
    if !args.bounds.is_empty() {
        settings.bounds = args.bounds.over(settings.bounds);
        settings.validate().map_err(crate::study::config::ConfigError::from)?;
    }
    let gravity = args.conditions.gravity.or(file.as_ref().and_then(|f| f.gravity));
    let force_cap = args.conditions.force_cap.or(file.as_ref().and_then(|f| f.force_cap));
    print!("{}", WorldFile::to_toml(&settings, gravity, force_cap));
    Ok(())
}

/// The flags of one run besides the world's: what [`scenario_of`] reads.
#[derive(Debug, Clone, Copy)]
pub struct OneRun {
    /// `--gravity` and `--force-cap`.
    pub conditions: Conditions,
    /// `--steps`.
    pub steps: Option<usize>,
    /// `--friction-time`.
    pub friction_time: Option<f64>,
    /// `--model`.
    pub model: Model,
    /// `--controller`.
    pub controller: Controller,
}

/// The scenario of a run of designs (`simulate`, `grad`, `animate --design`): the world file's
/// world, robot and task, the flags over them, read as a study reads its trial settings (one
/// owner of the scenario of settings, [`crate::optimize::TrialSettings::scenario_for`]), and
/// checked.
pub fn scenario_of(run: &OneRun, world: &WorldFlags) -> Result<Scenario, Failure> {
    run_of(run, world).map(|(scenario, _)| scenario)
}

/// The scenario of a run of designs ([`scenario_of`]) and the survivor thresholds that judge
/// it: the world file's `[task.survivor]` over SPEC 10's, as `optimize` reads them from the
/// same file (one owner, the trial settings).
pub fn run_of(run: &OneRun, world: &WorldFlags) -> Result<(Scenario, SurvivorCriteria), Failure> {
    let (file, settings) = world.settings(run.steps, run.friction_time)?;
    let (gravity, force_cap) = run.conditions.resolve(file.as_ref())?;
    let scenario = settings.scenario_for(gravity, force_cap, settings.steps).with_model(run.model).with_controller(run.controller);
    scenario.validate()?;
    Ok((scenario, settings.survivor))
}

fn trajectory_path(out: &Path, k: usize, n: usize) -> PathBuf {
    if n == 1 {
        return out.to_path_buf();
    }
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("trajectory");
    let name = match out.extension().and_then(|e| e.to_str()) {
        Some(ext) => format!("{stem}-{k}.{ext}"),
        None => format!("{stem}-{k}"),
    };
    out.with_file_name(name)
}

/// The JSON object of one evaluated design.
pub fn evaluation_json(k: usize, design: &Design, scenario: &Scenario, e: &Evaluation, g: Option<&Gradient>) -> serde_json::Value {
    let mut v = json!({
        "design": k,
        "gravity": scenario.gravity,
        "force_cap": scenario.force_cap,
        "steps": scenario.steps,
        "friction_time": scenario.friction_time,
        "raw": design.raw,
        "theta": design.theta(&scenario.bounds),
        "masses": e.masses,
        "loss": e.loss,
        "dx": e.terms.d_x,
        "terms": e.terms,
        "metrics": e.metrics,
    });
    if scenario.model != Model::Spec {
        v["model"] = json!(scenario.model.name());
    }
    if !scenario.controller.is_cpg() {
        v["controller"] = json!(scenario.controller.name());
    }
    if !scenario.bounds.is_spec() {
        v["bounds"] = json!(scenario.bounds);
    }
    for (key, value) in world_changes(scenario) {
        v[key] = json!(value);
    }
    if let Some(g) = g {
        v["grad_raw"] = json!(g.raw);
        v["grad_theta"] = json!(g.theta);
    }
    v
}

/// The parameters of `bounds` other than SPEC's, as `r_b 0.1..0.5` (the table's header).
fn bounds_text(bounds: &crate::model::Bounds) -> String {
    let spec = crate::model::Bounds::SPEC;
    (0..bounds.0.len())
        .filter(|&j| bounds.0[j] != spec.0[j])
        .map(|j| format!("{} {}..{}", PARAM_NAMES[j], short(bounds.0[j].lo), short(bounds.0[j].hi)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The table's header: the run's conditions, each number written short (`1e-300`, not 300
/// zeros: [`crate::number::short`], the same as `{}` from 1e-6 to 1e21).
fn table_header(scenario: &Scenario) -> String {
    format!(
        "g = {} m/s², force cap = {} N/kg, T = {} steps ({} substeps){}{}{}{}{}",
        short(scenario.gravity),
        short(scenario.force_cap),
        scenario.steps,
        scenario.substeps(),
        if scenario.has_spec_friction() {
            String::new()
        } else {
            format!(", friction time {} s (not SPEC's)", short(scenario.friction_time))
        },
        if scenario.model == Model::Spec { String::new() } else { format!(", model {} (docs/RIGID.md; not SPEC's)", scenario.model) },
        if scenario.controller.is_cpg() { String::new() } else { format!(", controller {}", scenario.controller) },
        if scenario.bounds.is_spec() { String::new() } else { format!(", bounds {} (not SPEC's)", bounds_text(&scenario.bounds)) },
        world_changes(scenario).iter().map(|(k, v)| format!(", {k} {} (not SPEC's)", short(*v))).collect::<String>()
    )
}

fn print_table(scenario: &Scenario, criteria: &SurvivorCriteria, rows: &[(Design, Evaluation, Option<Gradient>)]) {
    println!("{}", table_header(scenario));
    println!(
        "{:>6} {:>12} {:>9} {:>8} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9}",
        "design", "loss", "d_x m", "z_bar m", "e_b2 m²", "vz2", "E W", "m_b kg", "flight", "survivor"
    );
    for (k, (_, e, _)) in rows.iter().enumerate() {
        let t = &e.terms;
        println!(
            "{:>6} {:>12.6} {:>9.4} {:>8.4} {:>10.3e} {:>9.4} {:>9.3} {:>8.3} {:>7.1}% {:>9}",
            k,
            e.loss,
            t.d_x,
            t.z_bar,
            t.e_b2,
            t.vz2,
            t.energy,
            e.masses[0],
            100.0 * e.metrics.flight_frac,
            if criteria.judge(t.d_x, &e.metrics).survivor { "yes" } else { "no" }
        );
    }
    for (k, (_, _, g)) in rows.iter().enumerate() {
        if let Some(g) = g {
            println!("\ndesign {k} gradient");
            println!("{:>8} {:>14} {:>14}", "param", "dL/du", "dL/dtheta");
            for j in 0..PARAM_NAMES.len() {
                println!("{:>8} {:>14.6e} {:>14.6e}", PARAM_NAMES[j], g.raw[j], g.theta[j]);
            }
        }
    }
}

fn emit(args: &ScenarioArgs, scenario: &Scenario, criteria: &SurvivorCriteria, rows: &[(Design, Evaluation, Option<Gradient>)]) {
    if args.json {
        for (k, (d, e, g)) in rows.iter().enumerate() {
            println!("{}", evaluation_json(k, d, scenario, e, g.as_ref()));
        }
    } else {
        print_table(scenario, criteria, rows);
    }
}

/// Refuse a run whose numbers are not all finite (its loss, terms, masses and gradients over
/// the design and the world), naming the first design and number
/// ([`crate::sim::output::first_non_finite`]).
fn refuse_non_finite(rows: &[(Design, Evaluation, Option<Gradient>)], world: Option<&[WorldGradient]>) -> CliResult {
    use crate::sim::output::{first_non_finite, unstable_run};
    for (k, (_, e, g)) in rows.iter().enumerate() {
        let gradient = g.iter().flat_map(Gradient::numbers);
        let world = world.map(|w| &w[k]).into_iter().flat_map(WorldGradient::numbers);
        if let Some(what) = first_non_finite(e.numbers().chain(gradient).chain(world)) {
            return Err(Failure(format!("{} and none is printed", unstable_run(k, &what))));
        }
    }
    Ok(())
}

/// `spheropod simulate`.
pub fn simulate(args: SimulateArgs) -> CliResult {
    let (designs, scenario, criteria) = load(&args.scenario)?;
    let n = designs.len();
    if args.trajectory.is_some() {
        let frames = scenario.substeps() / args.stride + 1;
        if frames > crate::limits::MAX_TRAJECTORY_ROWS {
            return Err(Failure(format!(
                "--trajectory would hold {frames} rows (--steps {} is {} substeps, --stride {}), more than the limit of {}; raise --stride",
                scenario.steps,
                scenario.substeps(),
                args.stride,
                crate::limits::MAX_TRAJECTORY_ROWS
            )));
        }
    }
    let rows: Vec<(Design, Evaluation, Option<Gradient>)> = match &args.trajectory {
        None => in_lane_batches(&designs, |chunk| {
            let cases: Vec<Case> = chunk.iter().map(|d| (*d, scenario)).collect();
            let evaluations = evaluate_batch(args.scenario.engine, &cases);
            chunk.iter().zip(evaluations).map(|(d, e)| (*d, e, None)).collect()
        }),
        Some(out) => {
            let cases: Vec<(usize, Case)> = designs.iter().enumerate().map(|(k, d)| (k, (*d, scenario))).collect();
            let results: Vec<_> = in_lane_batches(&cases, |chunk| {
                let batch: Vec<Case> = chunk.iter().map(|(_, c)| *c).collect();
                let recorded = record_batch(args.scenario.engine, &batch, args.stride);
                chunk
                    .iter()
                    .zip(recorded)
                    .map(|((k, (d, _)), (e, traj))| {
                        let path = trajectory_path(out, *k, n);
                        crate::files::write_atomic_with(&path, |tmp| {
                            let file =
                                std::fs::File::create(tmp).map_err(|err| format!("{}: cannot write trajectory: {err}", path.display()))?;
                            let mut out = std::io::BufWriter::new(file);
                            traj.write_csv(&mut out).map_err(|err| format!("{}: cannot write trajectory: {err}", path.display()))?;
                            std::io::Write::flush(&mut out).map_err(|err| format!("{}: cannot write trajectory: {err}", path.display()))
                        })
                        .map_err(|e| e.to_string())?;
                        Ok::<_, String>((*d, e, None))
                    })
                    .collect()
            });
            results.into_iter().collect::<Result<_, _>>()?
        }
    };
    refuse_non_finite(&rows, None)?;
    emit(&args.scenario, &scenario, &criteria, &rows);
    Ok(())
}

/// `spheropod grad`.
pub fn grad(args: GradArgs) -> CliResult {
    let (designs, scenario, criteria) = load(&args.scenario)?;
    let rows: Vec<_> = in_lane_batches(&designs, |chunk| {
        let cases: Vec<Case> = chunk.iter().map(|d| (*d, scenario)).collect();
        let results = evaluate_with_gradient_batch(args.scenario.engine, &cases);
        chunk.iter().zip(results).map(|(d, (e, g))| (*d, e, Some(g))).collect()
    });
    if !args.scenario.json {
        refuse_non_finite(&rows, None)?;
        emit(&args.scenario, &scenario, &criteria, &rows);
        return Ok(());
    }
    // The JSON adds the gradient with respect to the world, one dual-number pass per design.
    let world: Vec<WorldGradient> =
        in_lane_batches(&designs, |chunk| chunk.iter().map(|d| crate::sim::world_gradient(d, &scenario).1).collect::<Vec<_>>());
    refuse_non_finite(&rows, Some(&world))?;
    for (k, ((d, e, g), w)) in rows.iter().zip(&world).enumerate() {
        let mut v = evaluation_json(k, d, &scenario, e, g.as_ref());
        v["grad_world"] = json!(w);
        println!("{v}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_header_writes_tiny_values_short() {
        // Issue 35: `{}` wrote 5e-324 in 326 characters, and the header of a run with several
        // tiny values in 1,600.
        let scenario = Scenario::with_steps(5e-324, 5e-324, 10)
            .with_world(WorldField::ContactDamping, 5e-324)
            .with_world(WorldField::Kd, 1e-300)
            .with_world(WorldField::WeightEnergy, 1e-310)
            .with_bounds(crate::model::Bounds::SPEC.with(7, crate::model::Interval { lo: 1e-300, hi: 0.25 }));
        let header = table_header(&scenario);
        assert!(header.len() < 400, "{} characters: {header}", header.len());
        for text in ["g = 5e-324 m/s²", "force cap = 5e-324 N/kg", "kd 1e-300 (not SPEC's)", "contact_damping 5e-324", "A 1e-300..0.25"] {
            assert!(header.contains(text), "{text}: {header}");
        }
        // From 1e-6 to 1e21 the numbers are written as before.
        let spec = table_header(&Scenario::with_steps(3.71, 60.0, 2000).with_world(WorldField::Mu, 0.6));
        assert_eq!(spec, "g = 3.71 m/s², force cap = 60 N/kg, T = 2000 steps (8000 substeps), mu 0.6 (not SPEC's)");
    }

    #[test]
    fn each_world_flag_is_the_one_its_field_names() {
        // `WorldField::flag` names the flags in the library's messages (Python's, too): they
        // are these flags, and every field has one.
        let command = <WorldFlags as clap::Args>::augment_args(clap::Command::new("world"));
        for field in WorldField::ALL {
            let arg = command.get_arguments().find(|a| a.get_id() == field.key()).unwrap_or_else(|| panic!("no flag for {field}"));
            let value = arg.get_value_names().expect("a value name")[0].to_string();
            assert_eq!(format!("--{} <{value}>", arg.get_long().unwrap()), field.flag());
        }
    }
}
