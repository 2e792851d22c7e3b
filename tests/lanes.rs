//! The lane engine against the scalar engine, bit for bit: loss, terms, metrics and gradient
//! of every lane equal the scalar engine's, on random designs, bounds, resting robots and
//! branch edges, every environment and cap, short and full horizons; a NaN, infinite or
//! extreme lane changes no other lane; batches of any size work. Both models: SPEC's and the
//! rigid model (resting and tumbling bodies, legs touching each other and the body).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spheropod::model::design::N_PARAMS;
use spheropod::model::environment::ENVIRONMENTS;
use spheropod::model::Design;
use spheropod::sim::batch::{evaluate_batch, evaluate_with_gradient_batch, loss_and_gradient_batch, loss_batch, Case, Engine};
use spheropod::sim::{lane_width, Evaluation, Gradient, LossTerms, Model, Scenario};

/// Every number of an evaluation, in a fixed order.
fn numbers(e: &Evaluation) -> Vec<f64> {
    let t = &e.terms;
    let m = &e.metrics;
    let mut v = vec![e.loss, t.d_x, t.z_bar, t.e_b2, t.vz2, t.energy];
    v.extend([m.body_contact_frac, m.body_pen_max, m.leg_overlap_max, m.flight_frac]);
    v.extend(m.leg_contact_frac);
    v.extend(m.leg_normal_force_mean);
    v.extend(e.masses);
    v
}

fn terms(t: &LossTerms<f64>) -> Vec<f64> {
    vec![t.loss(&spheropod::sim::LossWeights::SPEC), t.d_x, t.z_bar, t.e_b2, t.vz2, t.energy]
}

fn grad(g: &Gradient) -> Vec<f64> {
    g.raw.iter().chain(&g.theta).copied().collect()
}

/// Bit-identical, NaN equal to NaN.
fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

/// Compare all four batch functions of the two engines on `cases`.
fn assert_engines_agree(cases: &[Case], what: &str) {
    let (s, l) = (evaluate_batch(Engine::Scalar, cases), evaluate_batch(Engine::Lanes, cases));
    for (k, (a, b)) in s.iter().zip(&l).enumerate() {
        assert!(same(&numbers(a), &numbers(b)), "{what}: case {k} {:?}: evaluation differs\n{a:?}\n{b:?}", cases[k]);
    }
    let (s, l) = (loss_batch(Engine::Scalar, cases), loss_batch(Engine::Lanes, cases));
    for (k, (a, b)) in s.iter().zip(&l).enumerate() {
        assert!(same(&terms(a), &terms(b)), "{what}: case {k}: loss terms differ");
    }
    let (s, l) = (loss_and_gradient_batch(Engine::Scalar, cases), loss_and_gradient_batch(Engine::Lanes, cases));
    for (k, (a, b)) in s.iter().zip(&l).enumerate() {
        assert!(same(&terms(&a.0), &terms(&b.0)), "{what}: case {k}: loss terms differ (with gradient)");
        assert!(same(&grad(&a.1), &grad(&b.1)), "{what}: case {k} {:?}: gradient differs\n{:?}\n{:?}", cases[k], a.1, b.1);
    }
    let (s, l) = (evaluate_with_gradient_batch(Engine::Scalar, cases), evaluate_with_gradient_batch(Engine::Lanes, cases));
    for (k, (a, b)) in s.iter().zip(&l).enumerate() {
        assert!(same(&numbers(&a.0), &numbers(&b.0)) && same(&grad(&a.1), &grad(&b.1)), "{what}: case {k}: differs");
    }
    assert_eq!(s.len(), cases.len());
    assert_eq!(l.len(), cases.len());
}

/// A design of one of several kinds: spread, at the bounds, resting, on branch edges.
fn design(rng: &mut ChaCha8Rng, kind: usize) -> Design {
    let mut raw = [0.0; N_PARAMS];
    for (j, u) in raw.iter_mut().enumerate() {
        *u = match (kind, j < 8) {
            // Spread over the box.
            (0, true) => rng.random_range(-2.5..2.5),
            (_, false) => rng.random_range(-7.0..7.0),
            // Saturated at the bounds (tanh = ±1 to the last bit).
            (1, true) => {
                if rng.random_bool(0.5) {
                    25.0
                } else {
                    -25.0
                }
            }
            // Resting: the smallest stride, so the legs barely move.
            (2, true) => {
                if j == 7 {
                    -25.0
                } else {
                    rng.random_range(-1.5..1.5)
                }
            }
            // SPEC 9's start distribution.
            (_, true) => rng.random_range(-1.5..1.5),
        };
    }
    if kind == 3 {
        // Phases on a branch edge: all legs in phase (every foot lands at the same substep).
        for u in raw.iter_mut().skip(8) {
            *u = 0.0;
        }
    }
    Design { raw }
}

