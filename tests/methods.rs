//! Every method on known functions, through the same ask/tell driver and batch problem the
//! trials use; and budget accounting that counts the calls the methods make.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use spheropod::optimize::cmaes::Cmaes;
use spheropod::optimize::descent::Descent;
use spheropod::optimize::multistart::{MultiStart, MultiStartParams};
use spheropod::optimize::problem::functions::{rosenbrock, rosenbrock_grad, sphere, sphere_grad};
use spheropod::optimize::random::RandomSearch;
use spheropod::optimize::{drive, Adam, Cost, FnProblem, Method, NoiseSchedule, Outcome, Point, Problem, Sgd};
use std::cell::Cell;
use std::ops::ControlFlow;

const N: usize = 11;

fn run(method: &mut dyn Method, problem: &mut dyn Problem, budget: f64) -> Outcome {
    let mut out = Outcome::default();
    drive(method, problem, &Cost::measured(), budget, &mut |_| ControlFlow::Continue(()), &mut out).unwrap();
    out
}

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn start() -> Point {
    std::array::from_fn(|j| 0.8 - 0.13 * j as f64)
}

#[test]
fn adam_without_noise_descends_the_sphere() {
    let mut p = FnProblem::new(sphere, sphere_grad);
    let mut m =
        Descent::new(Box::new(Adam::spec()), start(), 400, NoiseSchedule { sigma_0: 0.0, ..NoiseSchedule::spec(400) }, None, rng(0));
    let out = run(&mut m, &mut p, 1e9);
    assert_eq!(out.losses.len(), 400);
    assert!(sphere(&m.current()) < 1e-3, "{}", sphere(&m.current()));
}

#[test]
fn sgd_without_noise_follows_its_rates_on_the_sphere() {
    let mut p = FnProblem::new(sphere, sphere_grad);
    let mut m = Descent::new(Box::new(Sgd::spec()), start(), 200, NoiseSchedule { sigma_0: 0.0, ..NoiseSchedule::spec(200) }, None, rng(0));
    run(&mut m, &mut p, 1e9);
    // u <- u (1 - 2 eta): 0.96 per step on the morphology, 0.55 on the phases.
    let u = m.current();
    for j in 0..N {
        let f: f64 = if j < 8 { 1.0 - 2.0 * 0.02 } else { 1.0 - 2.0 * 0.225 };
        assert!((u[j] - start()[j] * f.powi(200)).abs() < 1e-12, "entry {j}");
    }
}

#[test]
fn random_search_is_reproducible_and_keeps_the_best() {
    let go = |seed: u64| {
        let mut p = FnProblem::new(sphere, sphere_grad);
        let mut m = RandomSearch::new(start(), 100, rng(seed));
        let out = run(&mut m, &mut p, 100.0);
        (out, m.current())
    };
    let (a, best_a) = go(7);
    let (b, best_b) = go(7);
    let (c, _) = go(8);
    assert_eq!(a, b);
    assert_eq!(best_a, best_b);
    assert_ne!(a.losses, c.losses);
    assert_eq!(a.losses.len(), 100);
    assert_eq!(a.losses[0], sphere(&start()), "the trial's start is the first point");
    let min = a.losses.iter().cloned().fold(f64::INFINITY, f64::min);
    assert_eq!(a.best.unwrap().0, min);
    assert_eq!(sphere(&best_a), min);
    // Every later draw lies in SPEC 9's start box.
    let mut p = FnProblem::new(|x: &Point| x[0], sphere_grad);
    let mut m = RandomSearch::new(start(), 64, rng(1));
    while let Some(ask) = m.ask() {
        for x in ask.points().iter().filter(|x| **x != start()) {
            assert!(x[..8].iter().all(|v| (-1.5..1.5).contains(v)) && x[8..].iter().all(|v| (0.0..std::f64::consts::TAU).contains(v)));
        }
        let l = p.loss_batch(ask.points());
        m.tell(ask.points(), spheropod::optimize::Tell::Losses(&l));
    }
}

#[test]
fn multistart_refines_the_best_samples() {
    let mut p = FnProblem::new(sphere, sphere_grad);
    let budget = 900.0;
    let mut m = MultiStart::new(start(), budget, &Cost::measured(), MultiStartParams::default(), rng(3));
    let out = run(&mut m, &mut p, budget);
    let samples = out.calls.forward + 1; // the start (with its gradient), then the population
    let sampled_best = out.losses[..samples].iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(out.calls.gradient > 0);
    assert!(out.best.unwrap().0 < 1e-2 * sampled_best, "{} vs {sampled_best}", out.best.unwrap().0);
    assert!(out.calls.fpe(&Cost::measured()) <= budget);
    // Rosenbrock: from the samples' best into the valley.
    let mut p = FnProblem::new(rosenbrock, rosenbrock_grad);
    let mut m = MultiStart::new(start(), 3000.0, &Cost::measured(), MultiStartParams::default(), rng(3));
    let out = run(&mut m, &mut p, 3000.0);
    assert!(out.best.unwrap().0 < 10.0, "{}", out.best.unwrap().0);
}

