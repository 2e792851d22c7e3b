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
//! Writers take an exclusive lock on `<store>.lock` (an OS file lock, released when the
//! process dies, even by SIGKILL), so two studies never write one store; readers
//! ([`Store::open_read_only`]) need no lock and may read while a study runs.

use crate::model::constants::{N_LEGS, N_SPHERES, TOTAL_MASS};
use crate::model::design::{theta_of, N_PARAMS};
use crate::sim::{LossTerms, Metrics};
use crate::study::config::{Shard, StudyConfig};
use crate::study::record::{TrialRecord, TrialStatus};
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
    "environment", "gravity", "force_cap", "seed", "optimizer", "iters", "steps", "status", "failure",
    "final_loss", "d_x", "z_bar", "e_b2", "vz2", "energy", "survivor", "survivor_reasons",
    "body_mass_fraction", "masses", "initial_raw", "initial_theta", "design_raw", "design_theta",
    "r_FL", "r_FR", "r_BL", "r_BR", "r_b", "s_x", "s_y", "A", "phi_FR", "phi_BL", "phi_BR",
    "body_contact_frac", "body_pen_max", "leg_overlap_max", "flight_frac", "leg_contact_frac",
    "leg_normal_force_mean", "loss_curve", "first_grad_raw", "first_grad_theta", "skipped_updates",
    "final_design", "forward_calls", "gradient_calls", "budget_spent", "best_curve",
    "seconds", "code_version", "finished_at",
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
pub fn encode_curve(curve: &[(f64, f64)]) -> String {
    let pairs: Vec<String> = curve.iter().map(|&(a, b)| encode_floats(&[a, b])).collect();
    format!("[{}]", pairs.join(","))
}

/// Read a curve written by [`encode_curve`].
pub fn decode_curve(text: &str) -> Result<Vec<(f64, f64)>, String> {
    let v: Vec<Vec<Option<f64>>> = serde_json::from_str(text).map_err(|e| format!("not a curve: {e}"))?;
    v.into_iter()
        .map(|p| match p.as_slice() {
            [a, b] => Ok((a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN))),
            _ => Err("a curve point is not a pair".to_string()),
        })
        .collect()
}

