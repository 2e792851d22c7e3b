//! Issue 11, point 9: property tests (proptest) over hostile design files, study
//! configurations and store files. Nothing panics; every error is one line; a configuration
//! that is accepted is within every bound and round-trips; a store file that is refused keeps
//! every byte and gets nothing beside it.
//!
//! CI runs a brief pass (`PROPTEST_CASES` unset: 64 cases per property); a longer run is
//! `PROPTEST_CASES=5000 cargo test --release --test fuzz` (docs/RELIABILITY.md has its counts).

use proptest::prelude::*;
use spheropod::model::design_file::parse_designs;
use spheropod::study::config::{Overrides, StudyConfig};
use spheropod::study::Store;
use std::path::Path;
use std::sync::OnceLock;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)
}

/// Numbers a hostile file would hold.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|x| format!("{x:?}")),
        any::<i64>().prop_map(|x| x.to_string()),
        any::<u64>().prop_map(|x| x.to_string()),
        Just("1e400".to_string()),
        Just("-1e400".to_string()),
        Just("NaN".to_string()),
        Just("0".to_string()),
        Just("9".repeat(400)),
        (-20.0f64..20.0).prop_map(|x| format!("{x}")),
    ]
}

/// JSON-ish text: mostly well-formed designs with odd values, sometimes garbage.
fn design_text() -> impl Strategy<Value = String> {
    let array = prop::collection::vec(number(), 0..14).prop_map(|v| format!("[{}]", v.join(","))).boxed();
    let key = prop_oneof![Just("raw".to_string()), Just("theta".to_string()), "[a-z\"\\\\]{0,6}".prop_map(|k| k)];
    let object = prop::collection::vec((key, array.clone()), 0..3)
        .prop_map(|kv| format!("{{{}}}", kv.iter().map(|(k, v)| format!("\"{k}\": {v}")).collect::<Vec<_>>().join(",")))
        .boxed();
    prop_oneof![
        4 => object.clone(),
        2 => prop::collection::vec(object, 0..4).prop_map(|v| format!("[{}]", v.join(","))),
        1 => array,
        1 => ".{0,200}",
        1 => (1usize..5000).prop_map(|n| format!("{}{}", "[".repeat(n), "]".repeat(n))),
    ]
}

/// A TOML value for a configuration key.
fn toml_value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|x| x.to_string()),
        Just("9223372036854775807".to_string()),
        (0i64..500_000).prop_map(|x| x.to_string()),
        any::<f64>().prop_map(|x| if x.is_finite() {
            format!("{x:?}")
        } else if x.is_nan() {
            "nan".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        }),
        (0.0f64..200.0).prop_map(|x| format!("{x:?}")),
        "\"[ -~\\x00-\\x1f\\u{2028}\\u{FFFF}]{0,12}\"".prop_map(|s| format!("{s:?}")),
        Just("\"adam\"".to_string()),
        Just("\"sgd\"".to_string()),
        prop::collection::vec((0.0f64..20000.0).prop_map(|x| format!("{x:?}")), 0..4).prop_map(|v| format!("[{}]", v.join(", "))),
    ]
}

fn config_text() -> impl Strategy<Value = String> {
    let key = prop::sample::select(vec![
        "iters",
        "steps",
        "study_seed",
        "optimizer",
        "force_caps",
        "noise_sigma_0",
        "noise_decay_fraction",
        "grad_clip",
        "friction_time",
        "unknown_key",
    ]);
    let top = prop::collection::vec((key, toml_value()), 0..6);
    let env = (toml_value(), toml_value(), toml_value())
        .prop_map(|(n, g, s)| format!("[[environments]]\nname = {n}\ngravity = {g}\nseeds = {s}\n"));
    let envs = prop::collection::vec(env, 0..3);
    let survivor = prop::collection::vec(
        (prop::sample::select(vec!["min_d_x", "max_body_contact_frac", "max_body_penetration", "max_leg_overlap"]), toml_value()),
        0..3,
    );
    prop_oneof![
        8 => (top, survivor, envs).prop_map(|(top, survivor, envs)| {
            let mut s: String = top.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
            if !survivor.is_empty() {
                s.push_str("[survivor]\n");
                s.extend(survivor.iter().map(|(k, v)| format!("{k} = {v}\n")));
            }
            s.extend(envs);
            s
        }),
        1 => ".{0,200}",
    ]
}

fn one_line(e: &str) {
    assert!(!e.contains('\n') && !e.contains('\r'), "not one line: {e:?}");
    assert!(!e.is_empty());
}

