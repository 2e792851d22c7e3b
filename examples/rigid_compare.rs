//! Put two study stores side by side, one per model (docs/RIGID.md §11): per environment the
//! survivors, climb, body mass fraction, vestigial legs, gaits, leg overlaps, and the first
//! gradient's stance entries against its morphology entries.
//!
//! `cargo run --release --example rigid_compare -- SPEC_STORE RIGID_STORE`

use spheropod::analysis::gait::{gait_of, GaitPattern};
use spheropod::analysis::vestigial::vestigial_count;
use spheropod::study::{Store, TrialRecord, TrialStatus};

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn summary(label: &str, records: &[TrialRecord]) {
    let mut envs: Vec<(String, f64)> = records.iter().map(|r| (r.environment.clone(), r.gravity)).collect();
    envs.sort_by(|a, b| a.1.total_cmp(&b.1));
    envs.dedup();
    println!("\n{label}");
    println!(
        "| env | trials | failed | survivors | mean d_x m | mean m_b/M | runs with a vestigial leg | trot / pace / bound / pronk / walk | leg overlap > 1 cm | mean \\|dL/ds\\| | mean \\|dL/dr\\| |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (env, _) in &envs {
        let rs: Vec<&TrialRecord> = records.iter().filter(|r| &r.environment == env).collect();
        let done: Vec<&&TrialRecord> = rs.iter().filter(|r| matches!(r.status, TrialStatus::Done)).collect();
        let mut gaits = [0usize; 5];
        for r in &done {
            let k = match gait_of(r) {
                GaitPattern::Trot => 0,
                GaitPattern::Pace => 1,
                GaitPattern::Bound => 2,
                GaitPattern::Pronk => 3,
                GaitPattern::Walk => 4,
            };
            gaits[k] += 1;
        }
        println!(
            "| {env} | {} | {} | {} | {:.3} | {:.2} | {} | {} | {} | {:.3} | {:.3} |",
            rs.len(),
            rs.len() - done.len(),
            done.iter().filter(|r| r.survivor).count(),
            mean(done.iter().map(|r| r.terms.d_x)),
            mean(done.iter().map(|r| r.masses[0] / 12.0)),
            done.iter().filter(|r| vestigial_count(r) > 0).count(),
            gaits.map(|g| g.to_string()).join(" / "),
            done.iter().filter(|r| r.metrics.leg_overlap_max > 0.01).count(),
            mean(done.iter().map(|r| 0.5 * (r.first_grad_theta[5].abs() + r.first_grad_theta[6].abs()))),
            mean(done.iter().map(|r| r.first_grad_theta[..5].iter().map(|x| x.abs()).sum::<f64>() / 5.0)),
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    for (label, path) in [("SPEC's model", &args[1]), ("rigid model", &args[2])] {
        let store = Store::open_read_only(path).expect("store");
        let records = store.records().expect("records");
        println!("\n{label}: {path}, model {}", store.config().trial.model);
        summary(label, &records);
    }
}
