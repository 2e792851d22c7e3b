//! Helpers shared by the tests of the world's fields (`tests/world.rs`, `tests/bounds.rs`): a
//! random design, a batch's outputs as bits, batches that mix worlds, models and controllers,
//! the lanes-against-scalar check, central differences of the loss (also `tests/rigid.rs`), the
//! binary.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spheropod::model::design::N_PARAMS;
use spheropod::model::Design;
use spheropod::sim::batch::{evaluate_with_gradient_batch, Case};
use spheropod::sim::{Controller, Engine, Model, Scenario};
use std::process::Command;

/// A design of random raw entries: the morphology in (-2, 2), the phases in (0, 6.3).
pub fn random_design(rng: &mut ChaCha8Rng) -> Design {
    let raw = std::array::from_fn(|j| if j < 8 { rng.random_range(-2.0..2.0) } else { rng.random_range(0.0..6.3) });
    Design::from_raw(raw).unwrap()
}

/// Every number of a batch's outputs, as bits (NaN as one).
pub fn bits(out: &[(spheropod::sim::Evaluation, spheropod::sim::Gradient)]) -> Vec<Vec<u64>> {
    out.iter()
        .map(|(e, g)| {
            let m = &e.metrics;
            let mut v = vec![e.loss, e.terms.d_x, e.terms.z_bar, e.terms.e_b2, e.terms.vz2, e.terms.energy];
            v.extend([m.body_contact_frac, m.body_pen_max, m.leg_overlap_max, m.flight_frac]);
            v.extend(m.leg_contact_frac.iter().chain(&m.leg_normal_force_mean).chain(&e.masses).chain(&g.raw).chain(&g.theta));
            v.into_iter().map(|x| if x.is_nan() { f64::NAN.to_bits() } else { x.to_bits() }).collect()
        })
        .collect()
}

/// `per` random designs in each of `worlds` worlds, 60 steps each: case `n` of world `k` at
/// gravity `[9.81, 1.62, 3.71][n % 3]` and cap `[60, 30, 120][(n + k) % 3]`, under SPEC's
/// model, the rigid model and the rigid model's posture controller in turn, put in its world
/// by `world(k, n, scenario)`, checked; the whole interleaved (case `i` is case `7·i mod N`)
/// so that neighbours differ in their world.
pub fn mixed_cases(seed: u64, worlds: usize, per: usize, world: impl Fn(usize, usize, Scenario) -> Scenario) -> Vec<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cases: Vec<Case> = Vec::new();
    for k in 0..worlds {
        for n in 0..per {
            let s = world(k, n, Scenario::with_steps([9.81, 1.62, 3.71][n % 3], [60.0, 30.0, 120.0][(n + k) % 3], 60));
            let s = match n % 3 {
                0 => s,
                1 => s.with_model(Model::Rigid),
                _ => s.with_model(Model::Rigid).with_controller(Controller::Posture),
            };
            s.validate().unwrap();
            cases.push((random_design(&mut rng), s));
        }
    }
    let n = cases.len();
    (0..n).map(|i| cases[(i * 7) % n]).collect()
}

/// The lanes give the scalar engine's bits for every output of every case of the batch, and
/// each case alone gives them too.
pub fn assert_lanes_equal_scalar(cases: &[Case]) {
    let scalar = bits(&evaluate_with_gradient_batch(Engine::Scalar, cases));
    let lanes = bits(&evaluate_with_gradient_batch(Engine::Lanes, cases));
    for (k, c) in cases.iter().enumerate() {
        assert_eq!(lanes[k], scalar[k], "case {k}: {:?}", c.1);
        assert_eq!(bits(&evaluate_with_gradient_batch(Engine::Lanes, &[*c]))[0], scalar[k], "case {k} alone");
    }
}

