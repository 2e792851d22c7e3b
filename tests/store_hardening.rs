//! Issue 11, points 1–3: a refused store is not touched (not one byte, nothing beside it); one
//! writer per store whatever path names it; readers only read (a read-only file and
//! directory, nothing created beside the store, errors that say reading failed).

mod study_support;

use spheropod::study::{Store, StudyConfig};
use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use study_support::{bin, run_err, run_ok, small_study, SMALL};

/// Every file in `dir` with its bytes: what a refused or read-only command must not change.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().to_string(), std::fs::read(&p).unwrap()))
        .collect()
}

fn names(snap: &BTreeMap<String, Vec<u8>>) -> Vec<&str> {
    snap.keys().map(String::as_str).collect()
}

fn study_err(db: &Path, flags: &[&str]) -> String {
    let mut args = vec!["study", "--db", db.to_str().unwrap()];
    args.extend_from_slice(flags);
    run_err(&args)
}

/// Refused by `study` (another configuration, another shard) and by `merge` as its output:
/// every file of the directory keeps its bytes and no file appears.
fn assert_refusals_touch_nothing(dir: &Path, db: &Path, expect: &str) {
    let before = snapshot(dir);
    let e = study_err(db, &SMALL);
    assert!(e.contains(db.file_name().unwrap().to_str().unwrap()) && e.contains(expect), "{e}");
    assert_eq!(snapshot(dir), before, "study changed the directory of a refused store");
    let e = study_err(db, &["--envs", "moon", "--caps", "60", "--seeds", "5", "--iters", "2", "--steps", "20"]);
    assert!(e.contains(expect), "{e}");
    assert_eq!(snapshot(dir), before);
    let other = tempfile::tempdir().unwrap();
    let shard = other.path().join("shard.sqlite");
    small_study(&shard, &[]);
    let e = run_err(&["merge", db.to_str().unwrap(), shard.to_str().unwrap()]);
    assert!(e.contains(expect), "{e}");
    assert_eq!(snapshot(dir), before, "merge changed the directory of a refused output");
}

#[test]
fn a_refused_rollback_journal_store_keeps_every_byte_and_gets_no_siblings() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("old.sqlite");
    run_ok(&["study", "--db", db.to_str().unwrap(), "--envs", "moon", "--caps", "60", "--seeds", "2", "--iters", "2", "--steps", "20"]);
    {
        // A store some other tool switched back to a rollback journal (as an older spheropod
        // or `sqlite3 ... 'PRAGMA journal_mode=DELETE'` would leave it).
        let c = rusqlite::Connection::open(&db).unwrap();
        let mode: String = c.query_row("PRAGMA journal_mode = DELETE", [], |r| r.get(0)).unwrap();
        assert_eq!(mode, "delete");
    }
    std::fs::remove_file(dir.path().join("old.sqlite.lock")).unwrap();
    assert_eq!(names(&snapshot(dir.path())), ["old.sqlite"]);
    assert_eq!(std::fs::read(&db).unwrap()[18..20], [1, 1], "rollback-journal header");
    assert_refusals_touch_nothing(dir.path(), &db, "different configuration");
    let before = snapshot(dir.path());
    let e = study_err(&db, &["--envs", "moon", "--caps", "60", "--seeds", "2", "--iters", "2", "--steps", "20", "--shard", "1/2"]);
    assert!(e.contains("holds a whole study (no shard), not shard 1/2"), "{e}");
    assert_eq!(snapshot(dir.path()), before);
    // The same store, accepted, resumes (and only then becomes WAL).
    run_ok(&["study", "--db", db.to_str().unwrap(), "--envs", "moon", "--caps", "60", "--seeds", "2", "--iters", "2", "--steps", "20"]);
    assert_eq!(std::fs::read(&db).unwrap()[18..20], [2, 2], "WAL header once accepted");
}

