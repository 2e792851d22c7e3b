//! `spheropod report` (the analyses, figures, tables and page of a study store) and
//! `spheropod animate` (an animated GIF of one stored trial or of a design file).

use super::{CliResult, Failure};
use crate::analysis::coverage::ExpectedCell;
use crate::model::design_file::load_designs;
use crate::model::Design;
use crate::parse;
use crate::report::motion::{simulate, write_frame_png, write_gif};
use crate::report::{write_report, ReportInput};
use crate::study::store::{code_version, Store};
use crate::study::TrialRecord;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `spheropod report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The engine that re-simulates runs for animation: lanes or scalar (the same frames, bit
    /// for bit).
    #[arg(long, value_name = "ENGINE", default_value_t)]
    pub engine: crate::sim::Engine,
    /// The study store to report on.
    #[arg(long, value_name = "PATH", default_value = super::study::DEFAULT_DB)]
    pub db: PathBuf,
    /// The output directory (index.html, summary.md, figures/, tables/, motion/).
    #[arg(long, value_name = "DIR", default_value = "results/report")]
    pub out: PathBuf,
    /// Skip the animations (GIFs and the page's player).
    #[arg(long)]
    pub no_motion: bool,
    /// Another study store to show beside this one (survival, body mass, gaits, findings),
    /// e.g. SPEC's Adam beside the default study; named by its optimizer.
    #[arg(long, value_name = "PATH")]
    pub baseline: Option<PathBuf>,
}

/// Arguments of `spheropod compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The study stores, in the order the tables show them (e.g. SPEC's, the rigid model's with
    /// SPEC's CPG, the rigid model's with posture control).
    #[arg(value_name = "STORE", required = true, num_args = 1..)]
    pub stores: Vec<PathBuf>,
    /// The studies' names in the tables, one per store, in order (default: from each store's
    /// configuration: its model, controller and optimiser).
    #[arg(long = "label", value_name = "NAME", allow_hyphen_values = true)]
    pub labels: Vec<String>,
    /// The output directory (index.html, compare.md, figures/, tables/).
    #[arg(long, value_name = "DIR", default_value = "results/compare")]
    pub out: PathBuf,
    /// Bootstrap replicates per study.
    #[arg(long, value_name = "N", default_value_t = crate::analysis::bootstrap::RESAMPLES, value_parser = parse::resamples, allow_hyphen_values = true)]
    pub resamples: usize,
    /// The bootstrap's random seed.
    #[arg(long, value_name = "SEED", default_value_t = crate::analysis::bootstrap::SEED, value_parser = parse::seed, allow_hyphen_values = true)]
    pub seed: u64,
}

/// Arguments of `spheropod animate`: a stored trial (`--db`, `--trial`) or a design
/// (`--design`, `--gravity`, `--force-cap`).
#[derive(Args, Debug)]
pub struct AnimateArgs {
    /// The engine that re-simulates runs for animation: lanes or scalar (the same frames, bit
    /// for bit).
    #[arg(long, value_name = "ENGINE", default_value_t)]
    pub engine: crate::sim::Engine,
    /// The study store holding the trial.
    #[arg(long, value_name = "PATH", conflicts_with_all = ["design", "gravity", "force_cap", "world_file"])]
    pub db: Option<PathBuf>,
    /// The trial, as ENVIRONMENT/FORCE_CAP/SEED (e.g. Earth/60/3).
    #[arg(long, value_name = "ID")]
    pub trial: Option<String>,
    /// A design file holding one design ({"raw": [...]} or {"theta": [...]}).
    #[arg(long, value_name = "FILE")]
    pub design: Option<PathBuf>,
    /// The gravity and the force cap (with --design).
    #[command(flatten)]
    pub conditions: super::simulate::Conditions,
    /// Control steps T (with --design, default SPEC's 2000 or the world file's; a stored trial
    /// uses its own).
    #[arg(long, value_name = "T", value_parser = parse::steps, allow_hyphen_values = true)]
    pub steps: Option<usize>,
    /// Friction regularisation time tau_f in s (with --design; default SPEC's 0.002 or the
    /// world file's; a stored trial uses its study's).
    #[arg(long, value_name = "TAU", value_parser = parse::friction_time, allow_hyphen_values = true)]
    pub friction_time: Option<f64>,
    /// The model (with --design; a stored trial uses its study's): spec (SPEC's, the default)
    /// or rigid (docs/RIGID.md). A rigid body is drawn as a sphere, so its orientation does not
    /// show.
    #[arg(long, value_name = "MODEL", default_value_t)]
    pub model: crate::sim::Model,
    /// What drives the legs (with --design; a stored trial uses its study's): cpg (SPEC's
    /// open-loop CPG, the default), posture (docs/RIGID.md §14) or traction (docs/RIGID.md
    /// §16); the last two need --model rigid.
    #[arg(long, value_name = "CONTROLLER", default_value_t)]
    pub controller: crate::sim::Controller,
    /// The world and the mass budget (with --design; a stored trial uses its study's).
    #[command(flatten)]
    pub world: super::simulate::WorldFlags,
    /// The bounds of the morphology parameters (with --design; a stored trial uses its study's).
    #[command(flatten)]
    pub bounds: super::simulate::BoundFlags,
    /// The GIF to write (a name ending in .png writes one still frame instead, at --at).
    #[arg(long, value_name = "FILE.gif")]
    pub out: PathBuf,
    /// With --out FILE.png: the time of the still frame, s.
    #[arg(long, value_name = "SECONDS", default_value = "2.0", value_parser = parse::seconds, allow_hyphen_values = true)]
    pub at: f64,
}

