//! The study's SQLite store: one row per finished trial, written in one transaction when the
//! trial finishes, so that a kill at any moment leaves only whole rows.
//!
//! The file is SQLite (bundled, WAL mode) and reads with any SQLite client:
//!
//! ```text
//! studies   one row (id = 1): schema_version, config_toml, config_json, code_version,
//!           shard ("K/N" or NULL), trials_planned, created_at
//! trials    one row per finished trial, key (environment, force_cap, seed):
//!           environment, gravity, force_cap, seed, optimizer, iters, steps,
//!           status ('done' | 'failed'), failure (reason or NULL),
//!           final_loss, d_x, z_bar, e_b2, vz2, energy, survivor (0/1), survivor_reasons (JSON),
//!           body_mass_fraction, masses (JSON [body, FL, FR, BL, BR]),
//!           initial_raw, initial_theta, design_raw, design_theta (JSON arrays of 11),
//!           r_FL, r_FR, r_BL, r_BR, r_b, s_x, s_y, A, phi_FR, phi_BL, phi_BR (final theta),
//!           body_contact_frac, body_pen_max, leg_overlap_max, flight_frac,
//!           leg_contact_frac, leg_normal_force_mean (JSON [FL, FR, BL, BR]),
//!           loss_curve (JSON, K numbers), first_grad_raw, first_grad_theta (JSON arrays of 11),
//!           skipped_updates, final_design ('last' | 'best'), forward_calls, gradient_calls,
//!           budget_spent (forward-pass equivalents), best_curve (JSON [[fpe, loss], ...]),
//!           seconds, code_version, finished_at, cpu_seconds
//! ```
//!
//! Schema version 2 added `final_design` … `best_curve` and `cpu_seconds`. A version-1 store
//! reads as it is (its trials were Adam or SGD: `last`, `K` gradients, the best-so-far curve
//! rebuilt from the loss curve, no CPU time) and is migrated in place, in one transaction,
//! when a study opens it for writing; `merge` refuses a version-1 input until then.
//!
//! A NaN is stored as SQL `NULL`, and a non-finite entry of a JSON array as `null`. Numbers
//! round-trip exactly (REAL is IEEE double; JSON numbers are written in Rust's shortest
//! round-trip form and read back with Rust's correctly rounded parser).
//!
//! Writers take an exclusive lock on `<store>.lock` beside the store's canonical path (an OS
//! file lock, released when the process dies, even by SIGKILL), so two studies never write one
//! store, whatever path (a symlink, `..`) names it; and an OFD lock on one byte of the store
//! file itself, which a hard link meets too. An existing file is checked, reading only,
//! before the lock file is made or anything is written: a refused file keeps every byte and
//! gets nothing beside it. Readers ([`Store::open_read_only`]) need no lock, may read while a
//! study runs, and create nothing beside the store (they work on a read-only file or mount).

use crate::model::constants::{N_LEGS, N_SPHERES};
use crate::model::design::N_PARAMS;
use crate::optimize::record::{TrialRecord, TrialStatus};
use crate::sim::{LossTerms, Metrics};
use crate::study::config::{Shard, StudyConfig};
use rusqlite::types::Value as SqlValue;
use rusqlite::{params_from_iter, Connection, ErrorCode, OpenFlags, OptionalExtension};
use std::collections::{HashMap, HashSet};
use std::fs::{File, OpenOptions, TryLockError};
use std::path::{Path, PathBuf};

/// Version of the schema below; version 1 is read and migrated, any other is refused.
pub const SCHEMA_VERSION: i64 = 2;

const CREATE: &str = "
CREATE TABLE studies (
    id             INTEGER PRIMARY KEY CHECK (id = 1),
    schema_version INTEGER NOT NULL,
    config_toml    TEXT NOT NULL,
    config_json    TEXT NOT NULL,
    code_version   TEXT NOT NULL,
    shard          TEXT,
    trials_planned INTEGER NOT NULL,
    created_at     TEXT NOT NULL
);
CREATE TABLE trials (
    environment TEXT NOT NULL,
    gravity REAL NOT NULL,
    force_cap REAL NOT NULL,
    seed INTEGER NOT NULL,
    optimizer TEXT NOT NULL,
    iters INTEGER NOT NULL,
    steps INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    failure TEXT,
    final_loss REAL,
    d_x REAL, z_bar REAL, e_b2 REAL, vz2 REAL, energy REAL,
    survivor INTEGER NOT NULL CHECK (survivor IN (0, 1)),
    survivor_reasons TEXT NOT NULL,
    body_mass_fraction REAL,
    masses TEXT NOT NULL,
    initial_raw TEXT NOT NULL, initial_theta TEXT NOT NULL,
    design_raw TEXT NOT NULL, design_theta TEXT NOT NULL,
    r_FL REAL, r_FR REAL, r_BL REAL, r_BR REAL, r_b REAL, s_x REAL, s_y REAL, A REAL,
    phi_FR REAL, phi_BL REAL, phi_BR REAL,
    body_contact_frac REAL, body_pen_max REAL, leg_overlap_max REAL, flight_frac REAL,
    leg_contact_frac TEXT NOT NULL, leg_normal_force_mean TEXT NOT NULL,
    loss_curve TEXT NOT NULL, first_grad_raw TEXT NOT NULL, first_grad_theta TEXT NOT NULL,
    skipped_updates INTEGER NOT NULL,
    final_design TEXT NOT NULL CHECK (final_design IN ('last', 'best')),
    forward_calls INTEGER NOT NULL,
    gradient_calls INTEGER NOT NULL,
    budget_spent REAL,
    best_curve TEXT NOT NULL,
    seconds REAL NOT NULL,
    code_version TEXT NOT NULL,
    finished_at TEXT NOT NULL,
    cpu_seconds REAL,
    PRIMARY KEY (environment, force_cap, seed)
);
";

/// The columns of `trials`, in table order, but the last: [`CPU_COLUMN`] (a timing that,
/// like `seconds` and `finished_at`, differs from run to run).
pub const TRIAL_COLUMNS: [&str; 52] = [
    "environment",
    "gravity",
    "force_cap",
    "seed",
    "optimizer",
    "iters",
    "steps",
    "status",
    "failure",
    "final_loss",
    "d_x",
    "z_bar",
    "e_b2",
    "vz2",
    "energy",
    "survivor",
    "survivor_reasons",
    "body_mass_fraction",
    "masses",
    "initial_raw",
    "initial_theta",
    "design_raw",
    "design_theta",
    "r_FL",
    "r_FR",
    "r_BL",
    "r_BR",
    "r_b",
    "s_x",
    "s_y",
    "A",
    "phi_FR",
    "phi_BL",
    "phi_BR",
    "body_contact_frac",
    "body_pen_max",
    "leg_overlap_max",
    "flight_frac",
    "leg_contact_frac",
    "leg_normal_force_mean",
    "loss_curve",
    "first_grad_raw",
    "first_grad_theta",
    "skipped_updates",
    "final_design",
    "forward_calls",
    "gradient_calls",
    "budget_spent",
    "best_curve",
    "seconds",
    "code_version",
    "finished_at",
];

/// The last column of `trials`: the trial thread's CPU time, s.
pub const CPU_COLUMN: &str = "cpu_seconds";

/// Every column of `trials`, in table order.
pub fn all_trial_columns() -> Vec<&'static str> {
    let mut c = TRIAL_COLUMNS.to_vec();
    c.push(CPU_COLUMN);
    c
}

/// A best-so-far curve as JSON `[[fpe, loss], ...]` (non-finite entries `null`).
pub(crate) fn encode_curve(curve: &[(f64, f64)]) -> String {
    let pairs: Vec<String> = curve.iter().map(|&(a, b)| encode_floats(&[a, b])).collect();
    format!("[{}]", pairs.join(","))
}

/// Read a curve written by [`encode_curve`].
pub(crate) fn decode_curve(text: &str) -> Result<Vec<(f64, f64)>, String> {
    let v: Vec<Vec<Option<f64>>> = serde_json::from_str(text).map_err(|e| format!("not a curve: {e}"))?;
    v.into_iter()
        .map(|p| match p.as_slice() {
            [a, b] => Ok((a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN))),
            _ => Err("a curve point is not a pair".to_string()),
        })
        .collect()
}

/// The best-so-far curve of a descent's loss curve (one gradient of `cost` per iteration).
pub(crate) fn curve_of_losses(losses: &[f64], gradient_cost: f64) -> Vec<(f64, f64)> {
    let mut best = f64::INFINITY;
    let mut out = Vec::new();
    for (k, &l) in losses.iter().enumerate() {
        if l.is_finite() && l < best {
            best = l;
            out.push(((k + 1) as f64 * gradient_cost, l));
        }
    }
    out
}