#[test]
fn a_foreign_sqlite_file_keeps_every_byte_and_gets_no_siblings() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("notes.db");
    {
        let c = rusqlite::Connection::open(&db).unwrap();
        c.execute_batch("CREATE TABLE notes (t TEXT); INSERT INTO notes VALUES ('keep me');").unwrap();
    }
    assert_refusals_touch_nothing(dir.path(), &db, "is not a spheropod study store");
    // A foreign WAL database, and another program's file that merely has our table names.
    let wal = dir.path().join("wal.db");
    {
        let c = rusqlite::Connection::open(&wal).unwrap();
        c.query_row("PRAGMA journal_mode = WAL", [], |r| r.get::<_, String>(0)).unwrap();
        c.execute_batch("CREATE TABLE t (x); INSERT INTO t VALUES (1);").unwrap();
    }
    assert_refusals_touch_nothing(dir.path(), &wal, "is not a spheropod study store");
    let app = dir.path().join("app.db");
    {
        let c = rusqlite::Connection::open(&app).unwrap();
        c.execute_batch("PRAGMA application_id = 1196444487; CREATE TABLE studies (x); CREATE TABLE trials (y);").unwrap();
    }
    assert_refusals_touch_nothing(dir.path(), &app, "application id is 0x47504b47");
}

#[test]
fn a_damaged_or_non_database_file_keeps_every_byte_and_gets_no_siblings() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("damaged.sqlite");
    small_study(&db, &[]);
    std::fs::remove_file(dir.path().join("damaged.sqlite.lock")).unwrap();
    let mut data = std::fs::read(&db).unwrap();
    for b in &mut data[4096..4096 + 64] {
        *b = 0xA5;
    }
    std::fs::write(&db, &data).unwrap();
    assert_refusals_touch_nothing(dir.path(), &db, "damaged.sqlite is corrupt");
    let junk = dir.path().join("junk.sqlite");
    std::fs::write(&junk, "this is not a database\n".repeat(200)).unwrap();
    assert_refusals_touch_nothing(dir.path(), &junk, "junk.sqlite is not a SQLite database");
    let short = dir.path().join("short.sqlite");
    std::fs::write(&short, b"SQLite format 3\0").unwrap();
    assert_refusals_touch_nothing(dir.path(), &short, "short.sqlite is not a SQLite database");
}

#[test]
fn one_writer_per_store_whatever_path_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    small_study(&db, &[]);
    let config = Store::open_read_only(&db).unwrap().config().clone();
    let held = Store::open_for_study(&db, &config, None).unwrap();
    let link = dir.path().join("link.sqlite");
    std::os::unix::fs::symlink(&db, &link).unwrap();
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let dotted = sub.join("..").join("s.sqlite");
    let linked_dir = dir.path().join("alias");
    std::os::unix::fs::symlink(dir.path(), &linked_dir).unwrap();
    // A hard link in another directory: another name, another lock file, the same file.
    let other = tempfile::tempdir().unwrap();
    let hard = other.path().join("hard.sqlite");
    std::fs::hard_link(&db, &hard).unwrap();
    for name in [link.clone(), dotted, linked_dir.join("s.sqlite"), hard.clone()] {
        let e = study_err(&name, &SMALL);
        assert!(e.contains("is in use by another study"), "{}: {e}", name.display());
        assert!(matches!(Store::open_for_study(&name, &config, None), Err(spheropod::study::store::StoreError::Locked(_))));
    }
    drop(held);
    assert!(!other.path().join("hard.sqlite.lock").exists(), "the refused writer left no lock file");
    // Released, the store resumes through the symlink, and only one lock file exists.
    small_study(&link, &[]);
    let locks: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".lock"))
        .collect();
    assert_eq!(locks, ["s.sqlite.lock"]);
    // A symlink to a store yet to be made is refused, not followed into a new file.
    let dangling = dir.path().join("dangling.sqlite");
    std::os::unix::fs::symlink(dir.path().join("nowhere.sqlite"), &dangling).unwrap();
    let e = study_err(&dangling, &SMALL);
    assert!(e.contains("symbolic link to a missing file"), "{e}");
}

