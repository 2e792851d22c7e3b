//! Issue 11, point 9: property tests (proptest) over hostile design files, study
//! configurations and store files. Nothing panics; every error is one line; a configuration
//! that is accepted is within every bound and round-trips; a store file that is refused keeps
//! every byte and gets nothing beside it. Issue 21: the same over the Python boundary's checks
//! (`spheropod::arguments`, at the end of this file).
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
            match parse_designs(&text, &spheropod::model::Bounds::SPEC) {
                Ok(designs) => {
                    prop_assert!(!designs.is_empty());
                    for d in designs {
                        prop_assert!(d.raw.iter().all(|x| x.is_finite()), "{:?}", d.raw);
                        prop_assert!(d.theta_spec().iter().all(|x| x.is_finite()));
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

// Issue 21: the Python package's boundary. Every argument of `spheropod.simulate`,
// `loss_and_grad`, `to_theta`, `to_raw` and `optimize` reaches these functions
// (`spheropod::arguments`) as the text the extension makes of it: an int's decimal digits, a
// float's short and exact text, a str as it is. Refusals are one short, clean line naming the
// argument; what is accepted is within every bound.

use spheropod::arguments::{self, TrialArguments, Vectors};
use spheropod::limits::{MAX_BUDGET, MAX_DESIGNS, MAX_FORCE_CAP, MAX_GRAVITY, MAX_ITERS, MAX_STEPS, MAX_STUDY_SEED};
use spheropod::model::design::{BOUNDS, N_MORPHOLOGY, N_PARAMS};

/// Characters that break a line for Python's `str.splitlines` or a terminal, or reorder it on
/// screen: the C0 and C1 controls, the line and paragraph separators and the bidirectional
/// controls (Unicode's Bidi_Control).
fn is_raw_control(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{2028}' | '\u{2029}' | '\u{061c}' | '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

/// One short line: no raw control character, no number in more than 64 digits (a user's text
/// is shown up to 64 characters; a float takes at most 25), at most 600 characters.
fn one_clean_short_line(e: &str) -> Result<(), TestCaseError> {
    prop_assert!(!e.is_empty());
    prop_assert!(!e.chars().any(is_raw_control), "a raw control character: {:?}", e);
    let digits = e.split(|c: char| !c.is_ascii_digit()).map(str::len).max().unwrap_or(0);
    prop_assert!(digits <= 64, "a number of {} digits: {:?}", digits, e);
    prop_assert!(e.chars().count() <= 600, "{} characters: {:?}", e.chars().count(), e);
    Ok(())
}

/// The text of a hostile argument: any float as the extension writes it, integers of every
/// size, strings with control characters, line separators and bidirectional controls, long
/// strings, names in odd case.
fn hostile_text() -> impl Strategy<Value = String> {
    let special = prop::sample::select(vec![
        0.0,
        -0.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE,
        5e-324,
        1e-300,
        -1e-300,
        1e300,
        1e21,
        1e-7,
        0.00026,
        100.00000000000001,
        10000.000000000002,
        1e6,
        1000000.0000000001,
        0.5,
    ]);
    prop_oneof![
        3 => any::<f64>().prop_map(arguments::number_text),
        3 => special.prop_map(arguments::number_text),
        1 => (-1e7f64..1e7).prop_map(arguments::number_text),
        1 => any::<i64>().prop_map(|x| x.to_string()),
        1 => any::<u64>().prop_map(|x| x.to_string()),
        1 => any::<u128>().prop_map(|x| x.to_string()),
        1 => (0u32..128).prop_map(|k| (1u128 << k).to_string()),
        1 => (1usize..600).prop_map(|n| "9".repeat(n)),
        1 => (1usize..600).prop_map(|n| format!("-1{}", "0".repeat(n))),
        2 => "[ -~\\x00-\\x1f\\x7f\\u{85}\\u{a0}\\u{2028}\\u{2029}\\u{200e}\\u{202e}\\u{2066}\\u{feff}é]{0,12}",
        1 => (0usize..5000).prop_map(|n| "x".repeat(n)),
        2 => prop::sample::select(vec![
            "moon", "MOON", " moon ", "g2.5", "pluto", "", " ", "spec", "Spec", "rigid", "lanes", "LANES", "scalar", "adam", "Adam", "sgd",
            "random", "cmaes", "multistart", "last", "best", "1e6", "1e-300", "0x10", "+5", "1_000", "٣",
        ])
        .prop_map(String::from),
    ]
}

/// A valid value (most of the time) or a hostile one.
fn argument(valid: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![3 => prop::sample::select(valid).prop_map(String::from), 1 => hostile_text()]
}

fn optional_argument(valid: &'static [&'static str]) -> impl Strategy<Value = Option<String>> {
    prop_oneof![1 => Just(None), 3 => argument(valid).prop_map(Some)]
}

/// The arguments of a trial, each valid or hostile.
#[derive(Debug, Clone)]
struct Call {
    gravity: String,
    force_cap: String,
    seed: String,
    method: String,
    iters: Option<String>,
    steps: String,
    budget: Option<String>,
    final_design: String,
    grad_clip: Option<String>,
    study_seed: String,
    friction_time: Option<String>,
    engine: String,
    model: String,
    controller: String,
}

impl Call {
    fn arguments(&self) -> TrialArguments<'_> {
        TrialArguments {
            gravity: &self.gravity,
            force_cap: &self.force_cap,
            seed: &self.seed,
            method: &self.method,
            iters: self.iters.as_deref(),
            steps: &self.steps,
            budget: self.budget.as_deref(),
            final_design: &self.final_design,
            grad_clip: self.grad_clip.as_deref(),
            study_seed: &self.study_seed,
            friction_time: self.friction_time.as_deref(),
            engine: &self.engine,
            model: &self.model,
            controller: &self.controller,
        }
    }
}

fn call() -> impl Strategy<Value = Call> {
    let first = (
        argument(&["moon", "Earth", "3.71", "g2.5", "100"]),
        argument(&["60", "30", "0.5", "10000"]),
        argument(&["0", "7", "18446744073709551615"]),
        argument(&["adam", "sgd", "random", "cmaes", "multistart"]),
        optional_argument(&["1", "300", "100000"]),
        argument(&["1", "20", "2000", "100000"]),
        optional_argument(&["1", "700", "1350", "1000000"]),
    );
    let second = (
        argument(&["last", "best"]),
        optional_argument(&["1", "0.5"]),
        argument(&["0", "5", "9223372036854775807"]),
        optional_argument(&["0.002", "1", "0.0002604166666666667"]),
        argument(&["lanes", "scalar"]),
        argument(&["spec", "rigid"]),
        argument(&["cpg", "posture", "traction"]),
    );
    (first, second).prop_map(
        |(
            (gravity, force_cap, seed, method, iters, steps, budget),
            (final_design, grad_clip, study_seed, friction_time, engine, model, controller),
        )| {
            Call {
                gravity,
                force_cap,
                seed,
                method,
                iters,
                steps,
                budget,
                final_design,
                grad_clip,
                study_seed,
                friction_time,
                engine,
                model,
                controller,
            }
        },
    )
}

fn runner(cases: u32) -> proptest::test_runner::TestRunner {
    proptest::test_runner::TestRunner::new(ProptestConfig { cases, ..ProptestConfig::default() })
}

#[test]
fn python_arguments_never_panic_refusals_are_one_clean_short_line_and_accepted_ones_are_bounded() {
    runner(cases() * 4)
        .run(&call(), |c| {
            match arguments::trial(&c.arguments()) {
                Ok(t) => {
                    let (spec, s) = (&t.spec, &t.settings);
                    prop_assert!(spec.gravity > 0.0 && spec.gravity <= MAX_GRAVITY, "{}", spec.gravity);
                    prop_assert!(spec.force_cap > 0.0 && spec.force_cap <= MAX_FORCE_CAP, "{}", spec.force_cap);
                    prop_assert!(s.validate().is_ok());
                    prop_assert!(spec.scenario(s).validate().is_ok());
                    prop_assert!((1..=MAX_STEPS).contains(&s.steps) && (1..=MAX_ITERS).contains(&s.iters));
                    prop_assert!(!s.optimizer.is_descent() || s.descent_iters() <= MAX_ITERS);
                    prop_assert!(s.budget.is_none_or(|b| (1.0..=MAX_BUDGET).contains(&b)));
                    prop_assert!(s.study_seed <= MAX_STUDY_SEED);
                    prop_assert!(s.friction_time.is_finite() && s.friction_time >= spheropod::model::constants::H / 2.0);
                    // A float is read back exactly.
                    prop_assert_eq!(arguments::number_text(spec.force_cap).parse::<f64>().unwrap(), spec.force_cap);
                }
                Err(e) => one_clean_short_line(e.message())?,
            }
            match arguments::scenario(&c.gravity, &c.force_cap, &c.steps, c.friction_time.as_deref(), &c.model, &c.controller) {
                Ok(s) => {
                    prop_assert!(s.validate().is_ok() && s.gravity <= MAX_GRAVITY && s.force_cap <= MAX_FORCE_CAP && s.steps <= MAX_STEPS)
                }
                Err(e) => one_clean_short_line(e.message())?,
            }
            Ok(())
        })
        .unwrap();
}

/// The argument of a trial that a test changes, and the words that name it in a refusal (its
/// flag, or the setting's name in the library's check after the parsers).
const NAMED: [(&str, &[&str]); 14] = [
    ("gravity", &["'--gravity <G>'"]),
    ("force_cap", &["'--force-cap <A>'"]),
    ("seed", &["'--seed <N>'"]),
    ("method", &["'--optimizer <NAME>'"]),
    ("iters", &["'--iters <K>'"]),
    ("steps", &["'--steps <T>'"]),
    ("budget", &["'--budget <FPE>'", "budget "]),
    ("final_design", &["'--final-design <WHICH>'"]),
    ("grad_clip", &["'--grad-clip <C>'"]),
    ("study_seed", &["'--study-seed <S>'"]),
    ("friction_time", &["'--friction-time <TAU>'"]),
    ("engine", &["'--engine <ENGINE>'"]),
    ("model", &["'--model <MODEL>'"]),
    ("controller", &["'--controller <CONTROLLER>'"]),
];

#[test]
fn a_refused_python_argument_is_named() {
    let valid = Call {
        gravity: "moon".into(),
        force_cap: "60".into(),
        seed: "0".into(),
        method: "adam".into(),
        iters: None,
        steps: "20".into(),
        budget: None,
        final_design: "last".into(),
        grad_clip: None,
        study_seed: "0".into(),
        friction_time: None,
        engine: "lanes".into(),
        model: "spec".into(),
        controller: "cpg".into(),
    };
    assert!(arguments::trial(&valid.arguments()).is_ok());
    runner(cases() * 4)
        .run(&(0..NAMED.len(), hostile_text()), |(k, text)| {
            let mut c = valid.clone();
            let slot = match k {
                0 => &mut c.gravity,
                1 => &mut c.force_cap,
                2 => &mut c.seed,
                3 => &mut c.method,
                4 => c.iters.insert(String::new()),
                5 => &mut c.steps,
                6 => c.budget.insert(String::new()),
                7 => &mut c.final_design,
                8 => c.grad_clip.insert(String::new()),
                9 => &mut c.study_seed,
                10 => c.friction_time.insert(String::new()),
                11 => &mut c.engine,
                12 => &mut c.model,
                _ => &mut c.controller,
            };
            *slot = text;
            if let Err(e) = arguments::trial(&c.arguments()) {
                let (name, words) = NAMED[k];
                prop_assert!(words.iter().any(|w| e.message().contains(w)), "{} is not named: {}", name, e);
                one_clean_short_line(e.message())?;
            }
            Ok(())
        })
        .unwrap();
}

/// Odd numbers for a design array's entries.
fn entry() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -5.0f64..5.0,
        2 => any::<f64>(),
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, f64::MAX, 5e-324, 1e-300, -0.0, 20.0, -19.0]),
        2 => (0usize..N_MORPHOLOGY, 0.0f64..=1.0).prop_map(|(j, t)| BOUNDS[j].0 + t * (BOUNDS[j].1 - BOUNDS[j].0)),
    ]
}