/// A scenario: a study environment or an extreme gravity, a study or an extreme cap.
fn scenario(rng: &mut ChaCha8Rng, steps: usize, friction_time: f64) -> Scenario {
    let gravity = match rng.random_range(0..12) {
        k @ 0..=8 => ENVIRONMENTS[k].gravity,
        9 => 1e-3,
        10 => 40.0,
        _ => rng.random_range(0.5..12.0),
    };
    let force_cap = [30.0, 60.0, 120.0, 1.0, 1e6][rng.random_range(0..5)];
    Scenario::with_steps(gravity, force_cap, steps).with_friction_time(friction_time)
}

#[test]
fn lanes_equal_scalar_on_ten_thousand_short_designs() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut n = 0;
    for batch in 0..500 {
        // Horizons from 1 to 120 steps; one batch in three with a non-SPEC friction time;
        // batch sizes around every multiple of the lane width.
        let steps = [1, 2, 7, 30, 60, 120][batch % 6];
        let friction_time = if batch % 3 == 2 { 0.000_520_833 } else { 0.002 };
        let size = 1 + (batch * 7) % 40;
        let cases: Vec<Case> = (0..size).map(|i| (design(&mut rng, i % 4), scenario(&mut rng, steps, friction_time))).collect();
        assert_engines_agree(&cases, &format!("batch {batch}"));
        n += size;
    }
    assert!(n >= 10_000, "{n} designs");
}

#[test]
fn lanes_equal_scalar_at_the_full_horizon() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut n = 0;
    // Every environment at every study cap, four kinds of design each, plus a few at 400 steps.
    for (e, env) in ENVIRONMENTS.iter().enumerate() {
        for cap in [30.0, 60.0, 120.0] {
            let cases: Vec<Case> = (0..4).map(|kind| (design(&mut rng, kind), Scenario::new(env.gravity, cap))).collect();
            assert_engines_agree(&cases, &format!("{} at {cap}", env.name));
            n += cases.len();
        }
        let cases: Vec<Case> = (0..9).map(|k| (design(&mut rng, k % 4), scenario(&mut rng, 400, 0.002))).collect();
        assert_engines_agree(&cases, &format!("400 steps, batch {e}"));
        n += cases.len();
    }
    assert!(n >= 180);
}

#[test]
fn a_bad_lane_changes_no_other_lane() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let good: Vec<Case> = (0..lane_width().max(4)).map(|k| (design(&mut rng, k % 4), Scenario::with_steps(9.81, 60.0, 200))).collect();
    let alone: Vec<_> = good.iter().map(|c| evaluate_with_gradient_batch(Engine::Scalar, std::slice::from_ref(c))[0]).collect();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300] {
        for slot in 0..good.len() {
            let mut cases = good.clone();
            cases[slot].0.raw[(slot * 3) % N_PARAMS] = bad;
            let lanes = evaluate_with_gradient_batch(Engine::Lanes, &cases);
            for (k, (a, b)) in alone.iter().zip(&lanes).enumerate() {
                if k == slot {
                    continue;
                }
                assert!(
                    same(&numbers(&a.0), &numbers(&b.0)) && same(&grad(&a.1), &grad(&b.1)),
                    "bad {bad} in lane {slot} changed lane {k}"
                );
            }
            // The bad lane itself is what the scalar engine makes of it.
            let scalar = evaluate_with_gradient_batch(Engine::Scalar, &cases[slot..slot + 1]);
            assert!(same(&numbers(&scalar[0].0), &numbers(&lanes[slot].0)), "bad {bad}: lane {slot} differs from scalar");
            assert!(same(&grad(&scalar[0].1), &grad(&lanes[slot].1)));
        }
    }
}

#[test]
fn mixed_horizons_and_partial_batches() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // Consecutive cases with different horizons and friction times in one call.
    let cases: Vec<Case> = (0..23)
        .map(|k| {
            let steps = [10, 10, 10, 25, 25, 3][k % 6];
            let tau = if k % 5 == 0 { 0.001 } else { 0.002 };
            (design(&mut rng, k % 4), scenario(&mut rng, steps, tau))
        })
        .collect();
    assert_engines_agree(&cases, "mixed");
    for size in 0..=(2 * lane_width() + 1) {
        assert_engines_agree(&cases[..size], &format!("first {size}"));
    }
}

#[test]
fn trajectories_are_recorded_identically() {
    use spheropod::sim::batch::record_batch;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let cases: Vec<Case> = (0..lane_width() + 3).map(|k| (design(&mut rng, k % 4), scenario(&mut rng, 90, 0.002))).collect();
    for stride in [1, 4, 7] {
        let s = record_batch(Engine::Scalar, &cases, stride);
        let l = record_batch(Engine::Lanes, &cases, stride);
        for (k, (a, b)) in s.iter().zip(&l).enumerate() {
            assert!(same(&numbers(&a.0), &numbers(&b.0)), "case {k}: evaluation differs");
            // JSON of round-tripping floats: equal text is equal bits (and -0 stays -0).
            assert_eq!(serde_json::to_string(&a.1).unwrap(), serde_json::to_string(&b.1).unwrap(), "case {k}, stride {stride}");
            assert_eq!(a.1.frames.len(), 360_usize.div_ceil(stride));
        }
    }
}

