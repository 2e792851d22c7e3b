//! Running a study into its store: the trials not yet stored (of this shard), in canonical
//! order, on a rayon pool of `jobs` threads.
//!
//! Each trial runs on one thread and depends only on its identity and the configuration, so
//! its numbers are bit-identical whatever `jobs`, the order or the sharding. Finished trials
//! go through a channel to the calling thread, which writes each in its own transaction and
//! reports progress; so a kill loses at most the trials in flight. Setting the stop flag
//! (Ctrl-C) starts nothing new and cancels the trials in flight; finished rows stay.

use crate::optimize::lockstep::Batcher;
use crate::optimize::record::{TrialRecord, TrialStatus};
use crate::optimize::trial::run_trial_on;
use crate::optimize::trial::{failed_record, panic_message};
use crate::optimize::{Problem, SimProblem, TrialSettings, TrialSpec};
use crate::sim::{lane_width, Engine};
use crate::study::config::{Shard, StudyConfig};
use crate::study::store::{Store, StoreError, Summary, TrialKey};
use std::ops::ControlFlow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How to run a study.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions<'a> {
    /// Worker threads.
    pub jobs: usize,
    /// Run only this shard's trials (the store must hold the same shard).
    pub shard: Option<Shard>,
    /// When set, start no new trial and cancel those in flight.
    pub stop: &'a AtomicBool,
    /// The engine. With the lanes, each worker runs trials in lockstep groups of the lane
    /// width (`optimize::lockstep`); every trial's numbers are the same either way.
    pub engine: Engine,
}

/// Progress callbacks, all on the calling thread.
pub trait StudyProgress {
    /// Before the first trial: this run's share of trials, and what the store holds already.
    fn start(&mut self, _planned: usize, _already: &Summary, _to_run: usize) {}
    /// After each trial is stored, with the store's counts so far.
    fn trial_stored(&mut self, _record: &TrialRecord, _summary: &Summary) {}
    /// After the last trial (or the interruption).
    fn finish(&mut self) {}
}

/// Progress that shows nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl StudyProgress for Quiet {}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// Trials of this run's share (the study, or the shard).
    pub planned: usize,
    /// Already stored before this run (skipped).
    pub already: usize,
    /// Run and stored now.
    pub ran: usize,
    /// Stored now with status `failed`.
    pub failed_now: usize,
    /// Updates skipped for a non-finite gradient, over the trials run now.
    pub skipped_updates: usize,
    /// The store's counts at the end.
    pub summary: Summary,
    /// Stopped before every trial was stored.
    pub interrupted: bool,
    /// Wall time of this run.
    pub wall: Duration,
    /// Trial-iterations run now (`ran · K`; for a method that is not a descent, its budget in
    /// loss + gradient evaluations).
    pub trial_iterations: usize,
}

/// A function that runs one trial with its evaluations going to the problem it is given (the
/// trial's scenario); `None` means it was cancelled through the stop flag.
pub type TrialFn<'f> = dyn Fn(&TrialSpec, &TrialSettings, &AtomicBool, &mut dyn Problem) -> Option<TrialRecord> + Sync + 'f;

/// The trial function of a real study: [`run_trial_on`], cancelled when `stop` is set.
pub fn spec_trial(spec: &TrialSpec, settings: &TrialSettings, stop: &AtomicBool, problem: &mut dyn Problem) -> Option<TrialRecord> {
    let mut watch = |_: &crate::optimize::Iteration<'_>| {
        if stop.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    run_trial_on(spec, settings, &mut watch, problem).ok()
}

/// Run the study the store holds (its configuration) into it, skipping stored trials.
pub fn run_study(store: &mut Store, options: &RunOptions<'_>, progress: &mut dyn StudyProgress) -> Result<RunReport, StoreError> {
    run_study_with(store, options, progress, &spec_trial)
}

