//! Bounds on every count, size and physical input, in one place. Each is far beyond what
//! SPEC's study needs and low enough that no value within it overflows, exhausts memory or
//! runs for days by a slip of the finger; a value outside is refused with one line naming the
//! flag or the configuration field.

/// Control steps `T` of a rollout (SPEC: 2000). The forward pass keeps every substep's state
/// (240 bytes, 4 substeps a step, plus 160 bytes of PD forces in the scalar engine): 100 000
/// steps is 160 MB per running trial (77 MB a lane).
pub const MAX_STEPS: usize = 100_000;

/// Budget of a trial in forward-pass equivalents (the default study: 300 Adam iterations, about
/// 700): a million is an hour or more of one core per trial.
pub const MAX_BUDGET: f64 = 1e6;
/// Iterations `K` of a trial (SPEC: 300 with Adam, 1000 with SGD).
pub const MAX_ITERS: usize = 100_000;

/// Seeds per environment and force cap (SPEC: 20 or 50).
pub const MAX_SEEDS: usize = 100_000;

/// Environments in a study (SPEC: 9).
pub const MAX_ENVIRONMENTS: usize = 1_000;

/// Force caps in a study (SPEC: 3).
pub const MAX_FORCE_CAPS: usize = 100;

/// Trials in a study (SPEC: 900).
pub const MAX_TRIALS: usize = 1_000_000;

/// Worker threads.
pub const MAX_JOBS: usize = 4_096;

/// Shards of a study (`--shard K/N`).
pub const MAX_SHARDS: usize = 100_000;

/// Control steps times iterations times trials of a study: 100 times SPEC's full study
/// (5.4e8), about five hours on two cores. More is refused as a likely typo; run shards.
pub const MAX_WORK: f64 = 5.4e10;

/// Rows of one `--trajectory` file: substeps / stride + 1 (a row is about 1 kB of CSV, so
/// 200 000 rows is about 200 MB). SPEC's horizon at stride 1 is 8001 rows.
pub const MAX_TRAJECTORY_ROWS: usize = 200_000;

/// Designs in one design file.
pub const MAX_DESIGNS: usize = 100_000;

/// Characters of an environment name (they appear in file names, figures and tables).
pub const MAX_NAME_CHARS: usize = 64;

/// Gravity, m/s² (SPEC: 1.35 to 9.81; Jupiter's is 24.8). Beyond about 500 m/s² the
/// simulator's gradients stop being finite; 100 keeps a wide margin.
pub const MAX_GRAVITY: f64 = 100.0;

/// Force cap `a_max`, N/kg (SPEC: 30 to 120).
pub const MAX_FORCE_CAP: f64 = 10_000.0;

/// Check an environment name: not empty, at most [`MAX_NAME_CHARS`] characters, no control
/// character and no `/` (which separates `ENVIRONMENT/FORCE_CAP/SEED` in `--trial`). The name
/// is expected trimmed.
pub fn check_name(name: &str) -> Result<(), NameError> {
    if name.is_empty() {
        return Err(NameError::Empty);
    }
    if name.chars().count() > MAX_NAME_CHARS {
        return Err(NameError::TooLong { max: MAX_NAME_CHARS });
    }
    if name.chars().any(|c| c.is_control()) {
        return Err(NameError::ControlCharacter);
    }
    if name.contains('/') {
        return Err(NameError::Slash);
    }
    Ok(())
}

/// Why a name is refused. The message reads after the name's field (`environments[0].name is empty`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// The empty name.
    #[error("is empty")]
    Empty,
    /// Longer than the limit.
    #[error("is longer than {max} characters")]
    TooLong {
        /// The limit, characters.
        max: usize,
    },
    /// A control character (a line break, say).
    #[error("contains a control character")]
    ControlCharacter,
    /// A `/`.
    #[error("contains '/'")]
    Slash,
}
