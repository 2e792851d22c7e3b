//! SPEC 9 by hand: one step of each optimiser, the exploration noise and its schedule, the
//! seeded start, non-finite gradients and clipping — through `run_trial` and through the real
//! `spheropod optimize` binary.

mod study_support;

use rand_distr::{Distribution, StandardNormal};
use spheropod::model::Design;
use spheropod::optimize::start::initial_raw;
use spheropod::optimize::{run_trial, NoiseSchedule, OptimizerKind, TrialSettings, TrialSpec, Unobserved};
use spheropod::sim::Scenario;
use study_support::run_ok;

const N: usize = 11;

fn spec() -> TrialSpec {
    TrialSpec { environment: "Mars".into(), gravity: 3.71, force_cap: 60.0, seed: 4 }
}

fn settings(optimizer: OptimizerKind, iters: usize, sigma_0: f64) -> TrialSettings {
    TrialSettings { iters, steps: 80, noise_sigma_0: sigma_0, ..TrialSettings::spec(optimizer) }
}

fn gradient_at(u: &[f64; N], steps: usize) -> [f64; N] {
    (Scenario::with_steps(3.71, 60.0, steps)).loss_and_gradient(&Design { raw: *u }).1.raw
}

/// `eta_j = 0.02` for morphology, `0.015·15` for the phases.
fn eta(j: usize) -> f64 {
    if j < 8 {
        0.02
    } else {
        0.015 * 15.0
    }
}

#[test]
fn one_sgd_step_is_u_minus_eta_times_gradient() {
    let s = settings(OptimizerKind::Sgd, 1, 0.0);
    let r = run_trial(&spec(), &s, &mut Unobserved).unwrap();
    let g = gradient_at(&r.initial_raw, 80);
    assert_eq!(g, r.first_grad_raw);
    for j in 0..N {
        assert_eq!(r.design_raw[j], r.initial_raw[j] - eta(j) * g[j], "entry {j}");
    }
}

#[test]
fn two_adam_steps_follow_the_bias_corrected_formula() {
    let s = settings(OptimizerKind::Adam, 2, 0.0);
    let r = run_trial(&spec(), &s, &mut Unobserved).unwrap();
    let (b1, b2, lr, eps) = (0.9_f64, 0.999_f64, 0.05, 1e-8);
    let mut u = r.initial_raw;
    let (mut m, mut v) = ([0.0; N], [0.0; N]);
    for t in 1..=2 {
        let g = gradient_at(&u, 80);
        for j in 0..N {
            m[j] = b1 * m[j] + (1.0 - b1) * g[j];
            v[j] = b2 * v[j] + (1.0 - b2) * g[j] * g[j];
            let m_hat = m[j] / (1.0 - b1.powi(t));
            let v_hat = v[j] / (1.0 - b2.powi(t));
            u[j] -= lr * m_hat / (v_hat.sqrt() + eps);
        }
        if t == 1 {
            // The first Adam step moves every entry by almost exactly lr against its gradient.
            for j in 0..N {
                assert!(((u[j] - r.initial_raw[j]).abs() - lr).abs() < 1e-6 || g[j].abs() < 1e-6);
            }
        }
    }
    for j in 0..N {
        assert!((r.design_raw[j] - u[j]).abs() <= 1e-14 * u[j].abs().max(1.0), "entry {j}: {} vs {}", r.design_raw[j], u[j]);
    }
    assert_eq!(r.loss_curve.len(), 2);
}

#[test]
fn the_noise_schedule_decays_linearly_over_thirty_percent() {
    let s = NoiseSchedule::spec(1000);
    assert_eq!(s.sigma(0), 0.1);
    assert!((s.sigma(150) - 0.05).abs() < 1e-15);
    assert!((s.sigma(299) - 0.1 * (1.0 - 299.0 / 300.0)).abs() < 1e-15);
    assert_eq!(s.sigma(300), 0.0);
    assert_eq!(s.sigma(999), 0.0);
    let adam = NoiseSchedule::spec(300);
    assert!((adam.sigma(45) - 0.05).abs() < 1e-15);
    assert_eq!(adam.sigma(90), 0.0);
}

