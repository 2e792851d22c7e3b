//! The study of SPEC 10: many trials over environments, force caps and seeds, run in
//! parallel into a resumable SQLite store.
//!
//! - [`config`]: what a study runs ([`StudyConfig`], TOML), and sharding ([`Shard`]).
//! - [`store`]: the SQLite store ([`Store`]), its schema, and merging shard stores.
//! - [`record`]: one finished trial as plain data ([`TrialRecord`]).

pub mod config;
pub mod record;
pub mod store;

pub use config::{EnvironmentConfig, Overrides, Shard, StudyConfig};
pub use record::{TrialRecord, TrialStatus};
pub use store::{Store, StoreError, StudyInfo};