#[test]
fn design_files_never_panic_and_errors_are_one_line() {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig { cases: cases(), ..ProptestConfig::default() });
    runner
        .run(&design_text(), |text| {
            match parse_designs(&text) {
                Ok(designs) => {
                    prop_assert!(!designs.is_empty());
                    for d in designs {
                        prop_assert!(d.raw.iter().all(|x| x.is_finite()), "{:?}", d.raw);
                        prop_assert!(d.theta().iter().all(|x| x.is_finite()));
                    }
                }
                Err(e) => one_line(&e.to_string()),
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn configurations_never_panic_and_accepted_ones_are_bounded_and_round_trip() {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig { cases: cases() * 4, ..ProptestConfig::default() });
    runner
        .run(&config_text(), |text| {
            match StudyConfig::resolve(Some(&text), &Overrides::default()) {
                Ok(c) => {
                    prop_assert!(c.validate().is_ok());
                    prop_assert!(c.trial_count() <= spheropod::limits::MAX_TRIALS);
                    prop_assert!(c.trial.steps <= spheropod::limits::MAX_STEPS && c.trial.iters <= spheropod::limits::MAX_ITERS);
                    for e in &c.environments {
                        prop_assert!(e.gravity > 0.0 && e.gravity <= spheropod::limits::MAX_GRAVITY);
                        prop_assert_eq!(e.name.trim(), e.name.as_str());
                    }
                    let back = StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap();
                    prop_assert_eq!(back, c);
                }
                Err(e) => one_line(&e.to_string()),
            }
            Ok(())
        })
        .unwrap();
}

/// A small valid store's bytes (rollback journal, so the file is the whole database).
fn store_bytes() -> &'static (Vec<u8>, StudyConfig) {
    static STORE: OnceLock<(Vec<u8>, StudyConfig)> = OnceLock::new();
    STORE.get_or_init(|| {
        use spheropod::optimize::{run_trial, Unobserved};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sqlite");
        let mut config = StudyConfig {
            trial: spheropod::optimize::TrialSettings { iters: 2, steps: 20, ..StudyConfig::default().trial },
            force_caps: vec![60.0],
            ..StudyConfig::default()
        };
        config.environments.truncate(2);
        for e in &mut config.environments {
            e.seeds = 2;
        }
        {
            let mut store = Store::open_for_study(&path, &config, None).unwrap();
            for t in config.trials() {
                store.insert(&run_trial(&t, &config.trial_settings(), &mut Unobserved).unwrap()).unwrap();
            }
        }
        let c = rusqlite::Connection::open(&path).unwrap();
        c.query_row("PRAGMA journal_mode = DELETE", [], |r| r.get::<_, String>(0)).unwrap();
        drop(c);
        (std::fs::read(&path).unwrap(), config)
    })
}

#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, byte: u8 },
    Truncate(usize),
    Header { at: usize, byte: u8 },
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    let one = prop_oneof![
        4 => (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Mutation::Flip { at, byte }),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        3 => (0usize..100, any::<u8>()).prop_map(|(at, byte)| Mutation::Header { at, byte }),
    ];
    prop::collection::vec(one, 1..6)
}

fn siblings(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().to_string()).collect();
    v.sort();
    v
}

#[test]
fn damaged_store_files_never_panic_and_refused_ones_are_untouched() {
    let (valid, config) = store_bytes();
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig { cases: cases(), ..ProptestConfig::default() });
    runner
        .run(&mutations(), |muts| {
            let mut data = valid.clone();
            for m in &muts {
                match *m {
                    Mutation::Flip { at, byte } if !data.is_empty() => {
                        let i = at % data.len();
                        data[i] ^= byte | 1;
                    }
                    Mutation::Truncate(n) => data.truncate(n % (valid.len() + 1)),
                    Mutation::Header { at, byte } if at < data.len() => data[at] = byte,
                    _ => {}
                }
            }
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("s.sqlite");
            std::fs::write(&path, &data).unwrap();
            // Readers: no panic, an error or records; never a change.
            match Store::open_read_only(&path) {
                Ok(store) => {
                    let _ = store.records();
                    let _ = store.summary();
                }
                Err(e) => one_line(&e.to_string()),
            }
            prop_assert_eq!(std::fs::read(&path).unwrap(), data.clone(), "a reader changed the file");
            prop_assert_eq!(siblings(dir.path()), vec!["s.sqlite".to_string()]);
            // A writer: refused means untouched.
            match Store::open_for_study(&path, config, None) {
                Ok(store) => {
                    let _ = store.records();
                }
                Err(e) => {
                    one_line(&e.to_string());
                    prop_assert_eq!(std::fs::read(&path).unwrap(), data, "a refused store changed: {}", e);
                    prop_assert_eq!(siblings(dir.path()), vec!["s.sqlite".to_string()], "{}", e);
                }
            }
            Ok(())
        })
        .unwrap();
}