/// Why a store cannot be used. Every message is one line and names the file; it says what is
/// wrong, not what to type (the command line adds its flag hints, see `spheropod`'s `cli`).
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The store does not exist (reading).
    #[error("{0}: no such store")]
    Missing(PathBuf),
    /// Another study holds the store's lock.
    #[error("{0} is in use by another study (its lock file is held)")]
    Locked(PathBuf),
    /// The file is not a SQLite database.
    #[error("{0} is not a SQLite database (corrupt, or another kind of file); refusing to touch it")]
    NotADatabase(PathBuf),
    /// The file is damaged.
    #[error("{path} is corrupt ({detail}); refusing to touch it")]
    Corrupt {
        /// The store.
        path: PathBuf,
        /// What SQLite found.
        detail: String,
    },
    /// The file is a database, but not a spheropod store of this schema.
    #[error("{path} is not a spheropod study store ({detail}); refusing to touch it")]
    NotAStore {
        /// The file.
        path: PathBuf,
        /// Why not.
        detail: String,
    },
    /// A store of a newer spheropod: a schema version above this code's, or a configuration
    /// with a key this code does not know.
    #[error("{path} was written by a newer spheropod ({written_by}; {detail}); read it with that version or a later one")]
    Newer {
        /// The store.
        path: PathBuf,
        /// The code version the store records.
        written_by: String,
        /// What this code does not know.
        detail: String,
    },
    /// The file holds no study yet (it is empty, or a database without tables): a study or a
    /// merge is creating it, or one was killed while creating it.
    #[error("{path} is an incomplete study store ({detail}): it is being created by a study or merge, or its creation was interrupted")]
    Incomplete {
        /// The store.
        path: PathBuf,
        /// What it holds.
        detail: String,
    },
    /// The store cannot be created or written.
    #[error("cannot write the store {path}: {detail}")]
    Unwritable {
        /// The store.
        path: PathBuf,
        /// The operating system's or SQLite's reason.
        detail: String,
    },
    /// The store cannot be read (a reader's failure: permissions, I/O, a log it cannot see).
    #[error("cannot read the store {path}: {detail}")]
    Unreadable {
        /// The store.
        path: PathBuf,
        /// The operating system's or SQLite's reason.
        detail: String,
    },
    /// The store holds a study of another configuration.
    #[error("{path} holds a study with a different configuration: {field} is {stored} there but {requested} here")]
    ConfigMismatch {
        /// The store.
        path: PathBuf,
        /// The first differing field, e.g. `iters` or `environments.Mars.seeds`.
        field: String,
        /// The store's value.
        stored: String,
        /// The requested value.
        requested: String,
    },
    /// The store holds another shard (or a whole study) than the one requested.
    #[error("{path} holds {stored}, not {requested}")]
    ShardMismatch {
        /// The store.
        path: PathBuf,
        /// What the store holds, e.g. `shard 2/4`.
        stored: String,
        /// What was requested.
        requested: String,
    },
    /// Two stores to merge hold studies of different configurations.
    #[error("cannot merge {second} with {first}: their configurations differ in {field} ({second_value} there, {first_value} in {first})")]
    ConfigsDiffer {
        /// The store the others are compared with.
        first: PathBuf,
        /// The store that differs.
        second: PathBuf,
        /// The first differing field.
        field: String,
        /// The value in `first`.
        first_value: String,
        /// The value in `second`.
        second_value: String,
    },
    /// A trial is present twice (merging).
    #[error("trial {trial} is in both {first} and {second}; refusing to merge")]
    Duplicate {
        /// The trial, `environment/force_cap/seed`.
        trial: String,
        /// One store that holds it.
        first: PathBuf,
        /// Another.
        second: PathBuf,
    },
    /// Any other SQLite failure.
    #[error("{path}: {detail}")]
    Sqlite {
        /// The store.
        path: PathBuf,
        /// SQLite's message.
        detail: String,
    },
}

/// A trial's identity within a study: environment, force cap, seed index.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TrialKey {
    /// Environment name.
    pub environment: String,
    /// The bits of the force cap (`f64::to_bits`), so that the key is exact and hashable.
    pub force_cap_bits: u64,
    /// Seed index.
    pub seed: u64,
}

impl TrialKey {
    /// The key of a trial.
    pub fn new(environment: &str, force_cap: f64, seed: u64) -> Self {
        Self { environment: environment.to_string(), force_cap_bits: force_cap.to_bits(), seed }
    }
    /// The force cap.
    pub fn force_cap(&self) -> f64 {
        f64::from_bits(self.force_cap_bits)
    }
}

impl std::fmt::Display for TrialKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}/{}", self.environment, self.force_cap(), self.seed)
    }
}

/// The `studies` row: what the store holds and which code made it.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyInfo {
    /// The study's configuration (it includes the survivor thresholds).
    pub config: StudyConfig,
    /// The code version that created the store (see [`code_version`]).
    pub code_version: String,
    /// The shard this store holds, or `None` for a whole study (or a merge of shards).
    pub shard: Option<Shard>,
    /// Trials this store is meant to hold when complete.
    pub trials_planned: usize,
    /// When the store was created (UTC, ISO 8601).
    pub created_at: String,
}

/// Counts over a store's rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Summary {
    /// Rows with status `done`.
    pub done: usize,
    /// Rows with status `failed`.
    pub failed: usize,
    /// Survivors among them.
    pub survivors: usize,
}

/// An open study store.
pub struct Store {
    conn: Connection,
    path: PathBuf,
    info: StudyInfo,
    schema: i64,
    _lock: Option<File>,
    /// The writer's lock on the store file itself (see `lock_inode`).
    _inode_lock: Option<File>,
    /// A reader that opened the file with `immutable=1`: its size and time then (see `reread`).
    immutable_state: Option<(u64, Option<std::time::SystemTime>)>,
}

/// The version of this code: the crate version and, when it was built from a git checkout,
/// `git describe --always --dirty` of that tree at build time.
pub fn code_version() -> String {
    // `git describe` of the tree this binary was built from, pinned by build.rs.
    match env!("SPHEROPOD_GIT_DESCRIBE") {
        "" => format!("spheropod {}", env!("CARGO_PKG_VERSION")),
        git => format!("spheropod {} (git {git})", env!("CARGO_PKG_VERSION")),
    }
}

