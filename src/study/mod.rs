//! The study of SPEC 10: many trials over environments, force caps and seeds, run in
//! parallel into a resumable SQLite store.
//!
//! - [`config`]: what a study runs ([`StudyConfig`], TOML), and sharding ([`Shard`]).
//! - [`store`]: the SQLite store ([`Store`]), its schema, and merging shard stores.
//! - [`runner`]: running a study (or a shard) into a store on a thread pool, resumably.
//! - [`world_file`]: a world file (`--world FILE`): the world, the robot and the task as TOML.
//! - [`record`]: one finished trial as plain data ([`TrialRecord`]), owned by [`crate::optimize`].

pub mod config;

pub mod runner;
pub mod store;
pub mod world_file;

pub use crate::optimize::record::{self, TrialRecord, TrialStatus};
pub use config::{ConfigError, EnvironmentConfig, Overrides, Shard, StudyConfig};
pub use runner::{run_study, RunOptions, RunReport, StudyProgress};
pub use store::{merge, Store, StoreError, StudyInfo, Summary, TrialKey};
