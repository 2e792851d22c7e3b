//! Every method through the real binary: `--jobs 1` = `--jobs 2`, three shards merged = one
//! run, a partial store resumed = one run; what the store records (method, final design, calls, budget spent, CPU time, the
//! best-so-far curve); the migration of a version-1 store; and `spheropod league`.

mod study_support;

use spheropod::optimize::{Cost, OptimizerKind};
use spheropod::study::{Store, TrialStatus};
use study_support::{count, rows, run_err, run_ok, small_study};

const BUDGET: &str = "30";

#[test]
fn every_method_is_deterministic_across_jobs_and_shards() {
    let dir = tempfile::tempdir().unwrap();
    for m in OptimizerKind::ALL {
        let name = m.name();
        let flags = ["--optimizer", name, "--budget", BUDGET];
        let one = dir.path().join(format!("{name}-1.sqlite"));
        let two = dir.path().join(format!("{name}-2.sqlite"));
        small_study(&one, &[&flags[..], &["--jobs", "1"]].concat());
        small_study(&two, &[&flags[..], &["--jobs", "2"]].concat());
        assert_eq!(rows(&one), rows(&two), "{name}: --jobs 1 = --jobs 2");
        let mut shards = Vec::new();
        for k in 1..=3 {
            let p = dir.path().join(format!("{name}-shard{k}.sqlite"));
            small_study(&p, &[&flags[..], &["--shard", &format!("{k}/3"), "--jobs", "1"]].concat());
            shards.push(p.to_str().unwrap().to_string());
        }
        let merged = dir.path().join(format!("{name}-merged.sqlite"));
        let mut args = vec!["merge".to_string(), merged.to_str().unwrap().to_string()];
        args.extend(shards);
        run_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(rows(&merged), rows(&one), "{name}: merged shards = one run");
        // Resuming: a store holding one shard's trials, finished by the study, = one run.
        let partial = dir.path().join(format!("{name}-partial.sqlite"));
        run_ok(&["merge", partial.to_str().unwrap(), &dir.path().join(format!("{name}-shard2.sqlite")).to_string_lossy()]);
        assert_eq!(count(&partial), 4);
        let again = small_study(&partial, &flags);
        assert!(String::from_utf8_lossy(&again.stdout).contains("8 run now"), "{name}");
        assert_eq!(rows(&partial), rows(&one), "{name}: resumed = one run");

        let records = Store::open_read_only(&one).unwrap().records().unwrap();
        assert_eq!(records.len(), 12);
        for r in &records {
            assert_eq!(r.status, TrialStatus::Done, "{name}");
            assert_eq!(r.optimizer, name);
            assert!(r.budget_spent <= 30.0 && r.budget_spent > 30.0 - 12.0 * Cost::GRADIENT, "{name}: spent {}", r.budget_spent);
            assert_eq!(r.budget_spent, r.forward_calls as f64 + Cost::GRADIENT * r.gradient_calls as f64);
            assert_eq!(r.loss_curve.len(), r.forward_calls + r.gradient_calls, "{name}: every evaluation's loss");
            assert!(r.cpu_seconds > 0.0 && r.cpu_seconds.is_finite());
            let best = r.loss_curve.iter().cloned().filter(|l| l.is_finite()).fold(f64::INFINITY, f64::min);
            assert_eq!(r.best_curve.last().unwrap().1, best, "{name}: the curve ends at the best loss");
            match m {
                OptimizerKind::Adam | OptimizerKind::Sgd => {
                    let k = (30.0 / Cost::GRADIENT).floor() as usize;
                    assert_eq!((r.forward_calls, r.gradient_calls), (0, k), "{name}: K = floor(30 / gradient_cost)");
                    assert_eq!((r.iters, r.loss_curve.len()), (k, k), "{name}: the stored K is the one run");
                    assert_eq!(r.final_design, "last");
                }
                _ => {
                    assert_eq!(r.final_design, "best");
                    assert!(
                        (r.final_loss - best).abs() <= 1e-12 * best.abs().max(1.0),
                        "{name}: the final evaluation is at the best design ({} vs {best})",
                        r.final_loss
                    );
                }
            }
            if matches!(m, OptimizerKind::Random | OptimizerKind::Cmaes) {
                assert_eq!(r.gradient_calls, 0, "{name} asks for losses only");
                assert!(r.first_grad_raw.iter().all(|g| g.is_nan()));
            }
        }
    }
}

#[test]
fn all_methods_start_from_the_same_design() {
    let dir = tempfile::tempdir().unwrap();
    let mut starts = Vec::new();
    let mut first_gradients = Vec::new();
    for m in OptimizerKind::ALL {
        let db = dir.path().join(format!("{}.sqlite", m.name()));
        small_study(&db, &["--optimizer", m.name(), "--budget", "10", "--shard", "1/4"]);
        let rs = Store::open_read_only(&db).unwrap().records().unwrap();
        starts.push(rs.iter().map(|r| r.initial_raw.map(f64::to_bits)).collect::<Vec<_>>());
        first_gradients.push((m, rs.iter().map(|r| r.first_grad_theta.map(f64::to_bits)).collect::<Vec<_>>()));
    }
    assert!(starts.windows(2).all(|w| w[0] == w[1]));
    // Adam, SGD and multi-start Adam all take their first gradient at the start (Fig. 5).
    let adam = &first_gradients[0].1;
    for (m, g) in &first_gradients {
        if !matches!(m, OptimizerKind::Random | OptimizerKind::Cmaes) {
            assert_eq!(g, adam, "{m}");
        }
    }
}