fn classify(path: &Path, e: rusqlite::Error) -> StoreError {
    let path = path.to_path_buf();
    match &e {
        rusqlite::Error::SqliteFailure(f, _) => match f.code {
            ErrorCode::NotADatabase => StoreError::NotADatabase(path),
            ErrorCode::DatabaseCorrupt => StoreError::Corrupt { path, detail: one_line(&e.to_string()) },
            ErrorCode::DatabaseBusy | ErrorCode::DatabaseLocked => StoreError::Locked(path),
            ErrorCode::CannotOpen
            | ErrorCode::ReadOnly
            | ErrorCode::PermissionDenied
            | ErrorCode::DiskFull
            | ErrorCode::SystemIoFailure => StoreError::Unwritable { path, detail: one_line(&e.to_string()) },
            _ => StoreError::Sqlite { path, detail: one_line(&e.to_string()) },
        },
        _ => StoreError::Sqlite { path, detail: one_line(&e.to_string()) },
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// A JSON array of numbers; non-finite entries are `null`.
pub(crate) fn encode_floats(xs: &[f64]) -> String {
    let mut s = String::with_capacity(2 + 22 * xs.len());
    s.push('[');
    for (i, x) in xs.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        if x.is_finite() {
            s.push_str(&format!("{x:?}"));
        } else {
            s.push_str("null");
        }
    }
    s.push(']');
    s
}

/// Read a JSON array of numbers written by [`encode_floats`]; `null` reads as NaN.
pub(crate) fn decode_floats(text: &str) -> Result<Vec<f64>, String> {
    let inner = text.trim().strip_prefix('[').and_then(|t| t.strip_suffix(']')).ok_or_else(|| format!("not a JSON array: {text:.40}"))?;
    if inner.trim().is_empty() {
        return Ok(Vec::new());
    }
    inner
        .split(',')
        .map(|t| {
            let t = t.trim();
            if t == "null" {
                Ok(f64::NAN)
            } else {
                t.parse::<f64>().map_err(|_| format!("not a number: {t:.40}"))
            }
        })
        .collect()
}

fn decode_array<const N: usize>(text: &str, column: &str) -> Result<[f64; N], String> {
    let v = decode_floats(text).map_err(|e| format!("column {column}: {e}"))?;
    v.try_into().map_err(|v: Vec<f64>| format!("column {column}: {} numbers, expected {N}", v.len()))
}

fn real(x: f64) -> SqlValue {
    if x.is_nan() {
        SqlValue::Null
    } else {
        SqlValue::Real(x)
    }
}

/// The values of a record's row, in [`TRIAL_COLUMNS`] order without `finished_at`.
fn row_values(r: &TrialRecord, config: &StudyConfig, code: &str) -> Vec<SqlValue> {
    let (status, failure) = match &r.status {
        TrialStatus::Done => ("done", SqlValue::Null),
        TrialStatus::Failed(why) => ("failed", SqlValue::Text(why.clone())),
    };
    let reasons = r.verdict(&config.trial.survivor).reasons;
    let text = |s: String| SqlValue::Text(s);
    let m = &r.metrics;
    let mut v = vec![
        text(r.environment.clone()),
        real(r.gravity),
        real(r.force_cap),
        SqlValue::Integer(r.seed as i64),
        text(r.optimizer.clone()),
        SqlValue::Integer(r.iters as i64),
        SqlValue::Integer(r.steps as i64),
        text(status.to_string()),
        failure,
        real(r.final_loss),
        real(r.terms.d_x),
        real(r.terms.z_bar),
        real(r.terms.e_b2),
        real(r.terms.vz2),
        real(r.terms.energy),
        SqlValue::Integer(r.survivor as i64),
        text(serde_json::to_string(&reasons).expect("strings serialise")),
        real(r.body_mass_fraction()),
        text(encode_floats(&r.masses)),
        text(encode_floats(&r.initial_raw)),
        text(encode_floats(&config.trial.bounds.theta_of(&r.initial_raw))),
        text(encode_floats(&r.design_raw)),
        text(encode_floats(&r.design_theta)),
    ];
    v.extend(r.design_theta.iter().map(|&t| real(t)));
    v.extend([
        real(m.body_contact_frac),
        real(m.body_pen_max),
        real(m.leg_overlap_max),
        real(m.flight_frac),
        text(encode_floats(&m.leg_contact_frac)),
        text(encode_floats(&m.leg_normal_force_mean)),
        text(encode_floats(&r.loss_curve)),
        text(encode_floats(&r.first_grad_raw)),
        text(encode_floats(&r.first_grad_theta)),
        SqlValue::Integer(r.skipped_updates as i64),
        text(r.final_design.clone()),
        SqlValue::Integer(r.forward_calls as i64),
        SqlValue::Integer(r.gradient_calls as i64),
        real(r.budget_spent),
        text(encode_curve(&r.best_curve)),
        real(r.seconds),
        text(code.to_string()),
    ]);
    debug_assert_eq!(v.len(), TRIAL_COLUMNS.len() - 1);
    // After finished_at (given by SQL): the CPU time.
    v.push(real(r.cpu_seconds));
    v
}

fn record_of(row: &rusqlite::Row<'_>) -> Result<TrialRecord, String> {
    fn get<T: rusqlite::types::FromSql>(row: &rusqlite::Row<'_>, c: &str) -> Result<T, String> {
        row.get::<_, T>(c).map_err(|e| format!("column {c}: {e}"))
    }
    let f = |c: &str| -> Result<f64, String> { Ok(get::<Option<f64>>(row, c)?.unwrap_or(f64::NAN)) };
    let status = match get::<String>(row, "status")?.as_str() {
        "done" => TrialStatus::Done,
        _ => TrialStatus::Failed(get::<Option<String>>(row, "failure")?.unwrap_or_default()),
    };
    let leg_contact_frac: [f64; N_LEGS] = decode_array(&get::<String>(row, "leg_contact_frac")?, "leg_contact_frac")?;
    let leg_normal_force_mean: [f64; N_LEGS] = decode_array(&get::<String>(row, "leg_normal_force_mean")?, "leg_normal_force_mean")?;
    let masses: [f64; N_SPHERES] = decode_array(&get::<String>(row, "masses")?, "masses")?;
    let arr = |c: &str| -> Result<[f64; N_PARAMS], String> { decode_array(&get::<String>(row, c)?, c) };
    // Counts from the file are bounded before anything sizes a buffer or a loop by them.
    let steps = get::<i64>(row, "steps")?;
    let iters = get::<i64>(row, "iters")?;
    if !(1..=crate::limits::MAX_STEPS as i64).contains(&steps) || !(1..=crate::limits::MAX_ITERS as i64).contains(&iters) {
        return Err(format!(
            "a row has steps {steps} and iters {iters}, outside 1..={} and 1..={}",
            crate::limits::MAX_STEPS,
            crate::limits::MAX_ITERS
        ));
    }
    Ok(TrialRecord {
        environment: get(row, "environment")?,
        gravity: f("gravity")?,
        force_cap: f("force_cap")?,
        seed: get::<i64>(row, "seed")? as u64,
        optimizer: get(row, "optimizer")?,
        iters: iters as usize,
        steps: steps as usize,
        status,
        initial_raw: arr("initial_raw")?,
        design_raw: arr("design_raw")?,
        design_theta: arr("design_theta")?,
        masses,
        // The study's budget, set by the reader from its configuration ([`Store::records`]).
        total_mass: crate::sim::spec_total_mass(),
        final_loss: f("final_loss")?,
        terms: LossTerms { d_x: f("d_x")?, z_bar: f("z_bar")?, e_b2: f("e_b2")?, vz2: f("vz2")?, energy: f("energy")? },
        metrics: Metrics {
            body_contact_frac: f("body_contact_frac")?,
            body_pen_max: f("body_pen_max")?,
            leg_overlap_max: f("leg_overlap_max")?,
            flight_frac: f("flight_frac")?,
            leg_contact_frac,
            leg_normal_force_mean,
        },
        survivor: get::<i64>(row, "survivor")? != 0,
        loss_curve: decode_floats(&get::<String>(row, "loss_curve")?).map_err(|e| format!("column loss_curve: {e}"))?,
        first_grad_raw: arr("first_grad_raw")?,
        first_grad_theta: arr("first_grad_theta")?,
        skipped_updates: get::<i64>(row, "skipped_updates")? as usize,
        seconds: f("seconds")?,
        final_design: get(row, "final_design")?,
        forward_calls: get::<i64>(row, "forward_calls")? as usize,
        gradient_calls: get::<i64>(row, "gradient_calls")? as usize,
        budget_spent: f("budget_spent")?,
        cpu_seconds: f("cpu_seconds")?,
        best_curve: decode_curve(&get::<String>(row, "best_curve")?).map_err(|e| format!("column best_curve: {e}"))?,
    })
}

fn table_names(conn: &Connection, path: &Path) -> Result<Vec<String>, StoreError> {
    let mut stmt = conn.prepare("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name").map_err(|e| classify(path, e))?;
    let names = stmt
        .query_map([], |r| r.get::<_, String>(0))
        .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
        .map_err(|e| classify(path, e))?;
    Ok(names)
}

fn read_info(conn: &Connection, path: &Path) -> Result<StudyInfo, StoreError> {
    let not_store = |detail: String| StoreError::NotAStore { path: path.to_path_buf(), detail };
    let row = conn
        .query_row(
            "SELECT schema_version, config_toml, code_version, shard, trials_planned, created_at FROM studies WHERE id = 1",
            [],
            |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, Option<String>>(3)?,
                    r.get::<_, i64>(4)?,
                    r.get::<_, String>(5)?,
                ))
            },
        )
        .optional()
        .map_err(|e| match classify(path, e) {
            StoreError::Sqlite { detail, .. } => not_store(detail),
            other => other,
        })?;
    let (schema, toml_text, code_version, shard, planned, created_at) =
        row.ok_or_else(|| not_store("its studies table is empty".into()))?;
    let newer = |detail: String| StoreError::Newer {
        path: path.to_path_buf(),
        written_by: crate::number::shown(&one_line(&code_version)).to_string(),
        detail,
    };
    if schema > SCHEMA_VERSION {
        return Err(newer(format!("schema version {schema}, this code reads versions 1 and {SCHEMA_VERSION}")));
    }
    if schema != SCHEMA_VERSION && schema != 1 {
        return Err(not_store(format!("schema version {schema}, this code reads versions 1 and {SCHEMA_VERSION}")));
    }
    let mut config: StudyConfig = toml::from_str(&toml_text).map_err(|e| {
        // A key this code does not know is a newer version's; the parser's message alone (not
        // its quotation of the text, with carets under it) says what else is wrong.
        let message = one_line(e.message());
        match unknown_key(&message) {
            Some(key) => newer(format!("its configuration has the key {key}, which this version does not know")),
            None => not_store(format!("its configuration does not read: {message}")),
        }
    })?;
    // A study made before the league (schema 1) records no price of a gradient: it ran on the
    // scalar engine, where the league first measured 2.24 (a configuration file without one
    // gets today's, `Cost::GRADIENT`).
    if !toml_text.parse::<toml::Table>().is_ok_and(|t| t.contains_key("gradient_cost")) {
        config.trial.gradient_cost = SCALAR_GRADIENT_COST;
    }
    // A configuration out of bounds (written by something else) would overflow or run away later.
    config.validate().map_err(|e| not_store(format!("its configuration is invalid: {e}")))?;
    let shard = match shard {
        Some(s) => Some(s.parse::<Shard>().map_err(|e| not_store(format!("its shard does not read: {e}")))?),
        None => None,
    };
    Ok(StudyInfo { config, code_version, shard, trials_planned: planned as usize, created_at })
}

