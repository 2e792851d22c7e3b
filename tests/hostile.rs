//! Issue 11, point 10: a campaign of hostile runs of the real binary, by class, counting what
//! docs/RELIABILITY.md reports: inputs tried, panics, aborts (killed by a signal), hangs (over
//! 60 s), results that are not one `error:` line with exit code 2 where one is due, and bytes
//! changed (or files created) beside refused stores. The goal is zero in every column but the
//! first; the test fails otherwise and prints the table either way (`--nocapture`).

mod study_support;

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Default, Debug)]
struct Counts {
    inputs: usize,
    panics: usize,
    aborts: usize,
    hangs: usize,
    unclear: usize,
    bytes_changed: usize,
    examples: Vec<String>,
}

enum Expect {
    /// Exit code 2 and exactly one line `error: ...`.
    Refused,
    /// Either success or a one-line refusal; only panics, signals and hangs count.
    Either,
}

struct Campaign {
    classes: BTreeMap<&'static str, Counts>,
}

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_spheropod"))
}

impl Campaign {
    fn run(&mut self, class: &'static str, args: &[String], expect: Expect) {
        let c = self.classes.entry(class).or_default();
        c.inputs += 1;
        let mut child = Command::new(bin()).args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let started = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break Some(s);
            }
            if started.elapsed() > Duration::from_secs(60) {
                child.kill().unwrap();
                child.wait().unwrap();
                break None;
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        let note = |c: &mut Counts, what: &str| {
            if c.examples.len() < 5 {
                c.examples.push(format!("{what}: {args:?}: {}", stderr.trim()));
            }
        };
        match status {
            None => {
                c.hangs += 1;
                note(c, "hang");
            }
            Some(s) if s.signal().is_some() => {
                c.aborts += 1;
                note(c, "signal");
            }
            Some(s) if s.code() == Some(101) || stderr.contains("panicked") => {
                c.panics += 1;
                note(c, "panic");
            }
            Some(s) => {
                let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
                let errors = lines.iter().filter(|l| l.starts_with("error: ")).count();
                let one_line_refusal = s.code() == Some(2) && errors == 1;
                let ok = match expect {
                    Expect::Refused => one_line_refusal,
                    Expect::Either => s.success() || one_line_refusal,
                };
                if !ok {
                    c.unclear += 1;
                    note(c, "unclear");
                }
            }
        }
    }

    fn changed(&mut self, class: &'static str, what: String) {
        let c = self.classes.entry(class).or_default();
        c.bytes_changed += 1;
        if c.examples.len() < 5 {
            c.examples.push(what);
        }
    }
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

/// Every file in `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().to_string(), std::fs::read(&p).unwrap()))
        .collect()
}

const NUMBERS: [&str; 22] = [
    "0",
    "-1",
    "-0",
    "2147483648",
    "4294967296",
    "4611686018427387904",
    "9223372036854775807",
    "9223372036854775808",
    "18446744073709551616",
    "99999999999999999999999999",
    "1e9",
    "1.5",
    "",
    " ",
    "NaN",
    "inf",
    "+5",
    "0x10",
    "٣",
    "1_000",
    "100001",
    "ten",
];

const PHYSICAL: [&str; 20] = [
    "1e300",
    "-1e300",
    "0",
    "-0",
    "inf",
    "-inf",
    "nan",
    "1e-320",
    "100.0000001",
    "1e5",
    "5e-324",
    "1.7976931348623157e308",
    "moon ",
    "MOON",
    "vulcan",
    "g2.5",
    "",
    "\u{1b}[2J",
    "9.81e0",
    "1e-3",
];