#[test]
fn design_arrays_never_panic_and_accepted_designs_are_finite_and_in_bounds() {
    let dim = prop_oneof![4 => 0usize..4, 4 => Just(N_PARAMS), 1 => Just(N_PARAMS + 1), 1 => Just(MAX_DESIGNS + 1), 1 => Just(usize::MAX)];
    let shape = prop::collection::vec(dim, 0..4);
    let array = (shape, prop::collection::vec(entry(), 4 * N_PARAMS), any::<bool>());
    runner(cases() * 4)
        .run(&array, |(shape, pool, theta)| {
            let vectors = if theta { Vectors::Theta } else { Vectors::Raw };
            let batch = match arguments::batch(&shape, vectors) {
                Ok(b) => b,
                Err(e) => {
                    one_clean_short_line(e.message())?;
                    prop_assert!(e.message().contains(vectors.field()) || e.message().contains("design"), "{}", e);
                    return Ok(());
                }
            };
            prop_assert!(batch.count >= 1 && batch.count <= MAX_DESIGNS && shape.last() == Some(&N_PARAMS));
            if batch.count > 4 {
                return Ok(());
            }
            let values = &pool[..batch.count * N_PARAMS];
            match arguments::designs(batch, values, vectors, &spheropod::model::Bounds::SPEC) {
                Ok(designs) => {
                    prop_assert_eq!(designs.len(), batch.count);
                    for d in designs {
                        prop_assert!(d.raw.iter().all(|u| u.is_finite()), "{:?}", d.raw);
                        let t = d.theta_spec();
                        for j in 0..N_MORPHOLOGY {
                            prop_assert!(t[j] >= BOUNDS[j].0 && t[j] <= BOUNDS[j].1, "theta[{}] = {}", j, t[j]);
                        }
                    }
                }
                Err(e) => {
                    one_clean_short_line(e.message())?;
                    prop_assert!(e.message().contains(vectors.field()), "{}", e);
                }
            }
            Ok(())
        })
        .unwrap();
}