/// The library's gradient `dL/du` against central differences of the engines' loss (step
/// 1e-6, to 1e-5 relative).
pub fn central_differences(scenario: &Scenario, design: &Design) {
    let (_, g) = scenario.loss_and_gradient(design);
    for j in 0..N_PARAMS {
        let e = 1e-6;
        let (mut a, mut b) = (design.raw, design.raw);
        a[j] += e;
        b[j] -= e;
        let la = scenario.evaluate(&Design::from_raw(a).unwrap()).loss;
        let lb = scenario.evaluate(&Design::from_raw(b).unwrap()).loss;
        let fd = (la - lb) / (2.0 * e);
        assert!(
            (fd - g.raw[j]).abs() <= 1e-5 * (1.0 + fd.abs()),
            "{} ({}): param {j}: fd {fd} vs reverse {}",
            scenario.model,
            scenario.controller,
            g.raw[j]
        );
    }
}

/// The binary under test, run with `args`.
pub fn spheropod(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_spheropod")).args(args).output().unwrap()
}

/// SPEC's model: the hand-written reverse pass (`evaluate_with_gradient`) against dual numbers
/// over the same forward code (11 directions, to 1e-9 of the largest entry), and the loss to
/// 1e-12. `what` names the case in a failure.
pub fn assert_spec_gradient_is_dual(spec: &Scenario, design: &Design, what: &str) {
    use num_dual::DualSVec64;
    let (eval, grad) = spec.evaluate_with_gradient(design);
    let raw: [DualSVec64<11>; N_PARAMS] = std::array::from_fn(|j| DualSVec64::<11>::from_re(design.raw[j]).derivative(j));
    let loss = spheropod::sim::spec::loss_terms(&raw, spec).loss(&spec.loss_weights());
    let eps = loss.eps.unwrap_generic(nalgebra::Const::<11>, nalgebra::U1);
    assert!((eval.loss - loss.re).abs() <= 1e-12 * loss.re.abs().max(1.0), "{what}: loss");
    let scale = (0..N_PARAMS).map(|j| eps[j].abs()).fold(0.0f64, f64::max);
    for j in 0..N_PARAMS {
        assert!((grad.raw[j] - eps[j]).abs() <= 1e-9 * scale, "{what}, param {j}: {} vs dual {}", grad.raw[j], eps[j]);
    }
}

/// The rigid model: the library's gradient `dL/du` against dual numbers over the same forward
/// code (`rigid::loss_of_raw`, to 1e-9 of the largest entry); its `dL/dtheta` bit for bit the
/// hand-written adjoint's on the rollout's states, and that against the taped reverse pass
/// (to 1e-9). `what` names the case in a failure.
pub fn assert_rigid_gradient_is_dual_and_tape(scenario: &Scenario, design: &Design, what: &str) {
    use num_dual::Dual64;
    use spheropod::sim::rigid::{self, rollout_with, RigidRobot, RigidState, RigidWorld};
    let (_, g) = scenario.loss_and_gradient(design);
    let dual: [f64; N_PARAMS] = std::array::from_fn(|i| {
        let raw: [Dual64; N_PARAMS] = std::array::from_fn(|j| Dual64::new(design.raw[j], if i == j { 1.0 } else { 0.0 }));
        rigid::loss_of_raw(&raw, scenario).eps
    });
    let scale = dual.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let theta = design.theta(&scenario.bounds);
    let world = RigidWorld::of(scenario);
    let robot = RigidRobot::from_theta_with(&theta, &world.budget, &world.gains());
    let mut states = vec![RigidState::initial(&robot)];
    rollout_with(&robot, &world, states[0], scenario.substeps(), |_, _, _, next| states.push(*next));
    let hand = rigid::adjoint::reverse(&theta, &world, &states);
    let taped = rigid::gradient::reverse(&theta, &world, &states);
    let theta_scale = taped.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for j in 0..N_PARAMS {
        assert!((g.raw[j] - dual[j]).abs() <= 1e-9 * scale, "{what}, param {j}: {} vs dual {}", g.raw[j], dual[j]);
        assert_eq!(g.theta[j].to_bits(), hand[j].to_bits(), "{what}, theta {j}: the library's is the hand-written adjoint's");
        assert!((hand[j] - taped[j]).abs() <= 1e-9 * theta_scale, "{what}, theta {j}: {} vs taped {}", hand[j], taped[j]);
    }
}