/// Run the binary as an unprivileged user when the tests run as root (root ignores file
/// modes), so that a read-only file and directory are read-only to it.
fn as_reader(args: &[&str]) -> Command {
    let root = unsafe { libc_geteuid() } == 0;
    if root && Path::new("/usr/bin/setpriv").exists() {
        let mut c = Command::new("/usr/bin/setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"]).arg(env!("CARGO_BIN_EXE_spheropod")).args(args);
        c
    } else {
        let mut c = bin();
        c.args(args);
        c
    }
}

extern "C" {
    #[link_name = "geteuid"]
    fn libc_geteuid() -> u32;
}

fn chmod(p: &Path, mode: u32) {
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

/// A finished small study in a directory of its own; returns (that directory, the store).
fn finished_store(root: &Path) -> (PathBuf, PathBuf) {
    let dir = root.join("store");
    std::fs::create_dir(&dir).unwrap();
    let db = dir.join("s.sqlite");
    small_study(&db, &[]);
    std::fs::remove_file(dir.join("s.sqlite.lock")).unwrap();
    (dir, db)
}

#[test]
fn readers_only_read_a_read_only_store_and_create_nothing_beside_it() {
    let root = tempfile::tempdir().unwrap();
    chmod(root.path(), 0o755);
    let (dir, db) = finished_store(root.path());
    let out = root.path().join("out");
    std::fs::create_dir(&out).unwrap();
    chmod(&out, 0o777);
    chmod(&db, 0o444);
    chmod(&dir, 0o555);
    let before = snapshot(&dir);
    let mtime = std::fs::metadata(&db).unwrap().modified().unwrap();
    let d = db.to_str().unwrap();
    let report = out.join("report");
    let gif = out.join("still.png");
    let merged = out.join("merged.sqlite");
    for args in [
        vec!["report", "--db", d, "--out", report.to_str().unwrap(), "--no-motion"],
        vec!["animate", "--db", d, "--trial", "Moon/30/1", "--out", gif.to_str().unwrap(), "--at", "0.1"],
        vec!["merge", merged.to_str().unwrap(), d],
    ] {
        let o = as_reader(&args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(snapshot(&dir), before, "{args:?} changed or created files beside the store");
    }
    assert_eq!(std::fs::metadata(&db).unwrap().modified().unwrap(), mtime);
    assert!(report.join("index.html").is_file() && gif.is_file());
    assert_eq!(study_support::rows(&merged), study_support::rows(&db));
    chmod(&dir, 0o755);
}

#[test]
fn a_reader_that_cannot_read_says_so() {
    let root = tempfile::tempdir().unwrap();
    chmod(root.path(), 0o755);
    let (dir, db) = finished_store(root.path());
    chmod(&db, 0o000);
    let before = snapshot(&dir);
    let o = as_reader(&["report", "--db", db.to_str().unwrap(), "--out", root.path().join("r").to_str().unwrap()]).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    chmod(&db, 0o644);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("cannot read the store") && stderr.contains("s.sqlite") && !stderr.contains("write"), "{stderr}");
    assert_eq!(snapshot(&dir), before);
}

#[test]
fn a_reader_sees_the_rows_of_a_running_or_killed_study_through_its_log() {
    // A study killed before a checkpoint leaves rows only in `-wal`: a reader must see them.
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let mut config = StudyConfig {
        trial: spheropod::optimize::TrialSettings { iters: 2, steps: 20, ..StudyConfig::default().trial },
        force_caps: vec![60.0],
        ..StudyConfig::default()
    };
    config.environments.truncate(1);
    config.environments[0].seeds = 2;
    let mut store = Store::open_for_study(&db, &config, None).unwrap();
    let trial = &config.trials()[0];
    let record = spheropod::optimize::run_trial(trial, &config.trial_settings(), &mut spheropod::optimize::Unobserved).unwrap();
    store.insert(&record).unwrap();
    assert!(dir.path().join("s.sqlite-wal").exists());
    let reader = Store::open_read_only(&db).unwrap();
    assert_eq!(reader.records().unwrap(), vec![record]);
    drop(store);
}

#[test]
fn what_only_a_writer_finds_is_refused_without_leaving_a_lock_file() {
    // Found by tests/fuzz.rs: a file format SQLite opens only read-only (write version 3), and
    // a schema whose CHECK constraint names no column (read-only connections do not resolve
    // it). Both pass a read-only check; the writer must still leave nothing behind.
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    run_ok(&["study", "--db", db.to_str().unwrap(), "--envs", "moon", "--caps", "60", "--seeds", "1", "--iters", "2", "--steps", "20"]);
    std::fs::remove_file(dir.path().join("s.sqlite.lock")).unwrap();
    let good = std::fs::read(&db).unwrap();
    let flags = ["--envs", "moon", "--caps", "60", "--seeds", "1", "--iters", "2", "--steps", "20"];

    let mut newer = good.clone();
    newer[18] = 3;
    std::fs::write(&db, &newer).unwrap();
    let before = snapshot(dir.path());
    let e = study_err(&db, &flags);
    assert!(e.contains("write version is newer"), "{e}");
    assert_eq!(snapshot(dir.path()), before);

    let needle = b"CHECK (id = 1)";
    let at = good.windows(needle.len()).position(|w| w == needle).expect("the schema text is in the file");
    let mut bad = good.clone();
    bad[at..at + needle.len()].copy_from_slice(b"CHECK (xd = 1)");
    std::fs::write(&db, &bad).unwrap();
    let before = snapshot(dir.path());
    let e = study_err(&db, &flags);
    assert!(e.contains("s.sqlite") && e.contains("corrupt"), "{e}");
    assert_eq!(snapshot(dir.path()), before, "no .lock, -wal or -shm left, not one byte changed");

    // A lock file that was there before a refusal stays (another study may hold it).
    std::fs::write(dir.path().join("s.sqlite.lock"), b"").unwrap();
    let before = snapshot(dir.path());
    study_err(&db, &flags);
    assert_eq!(snapshot(dir.path()), before);
}

#[test]
fn the_python_reader_reads_a_read_only_store_and_creates_nothing() {
    // The system's Python (a user's pyenv under /root is not readable by `nobody`).
    let python = if Path::new("/usr/bin/python3").exists() { "/usr/bin/python3" } else { "python3" };
    if Command::new(python).arg("--version").output().is_err() {
        eprintln!("skipped: no python3");
        return;
    }
    let root = tempfile::tempdir().unwrap();
    chmod(root.path(), 0o755);
    let (dir, db) = finished_store(root.path());
    chmod(&db, 0o444);
    chmod(&dir, 0o555);
    let before = snapshot(&dir);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/read_store.py");
    let root_user = unsafe { libc_geteuid() } == 0;
    let mut cmd = if root_user && Path::new("/usr/bin/setpriv").exists() {
        let mut c = Command::new("/usr/bin/setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups", "--", python]);
        c
    } else {
        Command::new(python)
    };
    let o = cmd.arg(&script).arg(&db).output().unwrap();
    chmod(&dir, 0o755);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("12 trials"), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(snapshot(&dir), before, "the Python reader created or changed files beside the store");
}