/// The start and the noise come from the trial's own generator: `u_0..u_7 ~ U(-1.5, 1.5)`,
/// `u_8..u_10 ~ U(0, 2 pi)`, then after the update `sigma_0 · z`, `z ~ N(0, 1)`, per entry.
#[test]
fn the_binary_runs_specs_sgd_step_with_noise() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.json");
    run_ok(&[
        "optimize",
        "--gravity",
        "mars",
        "--force-cap",
        "60",
        "--seed",
        "4",
        "--optimizer",
        "sgd",
        "--iters",
        "1",
        "--steps",
        "80",
        "--out",
        out.to_str().unwrap(),
    ]);
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let arr = |v: &serde_json::Value| -> [f64; N] {
        let a: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        a.try_into().unwrap()
    };
    // serde_json's default float parser may be off by an ulp (Python's json is exact), so the
    // JSON side is compared to within a few ulp.
    let close = |a: [f64; N], b: [f64; N]| {
        for j in 0..N {
            assert!((a[j] - b[j]).abs() <= 4.0 * f64::EPSILON * b[j].abs(), "entry {j}: {} vs {}", a[j], b[j]);
        }
    };
    let s = settings(OptimizerKind::Sgd, 1, 0.1);
    let mut rng = spec().rng(&s);
    let u0 = initial_raw(&mut rng);
    close(arr(&doc["initial"]["raw"]), u0);
    for j in 0..8 {
        assert!((-1.5..1.5).contains(&u0[j]));
    }
    for j in 8..N {
        assert!((0.0..std::f64::consts::TAU).contains(&u0[j]));
    }
    let g = gradient_at(&u0, 80);
    close(arr(&doc["first_gradient"]["raw"]), g);
    let mut u = u0;
    for j in 0..N {
        u[j] -= eta(j) * g[j];
    }
    for x in u.iter_mut() {
        let z: f64 = StandardNormal.sample(&mut rng);
        *x += 0.1 * z;
    }
    close(arr(&doc["final"]["raw"]), u);
    assert_eq!(doc["optimizer"], "sgd");
    assert_eq!(doc["loss_curve"].as_array().unwrap().len(), 1);
    for key in ["final_loss", "terms", "metrics", "survivor", "survivor_reasons", "masses"] {
        assert!(doc.get(key).is_some(), "{key} missing");
    }
    let theta = arr(&doc["final"]["theta"]);
    close(theta, spheropod::model::Bounds::SPEC.theta_of(&u));
    assert_eq!(arr(&doc["first_gradient"]["theta"]).len(), N);
}

#[test]
fn a_non_finite_gradient_skips_the_update_but_not_the_noise() {
    let weird = TrialSpec { environment: "huge".into(), gravity: 1e300, force_cap: 60.0, seed: 0 };
    let s = TrialSettings { iters: 3, steps: 20, ..TrialSettings::spec(OptimizerKind::Adam) };
    let r = run_trial(&weird, &s, &mut Unobserved).unwrap();
    assert_eq!(r.skipped_updates, 3);
    let mut rng = weird.rng(&s);
    let mut u = initial_raw(&mut rng);
    for k in 0..3 {
        let sigma = s.noise().sigma(k);
        for x in u.iter_mut() {
            let z: f64 = StandardNormal.sample(&mut rng);
            *x += sigma * z;
        }
    }
    assert_eq!(r.design_raw, u, "only the noise moved the design");
    assert!(matches!(r.status, spheropod::study::TrialStatus::Failed(ref why) if why.contains("not finite")), "{:?}", r.status);
    assert!(!r.survivor);
}

#[test]
fn gradient_clipping_is_off_by_default_and_caps_the_norm() {
    assert_eq!(TrialSettings::spec(OptimizerKind::Adam).grad_clip, None);
    let s = TrialSettings { grad_clip: Some(1e-3), ..settings(OptimizerKind::Sgd, 1, 0.0) };
    let r = run_trial(&spec(), &s, &mut Unobserved).unwrap();
    let g = gradient_at(&r.initial_raw, 80);
    let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(norm > 1e-3, "the test needs a gradient larger than the clip");
    for j in 0..N {
        let expect = r.initial_raw[j] - eta(j) * (g[j] * (1e-3 / norm));
        assert_eq!(r.design_raw[j], expect);
    }
}
