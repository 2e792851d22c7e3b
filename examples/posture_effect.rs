//! The posture controller's measured effect (docs/RIGID.md §14): for study stores of the rigid
//! model, per environment and force cap, the survivors and, re-simulating each trial's final
//! design under its store's model and controller, how far the body tilts (largest `1 - R_zz`,
//! and the share of trials tipped past 60°), the share of substeps with the body on the
//! ground, and the share of loaded-foot substeps in which the foot slips (faster than
//! `10·v_eps`). Cells of the first store only.
//!
//! `cargo run --release --example posture_effect -- STORE...`

#[path = "common/footing.rs"]
mod footing;

use footing::{footing, Footing};
use spheropod::model::Design;
use spheropod::sim::rigid::RigidWorld;
use spheropod::study::{Store, TrialRecord};

/// What one trial's final design does under its store's model and controller.
fn motion(r: &TrialRecord, store: &Store) -> Footing {
    let trial = spheropod::optimize::trial::TrialSpec {
        environment: r.environment.clone(),
        gravity: r.gravity,
        force_cap: r.force_cap,
        seed: r.seed,
    };
    let scenario = trial.scenario(&store.config().trial);
    let theta = Design::from_raw(r.design_raw).expect("a stored design").theta_spec();
    footing(&theta, &RigidWorld::of(&scenario), scenario.substeps())
}

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    assert!(!paths.is_empty(), "give one or more study stores of the rigid model");
    let stores: Vec<(Store, Vec<TrialRecord>)> = paths
        .iter()
        .map(|p| {
            let store = Store::open_read_only(p).unwrap_or_else(|e| panic!("{p}: {e}"));
            let records = store.records().unwrap_or_else(|e| panic!("{p}: {e}"));
            (store, records)
        })
        .collect();
    let mut cells: Vec<(String, f64, f64)> = stores[0].1.iter().map(|r| (r.environment.clone(), r.gravity, r.force_cap)).collect();
    cells.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)));
    cells.dedup();
    println!("| environment | force cap | store | controller | trials | survivors | largest tilt, mean | tipped past 60° | body on the ground | loaded feet slipping |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (env, _, cap) in &cells {
        for (k, (store, records)) in stores.iter().enumerate() {
            let rs: Vec<&TrialRecord> = records.iter().filter(|r| &r.environment == env && r.force_cap == *cap).collect();
            if rs.is_empty() {
                continue;
            }
            let m: Vec<Footing> = rs.iter().map(|r| motion(r, store)).collect();
            let n = rs.len() as f64;
            let mean = |f: &dyn Fn(&Footing) -> f64| m.iter().map(f).sum::<f64>() / n;
            println!(
                "| {env} | {cap} | {} | {} | {} | {} | {:.3} | {:.0}% | {:.0}% | {:.0}% |",
                k + 1,
                store.config().trial.controller,
                rs.len(),
                rs.iter().filter(|r| r.survivor).count(),
                mean(&|x| x.tilt_max),
                100.0 * mean(&|x| x.tipped_at.is_some() as u8 as f64),
                100.0 * mean(&|x| x.body_on_ground),
                100.0 * mean(&|x| x.loaded_slipping)
            );
        }
    }
}