/// [`run_study`] with another trial function (tests inject faults through it). A panic in
/// `trial` is caught and stored as a failed trial, and the study goes on.
pub fn run_study_with(
    store: &mut Store,
    options: &RunOptions<'_>,
    progress: &mut dyn StudyProgress,
    trial: &TrialFn<'_>,
) -> Result<RunReport, StoreError> {
    let started = Instant::now();
    let config = store.config().clone();
    let settings = config.trial_settings();
    let (planned, pending) = pending_trials(store, &config, options.shard)?;
    let already = planned - pending.len();
    let mut summary = store.summary()?;
    progress.start(planned, &summary, pending.len());

    let jobs = options.jobs.max(1).min(pending.len().max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("trial-{i}"))
        .build()
        .map_err(|e| StoreError::Sqlite { path: store.path().to_path_buf(), detail: format!("cannot start {jobs} threads: {e}") })?;
    let (tx, rx) = mpsc::channel::<TrialRecord>();
    let halt = AtomicBool::new(false);
    let mut tally = Tally::default();

    std::thread::scope(|scope| {
        let (pending, settings, halt) = (&pending, &settings, &halt);
        scope.spawn(move || run_workers(&pool, jobs, pending, settings, options, trial, halt, tx));
        tally = store_records(store, rx, &mut summary, progress, halt);
    });
    progress.finish();
    if let Some(e) = tally.error {
        return Err(e);
    }
    let summary = store.summary()?;
    // Every row into the store file itself, so that the file alone is the study even while a
    // reader keeps it open (which stops SQLite from doing so when the study closes it).
    store.checkpoint()?;
    let ran = tally.ran;
    Ok(RunReport {
        planned,
        already,
        ran,
        failed_now: tally.failed_now,
        skipped_updates: tally.skipped_updates,
        summary,
        interrupted: already + ran < planned,
        wall: started.elapsed(),
        // Adam's or SGD's K; for the other methods their budget in Adam iterations (loss + gradient).
        trial_iterations: ran * (settings.budget_fpe() / settings.gradient_cost + 1e-9).floor() as usize,
    })
}

/// The trials of the study (or of its shard): how many in all, and those not yet in the store,
/// in the study's order.
fn pending_trials(store: &Store, config: &StudyConfig, shard: Option<Shard>) -> Result<(usize, Vec<TrialSpec>), StoreError> {
    let share = match shard {
        Some(s) => s.select(config.trials()),
        None => config.trials(),
    };
    let finished = store.finished_keys()?;
    let planned = share.len();
    let pending = share.into_iter().filter(|t| !finished.contains(&TrialKey::new(&t.environment, t.force_cap, t.seed))).collect();
    Ok((planned, pending))
}

/// What storing the records of one run counted.
#[derive(Default)]
struct Tally {
    ran: usize,
    failed_now: usize,
    skipped_updates: usize,
    error: Option<StoreError>,
}

/// `jobs` workers on `pool`, each taking the next group of pending trials (a lane group for
/// the lane engine, one trial for the scalar engine) until none is left, the run is stopped,
/// or the store failed (`halt`); every record goes to `tx`.
#[allow(clippy::too_many_arguments)]
fn run_workers(
    pool: &rayon::ThreadPool,
    jobs: usize,
    pending: &[TrialSpec],
    settings: &TrialSettings,
    options: &RunOptions<'_>,
    trial: &TrialFn<'_>,
    halt: &AtomicBool,
    tx: mpsc::Sender<TrialRecord>,
) {
    let next = AtomicUsize::new(0);
    let next = &next;
    let group = match options.engine {
        Engine::Lanes => lane_width(),
        Engine::Scalar => 1,
    };
    let stop = options.stop;
    pool.scope(|s| {
        for _ in 0..jobs {
            let tx = tx.clone();
            s.spawn(move |_| loop {
                if stop.load(Ordering::Relaxed) || halt.load(Ordering::Relaxed) {
                    break;
                }
                let first = next.fetch_add(group, Ordering::Relaxed);
                if first >= pending.len() {
                    break;
                }
                let specs = &pending[first..(first + group).min(pending.len())];
                if !run_group(specs, settings, stop, options.engine, trial, &tx) {
                    break;
                }
            });
        }
    });
    drop(tx);
}

