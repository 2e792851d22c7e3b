//! Issue 11, points 4 and 5 through the real binary: every count and size has a bound, every
//! physical input a finite result, and every input file is read with a size limit; a value
//! outside gives one line naming the flag or the file and field, exit code 2, nothing written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn spheropod<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spheropod")).args(args).output().expect("run spheropod")
}

/// The command fails with exit code 2 and a single stderr line containing every `needle`.
fn assert_fails<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S], needles: &[&str]) {
    let started = Instant::now();
    let out = spheropod(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: one line: {stderr}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{args:?}: '{n}' missing from: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(started.elapsed() < Duration::from_secs(10), "{args:?} took {:?}", started.elapsed());
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const CENTRE: &str = r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#;

#[test]
fn counts_past_their_bounds_name_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let design = write(dir.path(), "d.json", CENTRE);
    let d = design.to_str().unwrap();
    let db = dir.path().join("never.sqlite");
    let db = db.to_str().unwrap();
    let sim = |extra: &[&'static str]| -> Vec<String> {
        ["simulate", "--design", d, "--gravity", "moon", "--force-cap", "60"].iter().chain(extra).map(|s| s.to_string()).collect()
    };
    // 2^62 once overflowed into a 1-step run stored under the huge T.
    assert_fails(&sim(&["--steps", "4611686018427387904"]), &["--steps", "at most 100000", "4611686018427387904"]);
    assert_fails(&sim(&["--steps", "99999999999999999999999999999999999999999"]), &["--steps", "at most 100000"]);
    assert_fails(&sim(&["--steps", "0"]), &["--steps", "at least 1"]);
    assert_fails(&sim(&["--steps", "-5"]), &["--steps", "at least 1"]);
    assert_fails(&sim(&["--trajectory", "t.csv", "--stride", "18446744073709551616"]), &["--stride", "at most"]);
    // Within both bounds, a trajectory of 400 001 rows (about 400 MB of CSV) is refused.
    let traj = dir.path().join("t.csv");
    let mut args = sim(&["--steps", "100000", "--stride", "1", "--trajectory"]);
    args.push(traj.to_str().unwrap().to_string());
    assert_fails(&args, &["--trajectory", "400001 rows", "raise --stride"]);
    assert!(!traj.exists());
    let many = write(dir.path(), "many.json", &format!("[{}]", vec![CENTRE; 100_001].join(",")));
    assert_fails(
        &["grad", "--design", many.to_str().unwrap(), "--gravity", "moon", "--force-cap", "60"],
        &["many.json", "100001 designs, more than the limit of 100000"],
    );
    let study = |extra: &[&'static str]| -> Vec<String> {
        ["study", "--db", db, "--envs", "moon", "--caps", "60"].iter().chain(extra).map(|s| s.to_string()).collect()
    };
    assert_fails(&study(&["--iters", "1000000"]), &["--iters", "at most 100000"]);
    assert_fails(&study(&["--seeds", "1000001"]), &["--seeds", "at most 100000"]);
    assert_fails(&study(&["--jobs", "100000"]), &["--jobs", "at most 4096"]);
    assert_fails(&study(&["--shard", "1/1000001"]), &["--shard", "at most 100000"]);
    // Within each bound, but hours of work together: a likely typo.
    assert_fails(&study(&["--iters", "100000", "--steps", "100000", "--seeds", "20"]), &["step-iterations", "more than the limit"]);
    assert_fails(
        &["optimize", "--gravity", "moon", "--force-cap", "60", "--seed", "0", "--iters", "100001"],
        &["--iters", "at most 100000"],
    );
    // A study seed beyond TOML's integers: refused by its parser in every command (the
    // league's once panicked building its configuration).
    for command in
        [&["optimize", "--gravity", "moon", "--force-cap", "60", "--seed", "0"][..], &["study", "--db", db], &["league", "--dir", db]]
    {
        let mut args = command.to_vec();
        args.extend(["--study-seed", "18446744073709551615"]);
        assert_fails(&args, &["--study-seed", "at most 9223372036854775807"]);
    }
    assert_fails(
        &["animate", "--design", d, "--gravity", "moon", "--force-cap", "60", "--steps", "1000000", "--out", "x.gif"],
        &["--steps", "at most 100000"],
    );
    assert!(!Path::new(db).exists(), "nothing created");
}

#[test]
fn physical_inputs_without_a_finite_result_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let design = write(dir.path(), "d.json", CENTRE);
    let d = design.to_str().unwrap();
    let db = dir.path().join("never.sqlite");
    let db = db.to_str().unwrap();
    assert_fails(&["simulate", "--design", d, "--gravity", "1e300", "--force-cap", "60"], &["--gravity", "at most 100 m/s²", "1e300"]);
    assert_fails(&["grad", "--design", d, "--gravity", "moon", "--force-cap", "1e9"], &["--force-cap", "at most 10000 N/kg"]);
    assert_fails(&["study", "--db", db, "--envs", "moon,5000"], &["--envs 5000", "gravity must be at most 100"]);
    assert_fails(&["study", "--db", db, "--caps", "60,1e12"], &["--caps", "at most 10000"]);
    let toml = write(dir.path(), "g.toml", "[[environments]]\nname = \"Jupiter squared\"\ngravity = 613.0\nseeds = 2\n");
    assert_fails(&["study", "--config", toml.to_str().unwrap(), "--db", db], &["g.toml", "Jupiter squared", "at most 100 m/s²"]);
    let toml = write(dir.path(), "a.toml", "force_caps = [60.0, 1e300]\n");
    assert_fails(&["study", "--config", toml.to_str().unwrap(), "--db", db], &["a.toml", "force_caps[1]", "at most 10000"]);
    assert!(!Path::new(db).exists());
}

