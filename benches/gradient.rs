//! Benchmarks of the simulator at the full horizon (T = 2000 steps, S = 8000 substeps):
//! one forward pass, one loss + gradient, and 64 designs with gradients over all cores.
//!
//! Run with `cargo bench --bench gradient`.

mod common;

use common::{designs, scenario};
use rayon::prelude::*;

fn main() {
    divan::main();
}

/// Forward pass only, with the SPEC 10 metrics.
#[divan::bench]
fn forward_with_metrics(b: divan::Bencher) {
    let d = designs(1)[0];
    b.bench(|| scenario().evaluate(divan::black_box(&d)).loss);
}

/// Loss + exact gradient, no metrics (what an optimiser iteration costs).
#[divan::bench]
fn loss_and_gradient_one_design(b: divan::Bencher) {
    let d = designs(1)[0];
    b.bench(|| scenario().loss_and_gradient(divan::black_box(&d)).1.raw[0]);
}

/// Loss + exact gradient + metrics.
#[divan::bench]
fn evaluate_with_gradient_one_design(b: divan::Bencher) {
    let d = designs(1)[0];
    b.bench(|| scenario().evaluate_with_gradient(divan::black_box(&d)).1.raw[0]);
}

/// 64 designs with gradients, in parallel over all cores (one process).
#[divan::bench(sample_count = 20)]
fn loss_and_gradient_64_designs_parallel(b: divan::Bencher) {
    let ds = designs(64);
    b.bench(|| ds.par_iter().map(|d| scenario().loss_and_gradient(d).1.raw[0]).sum::<f64>());
}

/// Forward pass only, loss terms only (the baseline the gradient's cost is measured against).
#[divan::bench]
fn forward_loss_only(b: divan::Bencher) {
    let d = designs(1)[0];
    b.bench(|| spheropod::sim::spec::loss_terms(divan::black_box(&d.raw), &scenario()).d_x);
}

/// One lane batch (as many designs as this CPU has lanes) through each engine, in the same
/// run: the per-design time is the batch time over the lane count (divan's items/s).
mod engines {
    use super::*;
    use spheropod::sim::batch::{loss_and_gradient_batch, loss_batch, Case, Engine};
    use spheropod::sim::lane_width;

    fn cases() -> Vec<Case> {
        designs(lane_width()).into_iter().map(|d| (d, scenario())).collect()
    }

    #[divan::bench(args = [Engine::Scalar, Engine::Lanes])]
    fn forward_loss_only(b: divan::Bencher, engine: Engine) {
        let cases = cases();
        b.counter(divan::counter::ItemsCount::new(cases.len())).bench(|| loss_batch(engine, divan::black_box(&cases))[0].d_x);
    }

    #[divan::bench(args = [Engine::Scalar, Engine::Lanes])]
    fn loss_and_gradient(b: divan::Bencher, engine: Engine) {
        let cases = cases();
        b.counter(divan::counter::ItemsCount::new(cases.len()))
            .bench(|| loss_and_gradient_batch(engine, divan::black_box(&cases))[0].1.raw[0]);
    }

    /// 64 designs with gradients over all cores, each core running lane batches.
    #[divan::bench(args = [Engine::Scalar, Engine::Lanes], sample_count = 20)]
    fn loss_and_gradient_64_parallel(b: divan::Bencher, engine: Engine) {
        let cases: Vec<Case> = designs(64).into_iter().map(|d| (d, scenario())).collect();
        b.counter(divan::counter::ItemsCount::new(64usize))
            .bench(|| cases.par_chunks(lane_width()).map(|c| loss_and_gradient_batch(engine, c)[0].1.raw[0]).sum::<f64>());
    }
}

/// Both models on both engines, one lane batch at the full horizon, in the same run
/// (docs/PERFORMANCE.md, "Both models"): `cargo bench --bench gradient -- models`, with the
/// rigid model's taped reverse pass (the engine before its hand-written adjoint, now the
/// tests' oracle) beside them.
mod models {
    use super::common::cases;
    use spheropod::sim::batch::{loss_and_gradient_batch, loss_batch, Engine};
    use spheropod::sim::Model;
    use std::fmt;

