//! Tuning harness for the league (not part of the league itself): runs variants of the methods
//! on the reduced study at a given study seed and prints mean final loss, climbers and
//! survivors per environment and force cap.
//!
//! `cargo run --release --example tune -- STUDY_SEED SEEDS VARIANT...` where a variant is
//! `adam`, `random`, `cmaes`, or `ms:SAMPLE_FRACTION:CHAINS:STEP:PATIENCE:MIN_GAIN[:PHASE_TRIALS[:CLEARANCE]]`.

use rayon::prelude::*;
use spheropod::optimize::multistart::MultiStartParams;
use spheropod::optimize::{run_trial, OptimizerKind, TrialSettings, TrialSpec, Unobserved};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args[0] == "cost" {
        // Thread CPU time, per design, of what a problem asks the lanes for: a loss-only
        // forward pass (`loss_batch`) and a loss + gradient (`loss_and_gradient_batch`), on the
        // same 64 designs; and of the leg clearance check of multi-start Adam.
        use spheropod::model::clearance::leg_clearance;
        use spheropod::model::Design;
        use spheropod::optimize::{cpu::thread_cpu_seconds, start::initial_raw};
        use spheropod::sim::batch::{loss_and_gradient_batch, loss_batch, Engine};
        use spheropod::sim::Scenario;
        let sc = Scenario::new(9.81, 60.0);
        let mut rng = TrialSpec { environment: "Earth".into(), gravity: 9.81, force_cap: 60.0, seed: 0 }
            .rng(&TrialSettings::spec(OptimizerKind::Adam));
        let cases: Vec<_> = (0..64).map(|_| (Design { raw: initial_raw(&mut rng) }, sc)).collect();
        let n = cases.len() as f64;
        let mut ratios = Vec::new();
        for round in 0..5 {
            let t0 = thread_cpu_seconds();
            let a: f64 = loss_batch(Engine::Lanes, &cases).iter().map(|t| t.loss(&sc.loss_weights())).sum();
            let t1 = thread_cpu_seconds();
            let b: f64 = loss_and_gradient_batch(Engine::Lanes, &cases).iter().map(|r| r.0.loss(&sc.loss_weights())).sum();
            let t2 = thread_cpu_seconds();
            let c: f64 = (0..100).flat_map(|_| cases.iter()).map(|(d, _)| leg_clearance(&d.theta_spec())).sum();
            let t3 = thread_cpu_seconds();
            ratios.push((t2 - t1) / (t1 - t0));
            println!(
                "round {round}: forward {:.3} ms, loss+gradient {:.3} ms, ratio {:.2}; clearance {:.2} us ({a:.3} {b:.3} {c:.3})",
                (t1 - t0) * 1e3 / n,
                (t2 - t1) * 1e3 / n,
                (t2 - t1) / (t1 - t0),
                (t3 - t2) * 1e6 / (100.0 * n),
            );
        }
        ratios.sort_by(f64::total_cmp);
        println!("median ratio {:.2}", ratios[ratios.len() / 2]);
        return;
    }
    let study_seed: u64 = args[0].parse().unwrap();
    let seeds: u64 = args[1].parse().unwrap();
    let envs = [("Moon", 1.62), ("Mars", 3.71), ("g6.5", 6.5), ("Earth", 9.81)];
    let caps = [30.0, 60.0];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    for v in &args[2..] {
        let mut s = if let Some(rest) = v.strip_prefix("ms:") {
            let p: Vec<f64> = rest.split(':').map(|x| x.parse().unwrap()).collect();
            let mut s = TrialSettings::spec(OptimizerKind::Multistart);
            s.multistart = MultiStartParams {
                sample_fraction: p[0],
                chains: p[1] as usize,
                step: p[2],
                patience: p[3] as usize,
                min_gain: p[4],
                phase_trials: p.get(5).copied().unwrap_or(0.0) as usize,
                clearance: p.get(6).copied().unwrap_or(MultiStartParams::default().clearance),
            };
            s
        } else {
            TrialSettings::spec(v.parse().unwrap())
        };
        s.study_seed = study_seed;
        s.budget = Some(300.0 * spheropod::optimize::Cost::GRADIENT);
        let specs: Vec<TrialSpec> = envs
            .iter()
            .flat_map(|&(e, g)| {
                caps.iter()
                    .flat_map(move |&c| (0..seeds).map(move |k| TrialSpec { environment: e.into(), gravity: g, force_cap: c, seed: k }))
            })
            .collect();
        let t = std::time::Instant::now();
        let recs: Vec<_> = pool.install(|| specs.par_iter().map(|sp| run_trial(sp, &s, &mut Unobserved).unwrap()).collect());
        let mut line = format!("{v:<28}");
        let (mut tl, mut ts, mut tc) = (0.0, 0, 0);
        for &(e, _) in &envs {
            for &c in &caps {
                let g: Vec<_> = recs.iter().filter(|r| r.environment == e && r.force_cap == c).collect();
                let m = g.iter().map(|r| r.final_loss).sum::<f64>() / g.len() as f64;
                let surv = g.iter().filter(|r| r.survivor).count();
                let cl = g.iter().filter(|r| r.terms.d_x > 0.5).count();
                tl += m;
                ts += surv;
                tc += cl;
                line.push_str(&format!(" {e}/{c}:{m:+.3}({cl},{surv})"));
            }
        }
        let mut reasons = std::collections::BTreeMap::new();
        for r in &recs {
            for why in s.survivor.judge(r.terms.d_x, &r.metrics).reasons {
                let key: String = why.split_whitespace().take(3).collect::<Vec<_>>().join(" ");
                *reasons.entry(key).or_insert(0) += 1;
            }
        }
        let cpu = recs.iter().map(|r| r.cpu_seconds).sum::<f64>() / recs.len() as f64;
        println!("  reasons {reasons:?} cpu/trial {cpu:.2}s");
        println!("{line} | mean {:+.3} climbers {tc} surv {ts} | {:.0}s", tl / 8.0, t.elapsed().as_secs_f64());
    }
}