/// A rigid design of one of several kinds: [`design`]'s, plus big legs that touch each other
/// and the body, and a heavy body on tiny legs that falls and tumbles.
fn rigid_design(rng: &mut ChaCha8Rng, kind: usize) -> Design {
    let mut d = design(rng, kind % 4);
    match kind % 6 {
        // Legs at their largest, close together: the sphere pairs touch.
        4 => {
            d.raw[..4].copy_from_slice(&[25.0; 4]);
            d.raw[5] = -25.0;
            d.raw[6] = -25.0;
        }
        // The largest body on the smallest legs: it drops onto the slope and rolls.
        5 => {
            d.raw[..4].copy_from_slice(&[-25.0; 4]);
            d.raw[4] = 25.0;
        }
        _ => {}
    }
    d
}

#[test]
fn rigid_lanes_equal_scalar_on_short_designs() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut n = 0;
    for batch in 0..60 {
        let steps = [1, 2, 7, 30, 90][batch % 5];
        let size = 1 + (batch * 5) % 19;
        let cases: Vec<Case> =
            (0..size).map(|i| (rigid_design(&mut rng, i), scenario(&mut rng, steps, 0.002).with_model(Model::Rigid))).collect();
        assert_engines_agree(&cases, &format!("rigid batch {batch}"));
        n += size;
    }
    assert!(n >= 500, "{n} designs");
}

#[test]
fn rigid_lanes_equal_scalar_at_the_full_horizon() {
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    for (env, cap) in [(0, 30.0), (3, 60.0), (8, 120.0)] {
        let cases: Vec<Case> = (0..6)
            .map(|kind| (rigid_design(&mut rng, kind), Scenario::new(ENVIRONMENTS[env].gravity, cap).with_model(Model::Rigid)))
            .collect();
        assert_engines_agree(&cases, &format!("rigid, {} at {cap}", ENVIRONMENTS[env].name));
    }
}

#[test]
fn a_bad_rigid_lane_changes_no_other_lane() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let rigid = Scenario::with_steps(9.81, 60.0, 120).with_model(Model::Rigid);
    let good: Vec<Case> = (0..lane_width().max(4)).map(|k| (rigid_design(&mut rng, k), rigid)).collect();
    let alone: Vec<_> = good.iter().map(|c| evaluate_with_gradient_batch(Engine::Scalar, std::slice::from_ref(c))[0]).collect();
    for bad in [f64::NAN, f64::INFINITY, -1e300] {
        for slot in 0..good.len() {
            let mut cases = good.clone();
            cases[slot].0.raw[(slot * 5) % N_PARAMS] = bad;
            let lanes = evaluate_with_gradient_batch(Engine::Lanes, &cases);
            for (k, (a, b)) in alone.iter().zip(&lanes).enumerate() {
                if k != slot {
                    assert!(
                        same(&numbers(&a.0), &numbers(&b.0)) && same(&grad(&a.1), &grad(&b.1)),
                        "bad {bad} in lane {slot} changed lane {k}"
                    );
                }
            }
            let scalar = evaluate_with_gradient_batch(Engine::Scalar, &cases[slot..slot + 1]);
            assert!(same(&numbers(&scalar[0].0), &numbers(&lanes[slot].0)) && same(&grad(&scalar[0].1), &grad(&lanes[slot].1)));
        }
    }
}

#[test]
fn rigid_mixed_horizons_partial_batches_and_trajectories() {
    use spheropod::sim::batch::record_batch;
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let cases: Vec<Case> = (0..17)
        .map(|k| (rigid_design(&mut rng, k), scenario(&mut rng, [10, 10, 25, 25, 3][k % 5], 0.002).with_model(Model::Rigid)))
        .collect();
    for size in 0..=(2 * lane_width() + 1) {
        assert_engines_agree(&cases[..size], &format!("rigid, first {size}"));
    }
    assert_engines_agree(&cases, "rigid, mixed");
    for stride in [1, 7] {
        let s = record_batch(Engine::Scalar, &cases, stride);
        let l = record_batch(Engine::Lanes, &cases, stride);
        for (k, (a, b)) in s.iter().zip(&l).enumerate() {
            assert!(same(&numbers(&a.0), &numbers(&b.0)), "case {k}: evaluation differs");
            assert_eq!(serde_json::to_string(&a.1).unwrap(), serde_json::to_string(&b.1).unwrap(), "case {k}, stride {stride}");
        }
    }
}