/// Store every record from `rx` as it arrives, keeping `summary` and the progress up to date;
/// on the first store error, halt the workers and drop the rest.
fn store_records(
    store: &mut Store,
    rx: mpsc::Receiver<TrialRecord>,
    summary: &mut Summary,
    progress: &mut dyn StudyProgress,
    halt: &AtomicBool,
) -> Tally {
    let mut tally = Tally::default();
    for record in rx {
        if tally.error.is_some() {
            continue;
        }
        match store.insert(&record) {
            Ok(()) => {
                tally.ran += 1;
                tally.skipped_updates += record.skipped_updates;
                match &record.status {
                    TrialStatus::Done => summary.done += 1,
                    TrialStatus::Failed(_) => {
                        summary.failed += 1;
                        tally.failed_now += 1;
                    }
                }
                summary.survivors += record.survivor as usize;
                progress.trial_stored(&record, summary);
            }
            Err(e) => {
                halt.store(true, Ordering::Relaxed);
                tally.error = Some(e);
            }
        }
    }
    tally
}

/// Run one group of trials and send each record as it finishes: a lone trial on this thread
/// against a [`SimProblem`], or several in lockstep, one thread each, with this thread
/// serving their evaluations ([`Batcher`]). A panic in `trial` becomes a failed record.
/// Returns false once a trial was cancelled or the receiver is gone.
fn run_group(
    specs: &[TrialSpec],
    settings: &TrialSettings,
    stop: &AtomicBool,
    engine: Engine,
    trial: &TrialFn<'_>,
    tx: &mpsc::Sender<TrialRecord>,
) -> bool {
    let one = |spec: &TrialSpec, problem: &mut dyn Problem| -> Option<TrialRecord> {
        match catch_unwind(AssertUnwindSafe(|| trial(spec, settings, stop, problem))) {
            Ok(record) => record,
            Err(payload) => {
                let why = format!("panicked: {}", panic_message(payload.as_ref()).replace('\n', " "));
                Some(failed_record(spec, settings, why))
            }
        }
    };
    if specs.len() == 1 {
        let spec = &specs[0];
        let mut problem = SimProblem::with_engine(spec.scenario(settings), engine);
        return match one(spec, &mut problem) {
            Some(record) => tx.send(record).is_ok(),
            None => false,
        };
    }
    let batcher = Batcher::new(engine);
    let problems: Vec<_> = specs.iter().map(|spec| batcher.problem(spec.scenario(settings))).collect();
    let carried_on = AtomicBool::new(true);
    std::thread::scope(|scope| {
        for (spec, mut problem) in specs.iter().zip(problems) {
            let (tx, carried_on, one) = (tx.clone(), &carried_on, &one);
            std::thread::Builder::new()
                .name(format!("trial-{}-{}", spec.environment, spec.seed))
                .spawn_scoped(scope, move || {
                    let record = one(spec, &mut problem);
                    drop(problem);
                    let sent = record.is_some_and(|r| tx.send(r).is_ok());
                    if !sent {
                        carried_on.store(false, Ordering::Relaxed);
                    }
                })
                .expect("start a trial thread");
        }
        batcher.serve(specs.len());
    });
    carried_on.load(Ordering::Relaxed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::config::StudyConfig;

    fn small() -> StudyConfig {
        let mut c = StudyConfig {
            trial: crate::optimize::TrialSettings { iters: 2, steps: 10, ..StudyConfig::default().trial },
            force_caps: vec![60.0],
            ..StudyConfig::default()
        };
        c.environments.truncate(2);
        for e in c.environments.iter_mut() {
            e.seeds = 3;
        }
        c
    }

    #[test]
    fn runs_everything_once_then_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sqlite");
        let stop = AtomicBool::new(false);
        let mut store = Store::open_for_study(&path, &small(), None).unwrap();
        let opts = RunOptions { jobs: 2, shard: None, stop: &stop, engine: Engine::default() };
        let r = run_study(&mut store, &opts, &mut Quiet).unwrap();
        assert_eq!((r.planned, r.already, r.ran, r.interrupted), (6, 0, 6, false));
        assert_eq!(r.trial_iterations, 12);
        let again = run_study(&mut store, &opts, &mut Quiet).unwrap();
        assert_eq!((again.already, again.ran), (6, 0));
    }

    #[test]
    fn a_stop_flag_starts_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let mut store = Store::open_for_study(dir.path().join("s.sqlite"), &small(), None).unwrap();
        let stop = AtomicBool::new(true);
        let r = run_study(&mut store, &RunOptions { jobs: 2, shard: None, stop: &stop, engine: Engine::default() }, &mut Quiet).unwrap();
        assert_eq!(r.ran, 0);
        assert!(r.interrupted);
    }
}