fn open(db: &PathBuf) -> Result<(Store, Vec<TrialRecord>), Failure> {
    let store = Store::open_read_only(db)?;
    let records = store.records()?;
    Ok((store, records))
}

/// `spheropod report`.
pub fn report(args: ReportArgs) -> CliResult {
    let (store, records) = open(&args.db)?;
    if records.is_empty() {
        return Err(Failure(format!("{}: the store holds no trials yet; nothing to report", args.db.display())));
    }
    let config = store.config().clone();
    let info = store.info().clone();
    let expected: Vec<ExpectedCell> = config
        .force_caps
        .iter()
        .flat_map(|&cap| {
            config.environments.iter().map(move |e| ExpectedCell {
                environment: e.name.clone(),
                gravity: e.gravity,
                force_cap: cap,
                seeds: e.seeds as u64,
            })
        })
        .collect();
    let mut provenance = vec![
        ("store".to_string(), args.db.display().to_string()),
        ("trials stored".to_string(), format!("{} (the configuration asks for {})", records.len(), config.trial_count())),
        ("made by".to_string(), store.code_version().to_string()),
        ("store created".to_string(), info.created_at.clone()),
        ("report made by".to_string(), code_version()),
        ("optimizer".to_string(), {
            let s = config.trial_settings();
            if config.trial.optimizer.is_descent() {
                format!(
                    "{}, K = {} iterations, T = {} steps, final design: {} iterate",
                    config.trial.optimizer,
                    s.descent_iters(),
                    config.trial.steps,
                    s.final_design.name()
                )
            } else {
                format!(
                    "{}, budget {} forward-pass equivalents per trial, T = {} steps",
                    config.trial.optimizer,
                    s.budget_fpe(),
                    config.trial.steps
                )
            }
        }),
    ];
    if let Some(shard) = info.shard {
        provenance.push(("shard".to_string(), format!("this store holds shard {shard} of the study")));
    }
    // The analyses read stored numbers only; the animations re-simulate the best runs, and
    // that path knows SPEC's model only.
    let baseline = match &args.baseline {
        None => None,
        Some(path) => {
            let (base_store, base_records) = open(path)?;
            if base_records.is_empty() {
                return Err(Failure(format!("{}: the baseline store holds no trials yet; nothing to compare with", path.display())));
            }
            // Only the stored records are compared, so a baseline of any model will do.
            let label = store_label(base_store.config());
            provenance.push(("baseline".to_string(), format!("{} ({label})", path.display())));
            Some(crate::report::baseline::Baseline { label, records: base_records, criteria: base_store.config().trial.survivor })
        }
    };
    let input = ReportInput {
        baseline,
        records,
        criteria: config.trial.survivor,
        expected,
        configuration: config.to_toml(),
        provenance,
        motion: !args.no_motion,
        settings: config.trial_settings(),
        engine: args.engine,
    };
    let outcome = write_report(&input, &args.out)?;
    println!("report of {} trials ({} survivors) written to {}", outcome.trials, outcome.survivors, outcome.index.display());
    for line in outcome.coverage.describe() {
        println!("  partial: {line}");
    }
    let agrees = outcome.findings.iter().filter(|f| f.verdict == crate::analysis::findings::Verdict::Agrees).count();
    println!("  findings: {agrees} of {} agree with the paper", outcome.findings.len());
    Ok(())
}