/// The best-so-far curve of a descent's loss curve (one gradient of `cost` per iteration).
pub fn curve_of_losses(losses: &[f64], gradient_cost: f64) -> Vec<(f64, f64)> {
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

/// Why a store cannot be used. Every message is one line and names the file.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The store does not exist (reading).
    #[error("{0}: no such store")]
    Missing(PathBuf),
    /// Another study holds the store's lock.
    #[error("{0} is in use by another study (its lock file {0}.lock is held); wait for it to finish or use another --db")]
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
    /// The store cannot be created or written.
    #[error("cannot write the store {path}: {detail}")]
    Unwritable {
        /// The store.
        path: PathBuf,
        /// The operating system's or SQLite's reason.
        detail: String,
    },
    /// The store holds a study of another configuration.
    #[error("{path} holds a study with a different configuration: {field} is {stored} there but {requested} here (use another --db, or the store's configuration)")]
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
    #[error("{path} holds {stored}, not {requested} (use the same --shard, or another --db)")]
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
pub fn encode_floats(xs: &[f64]) -> String {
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
pub fn decode_floats(text: &str) -> Result<Vec<f64>, String> {
    let inner = text
        .trim()
        .strip_prefix('[')
        .and_then(|t| t.strip_suffix(']'))
        .ok_or_else(|| format!("not a JSON array: {text:.40}"))?;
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
    let reasons = match &r.status {
        TrialStatus::Done => config.survivor.judge(r.terms.d_x, &r.metrics).reasons,
        TrialStatus::Failed(why) => vec![format!("trial failed: {why}")],
    };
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
        real(r.masses[0] / TOTAL_MASS),
        text(encode_floats(&r.masses)),
        text(encode_floats(&r.initial_raw)),
        text(encode_floats(&theta_of(&r.initial_raw))),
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
    let leg_normal_force_mean: [f64; N_LEGS] =
        decode_array(&get::<String>(row, "leg_normal_force_mean")?, "leg_normal_force_mean")?;
    let masses: [f64; N_SPHERES] = decode_array(&get::<String>(row, "masses")?, "masses")?;
    let arr = |c: &str| -> Result<[f64; N_PARAMS], String> { decode_array(&get::<String>(row, c)?, c) };
    Ok(TrialRecord {
        environment: get(row, "environment")?,
        gravity: f("gravity")?,
        force_cap: f("force_cap")?,
        seed: get::<i64>(row, "seed")? as u64,
        optimizer: get(row, "optimizer")?,
        iters: get::<i64>(row, "iters")? as usize,
        steps: get::<i64>(row, "steps")? as usize,
        status,
        initial_raw: arr("initial_raw")?,
        design_raw: arr("design_raw")?,
        design_theta: arr("design_theta")?,
        masses,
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
    let mut stmt = conn
        .prepare("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")
        .map_err(|e| classify(path, e))?;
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
    if schema != SCHEMA_VERSION && schema != 1 {
        return Err(not_store(format!("schema version {schema}, this code reads versions 1 and {SCHEMA_VERSION}")));
    }
    let config: StudyConfig =
        toml::from_str(&toml_text).map_err(|e| not_store(format!("its configuration does not read: {}", one_line(&e.to_string()))))?;
    let shard = match shard {
        Some(s) => Some(s.parse::<Shard>().map_err(|e| not_store(format!("its shard does not read: {e}")))?),
        None => None,
    };
    Ok(StudyInfo { config, code_version, shard, trials_planned: planned as usize, created_at })
}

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

impl Store {
    /// Open an existing store for reading. Takes no lock: it may be read while a study writes it.
    pub fn open_read_only(path: impl AsRef<Path>) -> Result<Store, StoreError> {
        let path = path.as_ref().to_path_buf();
        if !path.is_file() {
            return Err(StoreError::Missing(path));
        }
        let flags = OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX | OpenFlags::SQLITE_OPEN_URI;
        let conn = Connection::open_with_flags(&path, flags).map_err(|e| classify(&path, e))?;
        let names = table_names(&conn, &path)?;
        if !(names.iter().any(|n| n == "studies") && names.iter().any(|n| n == "trials")) {
            return Err(StoreError::NotAStore { path, detail: "no studies and trials tables".into() });
        }
        let info = read_info(&conn, &path)?;
        let schema = read_schema(&conn, &path)?;
        Ok(Store { conn, path, info, schema, _lock: None })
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

    fn open_writable(path: &Path, config: &StudyConfig, shard: Option<Shard>, code: &str, planned: usize) -> Result<Store, StoreError> {
        let path = path.to_path_buf();
        let unwritable = |detail: String| StoreError::Unwritable { path: path.clone(), detail };
        if path.is_dir() {
            return Err(unwritable("it is a directory".into()));
        }
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| unwritable(format!("cannot create {}: {e}", parent.display())))?;
        }
        let mut lock_name = path.clone().into_os_string();
        lock_name.push(".lock");
        let lock = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_name)
            .map_err(|e| unwritable(format!("cannot create its lock file {}: {e}", PathBuf::from(&lock_name).display())))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => return Err(StoreError::Locked(path)),
            Err(TryLockError::Error(e)) => return Err(unwritable(format!("cannot lock {}: {e}", PathBuf::from(&lock_name).display()))),
        }
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE
            | OpenFlags::SQLITE_OPEN_CREATE
            | OpenFlags::SQLITE_OPEN_NO_MUTEX
            | OpenFlags::SQLITE_OPEN_URI;
        let mut conn = Connection::open_with_flags(&path, flags).map_err(|e| classify(&path, e))?;
        // Another study is kept out by the lock file above; SQLite's own locks are only ever held
        // briefly by readers (sqlite3, pandas, `spheropod report`), so wait for them rather than fail.
        conn.busy_timeout(std::time::Duration::from_secs(5)).map_err(|e| classify(&path, e))?;
        let names = table_names(&conn, &path)?;
        let ours = names.iter().any(|n| n == "studies") && names.iter().any(|n| n == "trials");
        if !names.is_empty() && !ours {
            return Err(StoreError::NotAStore { path, detail: format!("it holds other tables: {}", names.join(", ")) });
        }
        // WAL before anything is written, so that readers never block the study's writes.
        let mode: String = conn.query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0)).map_err(|e| classify(&path, e))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(unwritable(format!("cannot switch it to WAL mode (got {mode})")));
        }
        let info = if ours {
            let check: String = conn.query_row("PRAGMA quick_check", [], |r| r.get(0)).map_err(|e| classify(&path, e))?;
            if check != "ok" {
                return Err(StoreError::Corrupt { path, detail: one_line(&check) });
            }
            let info = read_info(&conn, &path)?;
            if let Some((field, stored, requested)) = info.config.first_difference(config) {
                return Err(StoreError::ConfigMismatch { path, field, stored, requested });
            }
            if info.shard != shard {
                return Err(StoreError::ShardMismatch { path, stored: describe_shard(info.shard), requested: describe_shard(shard) });
            }
            if read_schema(&conn, &path)? == 1 {
                migrate_v1(&mut conn, &path, info.config.gradient_cost)?;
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
        Ok(Store { conn, path, info, schema: SCHEMA_VERSION, _lock: Some(lock) })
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
        let mut stmt = self.conn.prepare(&sql).map_err(|e| classify(&self.path, e))?;
        let mut rows = stmt.query([]).map_err(|e| classify(&self.path, e))?;
        let mut out = Vec::new();
        while let Some(row) = rows.next().map_err(|e| classify(&self.path, e))? {
            let mut r = record_of(row).map_err(|detail| StoreError::NotAStore { path: self.path.clone(), detail })?;
            if self.schema == 1 {
                let cost = self.info.config.gradient_cost;
                r.budget_spent = r.gradient_calls as f64 * cost;
                r.best_curve = curve_of_losses(&r.loss_curve, cost);
            }
            out.push(r);
        }
        Ok(out)
    }

    /// The survivor verdict's reasons of every trial (empty for survivors), by key.
    pub fn survivor_reasons(&self) -> Result<HashMap<TrialKey, Vec<String>>, StoreError> {
        let mut stmt = self
            .conn
            .prepare("SELECT environment, force_cap, seed, survivor_reasons FROM trials")
            .map_err(|e| classify(&self.path, e))?;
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
                |r| Ok(Summary { done: r.get::<_, i64>(0)? as usize, failed: r.get::<_, i64>(1)? as usize, survivors: r.get::<_, i64>(2)? as usize }),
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
        let columns = all_trial_columns();
        let sql = format!("SELECT {} FROM trials ORDER BY environment, force_cap, seed", columns.join(", "));
        let mut stmt = self.conn.prepare(&sql).map_err(|e| classify(&self.path, e))?;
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
/// verbatim in one transaction.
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
    let mut target = Store::open_writable(out, &config, None, &code, config.trial_count())?;
    for key in target.finished_keys()? {
        if let Some(input) = owner.get(&key) {
            return Err(StoreError::Duplicate { trial: key.to_string(), first: out.to_path_buf(), second: input.clone() });
        }
    }
    let all = all_trial_columns();
    let columns = all.join(", ");
    let marks = (1..=all.len()).map(|i| format!("?{i}")).collect::<Vec<_>>().join(", ");
    let sql = format!("INSERT INTO trials ({columns}) VALUES ({marks})");
    let path = out.to_path_buf();
    let tx = target.conn.transaction().map_err(|e| classify(&path, e))?;
    {
        let mut stmt = tx.prepare(&sql).map_err(|e| classify(&path, e))?;
        for values in &rows {
            stmt.execute(params_from_iter(values.iter())).map_err(|e| classify(&path, e))?;
        }
    }
    tx.commit().map_err(|e| classify(&path, e))?;
    let total = target.finished_keys()?.len();
    Ok(MergeSummary { copied: rows.len(), total, planned: config.trial_count() })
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
        let config = StudyConfig { iters: 2, steps: 20, ..StudyConfig::default() };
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
        let other = StudyConfig { iters: 3, ..config.clone() };
        let e = Store::open_for_study(&path, &other, None).err().unwrap().to_string();
        assert!(e.contains("iters is 2 there but 3 here"), "{e}");
    }
}
