//! `spheropod terrain`: one study per slope and ground (one store each, resumable), then the
//! heat maps, the climb limits and the page.

use super::study::StudyFlags;
use super::{CliResult, Failure, StoreCommand};
use crate::analysis::terrain::World;
use crate::parse;
use crate::report::terrain::write_terrain;
use crate::study::runner::{run_study, Quiet, RunOptions};
use crate::study::store::Store;
use crate::terrain::Terrain;
use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// Arguments of `spheropod terrain`.
#[derive(Args, Debug)]
pub struct TerrainArgs {
    /// The engine: lanes or scalar (the same numbers, bit for bit).
    #[arg(long, value_name = "ENGINE", default_value_t)]
    pub engine: crate::sim::Engine,
    /// Slopes in degrees, comma-separated (default 0,10,25,35).
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = parse::slope, allow_hyphen_values = true)]
    pub slopes: Option<Vec<f64>>,
    /// Friction coefficients mu of the ground, comma-separated (default SPEC's 0.9).
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = parse::mu, allow_hyphen_values = true)]
    pub mus: Option<Vec<f64>>,
    /// The study every world runs, as `spheropod study` takes it (but the slope and the
    /// ground: --slopes, --mus; each world sets its slope_deg and mu over the file and flags).
    #[command(flatten)]
    pub study: StudyFlags,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "J", value_parser = parse::jobs, allow_hyphen_values = true)]
    pub jobs: Option<usize>,
    /// Directory of the stores, one per world, `slope-S-mu-M.sqlite` (default results/terrain).
    #[arg(long, value_name = "DIR", default_value = "results/terrain")]
    pub dir: PathBuf,
    /// Directory of the page, tables and figures (default: DIR/report).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `spheropod terrain`.
pub fn terrain(args: TerrainArgs) -> CliResult {
    if args.study.trial.world.slope_deg.is_some() {
        return Err("--slope: a terrain study sweeps the slope; give its slopes with --slopes".into());
    }
    if args.study.trial.world.mu.is_some() {
        return Err("--mu: a terrain study sweeps the ground; give its friction coefficients with --mus".into());
    }
    let defaults = Terrain::default();
    let terrain = Terrain { slopes: args.slopes.clone().unwrap_or(defaults.slopes), mus: args.mus.clone().unwrap_or(defaults.mus) };
    let (toml_text, overrides) = args.study.source()?;
    // The flags were refused above, so a slope or a ground among the overrides is the world
    // file's.
    for (key, flag) in [("slope_deg", "--slopes"), ("mu", "--mus")] {
        if overrides.trial.contains_key(key) {
            let path = args.study.trial.world.world_file.as_deref().unwrap_or(std::path::Path::new("")).display().to_string();
            return Err(Failure(format!("{path}: [world] {key}: a terrain study sweeps it; give its values with {flag}")));
        }
    }
    // Every world's configuration is checked before any runs.
    let configs = terrain.configs(toml_text.as_deref(), &overrides).map_err(|e| args.study.failure(e))?;
    std::fs::create_dir_all(&args.dir).map_err(|e| Failure(format!("{}: cannot create directory: {e}", args.dir.display())))?;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let stop = AtomicBool::new(false);
    let bar = indicatif::ProgressBar::new(configs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("terrain [{bar:30}] {pos}/{len} worlds, {msg} (ETA {eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let mut worlds = Vec::new();
    let mut provenance = Vec::new();
    for (surface, config) in configs {
        let (slope, mu) = (surface.slope_deg, surface.mu);
        let path = Terrain::store_path(&args.dir, surface);
        let world = Terrain::describe(surface);
        bar.set_message(format!("{world}: {} trials", config.trial_count()));
        let in_terrain = |e| Failure::of_store(e, StoreCommand::Terrain);
        let mut store = Store::open_for_study(&path, &config, None).map_err(in_terrain)?;
        let r =
            run_study(&mut store, &RunOptions { jobs, shard: None, stop: &stop, engine: args.engine }, &mut Quiet).map_err(in_terrain)?;
        bar.inc(1);
        bar.suspend(|| {
            eprintln!(
                "terrain: {world}: {} trials ({} run now, {} already there) in {:.1} s -> {}",
                r.planned,
                r.ran,
                r.already,
                r.wall.as_secs_f64(),
                path.display()
            )
        });
        let records = store.records().map_err(in_terrain)?;
        provenance.push((world, format!("{} ({} trials)", path.display(), records.len())));
        worlds.push(World { slope_deg: slope, mu, records, criteria: config.trial.survivor });
    }
    bar.finish_and_clear();
    provenance.push(("made by".into(), crate::study::store::code_version()));
    let out = args.out.unwrap_or_else(|| args.dir.join("report"));
    let outcome = write_terrain(&worlds, &provenance, &out)?;
    println!("terrain study of {} worlds written to {}", worlds.len(), outcome.index.display());
    for l in &outcome.limits {
        println!("  {} ({} m/s²) at {} N/kg, mu {}: {}", l.environment, l.gravity, l.force_cap, l.mu, l.describe());
    }
    Ok(())
}
