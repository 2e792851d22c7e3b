//! Running a study into its store: the trials not yet stored (of this shard), in canonical
//! order, on a rayon pool of `jobs` threads.
//!
//! Each trial runs on one thread and depends only on its identity and the configuration, so
//! its numbers are bit-identical whatever `jobs`, the order or the sharding. Finished trials
//! go through a channel to the calling thread, which writes each in its own transaction and
//! reports progress; so a kill loses at most the trials in flight. Setting the stop flag
//! (Ctrl-C) starts nothing new and cancels the trials in flight; finished rows stay.

use crate::optimize::trial::{failed_record, panic_message};
use crate::optimize::{run_trial, TrialSettings, TrialSpec};
use crate::study::config::Shard;
use crate::study::record::{TrialRecord, TrialStatus};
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

/// A function that runs one trial; `None` means it was cancelled through the stop flag.
pub type TrialFn<'f> = dyn Fn(&TrialSpec, &TrialSettings, &AtomicBool) -> Option<TrialRecord> + Sync + 'f;

/// The trial function of a real study: [`run_trial`], cancelled when `stop` is set.
pub fn spec_trial(spec: &TrialSpec, settings: &TrialSettings, stop: &AtomicBool) -> Option<TrialRecord> {
    let mut watch = |_: &crate::optimize::Iteration<'_>| {
        if stop.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    run_trial(spec, settings, &mut watch).ok()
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
    let share = match options.shard {
        Some(s) => s.select(config.trials()),
        None => config.trials(),
    };
    let finished = store.finished_keys()?;
    let planned = share.len();
    let pending: Vec<TrialSpec> = share
        .into_iter()
        .filter(|t| !finished.contains(&TrialKey::new(&t.environment, t.force_cap, t.seed)))
        .collect();
    let already = planned - pending.len();
    let mut summary = store.summary()?;
    progress.start(planned, &summary, pending.len());

    let jobs = options.jobs.max(1).min(pending.len().max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("trial-{i}"))
        .build()
        .map_err(|e| StoreError::Sqlite { path: store.path().to_path_buf(), detail: format!("cannot start {jobs} threads: {e}") })?;
    let next = AtomicUsize::new(0);
    let stop = options.stop;
    let (tx, rx) = mpsc::channel::<TrialRecord>();
    let mut ran = 0;
    let mut failed_now = 0;
    let mut skipped_updates = 0;
    let mut error: Option<StoreError> = None;
    let halt = AtomicBool::new(false);

    std::thread::scope(|scope| {
        let pending = &pending;
        let settings = &settings;
        let next = &next;
        let halt = &halt;
        scope.spawn(move || {
            pool.scope(|s| {
                for _ in 0..jobs {
                    let tx = tx.clone();
                    s.spawn(move |_| loop {
                        if stop.load(Ordering::Relaxed) || halt.load(Ordering::Relaxed) {
                            break;
                        }
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(spec) = pending.get(i) else { break };
                        let record = match catch_unwind(AssertUnwindSafe(|| trial(spec, settings, stop))) {
                            Ok(Some(r)) => r,
                            Ok(None) => break,
                            Err(payload) => {
                                let why = format!("panicked: {}", panic_message(payload.as_ref()).replace('\n', " "));
                                failed_record(spec, settings, why)
                            }
                        };
                        if tx.send(record).is_err() {
                            break;
                        }
                    });
                }
            });
            drop(tx);
        });
        for record in rx {
            if error.is_some() {
                continue;
            }
            match store.insert(&record) {
                Ok(()) => {
                    ran += 1;
                    skipped_updates += record.skipped_updates;
                    match &record.status {
                        TrialStatus::Done => summary.done += 1,
                        TrialStatus::Failed(_) => {
                            summary.failed += 1;
                            failed_now += 1;
                        }
                    }
                    summary.survivors += record.survivor as usize;
                    progress.trial_stored(&record, &summary);
                }
                Err(e) => {
                    halt.store(true, Ordering::Relaxed);
                    error = Some(e);
                }
            }
        }
    });
    progress.finish();
    if let Some(e) = error {
        return Err(e);
    }
    let summary = store.summary()?;
    Ok(RunReport {
        planned,
        already,
        ran,
        failed_now,
        skipped_updates,
        summary,
        interrupted: already + ran < planned,
        wall: started.elapsed(),
        // Adam's or SGD's K; for the other methods their budget in Adam iterations (loss + gradient).
        trial_iterations: ran * (settings.budget_fpe() / settings.gradient_cost + 1e-9).floor() as usize,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::config::StudyConfig;

    fn small() -> StudyConfig {
        let mut c = StudyConfig { iters: 2, steps: 10, force_caps: vec![60.0], ..StudyConfig::default() };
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
        let opts = RunOptions { jobs: 2, shard: None, stop: &stop };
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
        let r = run_study(&mut store, &RunOptions { jobs: 2, shard: None, stop: &stop }, &mut Quiet).unwrap();
        assert_eq!(r.ran, 0);
        assert!(r.interrupted);
    }
}
