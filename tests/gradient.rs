//! The reverse pass against two independent oracles:
//! forward-mode dual numbers over the same forward code (exact to rounding), and central
//! finite differences (on smooth cases).

use num_dual::DualSVec64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spheropod::model::design::N_PARAMS;
use spheropod::model::Design;
use spheropod::sim::spec::loss_terms;
use spheropod::sim::Scenario;

type D11 = DualSVec64<11>;

/// dL/du by forward mode: all 11 directions at once.
fn dual_gradient(design: &Design, scenario: &Scenario) -> (f64, [f64; N_PARAMS]) {
    let raw: [D11; N_PARAMS] = std::array::from_fn(|j| D11::from_re(design.raw[j]).derivative(j));
    let loss = loss_terms(&raw, scenario).loss(&scenario.loss_weights());
    let eps = loss.eps.unwrap_generic(nalgebra::Const::<11>, nalgebra::U1);
    (loss.re, std::array::from_fn(|j| eps[j]))
}

fn rel_l2(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
    let den: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    num / den.max(1e-300)
}

fn random_design(rng: &mut ChaCha8Rng) -> Design {
    let mut raw = [0.0; N_PARAMS];
    for (j, u) in raw.iter_mut().enumerate() {
        *u = if j < 8 { rng.random_range(-2.5..2.5) } else { rng.random_range(-7.0..7.0) };
    }
    Design::from_raw(raw).unwrap()
}

fn random_scenario(rng: &mut ChaCha8Rng, steps: usize) -> Scenario {
    Scenario::with_steps(rng.random_range(0.5..12.0), rng.random_range(10.0..150.0), steps)
}

fn check_against_duals(seed: u64, designs: usize, steps: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for k in 0..designs {
        let design = random_design(&mut rng);
        let scenario = random_scenario(&mut rng, steps);
        let (eval, grad) = scenario.evaluate_with_gradient(&design);
        let (loss, dual) = dual_gradient(&design, &scenario);
        assert!(grad.raw.iter().all(|g| g.is_finite()), "design {k}: non-finite gradient");
        // num-dual's elementary functions (tanh) round differently in the last bit.
        assert!((eval.loss - loss).abs() <= 1e-12 * loss.abs().max(1.0), "design {k}: forward passes differ: {} vs {loss}", eval.loss);
        let err = rel_l2(&grad.raw, &dual);
        assert!(err < 1e-9, "design {k} {design:?} {scenario:?}: adjoint vs dual rel err {err:.3e}\n{:?}\n{:?}", grad.raw, dual);
    }
}

#[test]
fn adjoint_equals_dual_numbers_at_a_short_horizon() {
    check_against_duals(1, 24, 150);
}

#[test]
fn adjoint_equals_dual_numbers_at_the_full_horizon() {
    check_against_duals(2, 6, 2000);
}

#[test]
fn adjoint_equals_dual_numbers_at_the_bounds_and_extreme_conditions() {
    // Saturated reparameterisation (theta at its bounds to rounding), vestigial legs, a huge
    // body, tiny and huge gravity and caps.
    let pi = std::f64::consts::PI;
    let designs = [
        [-30.0, 30.0, -30.0, 30.0, 30.0, -30.0, 30.0, 30.0, 0.0, pi, pi],
        [-3.0, -3.0, -3.0, -3.0, 3.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0],
        [3.0, 3.0, 3.0, 3.0, -3.0, 2.0, -2.0, -3.0, pi / 2.0, pi, 3.0 * pi / 2.0],
    ];
    for raw in designs {
        for (gravity, force_cap) in [(0.01, 1.0), (1.35, 120.0), (9.81, 30.0), (30.0, 500.0)] {
            let design = Design::from_raw(raw).unwrap();
            let scenario = Scenario::with_steps(gravity, force_cap, 300);
            let (_, grad) = scenario.evaluate_with_gradient(&design);
            let (_, dual) = dual_gradient(&design, &scenario);
            assert!(grad.raw.iter().all(|g| g.is_finite()));
            let err = rel_l2(&grad.raw, &dual);
            assert!(err < 1e-9, "{raw:?} g={gravity} a={force_cap}: rel err {err:.3e}");
        }
    }
}

#[test]
fn adjoint_equals_dual_numbers_with_another_friction_time() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for friction_time in [spheropod::model::constants::H, 0.01] {
        for _ in 0..3 {
            let design = random_design(&mut rng);
            let scenario = random_scenario(&mut rng, 300).with_friction_time(friction_time);
            let (_, grad) = scenario.evaluate_with_gradient(&design);
            let (_, dual) = dual_gradient(&design, &scenario);
            let err = rel_l2(&grad.raw, &dual);
            assert!(err < 1e-9, "tau_f = {friction_time}: rel err {err:.3e}");
        }
    }
}

#[test]
fn physical_gradient_is_the_raw_gradient_over_the_chain_factor() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let design = random_design(&mut rng);
    let (_, grad) = (Scenario::with_steps(3.71, 60.0, 100)).evaluate_with_gradient(&design);
    let chain = spheropod::model::Bounds::SPEC.dtheta_du(&design.raw);
    for j in 0..N_PARAMS {
        assert!((grad.theta[j] * chain[j] - grad.raw[j]).abs() <= 1e-15 * grad.raw[j].abs().max(1e-300) * 4.0);
    }
}

#[test]
fn adjoint_agrees_with_central_finite_differences_on_smooth_cases() {
    // The Hunt–Crossley contact keeps the loss continuous in the design, so central
    // differences converge to the reverse-mode gradient on these cases.
    let pi = std::f64::consts::PI;
    let cases = [
        ([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, pi, pi, 0.0], 3.71, 60.0, 200),
        ([0.5, -0.3, 0.2, 0.1, -0.4, 0.3, -0.2, 0.6, 1.0, 2.0, 3.0], 1.62, 120.0, 200),
        ([0.3, 0.3, -0.2, -0.2, 0.5, -0.5, 0.4, -0.3, 0.5, 3.5, 4.0], 9.81, 30.0, 120),
    ];
    for (raw, gravity, force_cap, steps) in cases {
        let design = Design::from_raw(raw).unwrap();
        let scenario = Scenario::with_steps(gravity, force_cap, steps);
        let (_, grad) = scenario.evaluate_with_gradient(&design);
        let h = 1e-6;
        let fd: Vec<f64> = (0..N_PARAMS)
            .map(|j| {
                let mut plus = raw;
                let mut minus = raw;
                plus[j] += h;
                minus[j] -= h;
                let lp = scenario.evaluate(&Design::from_raw(plus).unwrap()).loss;
                let lm = scenario.evaluate(&Design::from_raw(minus).unwrap()).loss;
                (lp - lm) / (2.0 * h)
            })
            .collect();
        let err = rel_l2(&grad.raw, &fd);
        assert!(err < 1e-5, "{raw:?}: adjoint vs central differences rel err {err:.3e}\n{:?}\n{fd:?}", grad.raw);
    }
}

#[test]
fn gradient_is_finite_at_rest_where_every_velocity_is_zero() {
    // One substep: every velocity is zero at q_0, so |v_i| and |vt| are zero-length vectors.
    let design = Design::centre();
    let (_, grad) = (Scenario::with_steps(9.81, 60.0, 1)).evaluate_with_gradient(&design);
    assert!(grad.raw.iter().all(|g| g.is_finite()), "{:?}", grad.raw);
}