/// How a store's study is named beside another: its optimiser, and its model and controller
/// where they are not SPEC's (`adam`, `adam, rigid model, posture controller`).
fn store_label(c: &crate::study::config::StudyConfig) -> String {
    match (c.trial.model, c.trial.controller) {
        (crate::sim::Model::Spec, _) => c.trial.optimizer.to_string(),
        (model, crate::sim::Controller::Cpg) => format!("{}, {model} model", c.trial.optimizer),
        (model, controller) => format!("{}, {model} model, {controller} controller", c.trial.optimizer),
    }
}

/// The text of a name as the page shows it: cleaned of control characters.
fn clean(name: &str) -> String {
    crate::report::text::clean(name)
}

/// The studies' names in the tables, each its own: a store's label, and where a later one's is
/// an earlier one's (two stores of one configuration), the later with its file's name, else
/// (the same file name in another folder) its path, else (one store given twice) its place
/// among the stores. Compared as the page shows them, cleaned of control characters.
fn distinct_labels(labels: Vec<String>, stores: &[PathBuf]) -> Vec<String> {
    let mut out: Vec<String> = labels.iter().map(|l| clean(l)).collect();
    for k in 1..out.len() {
        if !out[..k].contains(&out[k]) {
            continue;
        }
        let path = &stores[k];
        let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
        let candidates =
            [format!("{} ({name})", out[k]), format!("{} ({})", out[k], path.display()), format!("{} (store {})", out[k], k + 1)]
                .map(|c| clean(&c));
        let free = |c: &String| !out.iter().enumerate().any(|(j, l)| j != k && l == c);
        out[k] = candidates.iter().find(|c| free(c)).unwrap_or(&candidates[2]).clone();
    }
    out
}