#[test]
fn a_reader_that_read_without_locks_reads_again_when_a_study_changed_the_file() {
    // A reader opens a closed store with immutable=1 (no locks); a study then starts on it,
    // adds trials and checkpoints them into the file. The reader's next read notices the file
    // changed and reads it again through SQLite's locks: whole rows, the new ones included.
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let mut config = StudyConfig {
        trial: spheropod::optimize::TrialSettings { iters: 2, steps: 20, ..StudyConfig::default().trial },
        force_caps: vec![60.0],
        ..StudyConfig::default()
    };
    config.environments.truncate(1);
    config.environments[0].seeds = 3;
    let trials = config.trials();
    let run =
        |i: usize| spheropod::optimize::run_trial(&trials[i], &config.trial_settings(), &mut spheropod::optimize::Unobserved).unwrap();
    Store::open_for_study(&db, &config, None).unwrap().insert(&run(0)).unwrap();
    assert!(!dir.path().join("s.sqlite-wal").exists(), "closed cleanly");
    let reader = Store::open_read_only(&db).unwrap();
    assert_eq!(reader.records().unwrap().len(), 1);
    {
        let mut writer = Store::open_for_study(&db, &config, None).unwrap();
        writer.insert(&run(1)).unwrap();
        writer.insert(&run(2)).unwrap();
        let c = rusqlite::Connection::open(&db).unwrap();
        c.query_row("PRAGMA wal_checkpoint(TRUNCATE)", [], |_| Ok(())).unwrap();
        let records = reader.records().unwrap();
        assert_eq!(records.len(), 3, "the reader sees the checkpointed rows");
        assert_eq!(records, Store::open_read_only(&db).unwrap().records().unwrap());
    }
}

