//! `spheropod league`: every method on the same starts and budget (one study store per
//! method, resumable), then the table and the figure.

use super::{CliResult, Failure, StoreCommand};
use crate::league::{write_outputs, League};
use crate::optimize::OptimizerKind;
use crate::parse;
use crate::study::runner::{run_study, Quiet, RunOptions};
use crate::study::store::Store;
use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// Arguments of `spheropod league`.
#[derive(Args, Debug)]
pub struct LeagueArgs {
    /// The engine: lanes (trials in lockstep groups of the SIMD width, several designs per
    /// core) or scalar (one design at a time); both give the same numbers bit for bit.
    #[arg(long, value_name = "ENGINE", default_value_t)]
    pub engine: crate::sim::Engine,
    /// Methods, comma-separated (default: adam,sgd,random,cmaes,multistart).
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = |s: &str| s.parse::<OptimizerKind>(), allow_hyphen_values = true)]
    pub methods: Option<Vec<OptimizerKind>>,
    /// Environments (default: the reduced study, moon,mars,g6.5,earth).
    #[arg(long, value_name = "LIST", value_delimiter = ',', allow_hyphen_values = true)]
    pub envs: Option<Vec<String>>,
    /// Force caps (default: 30,60).
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = parse::force_cap, allow_hyphen_values = true)]
    pub caps: Option<Vec<f64>>,
    /// Seeds per environment and force cap (default 16).
    #[arg(long, value_name = "N", value_parser = parse::seeds, allow_hyphen_values = true)]
    pub seeds: Option<usize>,
    /// Budget per trial, forward-pass equivalents of the model (default 1350 = 300 Adam
    /// iterations at SPEC's 4.5).
    #[arg(long, value_name = "FPE", value_parser = parse::budget, allow_hyphen_values = true)]
    pub budget: Option<f64>,
    /// The study seed of the league's starts (default 1; the multi-start constants were tuned on 2).
    #[arg(long, value_name = "S", value_parser = parse::study_seed, allow_hyphen_values = true)]
    pub study_seed: Option<u64>,
    /// Control steps per rollout (default SPEC's 2000).
    #[arg(long, value_name = "T", value_parser = parse::steps, allow_hyphen_values = true)]
    pub steps: Option<usize>,
    /// The model: spec (SPEC's point masses, the default) or rigid (docs/RIGID.md), each
    /// method's gradient at the model's measured price.
    #[arg(long, value_name = "MODEL", default_value = "spec")]
    pub model: crate::sim::Model,
    /// What drives the legs: cpg (SPEC's open-loop CPG, the default), posture (the rigid
    /// model's levelling reflex, docs/RIGID.md §14) or traction (the rigid model's
    /// traction-aware virtual-model controller, docs/RIGID.md §16); the last two need
    /// --model rigid.
    #[arg(long, value_name = "CONTROLLER", default_value = "cpg")]
    pub controller: crate::sim::Controller,
    /// The world and the mass budget of every trial.
    #[command(flatten)]
    pub world: super::simulate::WorldFlags,
    /// The bounds of the morphology parameters of every trial.
    #[command(flatten)]
    pub bounds: super::simulate::BoundFlags,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "J", value_parser = parse::jobs, allow_hyphen_values = true)]
    pub jobs: Option<usize>,
    /// Directory of the stores, one per method, `<method>.sqlite` (default results/league).
    #[arg(long, value_name = "DIR", default_value = "results/league")]
    pub dir: PathBuf,
    /// Directory of the table and the figure (default: the stores' directory).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `spheropod league`.
pub fn league(args: LeagueArgs) -> CliResult {
    let mut l = League::reduced();
    if let Some(m) = args.methods {
        l.methods = m;
    }
    // A world file's gravity and force cap are the league's one environment and cap, unless
    // the flags name theirs (which follow).
    let (world, trial) = args.world.overrides()?;
    l.trial = trial;
    if let Some(g) = world.as_ref().and_then(|w| w.gravity) {
        l.envs = vec![crate::number::short(g).to_string()];
    }
    if let Some(a) = world.as_ref().and_then(|w| w.force_cap) {
        l.caps = vec![a];
    }
    if let Some(e) = args.envs {
        l.envs = e;
    }
    if let Some(c) = args.caps {
        l.caps = c;
    }
    if let Some(n) = args.seeds {
        l.seeds = n;
    }
    if let Some(b) = args.budget {
        l.budget = b;
    }
    if let Some(s) = args.study_seed {
        l.study_seed = s;
    }
    l.steps = args.steps;
    l.model = args.model;
    l.controller = args.controller;
    if !args.bounds.is_empty() {
        let bounds = toml::Value::try_from(&args.bounds).map_err(|e| Failure(e.to_string()))?;
        crate::study::config::merge_over(&mut l.trial, toml::Table::from_iter([("bounds".to_string(), bounds)]));
    }
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let stop = AtomicBool::new(false);
    let mut all = Vec::new();
    for (m, config) in l.configs()? {
        let path = League::store_path(&args.dir, m);
        let in_league = |e| Failure::of_store(e, StoreCommand::League);
        let mut store = Store::open_for_study(&path, &config, None).map_err(in_league)?;
        let r =
            run_study(&mut store, &RunOptions { jobs, shard: None, stop: &stop, engine: args.engine }, &mut Quiet).map_err(in_league)?;
        eprintln!(
            "league: {m}: {} trials ({} run now, {} already there) in {:.1} s -> {}",
            r.planned,
            r.ran,
            r.already,
            r.wall.as_secs_f64(),
            path.display()
        );
        all.push((m.name().to_string(), store.records()?));
    }
    let out = args.out.unwrap_or(args.dir.clone());
    let header = format!(
        "League: {} on {} at {} N/kg, {} seeds, study seed {}, budget {} forward-pass equivalents per trial \
         (a loss + gradient counts {} of them), horizon T = {}{}.",
        l.methods.iter().map(|m| m.name()).collect::<Vec<_>>().join(", "),
        l.envs.join(", "),
        l.caps.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(" and "),
        l.seeds,
        l.study_seed,
        l.budget,
        crate::optimize::Cost::of(l.model).gradient,
        l.steps.unwrap_or(crate::model::constants::STEPS),
        if l.model == crate::sim::Model::Spec { String::new() } else { format!(", {} model", l.model) }
            + &if l.controller.is_cpg() { String::new() } else { format!(", {} controller", l.controller) }
            + &l.trial.iter().map(|(k, v)| format!(", {k} {v}")).collect::<String>(),
    );
    let files = write_outputs(&out, &all, l.budget, &header).map_err(|e| Failure(e.to_string()))?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}
