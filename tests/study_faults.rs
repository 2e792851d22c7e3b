//! Faults (issue 3, point 6): trials that fail are stored as `failed` and the study goes on;
//! a store that is locked by another study, corrupt, foreign or unwritable gives one line
//! `error: ...` naming the file, exit code 2, and is left byte for byte as it was.

mod study_support;

use spheropod::optimize::{OptimizerKind, Problem, SimProblem, TrialSettings, TrialSpec};
use spheropod::sim::Engine;
use spheropod::study::runner::{run_study_with, spec_trial, Quiet, RunOptions};
use spheropod::study::{Store, StudyConfig, TrialStatus};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};
use study_support::{bin, bytes, count, rows, run_err, small_study, SMALL};

fn study_args(db: &Path) -> Vec<String> {
    let mut a = vec!["study".to_string(), "--db".into(), db.to_str().unwrap().into()];
    a.extend(SMALL.iter().map(|s| s.to_string()));
    a
}

fn err(args: &[String]) -> String {
    run_err(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn non_finite_trials_are_stored_as_failed_and_the_study_goes_on() {
    // A gravity with no finite result is refused at the door (issue 11) ...
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let e = run_err(&["study", "--db", db.to_str().unwrap(), "--envs", "moon,1e300", "--caps", "60", "--seeds", "2"]);
    assert!(e.contains("gravity must be at most 100 m/s²") && e.contains("1e300"), "{e}");
    assert!(!db.exists());
    // ... so a simulator fault is injected behind it: trials of the second environment run at
    // g = 1e300 and end non-finite; they are stored as failed and the study goes on.
    let mut config = StudyConfig {
        trial: spheropod::optimize::TrialSettings { optimizer: OptimizerKind::Adam, iters: 3, steps: 40, ..StudyConfig::default().trial },
        force_caps: vec![60.0],
        ..StudyConfig::default()
    };
    config.environments.truncate(2);
    for e in &mut config.environments {
        e.seeds = 2;
    }
    let mut store = Store::open_for_study(&db, &config, None).unwrap();
    let absurd = |spec: &TrialSpec, settings: &TrialSettings, stop: &AtomicBool, _: &mut dyn Problem| {
        let mut spec = spec.clone();
        if spec.environment == "Moon" {
            spec.gravity = 1e300;
        }
        // The fault must reach the simulator, so this trial evaluates its own scenario.
        spec_trial(&spec, settings, stop, &mut SimProblem::new(spec.scenario(settings)))
    };
    let stop = AtomicBool::new(false);
    let report =
        run_study_with(&mut store, &RunOptions { jobs: 2, shard: None, stop: &stop, engine: Engine::default() }, &mut Quiet, &absurd)
            .unwrap();
    assert_eq!((report.ran, report.failed_now, report.skipped_updates), (4, 2, 6));
    let records = store.records().unwrap();
    assert_eq!(records.len(), 4);
    for r in &records {
        if r.environment == "Titan" {
            assert_eq!(r.status, TrialStatus::Done);
        } else {
            assert_eq!(r.environment, "Moon");
            assert_eq!(r.skipped_updates, 3);
            assert!(matches!(&r.status, TrialStatus::Failed(why) if why.contains("not finite")), "{:?}", r.status);
            assert!(r.final_loss.is_nan() && !r.survivor);
        }
    }
}

#[test]
fn a_panicking_trial_is_stored_as_failed_and_the_study_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = StudyConfig {
        trial: spheropod::optimize::TrialSettings { iters: 2, steps: 20, ..StudyConfig::default().trial },
        force_caps: vec![60.0],
        ..StudyConfig::default()
    };
    config.environments.truncate(1);
    config.environments[0].seeds = 4;
    let mut store = Store::open_for_study(dir.path().join("s.sqlite"), &config, None).unwrap();
    let boom = |spec: &TrialSpec, settings: &TrialSettings, stop: &AtomicBool, problem: &mut dyn Problem| {
        if spec.seed == 1 {
            panic!("injected fault");
        }
        spec_trial(spec, settings, stop, problem)
    };
    let stop = AtomicBool::new(false);
    let report =
        run_study_with(&mut store, &RunOptions { jobs: 2, shard: None, stop: &stop, engine: Engine::default() }, &mut Quiet, &boom)
            .unwrap();
    assert_eq!((report.ran, report.failed_now, report.interrupted), (4, 1, false));
    let records = store.records().unwrap();
    assert_eq!(records.len(), 4);
    let failed: Vec<_> = records.iter().filter(|r| r.status != TrialStatus::Done).collect();
    assert_eq!(failed.len(), 1);
    assert_eq!(failed[0].seed, 1);
    assert_eq!(failed[0].status, TrialStatus::Failed("panicked: injected fault".into()));
}

#[test]
fn a_store_in_use_by_another_study_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("busy.sqlite");
    // Long enough (800 trials, about a minute) that the first study is still running, and so
    // still holding the store, when the second gives up waiting for it (`LOCK_WAIT`, 1 s): a
    // study of 40 short trials ended within that wait, and the second then resumed a finished store.
    let long = ["--envs", "moon,earth", "--caps", "60", "--seeds", "400", "--iters", "30", "--steps", "4000", "--jobs", "1"];
    let mut first = bin()
        .args(["study", "--db", db.to_str().unwrap()])
        .args(long)
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while count(&db) == 0 && Instant::now() < deadline && first.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut args = vec!["study", "--db", db.to_str().unwrap()];
    args.extend_from_slice(&long);
    let e = run_err(&args);
    assert!(first.try_wait().unwrap().is_none(), "the first study ended before the second was refused");
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(e.contains("busy.sqlite is in use by another study"), "{e}");
    // The lock dies with its process: the store resumes at once.
    assert!(count(&db) >= 1);
}

