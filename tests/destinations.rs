//! A study over a named destination and one of the paper's environments, from the real binary:
//! it runs, stores the destination under its name and gravity, reads back, reports, and
//! `optimize --gravity` by the name reproduces its stored trial. Under a second.

use spheropod::study::Store;
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_spheropod")).args(args).output().expect("the binary runs");
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

#[test]
fn a_study_over_europa_and_the_moon_runs_stores_reports_and_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("dest.sqlite");
    let db_s = db.to_str().unwrap();
    let tiny = ["--caps", "60", "--seeds", "1", "--iters", "2", "--steps", "30"];
    let mut study = vec!["study", "--db", db_s, "--envs", "europa,moon"];
    study.extend_from_slice(&tiny);
    run(&study);

    let records = Store::open_read_only(&db).unwrap().records().unwrap();
    let mut cells: Vec<(String, f64, usize)> = records.iter().map(|r| (r.environment.clone(), r.gravity, r.seed as usize)).collect();
    cells.sort_by(|a, b| a.1.total_cmp(&b.1));
    assert_eq!(cells, [("Europa".to_string(), 1.315, 0), ("Moon".to_string(), 1.62, 0)]);

    // The same study named by gravity is the same study: it resumes and runs nothing.
    let mut again = vec!["study", "--db", db_s, "--envs", "1.315,1.62"];
    again.extend_from_slice(&tiny);
    assert!(String::from_utf8_lossy(&run(&again).stdout).contains("0 run now"));

    // One trial of `optimize`, by the destination's name in another case, is the stored one.
    let europa = records.iter().find(|r| r.environment == "Europa").unwrap();
    let out = run(&["optimize", "--gravity", "EUROPA", "--force-cap", "60", "--seed", "0", "--iters", "2", "--steps", "30"]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["final_loss"].as_f64(), Some(europa.final_loss));

    let report = dir.path().join("report");
    run(&["report", "--db", db_s, "--out", report.to_str().unwrap(), "--no-motion"]);
    let summary = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert!(summary.contains("| Europa | 1.315 | 60 |") && summary.contains("| Moon | 1.62 | 60 |"), "{summary}");
    let csv = std::fs::read_to_string(report.join("tables/survival.csv")).unwrap();
    assert!(csv.contains("\nEuropa,1.315,60,"), "{csv}");
}