/// The key of serde's `unknown field `key`, expected ...` (shown short and escaped), if that is
/// the message.
fn unknown_key(message: &str) -> Option<String> {
    let rest = message.strip_prefix("unknown field `")?;
    let key = &rest[..rest.find('`')?];
    Some(format!("'{}'", crate::number::shown(&key.escape_debug().to_string())))
}

/// The price of a loss + gradient in the studies before the league (schema 1), on the scalar
/// engine, in forward passes.
const SCALAR_GRADIENT_COST: f64 = 2.24;

fn read_schema(conn: &Connection, path: &Path) -> Result<i64, StoreError> {
    conn.query_row("SELECT schema_version FROM studies WHERE id = 1", [], |r| r.get(0)).map_err(|e| classify(path, e))
}

/// Version 1 to 2: add the accounting columns, fill them as the version-1 trials ran (Adam or
/// SGD, last iterate, one gradient per loss-curve entry, the curve rebuilt from the loss
/// curve, no CPU time), in one transaction.
fn migrate_v1(conn: &mut Connection, path: &Path, gradient_cost: f64) -> Result<(), StoreError> {
    let tx = conn.transaction().map_err(|e| classify(path, e))?;
    tx.execute_batch(
        "ALTER TABLE trials ADD COLUMN final_design TEXT NOT NULL DEFAULT 'last' CHECK (final_design IN ('last', 'best'));
         ALTER TABLE trials ADD COLUMN forward_calls INTEGER NOT NULL DEFAULT 0;
         ALTER TABLE trials ADD COLUMN gradient_calls INTEGER NOT NULL DEFAULT 0;
         ALTER TABLE trials ADD COLUMN budget_spent REAL;
         ALTER TABLE trials ADD COLUMN best_curve TEXT NOT NULL DEFAULT '[]';
         ALTER TABLE trials ADD COLUMN cpu_seconds REAL;",
    )
    .map_err(|e| classify(path, e))?;
    let rows: Vec<(i64, String)> = {
        let mut stmt = tx.prepare("SELECT rowid, loss_curve FROM trials").map_err(|e| classify(path, e))?;
        let rows = stmt
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(|e| classify(path, e))?;
        rows
    };
    for (rowid, text) in rows {
        let losses = decode_floats(&text).map_err(|detail| StoreError::NotAStore { path: path.to_path_buf(), detail })?;
        tx.execute(
            "UPDATE trials SET gradient_calls = ?1, budget_spent = ?2, best_curve = ?3 WHERE rowid = ?4",
            rusqlite::params![
                losses.len() as i64,
                losses.len() as f64 * gradient_cost,
                encode_curve(&curve_of_losses(&losses, gradient_cost)),
                rowid
            ],
        )
        .map_err(|e| classify(path, e))?;
    }
    tx.execute("UPDATE studies SET schema_version = ?1 WHERE id = 1", [SCHEMA_VERSION]).map_err(|e| classify(path, e))?;
    tx.commit().map_err(|e| classify(path, e))
}

fn describe_shard(shard: Option<Shard>) -> String {
    match shard {
        Some(s) => format!("shard {s}"),
        None => "a whole study (no shard)".to_string(),
    }
}

/// `PRAGMA application_id` of a spheropod store ("SPOD" in ASCII), set when a store is created.
/// A store made before it was introduced has 0 and is recognised by its tables; any other id
/// is another program's file.
pub const APPLICATION_ID: i32 = 0x5350_4F44;

/// The first 16 bytes of every SQLite database file.
const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

/// `path` with `suffix` appended to its file name (`s.sqlite` -> `s.sqlite-wal`).
fn sibling(path: &Path, suffix: &str) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(suffix);
    PathBuf::from(s)
}

/// What is at a store's path, found by reading its first 100 bytes and nothing else.
enum Existing {
    /// No file: a writer creates it.
    Absent,
    /// A file of 0 bytes: a writer makes it a store.
    Empty,
    /// A SQLite database; `wal` if its header says WAL mode, `writable_format` if its file
    /// format's write version is one this SQLite writes (1 or 2; a higher one opens read-only).
    Database { wal: bool, writable_format: bool },
}

/// Look at the file before SQLite does: SQLite would happily make a journal beside anything.
fn sniff(path: &Path, io_error: &dyn Fn(String) -> StoreError) -> Result<Existing, StoreError> {
    use std::io::Read;
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Existing::Absent),
        Err(e) => return Err(io_error(e.to_string())),
    };
    if meta.is_dir() {
        return Err(io_error("it is a directory".into()));
    }
    if !meta.is_file() {
        return Err(StoreError::NotAStore {
            path: path.to_path_buf(),
            detail: "it is not a regular file (a device, FIFO or socket)".into(),
        });
    }
    if meta.len() == 0 {
        return Ok(Existing::Empty);
    }
    let mut header = [0u8; 100];
    let mut file = File::open(path).map_err(|e| io_error(e.to_string()))?;
    let mut got = 0;
    while got < header.len() {
        match file.read(&mut header[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(io_error(e.to_string())),
        }
    }
    if got < header.len() || &header[..16] != SQLITE_MAGIC {
        return Err(StoreError::NotADatabase(path.to_path_buf()));
    }
    // Bytes 18 and 19: the file format's write and read versions (1 rollback journal, 2 WAL);
    // a read version above 2 cannot be read at all.
    if !(1..=2).contains(&header[19]) {
        return Err(StoreError::NotAStore {
            path: path.to_path_buf(),
            detail: format!("its SQLite file format read version is {}", header[19]),
        });
    }
    Ok(Existing::Database { wal: header[18] == 2 && header[19] == 2, writable_format: (1..=2).contains(&header[18]) })
}

/// A `file:` URI for SQLite naming `path`, with `query`. Every byte but unreserved ones and `/`
/// is percent-encoded (SQLite's URI rules are RFC 3986's; this is eight lines, not a crate).
fn file_uri(path: &Path, query: &str) -> String {
    use std::os::unix::ffi::OsStrExt;
    let mut uri = String::from("file:");
    for &b in path.as_os_str().as_bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri.push('?');
    uri.push_str(query);
    uri
}

/// Open an existing database so that nothing in it or beside it is created or changed.
///
/// With no log beside it that holds changes the file lacks (no `-wal`, which a WAL store's last
/// connection removes when it closes, and no hot `-journal`), the file is the whole database and
/// SQLite's `immutable=1` reads it as it is: no locks, no `-wal`, `-shm` or `-journal` files,
/// on a read-only file or mount too. With a log, a study is writing the store (or was killed)
/// and the log is part of it: SQLite's plain read-only mode reads it through the `-shm` that
/// the writer made.
fn open_for_reading(path: &Path, wal: bool) -> rusqlite::Result<Connection> {
    let query = if reads_immutable(path, wal) { "mode=ro&immutable=1" } else { "mode=ro" };
    let flags = OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX | OpenFlags::SQLITE_OPEN_URI;
    let path = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let conn = Connection::open_with_flags(file_uri(&path, query), flags)?;
    conn.busy_timeout(std::time::Duration::from_secs(5))?;
    Ok(conn)
}

/// Whether [`open_for_reading`] reads `path` with `immutable=1`: no `-wal` (for a WAL file) and
/// no hot `-journal` beside it.
fn reads_immutable(path: &Path, wal: bool) -> bool {
    let live_wal = wal && sibling(path, "-wal").exists();
    let hot_journal = std::fs::metadata(sibling(path, "-journal")).map(|m| m.len() > 0).unwrap_or(false);
    !(live_wal || hot_journal)
}

/// The size and modification time of a file, to tell whether it changed under an immutable read.
fn file_state(path: &Path) -> Option<(u64, Option<std::time::SystemTime>)> {
    std::fs::metadata(path).ok().map(|m| (m.len(), m.modified().ok()))
}

/// Check an open database, reading only: spheropod's application id (or none), its tables, the
/// integrity check and its `studies` row. `None`: a database with no tables at all.
fn inspect(conn: &Connection, path: &Path) -> Result<Option<StudyInfo>, StoreError> {
    let app_id: i32 = conn.query_row("PRAGMA application_id", [], |r| r.get(0)).map_err(|e| classify(path, e))?;
    if app_id != 0 && app_id != APPLICATION_ID {
        return Err(StoreError::NotAStore {
            path: path.to_path_buf(),
            detail: format!("its application id is {app_id:#010x}, another program's"),
        });
    }
    let names = table_names(conn, path)?;
    let ours = names.iter().any(|n| n == "studies") && names.iter().any(|n| n == "trials");
    if names.is_empty() {
        return Ok(None);
    }
    if !ours {
        return Err(StoreError::NotAStore { path: path.to_path_buf(), detail: format!("it holds other tables: {}", names.join(", ")) });
    }
    let check: String = conn.query_row("PRAGMA quick_check", [], |r| r.get(0)).map_err(|e| classify(path, e))?;
    if check != "ok" {
        return Err(StoreError::Corrupt { path: path.to_path_buf(), detail: one_line(&check) });
    }
    read_info(conn, path).map(Some)
}