#[test]
fn a_lock_held_through_the_library_is_refused_too() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    small_study(&db, &[]);
    let config = Store::open_read_only(&db).unwrap().config().clone();
    let held = Store::open_for_study(&db, &config, None).unwrap();
    let before = rows(&db);
    let e = err(&study_args(&db));
    assert!(e.contains("in use by another study"), "{e}");
    drop(held);
    assert_eq!(rows(&db), before);
}

#[test]
fn a_file_that_is_not_a_database_is_refused_and_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("junk.sqlite");
    std::fs::write(&db, "this is not a database\n".repeat(200)).unwrap();
    let before = bytes(&db);
    let e = err(&study_args(&db));
    assert!(e.contains("junk.sqlite is not a SQLite database"), "{e}");
    let e = run_err(&["merge", dir.path().join("out.sqlite").to_str().unwrap(), db.to_str().unwrap()]);
    assert!(e.contains("junk.sqlite is not a SQLite database"), "{e}");
    assert_eq!(bytes(&db), before);
}

#[test]
fn a_damaged_store_is_refused_and_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("damaged.sqlite");
    small_study(&db, &[]);
    let mut data = bytes(&db);
    assert!(data.len() > 3 * 4096);
    for b in &mut data[4096..4096 + 64] {
        *b = 0xA5;
    }
    std::fs::write(&db, &data).unwrap();
    let e = err(&study_args(&db));
    assert!(e.contains("damaged.sqlite"), "{e}");
    assert!(e.contains("corrupt") || e.contains("not a SQLite database") || e.contains("not a spheropod"), "{e}");
    assert_eq!(bytes(&db), data);
}

#[test]
fn a_foreign_database_is_refused_and_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("other.sqlite");
    {
        let c = rusqlite::Connection::open(&db).unwrap();
        c.execute_batch("CREATE TABLE notes (t TEXT); INSERT INTO notes VALUES ('keep me');").unwrap();
    }
    let before = bytes(&db);
    let e = err(&study_args(&db));
    assert!(e.contains("other.sqlite is not a spheropod study store"), "{e}");
    assert_eq!(bytes(&db), before);
}

#[test]
fn an_unwritable_path_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain-file");
    std::fs::write(&file, "x").unwrap();
    let e = err(&study_args(&file.join("s.sqlite")));
    assert!(e.contains("cannot write the store") && e.contains("s.sqlite"), "{e}");
    let e = err(&study_args(dir.path()));
    assert!(e.contains("it is a directory"), "{e}");
    let e = run_err(&[
        "optimize",
        "--gravity",
        "moon",
        "--force-cap",
        "60",
        "--seed",
        "0",
        "--iters",
        "1",
        "--steps",
        "10",
        "--out",
        file.join("x.json").to_str().unwrap(),
    ]);
    assert!(e.contains("cannot write"), "{e}");
}

#[test]
fn another_configuration_is_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    small_study(&db, &[]);
    let before = rows(&db);
    let mut args = vec!["study".to_string(), "--db".into(), db.to_str().unwrap().into()];
    args.extend(["--envs", "moon,earth", "--caps", "30,120", "--seeds", "2", "--iters", "4", "--steps", "60"].map(String::from));
    let e = err(&args);
    assert!(e.contains("different configuration") && e.contains("environments.Moon.seeds is 3 there but 2 here"), "{e}");
    let mut sgd = study_args(&db);
    let at = sgd.iter().position(|a| a == "--optimizer").unwrap();
    sgd[at + 1] = "sgd".into();
    let e = err(&sgd);
    assert!(e.contains("optimizer is adam there but sgd here"), "{e}");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "iters = 4\nlearning_rate = 0.1\n").unwrap();
    let e = run_err(&["study", "--config", bad.to_str().unwrap(), "--db", db.to_str().unwrap()]);
    assert!(e.contains("bad.toml") && e.contains("learning_rate"), "{e}");
    assert_eq!(rows(&db), before);
}

#[test]
fn a_malformed_configuration_names_the_file_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text, field) in [
        ("type.toml", "iters = \"many\"\n", "field iters"),
        ("negative.toml", "iters = 3\nsteps = -1\n", "field steps"),
        ("nested.toml", "[survivor]\nmin_d_x = \"x\"\n", "field min_d_x"),
        ("unknown.toml", "itrs = 3\n", "unknown field `itrs`"),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let db = dir.path().join("never.sqlite");
        let e = run_err(&["study", "--config", path.to_str().unwrap(), "--db", db.to_str().unwrap()]);
        assert!(e.contains(name) && e.contains(field), "{e}");
        assert!(!db.exists(), "nothing is created for a bad configuration");
    }
}