#[test]
fn adam_can_end_at_its_best_iterate() {
    let dir = tempfile::tempdir().unwrap();
    let (last, best) = (dir.path().join("last.sqlite"), dir.path().join("best.sqlite"));
    small_study(&last, &["--shard", "1/4"]);
    small_study(&best, &["--shard", "1/4", "--final-design", "best"]);
    let a = Store::open_read_only(&last).unwrap().records().unwrap();
    let b = Store::open_read_only(&best).unwrap().records().unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.loss_curve, y.loss_curve, "the same iterates");
        assert_eq!((x.final_design.as_str(), y.final_design.as_str()), ("last", "best"));
        let min = y.loss_curve.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!((y.final_loss - min).abs() <= 1e-12 * min.abs().max(1.0), "{} vs {min}", y.final_loss);
    }
    let e = run_err(&[
        "study",
        "--db",
        best.to_str().unwrap(),
        "--envs",
        "moon,earth",
        "--caps",
        "30,120",
        "--seeds",
        "3",
        "--iters",
        "4",
        "--steps",
        "60",
        "--shard",
        "1/4",
    ]);
    assert!(e.contains("final_design"), "{e}");
}

/// A version-1 store (as the code before the league wrote it) reads, refuses to merge, and is
/// migrated in place by the next study on it, to the rows this code writes.
#[test]
fn a_version_1_store_reads_and_migrates() {
    let dir = tempfile::tempdir().unwrap();
    let v2 = dir.path().join("v2.sqlite");
    let v1 = dir.path().join("v1.sqlite");
    small_study(&v2, &["--shard", "2/3"]);
    std::fs::copy(&v2, &v1).unwrap();
    {
        let c = rusqlite::Connection::open(&v1).unwrap();
        for col in ["final_design", "forward_calls", "gradient_calls", "budget_spent", "best_curve", "cpu_seconds"] {
            c.execute_batch(&format!("ALTER TABLE trials DROP COLUMN {col}")).unwrap();
        }
        c.execute_batch("UPDATE studies SET schema_version = 1").unwrap();
    }
    let read = Store::open_read_only(&v1).unwrap().records().unwrap();
    let want = Store::open_read_only(&v2).unwrap().records().unwrap();
    assert_eq!(read.len(), want.len());
    for (a, b) in read.iter().zip(&want) {
        assert_eq!((a.final_design.as_str(), a.gradient_calls, a.forward_calls), ("last", 4, 0));
        assert_eq!(a.best_curve, b.best_curve);
        assert_eq!(a.budget_spent, b.budget_spent);
        assert!(a.cpu_seconds.is_nan());
    }
    let out = dir.path().join("out.sqlite");
    let e = run_err(&["merge", out.to_str().unwrap(), v1.to_str().unwrap()]);
    assert!(e.contains("schema version 1") && e.contains("migrate"), "{e}");
    let again = small_study(&v1, &["--shard", "2/3"]);
    assert!(String::from_utf8_lossy(&again.stdout).contains("0 run now"));
    // The row helper leaves out the timings (seconds, finished_at; cpu_seconds is not in TRIAL_COLUMNS).
    assert_eq!(rows(&v1), rows(&v2), "migrated rows equal the rows this code writes");
    assert_eq!(count(&v1), 4);
    run_ok(&["merge", out.to_str().unwrap(), v1.to_str().unwrap()]);
}

#[test]
fn the_league_command_writes_its_table_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = run_ok(&[
        "league",
        "--methods",
        "adam,random,multistart",
        "--envs",
        "moon,earth",
        "--caps",
        "60",
        "--seeds",
        "2",
        "--budget",
        "20",
        "--steps",
        "40",
        "--jobs",
        "2",
        "--dir",
        d,
    ]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("league_curves.png"));
    let md = std::fs::read_to_string(dir.path().join("league.md")).unwrap();
    for m in ["adam", "random", "multistart"] {
        assert!(md.contains(&format!("| {m} |")), "{md}");
        assert!(dir.path().join(format!("{m}.sqlite")).exists());
    }
    assert!(md.contains("| Moon | 60 |") && md.contains("| Earth | 60 |"), "{md}");
    let png = std::fs::read(dir.path().join("league_curves.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Run again: every store is complete, nothing runs, the same table comes out.
    run_ok(&[
        "league",
        "--methods",
        "adam,random,multistart",
        "--envs",
        "moon,earth",
        "--caps",
        "60",
        "--seeds",
        "2",
        "--budget",
        "20",
        "--steps",
        "40",
        "--dir",
        d,
    ]);
    let md2 = std::fs::read_to_string(dir.path().join("league.md")).unwrap();
    let table = |s: &str| {
        s.lines()
            .filter(|l| l.starts_with("| Moon") || l.starts_with("| Earth"))
            .map(|l| {
                // CPU seconds differ from run to run; compare the other columns.
                let cells: Vec<&str> = l.split('|').collect();
                [&cells[..9], &cells[10..]].concat().join("|")
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(table(&md), table(&md2));
}
