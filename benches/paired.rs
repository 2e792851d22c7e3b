//! Paired timings of the two models: a run of one and a run of the other, in turn, and the
//! median of their ratios (docs/PERFORMANCE.md, "Both models").
//!
//! divan times all samples of one benchmark, then all of the next. On a shared machine whose
//! speed drifts within seconds (another tenant on the host, the clock), the ratio of two such
//! medians takes that drift in: the same binary gave ratios from 3.1× to 5.5× for the rigid
//! forward pass against SPEC's within one hour. Here each sample of `A` sits next to a sample
//! of `B` (the order alternating from pair to pair), so a drift slower than one pair cancels
//! in their ratio `r_i = t_A,i / t_B,i`. What it prints for each comparison of `n` pairs:
//!
//! - the median of the `r_i` and its distribution-free 95% interval: the order statistics of
//!   ranks `floor(n/2 - 0.98·sqrt(n))` and `ceil(n/2 + 0.98·sqrt(n))` (1-based; the binomial
//!   interval for a median, no assumption on the distribution);
//! - each side's median time, for scale.
//!
//! Written by hand: divan (and criterion) time each benchmark on its own, and none of them
//! pairs samples of two.
//!
//! Run with `cargo bench --bench paired [-- [--pairs N] [FILTER...]]`: `N` pairs for every
//! comparison (default: each its own, about ten seconds of work), and only the comparisons
//! whose name contains one of the filters.

mod common;

use common::{cases, cases_under, rigid_taped_loss_and_gradient};
use spheropod::sim::batch::{loss_and_gradient_batch, loss_batch, Case, Engine};
use spheropod::sim::{lane_width, Controller, Model};
use std::hint::black_box;
use std::time::Instant;

/// One comparison: `a / b`, with the target it is held to.
struct Comparison {
    name: &'static str,
    target: &'static str,
    pairs: usize,
    a: fn(&Cases) -> f64,
    b: fn(&Cases) -> f64,
}

/// The two models' lane batches, and the rigid model's under its other controllers, made once.
struct Cases {
    spec: Vec<Case>,
    rigid: Vec<Case>,
    posture: Vec<Case>,
    traction: Vec<Case>,
}

const COMPARISONS: [Comparison; 4] = [
    Comparison {
        name: "forward pass: rigid lanes / SPEC lanes",
        target: "at most 3 (issue 18)",
        pairs: 201,
        a: |c| loss_batch(Engine::Lanes, black_box(&c.rigid))[0].d_x,
        b: |c| loss_batch(Engine::Lanes, black_box(&c.spec))[0].d_x,
    },
    Comparison {
        name: "loss + gradient: rigid lanes / SPEC lanes",
        target: "at most 6 (issue 18)",
        pairs: 101,
        a: |c| loss_and_gradient_batch(Engine::Lanes, black_box(&c.rigid))[0].1.raw[0],
        b: |c| loss_and_gradient_batch(Engine::Lanes, black_box(&c.spec))[0].1.raw[0],
    },
    Comparison {
        name: "loss + gradient: rigid taped scalar / rigid lanes",
        target: "at least 20 (issue 18)",
        pairs: 15,
        a: |c| rigid_taped_loss_and_gradient(black_box(&c.rigid)),
        b: |c| loss_and_gradient_batch(Engine::Lanes, black_box(&c.rigid))[0].1.raw[0],
    },
    Comparison {
        name: "loss + gradient: rigid traction / rigid posture",
        target: "at most 1.5 (issue 32)",
        pairs: 101,
        a: |c| loss_and_gradient_batch(Engine::Lanes, black_box(&c.traction))[0].1.raw[0],
        b: |c| loss_and_gradient_batch(Engine::Lanes, black_box(&c.posture))[0].1.raw[0],
    },
];

/// Seconds that `f` takes once.
fn seconds(f: impl FnOnce() -> f64) -> f64 {
    let start = Instant::now();
    black_box(f());
    start.elapsed().as_secs_f64()
}

/// The median of `x`, sorted in place.
fn median(x: &mut [f64]) -> f64 {
    x.sort_by(f64::total_cmp);
    let n = x.len();
    if n % 2 == 1 {
        x[n / 2]
    } else {
        0.5 * (x[n / 2 - 1] + x[n / 2])
    }
}

/// The median of `x` (sorted in place) and its 95% interval ([module doc](self)).
fn median_with_interval(x: &mut [f64]) -> (f64, f64, f64) {
    let median = median(x);
    let n = x.len();
    let half = 0.98 * (n as f64).sqrt();
    let lo = ((n as f64 / 2.0 - half).floor() as usize).clamp(1, n);
    let hi = ((n as f64 / 2.0 + half).ceil() as usize).clamp(1, n);
    (median, x[lo - 1], x[hi - 1])
}

fn main() {
    let mut pairs: Option<usize> = None;
    let mut filters = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--pairs" => {
                let n = args.next().and_then(|s| s.parse().ok()).filter(|&n| n >= 3);
                pairs = Some(n.unwrap_or_else(|| {
                    eprintln!("paired: --pairs takes a whole number of at least 3");
                    std::process::exit(2)
                }));
            }
            // cargo passes `--bench`; other flags are the harness's, not ours.
            a if a.starts_with("--") => {}
            a => filters.push(a.to_owned()),
        }
    }
    let cases = Cases {
        spec: cases(Model::Spec),
        rigid: cases(Model::Rigid),
        posture: cases_under(Model::Rigid, Controller::Posture),
        traction: cases_under(Model::Rigid, Controller::Traction),
    };
    println!(
        "paired timings: one lane batch ({} designs, Design::spread), full horizon, Earth, 60 N/kg; {}",
        lane_width(),
        common::cpu_name()
    );
    for c in COMPARISONS.iter().filter(|c| filters.is_empty() || filters.iter().any(|f| c.name.contains(f.as_str()))) {
        let n = pairs.unwrap_or(c.pairs);
        // One of each first, untimed: the tapes' memory, the lazily built tables.
        black_box(((c.a)(&cases), (c.b)(&cases)));
        let (mut ratio, mut ta, mut tb) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let (a, b) = if i % 2 == 0 {
                let a = seconds(|| (c.a)(&cases));
                (a, seconds(|| (c.b)(&cases)))
            } else {
                let b = seconds(|| (c.b)(&cases));
                (seconds(|| (c.a)(&cases)), b)
            };
            ratio.push(a / b);
            ta.push(a);
            tb.push(b);
        }
        let (r, lo, hi) = median_with_interval(&mut ratio);
        let (a, b) = (median(&mut ta), median(&mut tb));
        println!(
            "{:<52} {:>6.2}× (95%: {:.2}–{:.2}), {n} pairs; medians {:.3} ms and {:.3} ms a batch; target {}",
            c.name,
            r,
            lo,
            hi,
            a * 1e3,
            b * 1e3,
            c.target
        );
    }
}
