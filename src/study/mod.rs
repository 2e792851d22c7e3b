//! The study of SPEC 10: many trials over environments, force caps and seeds, run in
//! parallel into a resumable SQLite store.

pub mod record;

pub use record::{TrialRecord, TrialStatus};
