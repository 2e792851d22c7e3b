//! Resumability: a study killed with SIGKILL (twice, at different moments) and resumed ends
//! equal to an uninterrupted one, with no partial row; Ctrl-C (SIGINT) keeps finished rows
//! and exits with a message; running a finished study again runs nothing.

mod study_support;

use rusqlite::{Connection, OpenFlags};
use spheropod::study::Store;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};
use study_support::{bin, count, rows, run_ok};

/// 3 environments × 1 cap × 10 seeds = 30 trials of 20 iterations at T = 2000: long enough
/// (about half a second on two cores) to be killed in the middle.
const KILLABLE: [&str; 10] = ["--envs", "moon,mars,earth", "--caps", "60", "--seeds", "10", "--iters", "20", "--steps", "2000"];
const TOTAL: usize = 30;

fn spawn(db: &Path) -> Child {
    bin()
        .args(["study", "--db", db.to_str().unwrap(), "--jobs", "2"])
        .args(KILLABLE)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn spheropod")
}

/// Wait until the store holds at least `n` rows (or the child exits); returns the count seen.
fn wait_for_rows(db: &Path, n: usize, child: &mut Child) -> usize {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let c = count(db);
        if c >= n || Instant::now() > deadline || child.try_wait().unwrap().is_some() {
            return c;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn integrity_ok(db: &Path) {
    let conn = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY).unwrap();
    let check: String = conn.query_row("PRAGMA integrity_check", [], |r| r.get(0)).unwrap();
    assert_eq!(check, "ok");
    // Every row reads back as a whole record.
    let n = Store::open_read_only(db).unwrap().records().unwrap().len();
    assert_eq!(n, count(db));
}

#[test]
fn sigkill_twice_then_resume_equals_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let clean = dir.path().join("clean.sqlite");
    let mut args = vec!["study", "--db", clean.to_str().unwrap(), "--jobs", "2"];
    args.extend_from_slice(&KILLABLE);
    run_ok(&args);
    assert_eq!(count(&clean), TOTAL);

    let killed = dir.path().join("killed.sqlite");
    let mut seen = 0;
    for round in 0..2 {
        let mut child = spawn(&killed);
        let at = wait_for_rows(&killed, seen + 1 + 2 * round, &mut child);
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let after = count(&killed);
        assert!(after >= at && after < TOTAL, "round {round}: killed too late to test anything ({after} rows)");
        integrity_ok(&killed);
        seen = after;
    }
    let out = {
        let mut args = vec!["study", "--db", killed.to_str().unwrap(), "--jobs", "1"];
        args.extend_from_slice(&KILLABLE);
        run_ok(&args)
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains(&format!("{seen} already there")), "{stdout}");
    assert_eq!(rows(&killed), rows(&clean));
}

#[test]
fn sigint_keeps_finished_rows_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let mut child = spawn(&db);
    wait_for_rows(&db, 1, &mut child);
    if child.try_wait().unwrap().is_none() {
        let status = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
        assert!(status.success());
    }
    // Either interrupted, or (on a fast machine) already done before the signal: both below.
    let out = child.wait_with_output().unwrap();
    assert!(out.status.code() == Some(2) || (out.status.success() && count(&db) == TOTAL), "{out:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let kept = count(&db);
    if kept < TOTAL {
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains("interrupted") && stderr.contains("run the same command again to resume"), "{stderr}");
    }
    assert!(kept >= 1);
    integrity_ok(&db);
    let mut args = vec!["study", "--db", db.to_str().unwrap()];
    args.extend_from_slice(&KILLABLE);
    run_ok(&args);
    assert_eq!(count(&db), TOTAL);
}

#[test]
fn a_finished_study_runs_nothing_again() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    study_support::small_study(&db, &[]);
    let before = rows(&db);
    let out = study_support::small_study(&db, &["--jobs", "1"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 run now"));
    assert_eq!(rows(&db), before);
}