#[test]
fn hostile_runs_by_class_panic_abort_hang_or_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let centre = d.join("centre.json");
    std::fs::write(&centre, r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#).unwrap();
    let c = centre.to_str().unwrap().to_string();
    let never = d.join("never.sqlite").to_str().unwrap().to_string();
    let mut k = Campaign { classes: BTreeMap::new() };

    // 1. Counts and sizes on every flag that takes one.
    for n in NUMBERS {
        for (cmd, flag) in [("simulate", "--steps"), ("simulate", "--stride"), ("grad", "--steps"), ("animate", "--steps")] {
            let mut a = s(&[cmd, "--design", &c, "--gravity", "moon", "--force-cap", "60", flag, n]);
            if cmd == "simulate" && flag == "--stride" {
                a.extend(s(&["--steps", "5", "--trajectory", d.join("t.csv").to_str().unwrap()]));
            }
            if cmd == "animate" {
                a.extend(s(&["--out", d.join("x.gif").to_str().unwrap()]));
            }
            let expect = if flag == "--steps"
                && (!n.trim_start_matches('+').chars().all(|c| c.is_ascii_digit())
                    || n.is_empty()
                    || n == "0"
                    || n.len() > 6
                    || n == "100001")
            {
                Expect::Refused
            } else {
                Expect::Either
            };
            k.run("counts (flags)", &a, expect);
        }
        for flag in ["--iters", "--seeds", "--jobs", "--steps", "--study-seed"] {
            let a = s(&["study", "--db", &never, "--envs", "moon", "--caps", "60", flag, n, "--print-config"]);
            k.run("counts (flags)", &a, Expect::Either);
        }
        k.run("counts (flags)", &s(&["study", "--db", &never, "--shard", &format!("1/{n}"), "--print-config"]), Expect::Either);
        k.run(
            "counts (flags)",
            &s(&["optimize", "--gravity", "moon", "--force-cap", "60", "--seed", n, "--iters", "1", "--steps", "5"]),
            Expect::Either,
        );
    }
    assert!(!Path::new(&never).exists(), "--print-config and refusals create no store");

    // 2. Physical inputs.
    for v in PHYSICAL {
        for flag in ["--gravity", "--force-cap", "--friction-time"] {
            let mut a = s(&["simulate", "--design", &c, "--gravity", "moon", "--force-cap", "60", "--steps", "20"]);
            a.extend(s(&[flag, v]));
            k.run("physical inputs", &a, Expect::Either);
        }
        k.run("physical inputs", &s(&["study", "--db", &never, "--envs", &format!("moon,{v}"), "--print-config"]), Expect::Either);
        k.run("physical inputs", &s(&["study", "--db", &never, "--caps", &format!("60,{v}"), "--print-config"]), Expect::Either);
    }

    // 3. Input files: design files and configurations.
    let fifo = d.join("fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let big = d.join("big");
    std::fs::File::create(&big).unwrap().set_len(1 << 34).unwrap();
    let mut files: Vec<String> = vec![
        "/dev/zero".into(),
        "/dev/null".into(),
        "/dev/urandom".into(),
        fifo.to_str().unwrap().into(),
        big.to_str().unwrap().into(),
        d.to_str().unwrap().into(),
        d.join("missing").to_str().unwrap().into(),
    ];
    let texts: Vec<(&str, String)> = vec![
        ("empty", String::new()),
        ("binary", String::from_utf8_lossy(&[0u8, 159, 146, 150, 255, 0, 1]).to_string()),
        ("deep", format!("{}{}", "[".repeat(100_000), "]".repeat(100_000))),
        ("nan", r#"{"raw": [NaN,0,0,0,0,0,0,0,0,0,0]}"#.into()),
        ("huge", r#"{"raw": [1e400,0,0,0,0,0,0,0,0,0,0]}"#.into()),
        ("theta out", r#"{"theta": [9,9,9,9,9,9,9,9,9,9,9]}"#.into()),
        ("short", r#"{"raw": [0]}"#.into()),
        ("many", format!("[{}]", [r#"{"raw": [0,0,0,0,0,0,0,0,0,0,0]}"#; 3].join(","))),
        ("toml steps", "steps = 4611686018427387904\n".into()),
        ("toml seeds", "[[environments]]\nname = \"Moon\"\ngravity = 1.62\nseeds = 18446744073709551615\n".into()),
        ("toml name", "[[environments]]\nname = \"a\\u0000\\r\\nb\"\ngravity = 1.62\nseeds = 1\n".into()),
        ("toml gravity", "[[environments]]\nname = \"X\"\ngravity = 1e308\nseeds = 1\n".into()),
        ("toml work", "iters = 100000\nsteps = 100000\n".into()),
        ("toml raw line", "\u{1b}[2J\r = 1\n".into()),
    ];
    for (name, text) in &texts {
        let p = d.join(name.replace(' ', "_"));
        std::fs::write(&p, text).unwrap();
        files.push(p.to_str().unwrap().into());
    }
    for f in &files {
        k.run("input files", &s(&["simulate", "--design", f, "--gravity", "moon", "--force-cap", "60", "--steps", "5"]), Expect::Either);
        k.run(
            "input files",
            &s(&[
                "animate",
                "--design",
                f,
                "--gravity",
                "moon",
                "--force-cap",
                "60",
                "--steps",
                "5",
                "--out",
                d.join("f.gif").to_str().unwrap(),
            ]),
            Expect::Either,
        );
        k.run("input files", &s(&["study", "--config", f, "--db", &never, "--print-config"]), Expect::Either);
    }
    assert!(!Path::new(&never).exists());

    // 4. Refused stores, through every command that opens one: not one byte changed, nothing
    //    created beside them.
    let good_dir = d.join("good");
    std::fs::create_dir(&good_dir).unwrap();
    let good = good_dir.join("s.sqlite");
    study_support::small_study(&good, &[]);
    let good_bytes = std::fs::read(&good).unwrap();
    let mut stores: Vec<(String, Vec<u8>)> = vec![
        ("text".into(), b"not a database\n".repeat(300)),
        ("empty sqlite header".into(), b"SQLite format 3\0".to_vec()),
        ("truncated".into(), good_bytes[..good_bytes.len() / 2].to_vec()),
        ("zeros".into(), vec![0; 8192]),
    ];
    for (i, at) in [4096usize, 8192, 12288, 100, 28, 40, 56, 60, 96].iter().enumerate() {
        let mut b = good_bytes.clone();
        if *at < 100 {
            b[*at] ^= 0xFF;
        } else {
            for x in &mut b[*at..(*at + 64).min(good_bytes.len())] {
                *x = 0xA5 ^ (i as u8);
            }
        }
        stores.push((format!("damaged at {at}"), b));
    }
    {
        let p = d.join("foreign.db");
        let cn = rusqlite::Connection::open(&p).unwrap();
        cn.execute_batch("CREATE TABLE notes (t TEXT); INSERT INTO notes VALUES ('keep');").unwrap();
        drop(cn);
        stores.push(("foreign".into(), std::fs::read(&p).unwrap()));
        let p = d.join("rollback.db");
        std::fs::write(&p, &good_bytes).unwrap();
        let cn = rusqlite::Connection::open(&p).unwrap();
        cn.query_row("PRAGMA journal_mode = DELETE", [], |r| r.get::<_, String>(0)).unwrap();
        drop(cn);
        stores.push(("rollback journal, other configuration".into(), std::fs::read(&p).unwrap()));
    }
    let shard = d.join("shard.sqlite");
    study_support::run_ok(&[
        "study",
        "--db",
        shard.to_str().unwrap(),
        "--envs",
        "moon",
        "--caps",
        "60",
        "--seeds",
        "2",
        "--iters",
        "2",
        "--steps",
        "20",
    ]);
    for (name, bytes) in &stores {
        let sd = d.join(format!("store-{}", name.replace(' ', "_")));
        std::fs::create_dir(&sd).unwrap();
        let p = sd.join("s.sqlite");
        std::fs::write(&p, bytes).unwrap();
        let ps = p.to_str().unwrap().to_string();
        let runs: Vec<Vec<String>> = vec![
            s(&["study", "--db", &ps, "--envs", "moon", "--caps", "60", "--seeds", "2", "--iters", "2", "--steps", "20"]),
            s(&[
                "study",
                "--db",
                &ps,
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
                "1/2",
            ]),
            s(&["merge", &ps, shard.to_str().unwrap()]),
            s(&["report", "--db", &ps, "--out", d.join("r").to_str().unwrap(), "--no-motion"]),
            s(&["animate", "--db", &ps, "--trial", "Moon/30/0", "--out", d.join("a.png").to_str().unwrap()]),
            s(&["merge", d.join("m.sqlite").to_str().unwrap(), &ps]),
        ];
        for (i, a) in runs.into_iter().enumerate() {
            let before = snapshot(&sd);
            // The three writers must refuse every one of these; the readers may read a store
            // whose damage they do not meet, but must not change it either.
            k.run("refused stores", &a, if i < 3 { Expect::Refused } else { Expect::Either });
            if snapshot(&sd) != before {
                k.changed("refused stores", format!("{name}: {a:?} changed or created files beside the store"));
            }
        }
    }

    // Stores that are not files: devices, a FIFO, a directory, a dangling symlink.
    let dangling = d.join("dangling.sqlite");
    std::os::unix::fs::symlink(d.join("nowhere.sqlite"), &dangling).unwrap();
    for p in [
        "/dev/null".to_string(),
        "/dev/zero".to_string(),
        fifo.to_str().unwrap().to_string(),
        d.to_str().unwrap().to_string(),
        dangling.to_str().unwrap().to_string(),
    ] {
        for a in [
            s(&["study", "--db", &p, "--envs", "moon", "--caps", "60", "--seeds", "1", "--iters", "1", "--steps", "5"]),
            s(&["report", "--db", &p, "--out", d.join("rx").to_str().unwrap()]),
            s(&["animate", "--db", &p, "--trial", "Moon/60/0", "--out", d.join("x.png").to_str().unwrap()]),
            s(&["merge", &p, shard.to_str().unwrap()]),
            s(&["merge", d.join("mx.sqlite").to_str().unwrap(), &p]),
        ] {
            k.run("refused stores", &a, Expect::Refused);
        }
    }
    assert!(!d.join("nowhere.sqlite").exists(), "a dangling symlink is not followed into a new store");

    // 5. Readers on a good store: nothing created beside it, bytes unchanged.
    for a in [
        s(&["report", "--db", good.to_str().unwrap(), "--out", d.join("rg").to_str().unwrap(), "--no-motion"]),
        s(&["animate", "--db", good.to_str().unwrap(), "--trial", "Moon/30/0", "--out", d.join("g.png").to_str().unwrap(), "--at", "0.1"]),
        s(&["merge", d.join("mg.sqlite").to_str().unwrap(), good.to_str().unwrap()]),
    ] {
        let _ = std::fs::remove_file(good_dir.join("s.sqlite.lock"));
        let before = snapshot(&good_dir);
        k.run("readers", &a, Expect::Either);
        if snapshot(&good_dir) != before {
            k.changed("readers", format!("{a:?} changed or created files beside the store"));
        }
    }

    println!("\n| class | inputs tried | panics | aborts | hangs | unclear errors | bytes changed / files created |");
    println!("|---|---|---|---|---|---|---|");
    let mut total = Counts::default();
    for (class, c) in &k.classes {
        println!("| {class} | {} | {} | {} | {} | {} | {} |", c.inputs, c.panics, c.aborts, c.hangs, c.unclear, c.bytes_changed);
        total.inputs += c.inputs;
        total.panics += c.panics;
        total.aborts += c.aborts;
        total.hangs += c.hangs;
        total.unclear += c.unclear;
        total.bytes_changed += c.bytes_changed;
    }
    println!(
        "| all | {} | {} | {} | {} | {} | {} |",
        total.inputs, total.panics, total.aborts, total.hangs, total.unclear, total.bytes_changed
    );
    let problems: Vec<&String> = k.classes.values().flat_map(|c| &c.examples).collect();
    assert_eq!(total.panics + total.aborts + total.hangs + total.unclear + total.bytes_changed, 0, "{problems:#?}");
}

// Issue 21: directed tests of the defects found by the second hostile round.

use study_support::{count, run_err, run_ok};

/// Issue 21, point 1: a budget whose `K = floor(budget / gradient_cost)` passes the iters
/// limit is refused up front, by every writer, naming the setting; so no store holds a row that
/// readers refuse.
#[test]
fn a_budget_whose_iterations_pass_the_iters_limit_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let started = Instant::now();
    let e = run_err(&[
        "study",
        "--optimizer",
        "adam",
        "--budget",
        "455000",
        "--steps",
        "1",
        "--envs",
        "moon",
        "--caps",
        "30",
        "--seeds",
        "1",
        "--db",
        db.to_str().unwrap(),
    ]);
    assert!(e.contains("budget") && e.contains("101111") && e.contains("100000"), "{e}");
    assert!(!db.exists(), "nothing is created for a refused budget");
    let e = run_err(&[
        "optimize",
        "--optimizer",
        "sgd",
        "--budget",
        "455000",
        "--steps",
        "1",
        "--gravity",
        "1.62",
        "--force-cap",
        "30",
        "--seed",
        "0",
    ]);
    assert!(e.contains("budget") && e.contains("101111"), "{e}");
    let league = dir.path().join("league");
    let e = run_err(&[
        "league",
        "--budget",
        "1e6",
        "--envs",
        "moon",
        "--caps",
        "30",
        "--seeds",
        "1",
        "--steps",
        "1",
        "--methods",
        "random,adam",
        "--dir",
        league.to_str().unwrap(),
    ]);
    assert!(e.contains("budget") && e.contains("adam"), "{e}");
    assert!(!league.join("random.sqlite").exists(), "the league checks every method before running any");
    assert!(started.elapsed() < Duration::from_secs(10), "refused before any work");
}

/// Issue 21, point 8: `league --methods adam,adam` is refused like `--envs moon,moon`.
#[test]
fn league_refuses_a_method_listed_twice() {
    let dir = tempfile::tempdir().unwrap();
    let league = dir.path().join("league");
    let e = run_err(&[
        "league",
        "--methods",
        "adam,random,adam",
        "--envs",
        "moon",
        "--caps",
        "30",
        "--seeds",
        "1",
        "--steps",
        "1",
        "--budget",
        "9",
        "--dir",
        league.to_str().unwrap(),
    ]);
    assert!(e.contains("methods") && e.contains("adam") && e.contains("twice"), "{e}");
    assert!(!league.exists(), "nothing is run or created");
}

/// Issue 21, point 9: a merge killed at any moment leaves its output absent or complete.
#[test]
fn a_killed_merge_leaves_its_output_absent_or_complete() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let input = d.join("in.sqlite");
    run_ok(&[
        "study",
        "--optimizer",
        "adam",
        "--iters",
        "1",
        "--steps",
        "1",
        "--envs",
        "moon",
        "--caps",
        "30,60",
        "--seeds",
        "1500",
        "--jobs",
        "2",
        "--db",
        input.to_str().unwrap(),
    ]);
    let total = count(&input);
    let reference = d.join("whole.sqlite");
    let started = Instant::now();
    run_ok(&["merge", reference.to_str().unwrap(), input.to_str().unwrap()]);
    let took = started.elapsed();
    assert_eq!(count(&reference), total);
    let mut absent = 0;
    for (i, fraction) in [0.1, 0.3, 0.5, 0.7, 0.9].into_iter().enumerate() {
        let sub = d.join(format!("kill{i}"));
        std::fs::create_dir(&sub).unwrap();
        let out = sub.join("out.sqlite");
        let mut child = Command::new(bin())
            .args(["merge", out.to_str().unwrap(), input.to_str().unwrap()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(took.mul_f64(fraction));
        let _ = child.kill();
        child.wait().unwrap();
        if out.exists() {
            // Copied alone, without any log beside it, the output holds every trial.
            let copy = sub.join("copy.sqlite");
            std::fs::copy(&out, &copy).unwrap();
            assert_eq!(count(&copy), total, "a killed merge left a partial output (killed at {fraction} of its time)");
            assert!(!study_support_sibling(&out, "-wal").exists(), "a complete output has no -wal");
        } else {
            absent += 1;
        }
        // A merge after the killed one completes, whatever the first left.
        let _ = std::fs::remove_file(&out);
        run_ok(&["merge", out.to_str().unwrap(), input.to_str().unwrap()]);
        assert_eq!(count(&out), total);
    }
    println!("{absent} of 5 killed merges left no output, the others a complete one");
}

fn study_support_sibling(p: &Path, suffix: &str) -> PathBuf {
    let mut s = p.as_os_str().to_os_string();
    s.push(suffix);
    PathBuf::from(s)
}

/// Issue 21, point 12: a study that finishes while a reader holds its store open leaves every
/// row in the store file itself, so copying the `.sqlite` alone copies the study.
#[test]
fn a_finished_study_leaves_its_rows_in_the_store_file_while_a_reader_holds_it() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let mut child = Command::new(bin())
        .args([
            "study",
            "--optimizer",
            "adam",
            "--iters",
            "4",
            "--steps",
            "60",
            "--envs",
            "moon,earth",
            "--caps",
            "30,120",
            "--seeds",
            "12",
            "--jobs",
            "1",
            "--db",
        ])
        .arg(&db)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // A reader that opens the store as soon as it holds its tables, and keeps it open.
    let started = Instant::now();
    let reader = loop {
        assert!(started.elapsed() < Duration::from_secs(30), "the study never created its store");
        if let Ok(c) = rusqlite::Connection::open_with_flags(&db, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY) {
            if c.query_row("SELECT COUNT(*) FROM studies", [], |r| r.get::<_, i64>(0)).is_ok() {
                break c;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(child.wait().unwrap().success());
    let copy = dir.path().join("copy.sqlite");
    std::fs::copy(&db, &copy).unwrap();
    assert_eq!(count(&copy), 2 * 2 * 12, "the store file alone holds every finished trial");
    drop(reader);
}

/// Issue 21, point 13: a store still being created (empty, or a database without tables yet)
/// reads as incomplete, not as another program's file.
#[test]
fn a_store_being_created_reads_as_incomplete() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.sqlite");
    std::fs::write(&empty, b"").unwrap();
    let bare = dir.path().join("bare.sqlite");
    rusqlite::Connection::open(&bare).unwrap().query_row("PRAGMA journal_mode = WAL", [], |r| r.get::<_, String>(0)).unwrap();
    for p in [&empty, &bare] {
        let before = snapshot(dir.path());
        let e = run_err(&["report", "--db", p.to_str().unwrap(), "--out", dir.path().join("r").to_str().unwrap()]);
        assert!(e.contains(p.to_str().unwrap()) && e.contains("incomplete") && e.contains("being created"), "{e}");
        assert!(!e.contains("not a spheropod study store"), "{e}");
        let e = run_err(&["merge", dir.path().join("m.sqlite").to_str().unwrap(), p.to_str().unwrap()]);
        assert!(e.contains("incomplete"), "{e}");
        assert_eq!(snapshot(dir.path()), before, "a reader changes nothing");
    }
}

/// Issue 21: the binary's messages write a number short and exact (`1e-300`), not in the
/// hundreds of digits that Rust's `{}` gives for a tiny or huge `f64` (the `--friction-time
/// 1e-300` line was 504 characters).
#[test]
fn the_binarys_messages_write_tiny_and_huge_numbers_short() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let centre = d.join("centre.json");
    std::fs::write(&centre, r#"{"raw": [0,0,0,0,0,0,0,0,3.14,3.14,0]}"#).unwrap();
    let theta = d.join("theta.json");
    std::fs::write(&theta, r#"{"theta": [1e-300,0.1,0.1,0.1,0.2,0.2,0.2,0.1,1,2,3]}"#).unwrap();
    let config = d.join("c.toml");
    std::fs::write(&config, "noise_sigma_0 = -1e-300\n").unwrap();
    let db = d.join("never.sqlite");
    let (c, t, toml, db) = (centre.to_str().unwrap(), theta.to_str().unwrap(), config.to_str().unwrap(), db.to_str().unwrap());
    // The command with `flag` set to `value`, the other flags at plain values.
    let with = |command: &[&str], flag: &str, value: &str| {
        let mut args = command.to_vec();
        for (f, v) in [("--gravity", "moon"), ("--force-cap", "60")] {
            args.extend([f, if f == flag { value } else { v }]);
        }
        if !["--gravity", "--force-cap"].contains(&flag) {
            args.extend([flag, value]);
        }
        run_err(&args)
    };
    let simulate = |flag: &str, value: &str| with(&["simulate", "--design", c], flag, value);
    let optimize = |flag: &str, value: &str| with(&["optimize", "--seed", "0"], flag, value);
    for (line, number) in [
        (simulate("--friction-time", "1e-300"), "got 1e-300"),
        (simulate("--gravity", "-1e-300"), "got -1e-300"),
        (simulate("--force-cap", "-5e-324"), "got -5e-324"),
        (simulate("--force-cap", "1.7976931348623157e308"), "got 1.7976931348623157e308"),
        (optimize("--budget", "1e-300"), "got 1e-300"),
        (optimize("--budget", "1e300"), "got 1e300"),
        (optimize("--friction-time", "-1e-300"), "got -1e-300"),
        (run_err(&["simulate", "--design", t, "--gravity", "moon", "--force-cap", "60"]), "theta[0] (r_FL) = 1e-300 is outside"),
        (run_err(&["study", "--config", toml, "--db", db, "--print-config"]), "noise_sigma_0 must be a finite number >= 0, got -1e-300"),
    ] {
        assert!(line.contains(number), "{line}");
        let longest_run = line.split(|ch: char| !ch.is_ascii_digit()).map(str::len).max().unwrap_or(0);
        assert!(longest_run <= 25 && line.len() < 300, "{} characters: {line}", line.len());
    }
    assert!(!Path::new(db).exists());
}

/// Issue 21 ("Not covered"): a flag's text that clap or a command quotes back (a value, an
/// unknown flag or subcommand, a shard, an environment, a trial) is shown as every other
/// message shows a user's text: escaped, and by its beginning and length when long. clap wrote
/// a value of 10 000 characters whole (twice over with the parser's message), and dropped an
/// escape sequence's `ESC` while keeping the rest of it.
#[test]
fn a_long_or_control_character_flag_value_is_quoted_short_and_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let centre = d.join("centre.json");
    std::fs::write(&centre, r#"{"raw": [0,0,0,0,0,0,0,0,3.14,3.14,0]}"#).unwrap();
    let db = d.join("never.sqlite");
    let (c, db, gif) = (centre.to_str().unwrap(), db.to_str().unwrap(), d.join("x.gif"));
    let gif = gif.to_str().unwrap();
    let long = "9".repeat(10_000);
    let simulate = |extra: &[&str]| {
        let mut a = vec!["simulate", "--design", c, "--gravity", "moon", "--force-cap", "60"];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let owned = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let cases: Vec<(Vec<String>, usize)> = vec![
        (simulate(&["--steps", &long]), 10_000),
        (simulate(&["--engine", &long]), 10_000),
        (simulate(&[&format!("--json={long}")]), 10_000),
        (simulate(&[&format!("--x{long}")]), 10_003),
        (owned(&[&format!("x{long}")]), 10_001),
        (owned(&["study", "--db", db, "--caps", &format!("30,{long}"), "--print-config"]), 10_000),
        (owned(&["study", "--db", db, "--shard", &format!("1/{long}"), "--print-config"]), 10_002),
        (owned(&["study", "--db", db, "--envs", &format!("moon,x{long}"), "--print-config"]), 10_001),
        (owned(&["league", "--dir", db, "--methods", &format!("adam,x{long}")]), 10_001),
        (owned(&["animate", "--db", db, "--trial", &format!("x{long}"), "--out", gif]), 10_001),
    ];
    for (args, chars) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let line = run_err(&args);
        assert!(line.contains(&format!("… ({chars} characters)")), "{}", &line[..line.len().min(400)]);
        assert!(line.chars().count() < 600, "{} characters: {}", line.chars().count(), &line[..400]);
    }
    // An escape sequence in a value is shown escaped, whole, wherever it is quoted.
    for (args, quoted) in [
        (simulate(&["--engine", "a\u{1b}[2Jb"]), "'a\\u{1b}[2Jb'"),
        (simulate(&["--steps", "\u{1b}[31m5"]), "'\\u{1b}[31m5'"),
        (simulate(&["--x\u{1b}[2J"]), "'--x\\u{1b}[2J'"),
        (owned(&["study", "--db", db, "--envs", "moon,\u{1b}[2J", "--print-config"]), "--envs \\u{1b}[2J"),
    ] {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let line = run_err(&args);
        assert!(line.contains(quoted) && !line.contains('\u{1b}'), "{line}");
    }
    assert!(!Path::new(db).exists() && !Path::new(gif).exists());
}

// Issue 21's matrix: the surfaces of the second round (the league, merge, report --baseline,
// the rigid model at extremes; the Python package's row is python/tests/test_hostile_matrix.py),
// each under a set of hostile inputs, every run checked for each class of defect. Each test
// prints its row of docs/RELIABILITY.md's matrix (`--nocapture`) and fails unless every defect
// column is zero.

/// A class of defect, a column of the matrix.
#[derive(Debug, Clone, Copy)]
enum Defect {
    /// Killed by a signal, or a panic (exit code 101, `panicked`, a backtrace).
    Abort,
    /// Not finished within [`MATRIX_TIMEOUT`].
    Hang,
    /// A finished run whose numbers are not finite where a number is due, or differ from what
    /// they must equal (the other engine's, the inputs' rows, the same store's), or an input
    /// taken that must be refused.
    WrongNumber,
    /// A store, or an earlier output, changed or left unusable; a file left behind.
    DataLost,
    /// A refusal that is not exit code 2 with exactly one `error:` line of at most 600
    /// characters, without raw control characters, naming the flag or file at fault and no flag
    /// the command does not have.
    Unclear,
}

/// A run over this long is a hang.
const MATRIX_TIMEOUT: Duration = Duration::from_secs(60);

/// One surface's row: inputs tried and defects by class.
#[derive(Default, Debug)]
struct Row {
    inputs: usize,
    /// Runs that finished (the rest were refused, or defects).
    taken: usize,
    /// Clear refusals.
    refused: usize,
    counts: [usize; 5],
    examples: Vec<String>,
}

impl Row {
    fn defect(&mut self, d: Defect, what: String) {
        self.counts[d as usize] += 1;
        if self.examples.len() < 100 {
            self.examples.push(format!("{d:?}: {}", what.chars().take(600).collect::<String>()));
        }
    }

    /// Run the binary with `args` (one input tried) and classify the run: an abort, a hang, or
    /// a refusal that is not one clear line naming one of `names`. Returns the stdout of a
    /// success, the error line of a clear refusal, and `None` after a defect (counted).
    fn run(&mut self, args: &[String], names: &[&str]) -> Option<Result<String, String>> {
        self.inputs += 1;
        let outcome = self.again(args, names);
        match outcome {
            Some(Ok(_)) => self.taken += 1,
            Some(Err(_)) => self.refused += 1,
            None => {}
        }
        outcome
    }

    /// [`Row::run`] of an input already counted (a second run of it).
    fn again(&mut self, args: &[String], names: &[&str]) -> Option<Result<String, String>> {
        let shown = |args: &[String]| format!("{:?}", args.iter().map(|a| a.chars().take(80).collect::<String>()).collect::<Vec<_>>());
        let mut child = Command::new(bin()).args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        // Drained while it runs (a table or JSON may pass a pipe's buffer).
        let (mut out, mut err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
        let out = std::thread::spawn(move || {
            let mut s = Vec::new();
            std::io::Read::read_to_end(&mut out, &mut s).unwrap();
            s
        });
        let err = std::thread::spawn(move || {
            let mut s = Vec::new();
            std::io::Read::read_to_end(&mut err, &mut s).unwrap();
            s
        });
        let started = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break Some(s);
            }
            if started.elapsed() > MATRIX_TIMEOUT {
                child.kill().unwrap();
                child.wait().unwrap();
                break None;
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        let stdout = String::from_utf8_lossy(&out.join().unwrap()).to_string();
        let stderr = String::from_utf8_lossy(&err.join().unwrap()).to_string();
        let Some(status) = status else {
            self.defect(Defect::Hang, shown(args));
            return None;
        };
        if status.signal().is_some() || status.code() == Some(101) || stderr.contains("panicked") || stderr.contains("backtrace") {
            self.defect(Defect::Abort, format!("{}: {status}: {stderr}", shown(args)));
            return None;
        }
        if status.success() {
            return Some(Ok(stdout));
        }
        let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error: ")).collect();
        let command = args.first().map(String::as_str).unwrap_or("");
        let clear = status.code() == Some(2)
            && errors.len() == 1
            && errors[0].chars().count() <= 600
            && !errors[0].chars().any(|c| c.is_control())
            && names.iter().any(|n| errors[0].contains(n))
            && flags_named(errors[0]).iter().all(|f| flags_of(command).contains(f) || args.iter().any(|a| a.starts_with(f.as_str())));
        if !clear {
            self.defect(Defect::Unclear, format!("{}: {status}: {stderr}", shown(args)));
            return None;
        }
        Some(Err(errors[0].to_string()))
    }

    fn print(&self, surface: &str, test: &str) {
        let c = &self.counts;
        println!(
            "| {surface} | `{test}` | {} ({} runs finished, {} refused) | {} | {} | {} | {} | – | {} |",
            self.inputs, self.taken, self.refused, c[0], c[1], c[2], c[3], c[4]
        );
    }

    fn assert_clean(&self) {
        assert_eq!(self.counts, [0; 5], "{:#?}", self.examples);
    }
}

/// The flags (`--name`) a message names.
fn flags_named(line: &str) -> Vec<String> {
    let mut flags = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find("--") {
        let name: String = rest[at + 2..].chars().take_while(|c| c.is_ascii_lowercase() || *c == '-').collect();
        if name.chars().next().is_some_and(|c| c.is_ascii_lowercase()) {
            flags.push(format!("--{name}"));
        }
        rest = &rest[at + 2 + name.len()..];
    }
    flags
}

/// The flags a command takes, from its `--help`.
fn flags_of(command: &str) -> Vec<String> {
    let help = Command::new(bin()).args([command, "--help"]).output().unwrap();
    let mut flags = flags_named(&String::from_utf8_lossy(&help.stdout));
    flags.push("--help".into());
    flags
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// Every file under `dir` (recursively) with its bytes, `.lock` files aside (a lock file is
/// empty and stays by design).
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries {
            let p = e.unwrap().path();
            let kind = p.symlink_metadata().unwrap().file_type();
            if kind.is_dir() {
                stack.push(p);
            } else if kind.is_file() && !p.to_string_lossy().ends_with(".lock") {
                files.insert(p.clone(), std::fs::read(&p).unwrap());
            }
        }
    }
    files
}

/// The files two trees differ in.
fn differences(before: &BTreeMap<PathBuf, Vec<u8>>, after: &BTreeMap<PathBuf, Vec<u8>>) -> Vec<String> {
    let mut d: Vec<String> =
        before.iter().filter(|(p, b)| after.get(*p) != Some(b)).map(|(p, _)| format!("changed {}", p.display())).collect();
    d.extend(after.keys().filter(|p| !before.contains_key(*p)).map(|p| format!("created {}", p.display())));
    d
}

/// Hostile values of a count flag.
const HOSTILE_COUNTS: [&str; 8] = ["0", "-1", "", "x", "1e3", "100001", "18446744073709551616", "\u{1b}[2J"];
/// Hostile values of a physical flag (gravity, force cap, budget).
const HOSTILE_REALS: [&str; 12] = ["0", "-0", "-30", "nan", "inf", "-inf", "1e300", "1e-300", "5e-324", "", "x", "1e400"];

/// The matrix's league row: `spheropod league` with every flag made hostile in turn, against
/// a directory holding a finished league (whose stores must not change) and against a new one
/// (a league that runs is run again: the same table, the stores unchanged; every number of its
/// table finite).
#[test]
fn matrix_league() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let done = d.join("done");
    let base = |dir: &Path| {
        strings(&[
            "league",
            "--methods",
            "random,adam",
            "--envs",
            "moon",
            "--caps",
            "30",
            "--seeds",
            "1",
            "--steps",
            "2",
            "--budget",
            "9",
            "--jobs",
            "1",
        ])
        .into_iter()
        .chain(["--dir".to_string(), dir.to_str().unwrap().to_string()])
        .collect::<Vec<_>>()
    };
    run_ok(&base(&done).iter().map(String::as_str).collect::<Vec<_>>());
    let stores = |dir: &Path| {
        tree(dir)
            .into_iter()
            .filter(|(p, _)| p.extension().is_none_or(|e| e != "md" && e != "csv" && e != "png" && e != "svg"))
            .collect::<BTreeMap<_, _>>()
    };
    let finished = stores(&done);

    let long = "x".repeat(10_000);
    let file = d.join("a-file");
    std::fs::write(&file, "not a directory").unwrap();
    let foreign = d.join("foreign");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("random.sqlite"), b"not a database\n".repeat(100)).unwrap();
    let dangling = d.join("dangling");
    std::os::unix::fs::symlink(d.join("nowhere"), &dangling).unwrap();
    let odd = d.join("odd\u{1b}[2J\nname");
    let (file_s, foreign_s, dangling_s, odd_s) =
        (file.to_str().unwrap(), foreign.to_str().unwrap(), dangling.to_str().unwrap(), odd.to_str().unwrap());
    let mut variants: Vec<(&str, String)> = Vec::new();
    for v in ["", "adam,adam", "nope", "ADAM", " adam ", "adam,", ",", &long, "ad\u{1b}[2Jam", "random,cmaes,multistart,sgd"] {
        variants.push(("--methods", v.to_string()));
    }
    for v in HOSTILE_REALS.iter().copied().chain(["moon,moon", "moon,MOON", "vulcan", "100", "100.0000001", &long, "moon,earth"]) {
        variants.push(("--envs", v.to_string()));
    }
    for v in HOSTILE_REALS.iter().copied().chain(["1e5", "10000", "30,30", "30,60"]) {
        variants.push(("--caps", v.to_string()));
    }
    for v in HOSTILE_COUNTS.iter().copied().chain(["2"]) {
        variants.push(("--seeds", v.to_string()));
    }
    for v in HOSTILE_REALS.iter().copied().chain(["0.5", "1", "1e6", "1e7", "1000001"]) {
        variants.push(("--budget", v.to_string()));
    }
    for v in ["-1", "9223372036854775807", "9223372036854775808", "18446744073709551616", "x", "2"] {
        variants.push(("--study-seed", v.to_string()));
    }
    for v in HOSTILE_COUNTS.iter().copied().chain(["1"]) {
        variants.push(("--steps", v.to_string()));
    }
    for v in ["x", "", "RIGID", "rigid", &long] {
        variants.push(("--model", v.to_string()));
    }
    for v in ["0", "4097", "x", "64"] {
        variants.push(("--jobs", v.to_string()));
    }
    for v in ["x", "scalar", ""] {
        variants.push(("--engine", v.to_string()));
    }
    for v in [file_s, "/dev/null", foreign_s, dangling_s, odd_s] {
        variants.push(("--dir", v.to_string()));
    }
    for v in [file_s, "/dev/null"] {
        variants.push(("--out", v.to_string()));
    }
    variants.push(("--bogus", "1".into()));

    let mut row = Row::default();
    for (i, (flag, value)) in variants.iter().enumerate() {
        let with = |dir: &Path| {
            let mut a = base(dir);
            match a.iter().position(|x| x == flag) {
                Some(at) => a[at + 1] = value.clone(),
                None => a.extend([flag.to_string(), value.clone()]),
            }
            a
        };
        // What names the fault: the flag, its field (`environment Moon is listed twice`), or
        // the file.
        let field = match *flag {
            "--envs" => "environment",
            "--caps" => "force cap",
            "--methods" => "method",
            _ => flag.trim_start_matches("--"),
        };
        let names = [*flag, field, "odd", "nowhere", "a-file", "foreign", "random.sqlite", "/dev/null"];
        // Against the finished league: its stores stay as they were (a league that runs may
        // add the store of a method it lacks; a refused one creates nothing).
        let ran = matches!(row.run(&with(&done), &names), Some(Ok(_)));
        let changed: Vec<String> =
            differences(&finished, &stores(&done)).into_iter().filter(|c| !ran || !c.starts_with("created")).collect();
        if !changed.is_empty() {
            row.defect(Defect::DataLost, format!("{flag} {value:?}: {changed:?}"));
        }
        for (p, _) in stores(&done) {
            if !finished.contains_key(&p) {
                let _ = std::fs::remove_file(p);
            }
        }
        // In a new directory: a league that runs gives finite numbers, and the same table again.
        let fresh = d.join(format!("fresh{i}"));
        let args = with(&fresh);
        if let Some(Ok(_)) = row.run(&args, &names) {
            let out = match args.iter().position(|x| x == "--out") {
                Some(at) => PathBuf::from(&args[at + 1]),
                None => PathBuf::from(&args[args.iter().position(|x| x == "--dir").unwrap() + 1]),
            };
            let table = std::fs::read_to_string(out.join("league.csv")).unwrap_or_default();
            let cells: Vec<&str> = table.lines().skip(1).flat_map(|l| l.split(',')).collect();
            if table.lines().count() < 2 || cells.iter().any(|c| c.parse::<f64>().is_ok_and(|x| !x.is_finite()) || c.is_empty()) {
                row.defect(Defect::WrongNumber, format!("{flag} {value:?}: league.csv {table:?}"));
            }
            let stored = stores(&fresh);
            if let Some(Ok(_)) = row.again(&args, &names) {
                if std::fs::read_to_string(out.join("league.csv")).unwrap_or_default() != table || stores(&fresh) != stored {
                    row.defect(Defect::DataLost, format!("{flag} {value:?}: a second run changed the table or the stores"));
                }
            }
        }
    }
    row.print("`spheropod league`", "hostile::matrix_league");
    row.assert_clean();
}

/// The matrix's merge row: `spheropod merge` of good, foreign, damaged and odd stores, into
/// new, existing, foreign and odd outputs. No input ever changes; a refused merge leaves its
/// output's directory as it was; a merge that runs leaves the output alone beside it, holding
/// exactly the rows of its inputs (those of one process running the whole study).
#[test]
fn matrix_merge() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ins = d.join("in");
    std::fs::create_dir(&ins).unwrap();
    let p = |name: &str| ins.join(name);
    let small = |db: &Path, extra: &[&str]| {
        let mut a = vec!["study", "--db", db.to_str().unwrap()];
        a.extend_from_slice(&study_support::SMALL);
        a.extend_from_slice(extra);
        run_ok(&a);
    };
    small(&p("a.sqlite"), &["--shard", "1/2"]);
    small(&p("b.sqlite"), &["--shard", "2/2"]);
    small(&p("whole.sqlite"), &[]);
    small(&p("other.sqlite"), &["--study-seed", "7"]);
    let whole = study_support::rows(&p("whole.sqlite"));
    let shard_a = study_support::rows(&p("a.sqlite"));
    let a_bytes = std::fs::read(p("a.sqlite")).unwrap();
    let mut bad: Vec<PathBuf> = Vec::new();
    for (name, bytes) in [
        ("text.sqlite", b"not a database\n".repeat(300)),
        ("empty.sqlite", Vec::new()),
        ("header.sqlite", b"SQLite format 3\0".to_vec()),
        ("truncated.sqlite", a_bytes[..a_bytes.len() / 2].to_vec()),
        ("zeros.sqlite", vec![0; 8192]),
        ("flipped.sqlite", {
            let mut b = a_bytes.clone();
            b[4096..4160].fill(0xA5);
            b
        }),
    ] {
        std::fs::write(p(name), bytes).unwrap();
        bad.push(p(name));
    }
    {
        let c = rusqlite::Connection::open(p("foreign.sqlite")).unwrap();
        c.execute_batch("CREATE TABLE notes (t TEXT); INSERT INTO notes VALUES ('keep');").unwrap();
        let c = rusqlite::Connection::open(p("bare.sqlite")).unwrap();
        c.query_row("PRAGMA journal_mode = WAL", [], |r| r.get::<_, String>(0)).unwrap();
        bad.extend([p("foreign.sqlite"), p("bare.sqlite")]);
    }
    assert!(Command::new("mkfifo").arg(p("fifo")).status().unwrap().success());
    std::os::unix::fs::symlink(p("nowhere.sqlite"), p("dangling.sqlite")).unwrap();
    std::fs::create_dir(p("dir.sqlite")).unwrap();
    bad.extend([p("fifo"), p("dangling.sqlite"), p("dir.sqlite"), p("missing.sqlite"), "/dev/null".into(), "/dev/zero".into()]);
    let inputs = tree(&ins);

    /// Where a case's output is: a new path, a copy of a store, or a path as it is.
    enum Out {
        New(&'static str),
        Copy(PathBuf),
        At(PathBuf),
    }
    let (a, b, w, other) = (p("a.sqlite"), p("b.sqlite"), p("whole.sqlite"), p("other.sqlite"));
    /// What a case must do: merge into exactly these rows, refuse or merge into them, refuse.
    enum Then<'a> {
        Merges(&'a Vec<Vec<String>>),
        MayMerge(&'a Vec<Vec<String>>),
        Refuses,
    }
    use Then::*;
    let mut cases: Vec<(Out, Vec<PathBuf>, Then)> = vec![
        (Out::New("out.sqlite"), vec![a.clone(), b.clone()], Merges(&whole)),
        (Out::New("out.sqlite"), vec![b.clone(), a.clone()], Merges(&whole)),
        (Out::New("out.sqlite"), vec![a.clone()], Merges(&shard_a)),
        (Out::New("sub/dir/out.sqlite"), vec![a.clone(), b.clone()], Merges(&whole)),
        (Out::New("o\u{1b}[2J\nut.sqlite"), vec![a.clone(), b.clone()], Merges(&whole)),
        (Out::New("out.sqlite"), vec![a.clone(), a.clone()], Refuses),
        (Out::New("out.sqlite"), vec![a.clone(), w.clone()], Refuses),
        (Out::New("out.sqlite"), vec![a.clone(), other.clone()], Refuses),
        (Out::New("out.sqlite"), vec![other.clone(), a.clone()], Refuses),
        (Out::New("out.sqlite"), vec![], Refuses),
        (Out::New(""), vec![a.clone()], Refuses),
        (Out::New("out.sqlite"), vec!["".into()], Refuses),
        (Out::Copy(a.clone()), vec![b.clone()], MayMerge(&whole)),
        (Out::Copy(w.clone()), vec![a.clone()], Refuses),
        (Out::Copy(other.clone()), vec![a.clone()], Refuses),
        (Out::At(a.clone()), vec![a.clone()], Refuses),
        (Out::At(ins.join(".").join("a.sqlite")), vec![a.clone()], Refuses),
        (Out::At(d.join("in-link").join("a.sqlite")), vec![a.clone()], Refuses),
        (Out::At(ins.join("a-file").join("out.sqlite")), vec![a.clone()], Refuses),
    ];
    std::os::unix::fs::symlink(&ins, d.join("in-link")).unwrap();
    std::fs::write(ins.join("a-file"), "a file").unwrap();
    for x in &bad {
        cases.push((Out::New("out.sqlite"), vec![x.clone()], Refuses));
        cases.push((Out::New("out.sqlite"), vec![a.clone(), x.clone()], Refuses));
        // Into it: an empty file or a database without tables (a creation that was
        // interrupted) may be filled; nothing else.
        let fillable = ["empty.sqlite", "bare.sqlite"].iter().any(|n| x.ends_with(n));
        let then = if fillable { MayMerge(&shard_a) } else { Refuses };
        if x.starts_with(&ins) && x.symlink_metadata().is_ok_and(|m| m.is_file()) {
            cases.push((Out::Copy(x.clone()), vec![a.clone()], then));
        } else if x.symlink_metadata().is_ok() || !x.starts_with(&ins) {
            cases.push((Out::At(x.clone()), vec![a.clone()], then));
        }
    }
    let inputs = {
        let mut t = tree(&ins);
        t.retain(|p, _| inputs.contains_key(p) || p.ends_with("a-file"));
        t
    };

    let mut row = Row::default();
    for (i, (out, from, expected)) in cases.iter().enumerate() {
        let case = d.join(format!("case{i}"));
        std::fs::create_dir(&case).unwrap();
        let out = match out {
            Out::New("") => PathBuf::new(),
            Out::New(name) => case.join(name),
            Out::Copy(from) => {
                let to = case.join(from.file_name().unwrap());
                std::fs::copy(from, &to).unwrap();
                to
            }
            Out::At(p) => p.clone(),
        };
        let mut args = vec!["merge".to_string(), out.to_str().unwrap().to_string()];
        args.extend(from.iter().map(|p| p.to_str().unwrap().to_string()));
        let names: Vec<String> = from
            .iter()
            .chain([&out])
            .filter_map(|p| p.file_name())
            .map(|n| n.to_string_lossy().to_string())
            .chain(["IN".into(), "OUT".into(), "''".into()])
            .collect();
        let names: Vec<&str> = names.iter().map(|n| n.split(['\u{1b}', '\n']).next().unwrap()).filter(|n| !n.is_empty()).collect();
        let before = tree(&case);
        let outcome = row.run(&args, &names);
        let what = format!("merge {out:?} {from:?}");
        if tree(&ins) != inputs {
            row.defect(Defect::DataLost, format!("{what}: {:?}", differences(&inputs, &tree(&ins))));
        }
        match outcome {
            Some(Ok(_)) => {
                let left: Vec<PathBuf> = tree(&case).into_keys().filter(|p| *p != out).collect();
                if !left.is_empty() {
                    row.defect(Defect::DataLost, format!("{what}: left {left:?} beside the output"));
                }
                match expected {
                    Merges(rows) | MayMerge(rows) if study_support::rows(&out) == **rows => {}
                    _ => row.defect(Defect::WrongNumber, format!("{what}: merged, but its rows are not the inputs'")),
                }
            }
            Some(Err(line)) => {
                if let Merges(_) = expected {
                    row.defect(Defect::DataLost, format!("{what}: good stores that do not merge: {line}"));
                }
                if tree(&case) != before {
                    row.defect(Defect::DataLost, format!("{what}: refused, but {:?}", differences(&before, &tree(&case))));
                }
            }
            None => {}
        }
    }
    row.print("`spheropod merge`", "hostile::matrix_merge");
    row.assert_clean();
}

/// The cells of a CSV line (quoted cells may hold commas; `""` is a quote).
fn csv_cells(line: &str) -> Vec<String> {
    let (mut cells, mut cell, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cell.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => cells.push(std::mem::take(&mut cell)),
            _ => cell.push(c),
        }
    }
    cells.push(cell);
    cells
}

/// The matrix's `report --baseline` row: a report beside good, foreign, damaged and odd
/// baselines (and a good baseline beside odd stores). No store changes; a refused report leaves
/// the report directory as it was; a report that is written has every number of its baseline
/// tables finite, and beside the same study (the store itself or a copy) the two sides of every
/// column are equal.
#[test]
fn matrix_report_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let st = d.join("stores");
    std::fs::create_dir(&st).unwrap();
    let p = |name: &str| st.join(name);
    let small = |db: &Path, extra: &[&str]| {
        study_support::small_study(db, extra);
    };
    small(&p("s.sqlite"), &[]);
    std::fs::copy(p("s.sqlite"), p("copy.sqlite")).unwrap();
    small(&p("sgd.sqlite"), &["--optimizer", "sgd"]);
    small(&p("rigid.sqlite"), &["--model", "rigid"]);
    small(&p("shard.sqlite"), &["--shard", "1/2"]);
    run_ok(&[
        "study",
        "--db",
        p("other-envs.sqlite").to_str().unwrap(),
        "--envs",
        "mars,venus",
        "--caps",
        "60",
        "--seeds",
        "2",
        "--iters",
        "3",
        "--steps",
        "40",
    ]);
    let s_bytes = std::fs::read(p("s.sqlite")).unwrap();
    for (name, bytes) in [
        ("text.sqlite", b"not a database\n".repeat(300)),
        ("empty.sqlite", Vec::new()),
        ("header.sqlite", b"SQLite format 3\0".to_vec()),
        ("truncated.sqlite", s_bytes[..s_bytes.len() / 2].to_vec()),
        ("zeros.sqlite", vec![0; 8192]),
        ("flipped.sqlite", {
            let mut b = s_bytes.clone();
            b[4096..4160].fill(0xA5);
            b
        }),
    ] {
        std::fs::write(p(name), bytes).unwrap();
    }
    rusqlite::Connection::open(p("foreign.sqlite")).unwrap().execute_batch("CREATE TABLE notes (t TEXT);").unwrap();
    rusqlite::Connection::open(p("bare.sqlite")).unwrap().query_row("PRAGMA journal_mode = WAL", [], |r| r.get::<_, String>(0)).unwrap();
    assert!(Command::new("mkfifo").arg(p("fifo")).status().unwrap().success());
    std::os::unix::fs::symlink(p("nowhere.sqlite"), p("dangling.sqlite")).unwrap();
    std::fs::create_dir(p("dir.sqlite")).unwrap();
    std::fs::copy(p("s.sqlite"), p("od\u{1b}[2J\nd.sqlite")).unwrap();
    let stores = tree(&st);
    let earlier = d.join("earlier");
    run_ok(&["report", "--db", p("s.sqlite").to_str().unwrap(), "--out", earlier.to_str().unwrap(), "--no-motion"]);

    let good = ["s.sqlite", "copy.sqlite", "sgd.sqlite", "rigid.sqlite", "shard.sqlite", "other-envs.sqlite", "od\u{1b}[2J\nd.sqlite"];
    let odd = [
        "text.sqlite",
        "empty.sqlite",
        "header.sqlite",
        "truncated.sqlite",
        "zeros.sqlite",
        "flipped.sqlite",
        "foreign.sqlite",
        "bare.sqlite",
        "fifo",
        "dangling.sqlite",
        "dir.sqlite",
        "missing.sqlite",
    ];
    let mut cases: Vec<(PathBuf, PathBuf)> = Vec::new();
    for b in good.iter().chain(&odd) {
        cases.push((p("s.sqlite"), p(b)));
    }
    for x in ["/dev/null", "/dev/zero"] {
        cases.push((p("s.sqlite"), x.into()));
    }
    for db in odd.iter().take(4).map(|n| p(n)).chain(["/dev/null".into()]) {
        cases.push((db, p("s.sqlite")));
    }
    cases.push((p("shard.sqlite"), p("sgd.sqlite")));
    cases.push((p("rigid.sqlite"), p("s.sqlite")));

    let mut row = Row::default();
    for (i, (db, baseline)) in cases.iter().enumerate() {
        let out = d.join(format!("report{i}"));
        for (from, _) in tree(&earlier) {
            let to = out.join(from.strip_prefix(&earlier).unwrap());
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            std::fs::copy(&from, &to).unwrap();
        }
        let before = tree(&out);
        let args: Vec<String> = [
            "report",
            "--db",
            db.to_str().unwrap(),
            "--baseline",
            baseline.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-motion",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let names: Vec<String> = [db, baseline]
            .iter()
            .filter_map(|p| p.file_name())
            .map(|n| n.to_string_lossy().split(['\u{1b}', '\n']).next().unwrap().to_string())
            .collect();
        let names: Vec<&str> = names.iter().map(String::as_str).chain(["--baseline"]).collect();
        let what = format!("report --db {db:?} --baseline {baseline:?}");
        let outcome = row.run(&args, &names);
        if tree(&st) != stores {
            row.defect(Defect::DataLost, format!("{what}: {:?}", differences(&stores, &tree(&st))));
        }
        match outcome {
            Some(Ok(_)) => {
                let mut wrong = Vec::new();
                for table in ["baseline_cells.csv", "baseline_findings.csv", "baseline_gaits.csv"] {
                    let text = std::fs::read_to_string(out.join("tables").join(table)).unwrap_or_default();
                    let lines: Vec<Vec<String>> = text.lines().map(csv_cells).collect();
                    let Some((header, rows)) = lines.split_first() else {
                        wrong.push(format!("{table} missing or empty"));
                        continue;
                    };
                    for r in rows {
                        if r.len() != header.len() || r.iter().any(|c| c.parse::<f64>().is_ok_and(|x| !x.is_finite()) || c.contains("NaN"))
                        {
                            wrong.push(format!("{table}: {r:?}"));
                        }
                    }
                    // Beside the same study, each column equals its counterpart.
                    if db == &p("s.sqlite") && (baseline == &p("s.sqlite") || baseline == &p("copy.sqlite")) {
                        for (j, h) in header.iter().enumerate() {
                            let twin = header.iter().position(|t| *t == format!("{h}, adam") || (h == "ours" && t == "adam's"));
                            if let Some(k) = twin {
                                if rows.iter().any(|r| r[j] != r[k]) {
                                    wrong.push(format!("{table}: {h} differs from its baseline's"));
                                }
                            }
                        }
                    }
                }
                if !wrong.is_empty() {
                    row.defect(Defect::WrongNumber, format!("{what}: {wrong:?}"));
                }
            }
            Some(Err(_)) if tree(&out) != before => {
                row.defect(Defect::DataLost, format!("{what}: refused, but {:?}", differences(&before, &tree(&out))));
            }
            Some(Err(_)) | None => {}
        }
    }
    row.print("`spheropod report --baseline`", "hostile::matrix_report_baseline");
    row.assert_clean();
}

/// Every `null` (a number that was not finite) in `v`, by path, outside the `allowed` keys.
fn nulls(v: &serde_json::Value, path: &str, allowed: &[&str], out: &mut Vec<String>) {
    match v {
        serde_json::Value::Null => out.push(path.to_string()),
        serde_json::Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| nulls(x, &format!("{path}[{i}]"), allowed, out)),
        serde_json::Value::Object(o) => {
            for (k, x) in o {
                if !allowed.contains(&k.as_str()) {
                    nulls(x, &format!("{path}.{k}"), allowed, out);
                }
            }
        }
        _ => {}
    }
}

/// The matrix's row of the rigid model at extremes: `simulate`, `grad` and `optimize` with
/// `--model rigid` at extreme gravities and force caps (the smallest positive numbers, the
/// bounds), horizons of 1 to 100 000 steps, friction times at and beyond their bounds, NaN and
/// infinities, designs at their bounds (raw entries of ±1e300, theta a hair inside its
/// interval, phases of ±1e15). Each runs on both engines: a run that finishes gives only finite
/// numbers, the same bit for bit on `scalar` and `lanes` (an optimisation's record but its
/// times); a refusal is one clear line, the same on both.
#[test]
fn matrix_rigid_at_extremes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let file = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let extremes = file(
        "extremes.json",
        r#"[{"raw": [1e300, -1e300, 700, -700, 1e300, -1e300, 1e300, -1e300, 1e300, -1e300, 1e300]},
            {"raw": [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]},
            {"raw": [20, 20, 20, 20, 20, 20, 20, 20, 1e15, -1e15, 0]},
            {"raw": [-20, -20, -20, -20, -20, -20, -20, -20, 5e-324, -5e-324, 1e-300]},
            {"theta": [0.0300001, 0.2199999, 0.0300001, 0.2199999, 0.1000001, 0.3999999, 0.1000001, 0.2499999, -1e15, 1e15, 0]},
            {"theta": [0.2199999, 0.0300001, 0.2199999, 0.0300001, 0.2999999, 0.1500001, 0.3499999, 0.0200001, 3.14159, 3.14159, 0]}]"#,
    );
    let centre = file("centre.json", r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#);
    let odd_designs = [
        file("at-bound.json", r#"{"theta": [0.03, 0.1, 0.1, 0.1, 0.2, 0.2, 0.2, 0.1, 0, 0, 0]}"#),
        file("beyond.json", r#"{"raw": [1e400, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]}"#),
        file("nan.json", r#"{"raw": [NaN, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]}"#),
        file("inf.json", r#"{"raw": [Infinity, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]}"#),
        file("phases.json", r#"{"raw": [0, 0, 0, 0, 0, 0, 0, 0, 1e300, -1e300, 1.7976931348623157e308]}"#),
    ];
    let base = [("--gravity", "earth"), ("--force-cap", "60"), ("--steps", "50")];
    let mut scenarios: Vec<Vec<(&str, &str)>> = Vec::new();
    let with = |changes: &[(&'static str, &'static str)]| {
        let mut s: Vec<(&str, &str)> = base.to_vec();
        for (f, v) in changes {
            match s.iter_mut().find(|(g, _)| g == f) {
                Some(x) => x.1 = v,
                None => s.push((f, v)),
            }
        }
        s
    };
    for g in ["5e-324", "1e-300", "1e-3", "moon", "100", "0", "-0", "-1", "nan", "inf", "-inf", "100.0000001", "1e300"] {
        scenarios.push(with(&[("--gravity", g)]));
    }
    for a in ["5e-324", "1e-300", "1e-3", "10000", "0", "-60", "nan", "inf", "10000.000001", "1e300"] {
        scenarios.push(with(&[("--force-cap", a)]));
    }
    for t in ["1", "2", "2000", "0", "100001"] {
        scenarios.push(with(&[("--steps", t)]));
    }
    for tau in ["0.00026041666666666666", "1e300", "0.0002604", "nan", "inf", "-1"] {
        scenarios.push(with(&[("--friction-time", tau)]));
    }
    for (g, a) in [("100", "10000"), ("5e-324", "5e-324"), ("100", "5e-324"), ("5e-324", "10000"), ("1e-300", "1e-300")] {
        scenarios.push(with(&[("--gravity", g), ("--force-cap", a)]));
    }
    scenarios.push(with(&[("--gravity", "100"), ("--force-cap", "10000"), ("--steps", "2000")]));

    let mut row = Row::default();
    // `args` on the scalar engine, then on lanes: the same output, or the same refusal.
    let both = |row: &mut Row, args: Vec<String>, names: &[&str]| -> Option<String> {
        let on = |engine: &str| args.iter().cloned().chain(["--engine".to_string(), engine.to_string()]).collect::<Vec<_>>();
        let scalar = row.run(&on("scalar"), names)?;
        let lanes = row.again(&on("lanes"), names)?;
        match (&scalar, &lanes) {
            (Ok(a), Ok(b)) if a == b => Some(a.clone()),
            (Err(a), Err(b)) if a == b => None,
            (Ok(a), Ok(b)) if args[0] == "optimize" => {
                let strip = |t: &str| {
                    let mut v: serde_json::Value = serde_json::from_str(t).unwrap_or_default();
                    if let Some(o) = v.as_object_mut() {
                        o.remove("seconds");
                        o.remove("cpu_seconds");
                    }
                    v
                };
                if strip(a) == strip(b) {
                    Some(a.clone())
                } else {
                    row.defect(Defect::WrongNumber, format!("{args:?}: the engines' records differ"));
                    None
                }
            }
            _ => {
                row.defect(Defect::WrongNumber, format!("{args:?}: scalar {scalar:?}, lanes {lanes:?}"));
                None
            }
        }
    };
    let names = ["--gravity", "--force-cap", "--steps", "--friction-time", "gravity", "force cap", "friction time", "steps"];
    for command in ["simulate", "grad"] {
        let runs =
            scenarios.iter().map(|s| (extremes.clone(), s.clone())).chain(odd_designs.iter().map(|f| (f.clone(), base.to_vec()))).chain(
                (command == "simulate")
                    .then(|| (centre.clone(), with(&[("--gravity", "100"), ("--force-cap", "10000"), ("--steps", "100000")]))),
            );
        for (design, scenario) in runs {
            let mut args = strings(&[command, "--model", "rigid", "--json", "--design", &design]);
            args.extend(scenario.iter().flat_map(|(f, v)| [f.to_string(), v.to_string()]));
            let file_name = Path::new(&design).file_name().unwrap().to_string_lossy().to_string();
            let names: Vec<&str> = names.iter().copied().chain([file_name.as_str()]).collect();
            if let Some(out) = both(&mut row, args.clone(), &names) {
                let mut found = Vec::new();
                for line in out.lines() {
                    match serde_json::from_str::<serde_json::Value>(line) {
                        Ok(v) => nulls(&v, "", &[], &mut found),
                        Err(e) => found.push(format!("not JSON: {e}")),
                    }
                }
                if found.is_empty() && out.lines().count() == 0 {
                    found.push("no output".into());
                }
                if !found.is_empty() {
                    row.defect(Defect::WrongNumber, format!("{args:?}: not finite at {found:?}"));
                }
            }
        }
    }
    let mut trials: Vec<Vec<&str>> = Vec::new();
    for method in ["adam", "sgd", "random", "cmaes", "multistart"] {
        for (g, a) in [("100", "10000"), ("5e-324", "5e-324"), ("moon", "60"), ("1e-300", "10000")] {
            trials.push(vec!["--optimizer", method, "--gravity", g, "--force-cap", a, "--budget", "30"]);
        }
    }
    trials.push(vec!["--optimizer", "adam", "--gravity", "100", "--force-cap", "10000", "--grad-clip", "1e-300"]);
    trials.push(vec!["--optimizer", "sgd", "--gravity", "100", "--force-cap", "10000", "--grad-clip", "1e300", "--final-design", "best"]);
    trials.push(vec![
        "--optimizer",
        "adam",
        "--gravity",
        "5e-324",
        "--force-cap",
        "10000",
        "--study-seed",
        "9223372036854775807",
        "--seed",
        "18446744073709551615",
    ]);
    trials.push(vec!["--optimizer", "cmaes", "--gravity", "100", "--force-cap", "5e-324", "--budget", "1"]);
    trials.push(vec!["--optimizer", "adam", "--gravity", "100", "--force-cap", "10000", "--steps", "1", "--iters", "40"]);
    for t in trials {
        let mut args = strings(&["optimize", "--model", "rigid"]);
        args.extend(strings(&t));
        for (f, v) in [("--seed", "0"), ("--iters", "2"), ("--steps", "5")] {
            if !args.iter().any(|a| a == f) {
                args.extend([f.to_string(), v.to_string()]);
            }
        }
        if let Some(out) = both(&mut row, args.clone(), &names) {
            let v: serde_json::Value = serde_json::from_str(&out).unwrap_or_default();
            let mut found = Vec::new();
            nulls(&v, "", &["failure", "grad_clip", "first_gradient"], &mut found);
            let failed_clearly = v["status"] == "failed" && v["failure"].as_str().is_some_and(|f| !f.is_empty());
            if !(v["status"] == "done" && found.is_empty() || failed_clearly) {
                row.defect(Defect::WrongNumber, format!("{args:?}: status {}, not finite at {found:?}", v["status"]));
            }
        }
    }
    row.print("the rigid model at extremes", "hostile::matrix_rigid_at_extremes");
    row.assert_clean();
}

/// Found by the matrix: a negative number after a flag of `study`, `optimize` or `league` was
/// taken for flags of its own (`unexpected argument '-3' found`), naming neither the flag nor
/// what is wrong; `simulate`'s flags took it. Each is now its flag's refusal.
#[test]
fn a_negative_number_after_a_flag_is_that_flags_refusal() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("never.sqlite");
    let db = db.to_str().unwrap();
    let optimize = ["optimize", "--gravity", "moon", "--force-cap", "30", "--steps", "2", "--iters", "1"];
    for (args, flag) in [
        (vec!["study", "--db", db, "--caps", "-30", "--print-config"], "--caps"),
        (vec!["study", "--db", db, "--envs", "-1.62,moon", "--print-config"], "--envs"),
        (vec!["study", "--db", db, "--seeds", "-2", "--print-config"], "--seeds"),
        (vec!["study", "--db", db, "--jobs", "-1", "--print-config"], "--jobs"),
        (vec!["study", "--db", db, "--shard", "-1/2", "--print-config"], "--shard"),
        (vec!["study", "--db", db, "--study-seed", "-1", "--print-config"], "--study-seed"),
        (vec!["study", "--db", db, "--grad-clip", "-1e-300", "--print-config"], "--grad-clip"),
        (optimize.iter().copied().chain(["--seed", "-1"]).collect(), "--seed"),
        (optimize.iter().copied().chain(["--seed", "0", "--budget", "-5"]).collect(), "--budget"),
        (["optimize", "--gravity", "moon", "--force-cap", "30", "--seed", "0", "--iters", "-1"].to_vec(), "--iters"),
        (vec!["league", "--dir", db, "--budget", "-1"], "--budget"),
        (vec!["league", "--dir", db, "--caps", "-60,30"], "--caps"),
    ] {
        let line = run_err(&args);
        assert!(line.contains(&format!("'{flag} <")) || line.contains(&format!("{flag} ")), "{flag}: {line}");
        assert!(!line.contains("unexpected argument"), "{line}");
    }
    assert!(!Path::new(db).exists());
}