/// A reader's view of an error: what failed is reading, never writing.
fn as_read_error(e: StoreError) -> StoreError {
    match e {
        StoreError::Unwritable { path, detail } => StoreError::Unreadable { path, detail },
        StoreError::Locked(path) => StoreError::Unreadable { path, detail: "SQLite kept it locked for 5 s".into() },
        other => other,
    }
}

/// The file a path names, with every symbolic link resolved: the existing file, or (for a store
/// yet to be created) its canonical directory and name. Locks are keyed by it.
fn canonical_target(path: &Path) -> Result<PathBuf, String> {
    match path.canonicalize() {
        Ok(p) => Ok(p),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if path.symlink_metadata().is_ok() {
                return Err("it is a symbolic link to a missing file".into());
            }
            let name = path.file_name().ok_or_else(|| "it names no file".to_string())?;
            let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
            let parent = parent.canonicalize().map_err(|e| format!("cannot resolve {}: {e}", parent.display()))?;
            Ok(parent.join(name))
        }
        Err(e) => Err(format!("cannot resolve it: {e}")),
    }
}

/// How long a writer waits for a lock that is held before it reports the store as in use.
///
/// Both of a writer's locks (the lock file's and the one on the store, `lock_inode`) belong to
/// an open file description, and a child process shares its parent's descriptions from `fork`
/// until `exec` closes them (they are all close-on-exec). A lock its owner has just closed is
/// therefore still held for that moment if another thread of the process is starting a
/// program, as a test harness or Python's `subprocess` does: a writer that closes a store and
/// opens it again would be told another study holds it. No flag keeps a descriptor out of a
/// child (`O_CLOEXEC` acts only at `exec`), and a per-process POSIX lock would not keep out a
/// second writer of the same process, so the writer waits instead, in steps that double from
/// 1 ms. A real second study holds its locks for as long as it runs, and is refused after this.
const LOCK_WAIT: std::time::Duration = std::time::Duration::from_millis(1000);

/// Call `try_once` until it does not report the lock as held (`Err(None)`) or [`LOCK_WAIT`] has
/// passed, sleeping 1, 2, 4, … ms in between.
fn waiting_for_lock<T>(mut try_once: impl FnMut() -> Result<T, Option<String>>) -> Result<T, Option<String>> {
    let start = std::time::Instant::now();
    let mut pause = std::time::Duration::from_millis(1);
    loop {
        match try_once() {
            Err(None) if start.elapsed() < LOCK_WAIT => {
                std::thread::sleep(pause.min(LOCK_WAIT.saturating_sub(start.elapsed())));
                pause *= 2;
            }
            result => return result,
        }
    }
}

/// Take the exclusive OS lock on `lock_name`, creating the file if needed; returns the held
/// file and whether this call created it. `Err(None)`: another process holds it (still, after
/// [`LOCK_WAIT`]); `Err(Some(_))`: the reason it could not be taken.
fn take_lock(lock_name: &Path) -> Result<(File, bool), Option<String>> {
    waiting_for_lock(|| try_take_lock(lock_name))
}

/// One try of [`take_lock`]. After locking, the path must still name the locked file (a refused
/// writer removes a lock file it created); otherwise the lock protects nothing and this tries
/// again.
fn try_take_lock(lock_name: &Path) -> Result<(File, bool), Option<String>> {
    use std::os::unix::fs::MetadataExt;
    let io = |e: std::io::Error| Some(format!("cannot create or lock its lock file {}: {e}", lock_name.display()));
    for _ in 0..100 {
        let (file, created) = match OpenOptions::new().write(true).create_new(true).open(lock_name) {
            Ok(f) => (f, true),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => match OpenOptions::new().write(true).open(lock_name) {
                Ok(f) => (f, false),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(io(e)),
            },
            Err(e) => return Err(io(e)),
        };
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => return Err(None),
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        let held = file.metadata().map_err(io)?;
        match std::fs::metadata(lock_name) {
            Ok(now) if now.dev() == held.dev() && now.ino() == held.ino() => return Ok((file, created)),
            _ => continue,
        }
    }
    Err(Some(format!("its lock file {} keeps being replaced", lock_name.display())))
}

/// The byte of the store file that writers lock: far past SQLite's own lock bytes (which start
/// at 1 GiB) and past any real file's end, so it never meets SQLite's locks.
const INODE_LOCK_OFFSET: i64 = 0x7000_0000_0000_0000;

/// Take an open-file-description write lock (`F_OFD_SETLK`) on one byte of the store file, at
/// [`INODE_LOCK_OFFSET`]. It belongs to the file, not to a name, so every hard link of the store
/// meets it; being an OFD lock, SQLite closing its own descriptors does not release it, and
/// being a byte-range lock it works over NFS like SQLite's. `Err(None)`: another writer holds it
/// (still, after [`LOCK_WAIT`]).
fn lock_inode(real: &Path) -> Result<File, Option<String>> {
    let file = OpenOptions::new().read(true).write(true).open(real).map_err(|e| Some(format!("cannot lock it: {e}")))?;
    waiting_for_lock(|| lock_byte(&file))?;
    Ok(file)
}

/// One try of [`lock_inode`]'s lock on `file`.
fn lock_byte(file: &File) -> Result<(), Option<String>> {
    use std::os::fd::AsRawFd;
    // SAFETY: a zeroed `flock` is a valid value of this plain C struct; its fields are set below.
    let mut lock: libc::flock = unsafe { std::mem::zeroed() };
    lock.l_type = libc::F_WRLCK as libc::c_short;
    lock.l_whence = libc::SEEK_SET as libc::c_short;
    lock.l_start = INODE_LOCK_OFFSET;
    lock.l_len = 1;
    // SAFETY: `file` is an open descriptor and `lock` a valid flock for F_OFD_SETLK.
    if unsafe { libc::fcntl(file.as_raw_fd(), libc::F_OFD_SETLK, &lock) } == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EAGAIN) | Some(libc::EACCES) => Err(None),
        _ => Err(Some(format!("cannot lock it: {e}"))),
    }
}

impl Store {
    /// Open an existing store for reading. Takes no lock: it may be read while a study writes it.
    /// Nothing is created beside the store or written to it, so it reads on a read-only file or
    /// mount and leaves no files of this user's behind (see `open_for_reading`).
    pub fn open_read_only(path: impl AsRef<Path>) -> Result<Store, StoreError> {
        let path = path.as_ref().to_path_buf();
        let unreadable = |detail: String| StoreError::Unreadable { path: path.clone(), detail };
        match sniff(&path, &unreadable)? {
            Existing::Absent => Err(StoreError::Missing(path)),
            Existing::Empty => Err(StoreError::Incomplete { path, detail: "the file is empty".into() }),
            Existing::Database { wal, .. } => {
                let immutable_state = if reads_immutable(&path, wal) { file_state(&path) } else { None };
                let conn = open_for_reading(&path, wal).map_err(|e| as_read_error(classify(&path, e)))?;
                match inspect(&conn, &path).map_err(as_read_error)? {
                    Some(info) => {
                        let schema = read_schema(&conn, &path).map_err(as_read_error)?;
                        Ok(Store { conn, path, info, schema, _lock: None, _inode_lock: None, immutable_state })
                    }
                    None => Err(StoreError::Incomplete { path, detail: "no studies and trials tables yet".into() }),
                }
            }
        }
    }

    /// Open a store to run `config` (or the given shard of it) into: create it if it does not
    /// exist (and its directory), take its exclusive lock, and check that an existing store
    /// holds the same configuration and shard. Nothing is written to an existing store here.
    pub fn open_for_study(path: impl AsRef<Path>, config: &StudyConfig, shard: Option<Shard>) -> Result<Store, StoreError> {
        let planned = match shard {
            Some(s) => s.select(config.trials()).len(),
            None => config.trial_count(),
        };
        Self::open_writable(path.as_ref(), config, shard, &code_version(), planned)
    }

