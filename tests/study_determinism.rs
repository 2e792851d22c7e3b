//! A trial's numbers do not depend on the threads, the order or how the study is configured
//! (flags or a file): the real binary, `--jobs 1` against `--jobs 2`.

mod study_support;

use spheropod::study::Store;
use study_support::{rows, run_ok, small_study, SMALL};

#[test]
fn jobs_one_and_two_store_identical_rows() {
    let dir = tempfile::tempdir().unwrap();
    let (one, two) = (dir.path().join("one.sqlite"), dir.path().join("two.sqlite"));
    small_study(&one, &["--jobs", "1"]);
    small_study(&two, &["--jobs", "2"]);
    let (a, b) = (rows(&one), rows(&two));
    assert_eq!(a.len(), 12);
    assert_eq!(a, b);
    let records = Store::open_read_only(&one).unwrap().records().unwrap();
    assert!(records.iter().all(|r| r.optimizer == "adam" && r.iters == 4 && r.loss_curve.len() == 4));
}

#[test]
fn a_config_file_from_print_config_is_the_same_study() {
    let dir = tempfile::tempdir().unwrap();
    let mut args = vec!["study", "--print-config"];
    args.extend_from_slice(&SMALL);
    let toml = String::from_utf8(run_ok(&args).stdout).unwrap();
    assert!(toml.contains("iters = 4") && toml.contains("[[environments]]"), "{toml}");
    let file = dir.path().join("study.toml");
    std::fs::write(&file, &toml).unwrap();
    let (by_flags, by_file) = (dir.path().join("flags.sqlite"), dir.path().join("file.sqlite"));
    small_study(&by_flags, &[]);
    run_ok(&["study", "--config", file.to_str().unwrap(), "--db", by_file.to_str().unwrap(), "--jobs", "1"]);
    assert_eq!(rows(&by_flags), rows(&by_file));
    // The file's configuration is the flags' configuration, so flags may resume it.
    let again = small_study(&by_file, &[]);
    assert!(String::from_utf8_lossy(&again.stdout).contains("0 run now"));
}

#[test]
fn the_default_config_is_specs_full_study() {
    let toml = String::from_utf8(run_ok(&["study", "--print-config"]).stdout).unwrap();
    let c: spheropod::study::StudyConfig = toml::from_str(&toml).unwrap();
    assert_eq!(c, spheropod::study::StudyConfig::default());
    assert_eq!(c.trial_count(), 900);
    assert_eq!((c.trial.iters, c.trial.steps), (300, 2000));
}

#[test]
fn optimize_reproduces_the_studys_trial() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    small_study(&db, &[]);
    let out = dir.path().join("one.json");
    run_ok(&[
        "optimize",
        "--gravity",
        "earth",
        "--force-cap",
        "120",
        "--seed",
        "2",
        "--optimizer",
        "adam",
        "--iters",
        "4",
        "--steps",
        "60",
        "--out",
        out.to_str().unwrap(),
    ]);
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let records = Store::open_read_only(&db).unwrap().records().unwrap();
    let r = records.iter().find(|r| r.environment == "Earth" && r.force_cap == 120.0 && r.seed == 2).unwrap();
    let loss = doc["final_loss"].as_f64().unwrap();
    assert!((loss - r.final_loss).abs() <= 4.0 * f64::EPSILON * loss.abs(), "{loss} vs {}", r.final_loss);
    assert_eq!(doc["survivor"].as_bool().unwrap(), r.survivor);
}