    /// A model on an engine, as divan's argument.
    #[derive(Clone, Copy)]
    struct Run(Model, Engine);

    impl fmt::Display for Run {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{} {}", self.0, self.1)
        }
    }

    const RUNS: [Run; 4] = [
        Run(Model::Spec, Engine::Scalar),
        Run(Model::Spec, Engine::Lanes),
        Run(Model::Rigid, Engine::Scalar),
        Run(Model::Rigid, Engine::Lanes),
    ];

    #[divan::bench(args = RUNS, sample_count = 20)]
    fn forward_loss_only(b: divan::Bencher, run: Run) {
        let cases = cases(run.0);
        b.counter(divan::counter::ItemsCount::new(cases.len())).bench(|| loss_batch(run.1, divan::black_box(&cases))[0].d_x);
    }

    #[divan::bench(args = RUNS, sample_count = 10)]
    fn loss_and_gradient(b: divan::Bencher, run: Run) {
        let cases = cases(run.0);
        b.counter(divan::counter::ItemsCount::new(cases.len()))
            .bench(|| loss_and_gradient_batch(run.1, divan::black_box(&cases))[0].1.raw[0]);
    }

    /// The rigid model's loss and gradient by its taped reverse pass, one design at a time
    /// (the forward pass keeps the states, the tape replays each substep): the rigid engine
    /// before the hand-written adjoint, the baseline of issue 18's targets.
    #[divan::bench(sample_count = 3)]
    fn rigid_taped_loss_and_gradient(b: divan::Bencher) {
        let cases = cases(Model::Rigid);
        b.counter(divan::counter::ItemsCount::new(cases.len()))
            .bench(|| super::common::rigid_taped_loss_and_gradient(divan::black_box(&cases)));
    }
}

/// The divider unit's throughput on this CPU, the bound of the lane engine
/// (docs/PERFORMANCE.md, "What bounds it"): `N` independent divisions or square roots, as
/// one AVX-512 instruction per 8 lanes (`vdivpd`/`vsqrtpd` on `zmm`), one AVX instruction per
/// 4 (on `ymm`) and as scalar ones
/// (`divsd`/`sqrtsd`). divan's items/s is instructions a second. Hand-written intrinsics: the
/// point is to time these exact instructions, which no SIMD crate guarantees to emit alone.
#[cfg(target_arch = "x86_64")]
mod divider {
    use std::arch::x86_64::*;

    const N: usize = 1 << 14;
    const CHAINS: usize = 8;

    /// `acc_c += op(x_c)`, `x_c += step` for `N / CHAINS` rounds of `CHAINS` independent chains.
    #[target_feature(enable = "avx512f")]
    fn zmm(sqrt: bool) -> f64 {
        let step = _mm512_set1_pd(1.0e-3);
        let y = _mm512_set1_pd(1.000_000_1);
        let mut x: [__m512d; CHAINS] = std::array::from_fn(|c| _mm512_set1_pd(1.0 + c as f64));
        let mut acc = [_mm512_setzero_pd(); CHAINS];
        for _ in 0..N / CHAINS {
            for c in 0..CHAINS {
                let r = if sqrt { _mm512_sqrt_pd(x[c]) } else { _mm512_div_pd(x[c], y) };
                acc[c] = _mm512_add_pd(acc[c], r);
                x[c] = _mm512_add_pd(x[c], step);
            }
        }
        acc.iter().map(|a| _mm512_reduce_add_pd(*a)).sum()
    }

