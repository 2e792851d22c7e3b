//! Benchmarks of the simulator at the full horizon (T = 2000 steps, S = 8000 substeps):
//! one forward pass, one loss + gradient, and 64 designs with gradients over all cores.
//!
//! Run with `cargo bench --bench gradient`.

use rayon::prelude::*;
use spheropod::model::Design;
use spheropod::sim::{adjoint::loss_and_gradient, evaluate, evaluate_with_gradient, Scenario};

fn main() {
    divan::main();
}

fn designs(n: usize) -> Vec<Design> {
    // A fixed spread of designs across the box (no RNG dependency in the benchmark).
    (0..n)
        .map(|k| {
            let t = k as f64 + 0.5;
            let raw = std::array::from_fn(|j| {
                let x = ((t * (j as f64 + 1.0) * 0.618_033_988_7).fract() - 0.5) * 3.0;
                if j < 8 { x } else { (x + 1.5) * 2.0 }
            });
            Design::from_raw(raw).unwrap()
        })
        .collect()
}

fn scenario() -> Scenario {
    Scenario::new(9.81, 60.0)
}

/// Forward pass only, with the SPEC 10 metrics.
#[divan::bench]
fn forward_with_metrics(b: divan::Bencher) {
    let d = designs(1)[0];
    b.bench(|| evaluate(divan::black_box(&d), &scenario()).loss);
}

/// Loss + exact gradient, no metrics (what an optimiser iteration costs).
#[divan::bench]
fn loss_and_gradient_one_design(b: divan::Bencher) {
    let d = designs(1)[0];
    b.bench(|| loss_and_gradient(divan::black_box(&d), &scenario()).1.raw[0]);
}

/// Loss + exact gradient + metrics.
#[divan::bench]
fn evaluate_with_gradient_one_design(b: divan::Bencher) {
    let d = designs(1)[0];
    b.bench(|| evaluate_with_gradient(divan::black_box(&d), &scenario()).1.raw[0]);
}

/// 64 designs with gradients, in parallel over all cores (one process).
#[divan::bench(sample_count = 20)]
fn loss_and_gradient_64_designs_parallel(b: divan::Bencher) {
    let ds = designs(64);
    b.bench(|| ds.par_iter().map(|d| loss_and_gradient(d, &scenario()).1.raw[0]).sum::<f64>());
}

/// Forward pass only, loss terms only (the baseline the gradient's cost is measured against).
#[divan::bench]
fn forward_loss_only(b: divan::Bencher) {
    let d = designs(1)[0];
    b.bench(|| spheropod::sim::rollout::loss_terms(divan::black_box(&d.raw), &scenario()).d_x);
}