#[test]
fn a_writer_reopens_at_once_while_another_thread_starts_processes() {
    // A child process holds copies of its parent's descriptors from fork until exec, the
    // writer's lock file and its lock on the store among them, so for that moment a lock its
    // owner has closed is still held. A writer that closes a store and opens it again while
    // another thread of the process starts programs (as a test harness, or Python's
    // subprocess, does) must not be told that another study holds it.
    use std::sync::atomic::{AtomicBool, Ordering};
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let config = StudyConfig { force_caps: vec![60.0], ..StudyConfig::default() };
    drop(Store::open_for_study(&db, &config, None).unwrap());
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                while !stop.load(Ordering::Relaxed) {
                    Command::new("true").status().unwrap();
                }
            });
        }
        let opened = (0..400).map(|_| Store::open_for_study(&db, &config, None).map(drop)).collect::<Vec<_>>();
        stop.store(true, Ordering::Relaxed);
        let refused = opened.iter().filter(|r| r.is_err()).count();
        assert_eq!(refused, 0, "{refused} of 400 reopenings refused, the first: {:?}", opened.iter().find(|r| r.is_err()));
    });
}

#[test]
fn a_store_of_a_newer_spheropod_says_so() {
    // Issue 35: a store whose configuration holds a key this version does not know was "not a
    // spheropod study store" with the TOML parser's quotation and 85 carets.
    let root = tempfile::tempdir().unwrap();
    let (dir, db) = finished_store(root.path());
    for (update, says) in [
        (
            "UPDATE studies SET config_toml = config_toml || char(10) || 'tide_model = \"lunar\"' || char(10), code_version = 'spheropod 9.0.0'",
            "was written by a newer spheropod (spheropod 9.0.0; its configuration has the key 'tide_model', which this version does not know)",
        ),
        ("UPDATE studies SET schema_version = 7", "was written by a newer spheropod (spheropod 9.0.0; schema version 7, this code reads versions 1 and 2)"),
    ] {
        rusqlite::Connection::open(&db).unwrap().execute_batch(update).unwrap();
        let before = snapshot(&dir);
        for args in [vec!["report", "--db", db.to_str().unwrap(), "--no-motion"], vec!["study", "--db", db.to_str().unwrap()]] {
            let e = run_err(&args);
            assert!(e.contains(db.to_str().unwrap()) && e.contains(says), "{args:?}: {e}");
            assert!(!e.contains("not a spheropod study store") && !e.contains('^') && e.len() < 400, "{e}");
        }
        assert_eq!(snapshot(&dir), before, "a refused store is not touched");
    }
}