    /// An existing store's `studies` row if it may take `config` and `shard`, `None` if there is
    /// no store yet (no file, an empty file or a database without tables); read-only, so that
    /// a refused file keeps every byte and gets nothing beside it.
    fn check_existing(path: &Path, real: &Path, config: &StudyConfig, shard: Option<Shard>) -> Result<Option<StudyInfo>, StoreError> {
        let unwritable = |detail: String| StoreError::Unwritable { path: path.to_path_buf(), detail };
        let wal = match sniff(real, &unwritable)? {
            Existing::Absent | Existing::Empty => return Ok(None),
            Existing::Database { writable_format: false, .. } => {
                return Err(unwritable("its SQLite file format's write version is newer than this SQLite writes".into()))
            }
            Existing::Database { wal, .. } => wal,
        };
        // Writing needs the file and its directory (for the -wal and -shm logs) writable: find
        // out now, before the lock file is made, rather than from a failed write after it.
        let access = |p: &Path, mode: libc::c_int| -> std::io::Result<()> {
            use std::os::unix::ffi::OsStrExt;
            let c = std::ffi::CString::new(p.as_os_str().as_bytes()).map_err(std::io::Error::other)?;
            // SAFETY: `c` is a valid NUL-terminated path; access(2) only reads it.
            if unsafe { libc::access(c.as_ptr(), mode) } == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        };
        access(real, libc::R_OK | libc::W_OK).map_err(|e| unwritable(format!("cannot write it: {e}")))?;
        let dir = real.parent().unwrap_or(Path::new("/"));
        access(dir, libc::W_OK | libc::X_OK).map_err(|e| unwritable(format!("cannot write its directory {}: {e}", dir.display())))?;
        let conn = open_for_reading(real, wal).map_err(|e| classify(path, e))?;
        let Some(info) = inspect(&conn, path)? else { return Ok(None) };
        if let Some((field, stored, requested)) = info.config.first_difference(config) {
            return Err(StoreError::ConfigMismatch { path: path.to_path_buf(), field, stored, requested });
        }
        if info.shard != shard {
            return Err(StoreError::ShardMismatch {
                path: path.to_path_buf(),
                stored: describe_shard(info.shard),
                requested: describe_shard(shard),
            });
        }
        Ok(Some(info))
    }

    fn open_writable(path: &Path, config: &StudyConfig, shard: Option<Shard>, code: &str, planned: usize) -> Result<Store, StoreError> {
        let path = path.to_path_buf();
        let unwritable = |detail: String| StoreError::Unwritable { path: path.clone(), detail };
        if path.is_dir() {
            return Err(unwritable("it is a directory".into()));
        }
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| unwritable(format!("cannot create {}: {e}", parent.display())))?;
        }
        // Every name of the store (a symlink, `./x`, an absolute path) resolves to one file, and
        // the lock and SQLite both use that file's canonical path.
        let real = canonical_target(&path).map_err(unwritable)?;
        // Check first, reading only and before any lock file exists, so that a refused file is
        // left exactly as it was; then again under the lock, since another study may have
        // created the store in between.
        Self::check_existing(&path, &real, config, shard)?;
        let lock_name = sibling(&real, ".lock");
        let (lock, created) = match take_lock(&lock_name) {
            Ok(taken) => taken,
            Err(None) => return Err(StoreError::Locked(path)),
            Err(Some(detail)) => return Err(unwritable(detail)),
        };
        match Self::open_locked(&path, &real, config, shard, code, planned) {
            Ok((conn, info, inode)) => {
                Ok(Store { conn, path, info, schema: SCHEMA_VERSION, _lock: Some(lock), _inode_lock: Some(inode), immutable_state: None })
            }
            Err(e) => {
                // Refused after all (SQLite found more than the read-only check could): leave
                // no lock file that was not there before. It is removed while still held, so
                // no other writer holds it; `take_lock` makes a writer that opened it before
                // the removal try again.
                if created {
                    let _ = std::fs::remove_file(&lock_name);
                }
                drop(lock);
                Err(e)
            }
        }
    }

    /// The part of [`Store::open_writable`] done under the lock: check again, open for writing,
    /// switch to WAL and create the tables of a new store.
    fn open_locked(
        path: &Path,
        real: &Path,
        config: &StudyConfig,
        shard: Option<Shard>,
        code: &str,
        planned: usize,
    ) -> Result<(Connection, StudyInfo, File), StoreError> {
        let path = path.to_path_buf();
        let unwritable = |detail: String| StoreError::Unwritable { path: path.clone(), detail };
        let existing = Self::check_existing(&path, real, config, shard)?;
        // No SQLITE_OPEN_URI: the canonical path is absolute, so it is never read as a URI.
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_CREATE | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        let mut conn = Connection::open_with_flags(real, flags).map_err(|e| classify(&path, e))?;
        // The file exists now: lock it too, which keeps out a writer that names it by another
        // hard link (whose lock file would be another).
        let inode = match lock_inode(real) {
            Ok(f) => f,
            Err(None) => return Err(StoreError::Locked(path)),
            Err(Some(detail)) => return Err(unwritable(detail)),
        };
        // Another study is kept out by the lock file above; SQLite's own locks are only ever held
        // briefly by readers (sqlite3, pandas, `spheropod report`), so wait for them rather than fail.
        conn.busy_timeout(std::time::Duration::from_secs(5)).map_err(|e| classify(&path, e))?;
        // WAL before anything is written, so that readers never block the study's writes; the
        // store has passed every check by now.
        let mode: String = conn.query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0)).map_err(|e| classify(&path, e))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(unwritable(format!("cannot switch it to WAL mode (got {mode})")));
        }
        let info = if let Some(info) = existing {
            // A version-1 store that passed every check is brought to this schema, in one
            // transaction, before the study adds to it.
            if read_schema(&conn, &path)? == 1 {
                migrate_v1(&mut conn, &path, info.config.trial.gradient_cost)?;
            }
            info
        } else {
            let info = StudyInfo {
                config: config.clone(),
                code_version: code.to_string(),
                shard,
                trials_planned: planned,
                created_at: String::new(),
            };
            let tx = conn.transaction().map_err(|e| classify(&path, e))?;
            tx.execute_batch(CREATE).map_err(|e| classify(&path, e))?;
            tx.pragma_update(None, "application_id", APPLICATION_ID).map_err(|e| classify(&path, e))?;
            tx.execute(
                "INSERT INTO studies (id, schema_version, config_toml, config_json, code_version, shard, trials_planned, created_at)
                 VALUES (1, ?1, ?2, ?3, ?4, ?5, ?6, strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))",
                rusqlite::params![
                    SCHEMA_VERSION,
                    config.to_toml(),
                    serde_json::to_string(config).expect("config serialises"),
                    code,
                    shard.map(|s| s.to_string()),
                    planned as i64
                ],
            )
            .map_err(|e| classify(&path, e))?;
            tx.commit().map_err(|e| classify(&path, e))?;
            read_info(&conn, &path).unwrap_or(info)
        };
        conn.pragma_update(None, "synchronous", "NORMAL").map_err(|e| classify(&path, e))?;
        Ok((conn, info, inode))
    }

    /// The store's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The `studies` row.
    pub fn info(&self) -> &StudyInfo {
        &self.info
    }

    /// The study's configuration, survivor thresholds included.
    pub fn config(&self) -> &StudyConfig {
        &self.info.config
    }

    /// The code version that created the store.
    pub fn code_version(&self) -> &str {
        &self.info.code_version
    }

    /// The shard the store holds (`None`: a whole study).
    pub fn shard(&self) -> Option<Shard> {
        self.info.shard
    }

    /// Every finished trial, ordered by gravity, environment, force cap and seed.
    pub fn records(&self) -> Result<Vec<TrialRecord>, StoreError> {
        let select = if self.schema == 1 {
            // A version-1 store read as it is: its trials were Adam or SGD, last iterate.
            "SELECT *, 'last' AS final_design, 0 AS forward_calls, json_array_length(loss_curve) AS gradient_calls,
                    NULL AS budget_spent, '[]' AS best_curve, NULL AS cpu_seconds FROM trials"
        } else {
            "SELECT * FROM trials"
        };
        let sql = format!("{select} ORDER BY gravity, environment, force_cap, seed");
        self.reread(|conn| {
            let mut stmt = conn.prepare(&sql).map_err(|e| classify(&self.path, e))?;
            let mut rows = stmt.query([]).map_err(|e| classify(&self.path, e))?;
            let mut out = Vec::new();
            while let Some(row) = rows.next().map_err(|e| classify(&self.path, e))? {
                let mut r = record_of(row).map_err(|detail| StoreError::NotAStore { path: self.path.clone(), detail })?;
                // Every trial of a store shares its configuration's world, recorded there.
                r.total_mass = self.info.config.trial.total_mass;
                if self.schema == 1 {
                    let cost = self.info.config.trial.gradient_cost;
                    r.budget_spent = r.gradient_calls as f64 * cost;
                    r.best_curve = curve_of_losses(&r.loss_curve, cost);
                }
                out.push(r);
            }
            Ok(out)
        })
    }

    /// Run a read. A reader that opened the file with `immutable=1` (no study had it open)
    /// takes no lock, so a study that started meanwhile and checkpointed into the file could
    /// have changed pages under it: if the file's size or time moved, the read is done again
    /// through SQLite's plain read-only mode, which sees the study's log and locks.
    fn reread<T>(&self, read: impl Fn(&Connection) -> Result<T, StoreError>) -> Result<T, StoreError> {
        let first = read(&self.conn);
        match self.immutable_state {
            Some(then) if file_state(&self.path) != Some(then) => {
                let conn = open_for_reading(&self.path, true).map_err(|e| as_read_error(classify(&self.path, e)))?;
                read(&conn).map_err(as_read_error)
            }
            _ if self._lock.is_none() => first.map_err(as_read_error),
            _ => first,
        }
    }

    /// The survivor verdict's reasons of every trial (empty for survivors), by key.
    pub fn survivor_reasons(&self) -> Result<HashMap<TrialKey, Vec<String>>, StoreError> {
        let mut stmt =
            self.conn.prepare("SELECT environment, force_cap, seed, survivor_reasons FROM trials").map_err(|e| classify(&self.path, e))?;
        let rows = stmt
            .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, f64>(1)?, r.get::<_, i64>(2)?, r.get::<_, String>(3)?)))
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(|e| classify(&self.path, e))?;
        Ok(rows
            .into_iter()
            .map(|(e, a, s, text)| (TrialKey::new(&e, a, s as u64), serde_json::from_str(&text).unwrap_or_default()))
            .collect())
    }

    /// The keys of the finished trials.
    pub fn finished_keys(&self) -> Result<HashSet<TrialKey>, StoreError> {
        let mut stmt = self.conn.prepare("SELECT environment, force_cap, seed FROM trials").map_err(|e| classify(&self.path, e))?;
        let keys = stmt
            .query_map([], |r| Ok(TrialKey::new(&r.get::<_, String>(0)?, r.get::<_, f64>(1)?, r.get::<_, i64>(2)? as u64)))
            .and_then(|rows| rows.collect::<Result<HashSet<_>, _>>())
            .map_err(|e| classify(&self.path, e))?;
        Ok(keys)
    }

    /// Counts of done, failed and surviving trials.
    pub fn summary(&self) -> Result<Summary, StoreError> {
        self.conn
            .query_row(
                "SELECT COALESCE(SUM(status = 'done'), 0), COALESCE(SUM(status = 'failed'), 0), COALESCE(SUM(survivor), 0) FROM trials",
                [],
                |r| {
                    Ok(Summary {
                        done: r.get::<_, i64>(0)? as usize,
                        failed: r.get::<_, i64>(1)? as usize,
                        survivors: r.get::<_, i64>(2)? as usize,
                    })
                },
            )
            .map_err(|e| classify(&self.path, e))
    }

    /// Store one finished trial, in one transaction. A trial already present is an error
    /// (the row is never overwritten).
    pub fn insert(&mut self, record: &TrialRecord) -> Result<(), StoreError> {
        let values = row_values(record, &self.info.config, &code_version());
        let columns = all_trial_columns().join(", ");
        let n = TRIAL_COLUMNS.len();
        let marks = (1..n).map(|i| format!("?{i}")).collect::<Vec<_>>().join(", ");
        let sql = format!("INSERT INTO trials ({columns}) VALUES ({marks}, strftime('%Y-%m-%dT%H:%M:%fZ', 'now'), ?{n})");
        let path = self.path.clone();
        let tx = self.conn.transaction().map_err(|e| classify(&path, e))?;
        tx.execute(&sql, params_from_iter(values)).map_err(|e| classify(&path, e))?;
        tx.commit().map_err(|e| classify(&path, e))
    }

    /// Copy every change in the `-wal` log into the store file and empty the log
    /// (`PRAGMA wal_checkpoint(TRUNCATE)`), waiting up to the busy timeout for readers in the
    /// middle of a read. Returns whether the log was emptied: `false` if a reader kept reading
    /// older pages all along (the rows are then still safe in the log, and the next checkpoint
    /// moves them). A study calls it when it ends, a merge before its output is renamed into place.
    pub fn checkpoint(&self) -> Result<bool, StoreError> {
        let busy: i64 = self.conn.query_row("PRAGMA wal_checkpoint(TRUNCATE)", [], |r| r.get(0)).map_err(|e| classify(&self.path, e))?;
        Ok(busy == 0)
    }

    /// Every row of `trials` as SQL values in [`TRIAL_COLUMNS`] order, by key.
    fn raw_rows(&self) -> Result<Vec<(TrialKey, Vec<SqlValue>)>, StoreError> {
        if self.schema != SCHEMA_VERSION {
            return Err(StoreError::NotAStore {
                path: self.path.clone(),
                detail: format!(
                    "schema version {}; run `spheropod study` on it once with its configuration to migrate it to version {SCHEMA_VERSION}",
                    self.schema
                ),
            });
        }
        self.reread(|conn| self.raw_rows_from(conn))
    }

    fn raw_rows_from(&self, conn: &Connection) -> Result<Vec<(TrialKey, Vec<SqlValue>)>, StoreError> {
        let columns = all_trial_columns();
        let sql = format!("SELECT {} FROM trials ORDER BY environment, force_cap, seed", columns.join(", "));
        let mut stmt = conn.prepare(&sql).map_err(|e| classify(&self.path, e))?;
        let rows = stmt
            .query_map([], |r| {
                let key = TrialKey::new(&r.get::<_, String>(0)?, r.get::<_, f64>(2)?, r.get::<_, i64>(3)? as u64);
                let values = (0..columns.len()).map(|i| r.get::<_, SqlValue>(i)).collect::<Result<Vec<_>, _>>()?;
                Ok((key, values))
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(|e| classify(&self.path, e))?;
        Ok(rows)
    }
}

/// What a merge did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MergeSummary {
    /// Rows copied into the output.
    pub copied: usize,
    /// Rows the output holds now.
    pub total: usize,
    /// Trials the configuration has in all.
    pub planned: usize,
}

