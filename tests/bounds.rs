//! The bounds of the morphology parameters as a field of the scenario and of the trial
//! settings (issue 20): SPEC's by default (and then absent from the files), the map from raw
//! `u` to physical `theta` and its derivative in other bounds under both models and both
//! engines, the exact gradient, the checks, the command line and the study configuration.

mod world_support;
use world_support::*;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use spheropod::model::design::{BODY_RADIUS, LEG_RADIUS, N_MORPHOLOGY, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH, STRIDE_AMPLITUDE};
use spheropod::model::{Bounds, Design, Interval};
use spheropod::sim::rigid;
use spheropod::sim::{Controller, Model, Scenario};

/// Bounds other than SPEC's, each parameter changed in one of them at least; the last is SPEC's.
fn all_bounds() -> [Bounds; 4] {
    let i = |lo, hi| Interval { lo, hi };
    [
        Bounds::SPEC.with(BODY_RADIUS, i(0.15, 0.45)).with(STRIDE_AMPLITUDE, i(0.0, 0.1)),
        Bounds::SPEC
            .with(LEG_RADIUS, i(0.05, 0.1))
            .with(LEG_RADIUS + 1, i(0.02, 0.3))
            .with(LEG_RADIUS + 2, i(0.04, 0.12))
            .with(LEG_RADIUS + 3, i(0.06, 0.2)),
        Bounds::SPEC.with(STANCE_HALF_LENGTH, i(0.25, 0.6)).with(STANCE_HALF_WIDTH, i(0.05, 0.2)),
        Bounds::SPEC,
    ]
}

/// A batch whose neighbours have different bounds, under both models and both controllers:
/// the lanes give the scalar engine's bits; each case alone gives them too; the bounds change
/// the loss and the masses (the radii are theta's).
#[test]
fn the_lanes_equal_the_scalar_engine_in_any_bounds() {
    let bounds = all_bounds();
    let cases = mixed_cases(30, bounds.len(), 6, |k, _, s| s.with_bounds(bounds[k]));
    assert!(cases.windows(2).any(|w| w[0].1.bounds != w[1].1.bounds && w[0].1.model == w[1].1.model));
    assert_lanes_equal_scalar(&cases);
    let d = Design::centre();
    for model in [Model::Spec, Model::Rigid] {
        let spec = Scenario::with_steps(3.71, 60.0, 60).with_model(model);
        let loss = spec.evaluate(&d).loss;
        assert_eq!(spec.with_bounds(Bounds::SPEC).evaluate(&d).loss.to_bits(), loss.to_bits());
        // The third bounds (the stance's) leave SPEC's model's loss of the centre design the
        // same to the bit (its point-mass legs do not touch each other): checked under the
        // rigid model only.
        let felt = if model == Model::Spec { 2 } else { 3 };
        for b in &all_bounds()[..felt] {
            assert_ne!(spec.with_bounds(*b).evaluate(&d).loss, loss, "{model}: {b:?} changes nothing");
        }
    }
}

/// The theta of every design lies strictly within its bounds; the final design a trial
/// records is the theta of its raw vector in the trial's bounds.
#[test]
fn every_theta_lies_within_its_bounds() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for b in all_bounds() {
        for n in 0..200 {
            let mut d = random_design(&mut rng);
            let t = d.theta(&b);
            for j in 0..N_MORPHOLOGY {
                assert!(t[j] > b.0[j].lo && t[j] < b.0[j].hi, "{j}: {} outside {:?}", t[j], b.0[j]);
            }
            // Where tanh saturates, theta is an end of its interval, to the rounding of
            // `lo + (hi - lo)`.
            d.raw[n % N_MORPHOLOGY] = if n % 2 == 0 { 40.0 } else { -40.0 };
            let t = d.theta(&b);
            for j in 0..N_MORPHOLOGY {
                let Interval { lo, hi } = b.0[j];
                assert!(t[j] >= lo && t[j] <= hi + 4.0 * f64::EPSILON * hi, "{j}: {} outside {:?}", t[j], b.0[j]);
            }
        }
    }
    use spheropod::optimize::{run_trial, OptimizerKind, TrialSettings, TrialSpec};
    let bounds = all_bounds()[0];
    let settings = TrialSettings { iters: 2, steps: 30, bounds, ..TrialSettings::spec(OptimizerKind::Adam) };
    let spec = TrialSpec { environment: "Mars".into(), gravity: 3.71, force_cap: 60.0, seed: 0 };
    let r = run_trial(&spec, &settings, &mut spheropod::optimize::Unobserved).unwrap();
    assert_eq!(r.design_theta, bounds.theta_of(&r.design_raw));
    assert!(r.design_theta[BODY_RADIUS] > 0.15 && r.design_theta[STRIDE_AMPLITUDE] < 0.1);
}