/// `spheropod compare`.
pub fn compare(args: CompareArgs) -> CliResult {
    if !args.labels.is_empty() && args.labels.len() != args.stores.len() {
        return Err(Failure(format!("--label: {} names for {} stores; give one per store, or none", args.labels.len(), args.stores.len())));
    }
    let mut studies = Vec::new();
    for (k, path) in args.stores.iter().enumerate() {
        let (store, records) = open(path)?;
        if records.is_empty() {
            return Err(Failure(format!("{}: the store holds no trials yet; nothing to compare", path.display())));
        }
        let label = match args.labels.get(k) {
            Some(l) if l.trim().is_empty() => return Err(Failure(format!("--label {}: a name must not be empty", k + 1))),
            // Two columns of one name could not be told apart (the page shows the names
            // cleaned of control characters, so names alike once cleaned are alike).
            Some(l) if args.labels[..k].iter().any(|m| clean(m) == clean(l)) => {
                return Err(Failure(format!(
                    "--label {}: '{}' names an earlier store too; give each store its own name",
                    k + 1,
                    crate::number::shown(l)
                )))
            }
            Some(l) => l.clone(),
            None => store_label(store.config()),
        };
        studies.push(crate::report::compare::Study {
            label,
            source: path.display().to_string(),
            records,
            criteria: store.config().trial.survivor,
        });
    }
    let labels = distinct_labels(studies.iter().map(|s| s.label.clone()).collect(), &args.stores);
    for (study, label) in studies.iter_mut().zip(labels) {
        study.label = label;
    }
    let settings = crate::analysis::bootstrap::Settings { resamples: args.resamples, seed: args.seed };
    let bar = indicatif::ProgressBar::new((settings.resamples * studies.len()) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("bootstrap [{bar:30}] {pos}/{len} replicates (ETA {eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let outcome = crate::report::compare::write_comparison(&studies, settings, &args.out, &|| bar.inc(1))?;
    bar.finish_and_clear();
    println!("comparison of {} studies written to {}", studies.len(), outcome.index.display());
    for (label, r) in &outcome.studies {
        let n = |j: crate::analysis::bootstrap::Judgement| r.findings.iter().filter(|f| f.judgement == j).count();
        use crate::analysis::bootstrap::Judgement as J;
        println!(
            "  {label}: {} of {} findings agree, {} differ, {} inconclusive, {} without data",
            n(J::Agrees),
            r.findings.len(),
            n(J::Differs),
            n(J::Inconclusive),
            n(J::NoData)
        );
    }
    Ok(())
}

/// Parse `ENV/CAP/SEED`.
fn parse_trial(id: &str) -> Result<(String, f64, u64), Failure> {
    let parts: Vec<&str> = id.split('/').map(str::trim).collect();
    let bad = || Failure(format!("--trial must be ENVIRONMENT/FORCE_CAP/SEED (e.g. Earth/60/3), got '{}'", crate::number::shown(id)));
    if parts.len() != 3 {
        return Err(bad());
    }
    let cap: f64 = parts[1].parse().map_err(|_| bad())?;
    let seed: u64 = parts[2].parse().map_err(|_| bad())?;
    Ok((parts[0].to_string(), cap, seed))
}

/// `spheropod animate`.
pub fn animate(args: AnimateArgs) -> CliResult {
    let (design, scenario, title) = match (&args.db, &args.design) {
        (Some(db), None) => {
            let trial = args.trial.as_deref().ok_or("--db needs --trial ENVIRONMENT/FORCE_CAP/SEED")?;
            let (env, cap, seed) = parse_trial(trial)?;
            let (store, records) = open(db)?;
            let r = records
                .iter()
                .find(|r| r.environment.eq_ignore_ascii_case(&env) && r.force_cap == cap && r.seed == seed)
                .ok_or_else(|| Failure(format!("{}: no trial {trial} in the store", db.display())))?;
            let design = Design::from_raw(r.design_raw).map_err(|e| Failure(format!("trial {trial}: {e}")))?;
            // The store's numbers meet the same bounds as a command line's (another program may
            // have written them): no simulation without a finite result.
            if crate::limits::check_gravity(r.gravity).is_err() || crate::limits::check_force_cap(r.force_cap).is_err() {
                return Err(Failure(format!(
                    "{}: trial {trial} has gravity {:?} and force cap {:?}, outside (0, {}] m/s² and (0, {}] N/kg",
                    db.display(),
                    r.gravity,
                    r.force_cap,
                    crate::limits::MAX_GRAVITY,
                    crate::limits::MAX_FORCE_CAP
                )));
            }
            let scenario = store.config().trial_settings().scenario_for(r.gravity, r.force_cap, r.steps);
            (design, scenario, format!("{} · {} N/kg · seed {}", r.environment, r.force_cap, r.seed))
        }
        (None, Some(file)) => {
            let run = super::simulate::OneRun {
                conditions: args.conditions,
                steps: args.steps,
                friction_time: args.friction_time,
                model: args.model,
                controller: args.controller,
            };
            let scenario = args.bounds.on(super::simulate::scenario_of(&run, &args.world)?);
            scenario.validate()?;
            // A design given as `theta` is converted within the run's bounds.
            let designs = load_designs(file, &scenario.bounds)?;
            if designs.len() != 1 {
                return Err(Failure(format!("{}: holds {} designs; animate takes one", file.display(), designs.len())));
            }
            let name = file.file_stem().and_then(|s| s.to_str()).unwrap_or("design").to_string();
            (designs[0], scenario, format!("{name} · g {} m/s² · {} N/kg", scenario.gravity, scenario.force_cap))
        }
        _ if args.trial.is_some() => return Err("--trial needs --db PATH".into()),
        _ => return Err("give either --db PATH --trial ID or --design FILE --gravity G --force-cap A".into()),
    };
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Failure(format!("{}: cannot create directory: {e}", dir.display())))?;
    }
    let motion = simulate(&design, &scenario, 1, title, args.engine);
    if args.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        let k = ((args.at / motion.dt).round() as usize).min(motion.pos.len().saturating_sub(1));
        write_frame_png(&motion, k, &args.out)?;
        println!("wrote {} (frame at t = {:.2} s, d_x = {:.3} m)", args.out.display(), k as f64 * motion.dt, motion.d_x);
        return Ok(());
    }
    write_gif(&motion, &args.out)?;
    println!("wrote {} ({:.2} s, d_x = {:.3} m)", args.out.display(), motion.pos.len() as f64 * motion.dt, motion.d_x);
    Ok(())
}