/// Combine stores `inputs` (typically the shards of one study) into `out`, creating it if
/// needed. Refused, with nothing written, if the inputs' configurations differ (from each
/// other or from an existing `out`), or if any trial is present twice. All rows are copied
/// verbatim in one transaction, and the output is checkpointed (its file alone holds them).
/// A new output is built beside it under a temporary name and renamed into place when
/// complete, so that a merge killed at any moment leaves it absent or complete.
pub fn merge(out: &Path, inputs: &[PathBuf]) -> Result<MergeSummary, StoreError> {
    let first_path = inputs.first().ok_or_else(|| StoreError::Sqlite { path: out.to_path_buf(), detail: "no stores to merge".into() })?;
    let mut stores = Vec::with_capacity(inputs.len());
    for p in inputs {
        if out.exists() && p.exists() && same_file(out, p) {
            return Err(StoreError::Unwritable { path: out.to_path_buf(), detail: "it is also one of the inputs".into() });
        }
        stores.push(Store::open_read_only(p)?);
    }
    let config = stores[0].config().clone();
    for s in &stores[1..] {
        if let Some((field, first_value, second_value)) = config.first_difference(s.config()) {
            return Err(StoreError::ConfigsDiffer {
                first: first_path.clone(),
                second: s.path().to_path_buf(),
                field,
                first_value,
                second_value,
            });
        }
    }
    let mut owner: HashMap<TrialKey, PathBuf> = HashMap::new();
    let mut rows = Vec::new();
    for s in &stores {
        for (key, values) in s.raw_rows()? {
            if let Some(first) = owner.get(&key) {
                return Err(StoreError::Duplicate { trial: key.to_string(), first: first.clone(), second: s.path().to_path_buf() });
            }
            owner.insert(key, s.path().to_path_buf());
            rows.push(values);
        }
    }
    let mut versions: Vec<String> = stores.iter().map(|s| s.code_version().to_string()).collect();
    versions.dedup();
    let code = versions.join("; ");
    if out.symlink_metadata().is_ok() {
        // Into an existing store: its rows stay, the new ones come in one transaction.
        let mut target = Store::open_writable(out, &config, None, &code, config.trial_count())?;
        for key in target.finished_keys()? {
            if let Some(input) = owner.get(&key) {
                return Err(StoreError::Duplicate { trial: key.to_string(), first: out.to_path_buf(), second: input.clone() });
            }
        }
        insert_rows(&mut target, out, &rows)?;
        target.checkpoint()?;
        let total = target.finished_keys()?.len();
        return Ok(MergeSummary { copied: rows.len(), total, planned: config.trial_count() });
    }
    merge_into_new(out, &config, &code, &rows)?;
    Ok(MergeSummary { copied: rows.len(), total: rows.len(), planned: config.trial_count() })
}

