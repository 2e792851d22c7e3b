//! Helpers shared by the `tests/study_*.rs` end-to-end tests: run the real binary, compare
//! stores row by row.
#![allow(dead_code)]

use rusqlite::types::Value;
use rusqlite::{Connection, OpenFlags};
use spheropod::study::store::TRIAL_COLUMNS;
use std::path::Path;
use std::process::{Command, Output};

/// A small study: 2 environments × 2 force caps × 3 seeds = 12 trials, 4 Adam iterations of a
/// 60-step horizon.
pub const SMALL: [&str; 12] =
    ["--envs", "moon,earth", "--caps", "30,120", "--seeds", "3", "--optimizer", "adam", "--iters", "4", "--steps", "60"];

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spheropod"))
}

/// Run the binary; it must succeed.
pub fn run_ok(args: &[&str]) -> Output {
    let out = bin().args(args).output().expect("spawn spheropod");
    assert!(out.status.success(), "spheropod {args:?} failed: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    out
}

/// Run the binary; it must fail with exit code 2 and exactly one line `error: ...` on stderr,
/// which is returned.
pub fn run_err(args: &[&str]) -> String {
    let out = bin().args(args).output().expect("spawn spheropod");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "spheropod {args:?} should fail with 2; stderr: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    let errors: Vec<&&str> = lines.iter().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(errors.len(), 1, "exactly one error line expected: {stderr}");
    assert!(!errors[0].contains('\n'));
    errors[0].to_string()
}

/// `study` with the SMALL flags plus `extra`.
pub fn small_study(db: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["study", "--db", db.to_str().unwrap()];
    args.extend_from_slice(&SMALL);
    if extra.contains(&"--optimizer") {
        // The caller's method instead of SMALL's Adam.
        let at = args.iter().position(|a| *a == "--optimizer").expect("SMALL names its method");
        args.drain(at..at + 2);
    }
    args.extend_from_slice(extra);
    run_ok(&args)
}

/// Every row of `trials`, every column but the wall-clock ones (`seconds`, `finished_at`),
/// ordered by key, rendered exactly (floats by their bits).
pub fn rows(db: &Path) -> Vec<Vec<String>> {
    let conn = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY).unwrap();
    let cols: Vec<&str> = TRIAL_COLUMNS.iter().copied().filter(|c| *c != "seconds" && *c != "finished_at").collect();
    let sql = format!("SELECT {} FROM trials ORDER BY environment, force_cap, seed", cols.join(", "));
    let mut stmt = conn.prepare(&sql).unwrap();
    let n = cols.len();
    stmt.query_map([], |r| {
        (0..n)
            .map(|i| {
                r.get::<_, Value>(i).map(|v| match v {
                    Value::Real(x) => format!("real:{:016x}", x.to_bits()),
                    other => format!("{other:?}"),
                })
            })
            .collect::<Result<Vec<_>, _>>()
    })
    .unwrap()
    .collect::<Result<Vec<_>, _>>()
    .unwrap()
}

/// Rows in `trials`, or 0 if the store cannot be read yet.
pub fn count(db: &Path) -> usize {
    let Ok(conn) = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY) else { return 0 };
    conn.query_row("SELECT count(*) FROM trials", [], |r| r.get::<_, i64>(0)).map(|n| n as usize).unwrap_or(0)
}

/// The bytes of a file (to show that a refused command changed nothing).
pub fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}