/// SPEC's model: the hand-written reverse pass against dual numbers over the same forward code
/// in other bounds, and against central differences.
#[test]
fn specs_gradient_is_exact_in_other_bounds() {
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    for (k, bounds) in all_bounds()[..3].iter().enumerate() {
        let design = random_design(&mut rng);
        let scenario = Scenario::with_steps([9.81, 1.62, 3.71][k], [60.0, 30.0, 120.0][k], 300).with_bounds(*bounds);
        assert_spec_gradient_is_dual(&scenario, &design, &format!("bounds {k}"));
    }
    let scenario =
        Scenario::with_steps(3.71, 120.0, 40).with_world(spheropod::limits::WorldField::Slope, 10.0).with_bounds(all_bounds()[0]);
    let design = Design::from_raw([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.3, 0.4, 2.0, 3.5, 0.7]).unwrap();
    central_differences(&scenario, &design);
}

/// The rigid model: the hand-written adjoint against dual numbers (over the raw vector, so
/// through the bounds' map) and against the tape on the same states, both controllers, and
/// against central differences.
#[test]
fn the_rigid_gradient_is_exact_in_other_bounds() {
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    for (k, bounds) in all_bounds()[..3].iter().enumerate() {
        let design = random_design(&mut rng);
        let mut scenario =
            Scenario::with_steps([9.81, 1.62, 3.71][k], [60.0, 30.0, 120.0][k], 200).with_model(Model::Rigid).with_bounds(*bounds);
        if k % 2 == 1 {
            scenario = scenario.with_controller(Controller::Posture);
        }
        let (terms, _) = scenario.loss_and_gradient(&design);
        assert_eq!(rigid::loss_of_raw(&design.raw, &scenario).to_bits(), terms.loss(&scenario.loss_weights()).to_bits(), "same loss");
        assert_rigid_gradient_is_dual_and_tape(&scenario, &design, &format!("bounds {k}"));
    }
    let scenario = Scenario::with_steps(3.71, 120.0, 60)
        .with_world(spheropod::limits::WorldField::Slope, 10.0)
        .with_model(Model::Rigid)
        .with_bounds(all_bounds()[2]);
    let design = Design::from_raw([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.3, 0.4, 2.0, 3.5, 0.7]).unwrap();
    central_differences(&scenario, &design);
}