/// Copy `rows` into `target` (named `out` in errors) in one transaction.
fn insert_rows(target: &mut Store, out: &Path, rows: &[Vec<SqlValue>]) -> Result<(), StoreError> {
    let all = all_trial_columns();
    let columns = all.join(", ");
    let marks = (1..=all.len()).map(|i| format!("?{i}")).collect::<Vec<_>>().join(", ");
    let sql = format!("INSERT INTO trials ({columns}) VALUES ({marks})");
    let tx = target.conn.transaction().map_err(|e| classify(out, e))?;
    {
        let mut stmt = tx.prepare(&sql).map_err(|e| classify(out, e))?;
        for values in rows {
            stmt.execute(params_from_iter(values.iter())).map_err(|e| classify(out, e))?;
        }
    }
    tx.commit().map_err(|e| classify(out, e))
}

/// The temporary name a merge builds a new output under: beside it (same directory, so the
/// rename is atomic), hidden, `.<name>.merging`.
fn merging_name(real_out: &Path) -> PathBuf {
    let name = real_out.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    real_out.with_file_name(format!(".{name}.merging"))
}

/// A merge into a store that does not exist yet: built under [`merging_name`] while holding
/// the output's lock (so no study creates it meanwhile, and no other merge uses the same
/// temporary name), checkpointed, closed, and renamed into place only when complete; a merge
/// killed at any moment leaves the output absent (and the temporary file, which the next merge
/// into it removes) or complete.
fn merge_into_new(out: &Path, config: &StudyConfig, code: &str, rows: &[Vec<SqlValue>]) -> Result<(), StoreError> {
    let unwritable = |detail: String| StoreError::Unwritable { path: out.to_path_buf(), detail };
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| unwritable(format!("cannot create {}: {e}", parent.display())))?;
    }
    let real = canonical_target(out).map_err(unwritable)?;
    let (_lock, _) = match take_lock(&sibling(&real, ".lock")) {
        Ok(taken) => taken,
        Err(None) => return Err(StoreError::Locked(out.to_path_buf())),
        Err(Some(detail)) => return Err(unwritable(detail)),
    };
    if real.symlink_metadata().is_ok() {
        return Err(unwritable("it was created by another program during the merge".into()));
    }
    let temp = merging_name(&real);
    let remove_temp = || {
        for suffix in ["", "-wal", "-shm", "-journal", ".lock"] {
            let _ = std::fs::remove_file(sibling(&temp, suffix));
        }
    };
    // What a killed merge into this output left.
    remove_temp();
    let built = (|| -> Result<(), StoreError> {
        let mut target = Store::open_writable(&temp, config, None, code, config.trial_count())?;
        insert_rows(&mut target, out, rows)?;
        if !target.checkpoint()? {
            return Err(unwritable("cannot move its rows out of the -wal log: a reader holds the temporary store".into()));
        }
        drop(target);
        // Its own connection closed, SQLite removed the emptied log; no log may follow the rename.
        if sibling(&temp, "-wal").exists() {
            return Err(unwritable("its -wal log outlived the merge".into()));
        }
        std::fs::rename(&temp, &real).map_err(|e| unwritable(format!("cannot rename {} into place: {e}", temp.display())))?;
        if let Some(dir) = real.parent() {
            // The rename itself on disk (a failure here leaves a complete output all the same).
            let _ = File::open(dir).and_then(|d| d.sync_all());
        }
        Ok(())
    })();
    remove_temp();
    built
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::design::PARAM_NAMES;

    #[test]
    fn floats_round_trip_exactly() {
        let xs = [0.1, -0.0, 1e-300, 5e-324, 1.7976931348623157e308, -2.5, 1.0 / 3.0, f64::NAN];
        let back = decode_floats(&encode_floats(&xs)).unwrap();
        for (a, b) in xs.iter().zip(&back) {
            if a.is_nan() {
                assert!(b.is_nan());
            } else {
                assert_eq!(a.to_bits(), b.to_bits());
            }
        }
        let v: serde_json::Value = serde_json::from_str(&encode_floats(&xs)).unwrap();
        assert_eq!(v.as_array().unwrap().len(), xs.len(), "valid JSON");
        assert_eq!(decode_floats("[]").unwrap(), Vec::<f64>::new());
    }

    /// The columns of a table as docs/STORE.md documents them: every backticked name in the
    /// first cell of each row of the first table after the heading "### `table`", with the
    /// row's type.
    fn documented_columns(doc: &str, table: &str) -> Vec<(String, String)> {
        let heading = format!("### `{table}`");
        let start = doc.find(&heading).unwrap_or_else(|| panic!("docs/STORE.md has no heading {heading}"));
        let rows = doc[start..].lines().skip(1).skip_while(|l| !l.starts_with('|')).take_while(|l| l.starts_with('|')).skip(2); // the header and its rule
        let mut out = Vec::new();
        for row in rows {
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            let (names, kind) = (cells[1], cells[2]);
            for name in names.split('`').skip(1).step_by(2) {
                out.push((name.to_string(), kind.to_string()));
            }
        }
        out
    }

    #[test]
    fn store_md_documents_every_column_and_only_them() {
        let doc = include_str!("../../docs/STORE.md");
        let conn = Connection::open_in_memory().unwrap();
        conn.execute_batch(CREATE).unwrap();
        for table in ["studies", "trials"] {
            let mut stmt = conn.prepare(&format!("SELECT name, type FROM pragma_table_info('{table}')")).unwrap();
            let code: Vec<(String, String)> =
                stmt.query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, String>(1)?))).unwrap().map(Result::unwrap).collect();
            let documented = documented_columns(doc, table);
            for (name, kind) in &code {
                let found = documented.iter().find(|(n, _)| n == name);
                assert!(found.is_some(), "docs/STORE.md does not document column {table}.{name}");
                assert_eq!(&found.unwrap().1, kind, "docs/STORE.md gives {table}.{name} another type");
            }
            for (name, _) in &documented {
                assert!(code.iter().any(|(n, _)| n == name), "docs/STORE.md documents {table}.{name}, which the schema does not have");
            }
            let order: Vec<&str> = documented.iter().map(|(n, _)| n.as_str()).collect();
            let code_order: Vec<&str> = code.iter().map(|(n, _)| n.as_str()).collect();
            assert_eq!(order, code_order, "docs/STORE.md lists {table}'s columns in another order");
        }
        // The code's own list is the schema's (see columns_match_the_schema).
        assert_eq!(documented_columns(doc, "trials").into_iter().map(|(n, _)| n).collect::<Vec<_>>(), all_trial_columns());
    }

    #[test]
    fn columns_match_the_schema() {
        let conn = Connection::open_in_memory().unwrap();
        conn.execute_batch(CREATE).unwrap();
        let stmt = conn.prepare("SELECT * FROM trials").unwrap();
        let names: Vec<String> = stmt.column_names().map(String::from).collect();
        assert_eq!(names, all_trial_columns());
        for (j, name) in PARAM_NAMES.iter().enumerate() {
            assert_eq!(TRIAL_COLUMNS[23 + j], *name);
        }
    }

    #[test]
    fn a_record_round_trips_and_keys_are_unique() {
        use crate::optimize::{run_trial, Unobserved};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub").join("s.sqlite");
        let config = StudyConfig {
            trial: crate::optimize::TrialSettings { iters: 2, steps: 20, ..StudyConfig::default().trial },
            ..StudyConfig::default()
        };
        let trial = &config.trials()[5];
        let record = run_trial(trial, &config.trial_settings(), &mut Unobserved).unwrap();
        {
            let mut store = Store::open_for_study(&path, &config, None).unwrap();
            assert!(matches!(Store::open_for_study(&path, &config, None), Err(StoreError::Locked(_))));
            store.insert(&record).unwrap();
            assert!(store.insert(&record).is_err(), "a finished row is never overwritten");
        }
        let store = Store::open_read_only(&path).unwrap();
        assert_eq!(store.records().unwrap(), vec![record.clone()]);
        assert_eq!(store.config(), &config);
        assert_eq!(store.summary().unwrap().done, 1);
        let other = StudyConfig { trial: crate::optimize::TrialSettings { iters: 3, ..config.clone().trial }, ..config.clone() };
        let e = Store::open_for_study(&path, &other, None).err().unwrap().to_string();
        assert!(e.contains("iters is 2 there but 3 here"), "{e}");
    }

    #[test]
    fn a_configuration_stored_without_a_gradient_cost_is_priced_as_before_the_league() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.sqlite");
        drop(Store::open_for_study(&path, &StudyConfig::default(), None).unwrap());
        assert_eq!(Store::open_read_only(&path).unwrap().config().trial.gradient_cost, crate::optimize::Cost::GRADIENT);
        {
            let c = Connection::open(&path).unwrap();
            c.execute("UPDATE studies SET config_toml = replace(config_toml, 'gradient_cost = 4.5', '')", []).unwrap();
        }
        assert_eq!(Store::open_read_only(&path).unwrap().config().trial.gradient_cost, SCALAR_GRADIENT_COST);
    }
}