    /// The same with AVX instructions on `ymm`, 4 lanes each (the lanes of an AVX2 CPU).
    #[target_feature(enable = "avx")]
    fn ymm(sqrt: bool) -> f64 {
        let step = _mm256_set1_pd(1.0e-3);
        let y = _mm256_set1_pd(1.000_000_1);
        let mut x: [__m256d; CHAINS] = std::array::from_fn(|c| _mm256_set1_pd(1.0 + c as f64));
        let mut acc = [_mm256_setzero_pd(); CHAINS];
        for _ in 0..N / CHAINS {
            for c in 0..CHAINS {
                let r = if sqrt { _mm256_sqrt_pd(x[c]) } else { _mm256_div_pd(x[c], y) };
                acc[c] = _mm256_add_pd(acc[c], r);
                x[c] = _mm256_add_pd(x[c], step);
            }
        }
        acc.iter()
            .map(|a| {
                let pair = _mm_add_pd(_mm256_castpd256_pd128(*a), _mm256_extractf128_pd::<1>(*a));
                _mm_cvtsd_f64(pair) + _mm_cvtsd_f64(_mm_unpackhi_pd(pair, pair))
            })
            .sum()
    }

    /// The same with scalar SSE2 instructions (`divsd`/`sqrtsd` on the low lane), which the
    /// compiler would otherwise turn into two-lane `divpd`/`sqrtpd`.
    fn scalar(sqrt: bool) -> f64 {
        // SAFETY: SSE2 is part of x86_64.
        unsafe {
            let step = _mm_set_sd(1.0e-3);
            let y = _mm_set_sd(1.000_000_1);
            let mut x: [__m128d; CHAINS] = std::array::from_fn(|c| _mm_set_sd(1.0 + c as f64));
            let mut acc = [_mm_setzero_pd(); CHAINS];
            for _ in 0..N / CHAINS {
                for c in 0..CHAINS {
                    let r = if sqrt { _mm_sqrt_sd(x[c], x[c]) } else { _mm_div_sd(x[c], y) };
                    acc[c] = _mm_add_sd(acc[c], r);
                    x[c] = _mm_add_sd(x[c], step);
                }
            }
            acc.iter().map(|a| _mm_cvtsd_f64(*a)).sum()
        }
    }

    fn bench_zmm(b: divan::Bencher, sqrt: bool) {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            eprintln!("no AVX-512 on this CPU: the zmm divider benchmarks are skipped");
            return;
        }
        // SAFETY: AVX-512F is present (checked above).
        b.counter(divan::counter::ItemsCount::new(N)).bench(|| unsafe { zmm(divan::black_box(sqrt)) });
    }

    fn bench_ymm(b: divan::Bencher, sqrt: bool) {
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("no AVX on this CPU: the ymm divider benchmarks are skipped");
            return;
        }
        // SAFETY: AVX is present (checked above).
        b.counter(divan::counter::ItemsCount::new(N)).bench(|| unsafe { ymm(divan::black_box(sqrt)) });
    }

    /// `vdivpd ymm`: 4 divisions an instruction.
    #[divan::bench]
    fn vdivpd_ymm(b: divan::Bencher) {
        bench_ymm(b, false);
    }

    /// `vsqrtpd ymm`: 4 square roots an instruction.
    #[divan::bench]
    fn vsqrtpd_ymm(b: divan::Bencher) {
        bench_ymm(b, true);
    }

    /// `vdivpd zmm`: 8 divisions an instruction.
    #[divan::bench]
    fn vdivpd_zmm(b: divan::Bencher) {
        bench_zmm(b, false);
    }

    /// `vsqrtpd zmm`: 8 square roots an instruction.
    #[divan::bench]
    fn vsqrtpd_zmm(b: divan::Bencher) {
        bench_zmm(b, true);
    }

    /// `divsd`: one division an instruction.
    #[divan::bench]
    fn divsd(b: divan::Bencher) {
        b.counter(divan::counter::ItemsCount::new(N)).bench(|| scalar(divan::black_box(false)));
    }

    /// `sqrtsd`: one square root an instruction.
    #[divan::bench]
    fn sqrtsd(b: divan::Bencher) {
        b.counter(divan::counter::ItemsCount::new(N)).bench(|| scalar(divan::black_box(true)));
    }
}