/// With a clearance, multi-start Adam evaluates (after the trial's start) and returns only
/// designs whose legs clear each other by that much at their foot targets, even where the loss
/// pulls the legs into each other; without it, the same loss ends in an overlap.
#[test]
fn multistart_keeps_its_clearance() {
    use spheropod::model::clearance::leg_clearance;
    use spheropod::model::Design;
    use std::cell::RefCell;
    // Bigger legs and a narrower stance lower the loss.
    let f = |x: &Point| -x[0] - x[1] - x[2] - x[3] + x[5] + x[6];
    let grad = |_: &Point| -> Point { std::array::from_fn(|j| [-1.0, -1.0, -1.0, -1.0, 0.0, 1.0, 1.0][..].get(j).copied().unwrap_or(0.0)) };
    let clearance = |u: &Point| leg_clearance(&Design { raw: *u }.theta_spec());
    let go = |c: f64| {
        let seen = RefCell::new(Vec::new());
        let mut p = FnProblem::new(
            |x: &Point| {
                seen.borrow_mut().push(*x);
                f(x)
            },
            grad,
        );
        let params = MultiStartParams { clearance: c, phase_trials: 4, ..MultiStartParams::default() };
        let mut m = MultiStart::new(start(), 800.0, &Cost::measured(), params, rng(5));
        let out = run(&mut m, &mut p, 800.0);
        assert!(out.calls.gradient > 20, "the chains ran: {:?}", out.calls);
        (out, seen.into_inner())
    };
    let (out, seen) = go(0.03);
    for (k, u) in seen.iter().enumerate().skip(1) {
        assert!(clearance(u) >= 0.03, "point {k}: clearance {}", clearance(u));
    }
    let best = out.best.unwrap();
    assert!(out.best_feasible && clearance(&best.1) >= 0.03);
    assert!(seen.contains(&best.1), "the result is a design it evaluated");
    let (free, _) = go(-1.0);
    assert!(clearance(&free.best.unwrap().1) < 0.0, "without the clearance the legs overlap");
    assert!(free.best.unwrap().0 < best.0, "the clearance costs loss here");
}

/// The driver's accounting equals the calls the function saw, and no method exceeds its budget.
#[test]
fn budget_accounting_counts_the_calls() {
    let budget = 500.0;
    let cost = Cost::measured();
    for which in 0..5 {
        let forward = Cell::new(0usize);
        let grads = Cell::new(0usize);
        let mut p = FnProblem::new(
            |x: &Point| {
                forward.set(forward.get() + 1);
                sphere(x)
            },
            |x: &Point| {
                grads.set(grads.get() + 1);
                sphere_grad(x)
            },
        );
        let iters = (budget / cost.gradient) as usize;
        let mut m: Box<dyn Method> = match which {
            0 => Box::new(Descent::new(Box::new(Adam::spec()), start(), iters, NoiseSchedule::spec(iters), None, rng(0))),
            1 => Box::new(Descent::new(Box::new(Sgd::spec()), start(), iters, NoiseSchedule::spec(iters), None, rng(0))),
            2 => Box::new(RandomSearch::new(start(), budget as usize, rng(0))),
            3 => Box::new(Cmaes::new(start(), [0.9; N], Cmaes::generations_for(budget as usize), rng(0))),
            _ => Box::new(MultiStart::new(start(), budget, &cost, MultiStartParams::default(), rng(0))),
        };
        let out = run(m.as_mut(), &mut p, budget);
        // FnProblem evaluates the loss once per point of either kind.
        assert_eq!(out.calls.gradient, grads.get(), "method {which}");
        assert_eq!(out.calls.forward + out.calls.gradient, forward.get(), "method {which}");
        assert_eq!(out.calls, p.calls());
        assert_eq!(out.losses.len(), forward.get());
        let spent = out.calls.fpe(&cost);
        assert!(spent <= budget && spent > budget - 12.0 * cost.gradient, "method {which}: spent {spent} of {budget}");
        assert_eq!(out.curve.last().unwrap().1, out.best.unwrap().0);
        assert!(out.curve.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 > w[1].1));
    }
    // A method that asks beyond the budget is stopped before the call.
    let mut p = FnProblem::new(sphere, sphere_grad);
    let mut m = RandomSearch::new(start(), 1000, rng(0));
    let out = run(&mut m, &mut p, 20.0);
    assert_eq!(p.calls().forward, 16, "two batches of 8 fit in 20, the third does not");
    assert_eq!(out.losses.len(), 16);
}