/// SPEC's bounds stay out of a scenario's JSON (an old one reads as SPEC's); others are
/// written and read back; bounds out of range are refused with one line naming the parameter,
/// by the scenario and by the trial settings.
#[test]
fn the_bounds_are_checked_and_serialised() {
    let s = Scenario::with_steps(3.71, 60.0, 10);
    let text = serde_json::to_string(&s).unwrap();
    assert!(!text.contains("bounds"), "{text}");
    assert_eq!(serde_json::from_str::<Scenario>(&text).unwrap(), s);
    let other = s.with_bounds(all_bounds()[0]);
    let text = serde_json::to_string(&other).unwrap();
    assert!(text.contains(r#""bounds":{"r_FL":[0.03,0.22],"#), "{text}");
    assert_eq!(serde_json::from_str::<Scenario>(&text).unwrap(), other);
    use spheropod::optimize::TrialSettings;
    for (j, lo, hi, words) in [
        (BODY_RADIUS, 0.3, 0.2, "bounds.r_b: lo must be below hi, got 0.3 and 0.2"),
        (LEG_RADIUS + 3, 0.0, 0.2, "bounds.r_BR: lo must be at least 0.001 m, got 0"),
        (BODY_RADIUS, 1e-300, 1e-299, "bounds.r_b: lo must be at least 0.001 m, got 1e-300"),
        (STRIDE_AMPLITUDE, -0.1, 0.2, "bounds.A: lo must be at least 0 m, got -0.1"),
        (STANCE_HALF_LENGTH, 0.1, 1e3, "bounds.s_x: hi must be at most 10 m, got 1000"),
        (STANCE_HALF_WIDTH, f64::NAN, 0.2, "bounds.s_y: lo and hi must be finite numbers of m, got NaN and 0.2"),
    ] {
        let b = Bounds::SPEC.with(j, Interval { lo, hi });
        assert_eq!(s.with_bounds(b).validate().unwrap_err().to_string(), words);
        let e = TrialSettings { bounds: b, ..TrialSettings::default() }.validate().unwrap_err();
        assert_eq!(e.to_string(), words);
        assert_eq!(e.field(), format!("bounds.{}", spheropod::model::PARAM_NAMES[j]));
    }
}

/// `--bound` on `simulate` and `grad` gives the library's numbers under both models and both
/// engines, prints `"bounds"` only when not SPEC's, converts a design given as `theta` within
/// the run's bounds; a bad `--bound` is one line naming the flag on every simulating command.
#[test]
fn the_command_line_takes_the_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(
        &file,
        r#"[{"raw": [0.3,0,-0.2,0,0.5,0,0,0,3.141592653589793,3.141592653589793,0]}, {"theta": [0.1,0.1,0.1,0.1,0.4,0.3,0.2,0.05,1,2,3]}]"#,
    )
    .unwrap();
    let file = file.to_str().unwrap();
    let base = ["--design", file, "--gravity", "mars", "--force-cap", "60", "--steps", "50", "--json"];
    let bounds = all_bounds()[0];
    let theta_design = Design::from_theta([0.1, 0.1, 0.1, 0.1, 0.4, 0.3, 0.2, 0.05, 1.0, 2.0, 3.0], &bounds).unwrap();
    for model in ["spec", "rigid"] {
        let scenario = Scenario::with_steps(3.71, 60.0, 50).with_model(model.parse().unwrap()).with_bounds(bounds);
        let want = scenario.evaluate(&theta_design).loss;
        for engine in ["lanes", "scalar"] {
            for command in ["simulate", "grad"] {
                let flags = ["--bound", "r_b=0.15,0.45", "--bound", "A=0,0.1", "--model", model, "--engine", engine];
                let out = spheropod(&[&[command], &base[..], &flags].concat());
                assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
                let lines: Vec<serde_json::Value> =
                    String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
                assert_eq!(lines[0]["bounds"]["r_b"], serde_json::json!([0.15, 0.45]));
                assert_eq!(lines[1]["loss"].as_f64().unwrap().to_bits(), want.to_bits(), "{model} {engine} {command}");
                assert!((lines[1]["theta"][4].as_f64().unwrap() - 0.4).abs() < 1e-12);
                let spec = spheropod(&[&[command], &base[..], &["--model", model, "--engine", engine]].concat());
                assert!(!String::from_utf8_lossy(&spec.stdout).contains("bounds"), "SPEC's bounds stay out of the JSON");
            }
        }
    }
    // A theta outside SPEC's bounds needs the run's.
    let out = spheropod(&[&["simulate"], &base[..]].concat());
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("theta[4] (r_b) = 0.4"));
    // Issue 35: "r_b=1e-300,1e-299" had passed, and its volume underflowed to NaN.
    for value in ["r_b=0.3,0.2", "phi_FR=0,1", "r_b", "r_b=1e-300,1e-299"] {
        for command in ["simulate", "grad", "optimize", "study", "league", "animate", "terrain"] {
            let mut args = vec![command, "--bound", value];
            if !["study", "league", "terrain"].contains(&command) {
                args.extend(["--gravity", "moon", "--force-cap", "60"]);
            }
            let out = spheropod(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{command} {value}: {err}");
            assert_eq!(err.trim().lines().count(), 1, "{err}");
            assert!(err.contains(&format!("'{value}' for '--bound <")), "{command}: {err}");
        }
    }
}

/// A study TOML with `[bounds]` (a subset) reads over SPEC's, round-trips through
/// `--print-config`, and `--bound` goes over the file's table entry by entry.
#[test]
fn a_study_reads_and_writes_its_bounds() {
    use spheropod::study::{Overrides, StudyConfig};
    let c = StudyConfig::resolve(Some("[bounds]\nr_b = [0.15, 0.45]\nA = [0.0, 0.1]\n"), &Overrides::default()).unwrap();
    assert_eq!(c.trial.bounds, all_bounds()[0]);
    assert_eq!(StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap(), c);
    let spec = StudyConfig::resolve(None, &Overrides::default()).unwrap();
    assert!(spec.trial.bounds.is_spec() && !spec.to_toml().contains("bounds"));
    let e = StudyConfig::resolve(Some("[bounds]\nr_b = [0.3, 0.2]\n"), &Overrides::default()).unwrap_err().to_string();
    assert!(e.contains("bounds.r_b: lo must be below hi") && !e.contains('\n'), "{e}");
    let e = StudyConfig::resolve(Some("[bounds]\nphase = [0.1, 0.2]\n"), &Overrides::default()).unwrap_err().to_string();
    assert!(e.contains("unknown parameter \"phase\" in bounds") && !e.contains('\n'), "{e}");

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("study.toml");
    std::fs::write(&path, "[bounds]\nr_b = [0.15, 0.45]\nA = [0.0, 0.1]\n").unwrap();
    let path = path.to_str().unwrap();
    let out = spheropod(&["study", "--config", path, "--print-config"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let printed = String::from_utf8(out.stdout).unwrap();
    assert!(printed.contains("[bounds]"), "{printed}");
    assert_eq!(StudyConfig::resolve(Some(&printed), &Overrides::default()).unwrap(), c);
    let out = spheropod(&["study", "--config", path, "--bound", "s_x=0.25,0.6", "--print-config"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let both = StudyConfig::resolve(Some(&String::from_utf8(out.stdout).unwrap()), &Overrides::default()).unwrap();
    assert_eq!(both.trial.bounds, all_bounds()[0].with(STANCE_HALF_LENGTH, Interval { lo: 0.25, hi: 0.6 }));
}