#[test]
fn configuration_counts_and_names_are_bounded_and_normalised() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("never.sqlite");
    let db = db.to_str().unwrap();
    for (name, text, needles) in [
        ("steps.toml", "steps = 4611686018427387904\n", &["steps.toml", "steps must be at most 100000"][..]),
        ("iters.toml", "iters = 9223372036854775807\n", &["iters.toml", "iters must be at most 100000"]),
        (
            "seeds.toml",
            "[[environments]]\nname = \"Moon\"\ngravity = 1.62\nseeds = 9223372036854775807\n",
            &["seeds.toml", "environment Moon must have at most 100000 seeds"],
        ),
        (
            "trials.toml",
            "force_caps = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0]\n[[environments]]\nname = \"Moon\"\ngravity = 1.62\nseeds = 100000\n",
            &["trials.toml", "1200000 trials, more than the limit of 1000000"],
        ),
        (
            "control.toml",
            "[[environments]]\nname = \"a\\u0007b\"\ngravity = 1.62\nseeds = 2\n",
            &["control.toml", "environments[0].name contains a control character"],
        ),
        (
            "long.toml",
            &format!("[[environments]]\nname = \"{}\"\ngravity = 1.62\nseeds = 2\n", "x".repeat(300)),
            &["long.toml", "environments[0].name is longer than 64 characters"],
        ),
        (
            "slash.toml",
            "[[environments]]\nname = \"a/b\"\ngravity = 1.62\nseeds = 2\n",
            &["slash.toml", "environments[0].name contains '/'"],
        ),
        (
            "twice.toml",
            "[[environments]]\nname = \" Moon\"\ngravity = 1.62\nseeds = 2\n[[environments]]\nname = \"Moon\"\ngravity = 1.62\nseeds = 2\n",
            &["twice.toml", "environment Moon is listed twice"],
        ),
    ] {
        let path = write(dir.path(), name, text);
        assert_fails(&["study", "--config", path.to_str().unwrap(), "--db", db], needles);
    }
    assert!(!Path::new(db).exists());
    // " Moon" is Moon: trimmed once, when the configuration is read.
    let path = write(
        dir.path(),
        "spaced.toml",
        "iters = 2\nsteps = 20\nforce_caps = [60.0]\n[[environments]]\nname = \"  Moon \"\ngravity = 1.62\nseeds = 1\n",
    );
    let out = spheropod(&["study", "--config", path.to_str().unwrap(), "--print-config"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("name = \"Moon\""), "{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn input_files_are_read_with_a_size_limit_and_devices_and_fifos_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("never.sqlite");
    let db = db.to_str().unwrap();
    // A sparse file of 17 MiB: refused from its size, without reading it.
    let big = dir.path().join("big.json");
    std::fs::File::create(&big).unwrap().set_len(17 << 20).unwrap();
    let fifo = dir.path().join("fifo.json");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let sim = |design: &str| ["simulate", "--design", design, "--gravity", "moon", "--force-cap", "60", "--steps", "5"].map(String::from);
    let run = |args: [String; 9]| args.iter().map(String::as_str).map(String::from).collect::<Vec<_>>();
    for (file, needle) in [
        (big.to_str().unwrap(), "more than the limit of 16777216"),
        (fifo.to_str().unwrap(), "not a regular file"),
        ("/dev/zero", "not a regular file"),
        ("/dev/null", "not a regular file"),
    ] {
        let args = run(sim(file));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_fails(&args, &[file, "cannot read the design file", needle]);
        assert_fails(&["study", "--config", file, "--db", db], &[file, "cannot read the configuration", needle]);
    }
    assert!(!Path::new(db).exists());
}

#[test]
fn a_store_with_counts_out_of_bounds_is_refused_by_its_readers() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let out = spheropod(&[
        "study",
        "--db",
        db.to_str().unwrap(),
        "--envs",
        "moon",
        "--caps",
        "60",
        "--seeds",
        "1",
        "--iters",
        "2",
        "--steps",
        "20",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    {
        // Another program's edit: a row claiming a huge T (animate would size a rollout by it).
        let c = rusqlite::Connection::open(&db).unwrap();
        c.execute("UPDATE trials SET steps = 4611686018427387904", []).unwrap();
    }
    assert_fails(
        &["animate", "--db", db.to_str().unwrap(), "--trial", "Moon/60/0", "--out", dir.path().join("x.gif").to_str().unwrap()],
        &["s.sqlite", "steps 4611686018427387904"],
    );
    {
        // ... or a gravity with no finite result.
        let c = rusqlite::Connection::open(&db).unwrap();
        c.execute("UPDATE trials SET steps = 20, gravity = 1e300", []).unwrap();
    }
    assert_fails(
        &["animate", "--db", db.to_str().unwrap(), "--trial", "Moon/60/0", "--out", dir.path().join("x.gif").to_str().unwrap()],
        &["s.sqlite", "trial Moon/60/0 has gravity 1e300"],
    );
    assert!(!dir.path().join("x.gif").exists());
    {
        let c = rusqlite::Connection::open(&db).unwrap();
        c.execute("UPDATE trials SET steps = 20, gravity = 1.62", []).unwrap();
        c.execute("UPDATE studies SET config_toml = replace(config_toml, 'steps = 20', 'steps = 4611686018427387904')", []).unwrap();
    }
    assert_fails(
        &["report", "--db", db.to_str().unwrap(), "--out", dir.path().join("r").to_str().unwrap()],
        &["s.sqlite", "its configuration is invalid: steps must be at most 100000"],
    );
}

#[test]
fn error_lines_show_control_characters_as_escapes() {
    // A file name or a flag's text may hold anything; the error stays one printable line.
    let out = spheropod(&["simulate", "--design", "no\rsuch\u{1b}[2J.json", "--gravity", "moon", "--force-cap", "60"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(!stderr.trim_end().contains(['\r', '\u{1b}']), "{stderr:?}");
    assert!(stderr.contains("no\\rsuch\\u{1b}[2J.json"), "{stderr:?}");
    assert_fails(&["study", "--envs", "moon,pl\u{7}uto", "--db", "/nonexistent/x.sqlite"], &["--envs pl\\u{7}uto", "unknown environment"]);
}
