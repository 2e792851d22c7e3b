//! The `spheropod` command line: a thin clap layer over the library, one file per command
//! family. [`run`] parses the arguments and runs the command; every failure ends as one line
//! `error: ...` on stderr and exit code 2. The flags' values are read by [`crate::parse`].

pub mod league;
pub mod report;
pub mod simulate;
pub mod study;
pub mod terrain;

use clap::{Parser, Subcommand};
use std::fmt;

/// A failure to report to the user: one line, exit code 2.
#[derive(Debug)]
pub struct Failure(pub String);

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl From<String> for Failure {
    fn from(s: String) -> Self {
        Failure(s.replace('\n', " "))
    }
}

impl From<&str> for Failure {
    fn from(s: &str) -> Self {
        Failure(s.to_string())
    }
}

/// The command whose flags a store's refusal hints at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoreCommand {
    /// `study` (and the readers, `report` and `animate`): `--db`, `--shard`.
    Study,
    /// `league`: `--dir`.
    League,
    /// `terrain`: `--dir` (a store per world).
    Terrain,
    /// `merge`: no flag; its output.
    Merge,
}

impl Failure {
    /// The store's one-line message, with the hint of the flag of `command` to change where
    /// there is one (a league's or a merge's refusal named `study`'s `--db` and `--shard`).
    pub fn of_store(e: crate::study::StoreError, command: StoreCommand) -> Self {
        use crate::study::StoreError::*;
        use StoreCommand as C;
        let hint = match (&e, command) {
            (Locked(_), C::Study) => "; wait for it to finish or use another --db",
            (Locked(_), C::League | C::Terrain) => "; wait for it to finish or use another --dir",
            (Locked(_), C::Merge) => "; wait for it to finish",
            (ConfigMismatch { .. }, C::Study) => " (use another --db, or the store's configuration)",
            (ConfigMismatch { .. }, C::League) => " (use another --dir, or the settings of the league that made it)",
            (ConfigMismatch { .. }, C::Terrain) => " (use another --dir, or the settings of the terrain study that made it)",
            (ConfigMismatch { .. }, C::Merge) => " (merge into a new store, or into one of the same study)",
            (ShardMismatch { .. }, C::Study) => " (use the same --shard, or another --db)",
            (ShardMismatch { .. }, C::League | C::Terrain) => " (use another --dir)",
            (ShardMismatch { .. }, C::Merge) => " (merge into a new store, or into the whole study's)",
            _ => "",
        };
        Failure(format!("{e}{hint}").replace('\n', " "))
    }
}

impl From<crate::study::StoreError> for Failure {
    /// The store's one-line message, with the hint of `study`'s flag to change where there is
    /// one ([`Failure::of_store`]).
    fn from(e: crate::study::StoreError) -> Self {
        Failure::of_store(e, StoreCommand::Study)
    }
}

/// Every layer's error becomes its one-line message.
macro_rules! failure_from {
    ($($t:ty),*) => {$(
        impl From<$t> for Failure {
            fn from(e: $t) -> Self {
                Failure(e.to_string().replace('\n', " "))
            }
        }
    )*};
}

failure_from!(crate::files::FileError, crate::model::ModelError, crate::sim::ScenarioError, crate::report::ReportError);

impl From<crate::study::config::ConfigError> for Failure {
    /// The configuration's one-line message, an environment or shard given on the command line
    /// shown as every message shows a user's text (`short_config_error`).
    fn from(e: crate::study::config::ConfigError) -> Self {
        Failure(short_config_error(e).to_string().replace('\n', " "))
    }
}

/// `e` with the text the user gave for an environment (`--envs`) or a shard (`--shard`) shown
/// up to [`crate::number::MAX_SHOWN`] characters ([`crate::number::shown`]), as the messages
/// of the library show every other text: a name of a megabyte was written whole.
fn short_config_error(e: crate::study::config::ConfigError) -> crate::study::config::ConfigError {
    use crate::number::shown;
    use crate::study::config::ConfigError;
    match e {
        ConfigError::Environment { name, source } => ConfigError::Environment { name: shown(&name).to_string(), source },
        ConfigError::Shard { text } => ConfigError::Shard { text: shown(&text).to_string() },
        ConfigError::ShardCount { text, max } => ConfigError::ShardCount { text: shown(&text).to_string(), max },
        e => e,
    }
}

/// The result of a command handler.
pub type CliResult = Result<(), Failure>;

/// Differentiable co-design of mass-limited five-sphere legged robots across planetary gravity.
#[derive(Parser)]
#[command(name = "spheropod", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Designs per SIMD register of the lanes engine: 8 (AVX-512), 4 (AVX2), 2 or 1; default
    /// the widest this CPU runs (docs/PERFORMANCE.md, "The lane width"). Every width gives the
    /// same numbers bit for bit; only the speed differs.
    #[arg(long, global = true, value_name = "W", value_parser = lane_width_arg)]
    lanes: Option<usize>,
}

/// `--lanes`: 1, 2, 4 or 8 (whether this CPU runs it is checked when the command starts).
fn lane_width_arg(text: &str) -> Result<usize, String> {
    match text {
        "1" | "2" | "4" | "8" => Ok(text.parse().expect("a digit")),
        _ => Err(format!("expected 1, 2, 4 or 8, got '{}'", crate::number::shown(text))),
    }
}

#[derive(Subcommand)]
enum Command {
    /// Simulate designs: loss, its five terms and the trajectory metrics.
    Simulate(simulate::SimulateArgs),
    /// Simulate designs and compute the exact gradient of the loss (dL/du and dL/dtheta).
    Grad(simulate::GradArgs),
    /// Run one trial of co-optimisation (SPEC 9) and write its designs, loss curve and verdict.
    Optimize(study::OptimizeArgs),
    /// Run (or resume) the study of SPEC 10 into a SQLite store, in parallel, optionally one shard.
    Study(study::StudyArgs),
    /// Combine study stores (e.g. the shards of one study) into one.
    Merge(study::MergeArgs),
    /// Run every optimisation method on the same starts and budget; write a table and a figure.
    League(league::LeagueArgs),
    /// Run one study per slope and ground (--slopes, --mus), then heat maps of survival and morphology against slope and gravity.
    Terrain(terrain::TerrainArgs),
    /// Analyse a study store: figures (PNG, SVG), tables (CSV, summary.md) and one self-contained index.html.
    Report(report::ReportArgs),
    /// Set several study stores side by side: the paper's findings, survival and body mass under each, with bootstrap intervals over seeds.
    Compare(report::CompareArgs),
    /// Animate one run as a GIF: a stored trial (--db, --trial) or a design (--design, --gravity, --force-cap).
    Animate(report::AnimateArgs),
    /// Print the world, the robot and the task (SPEC's, or --world FILE's with the flags over it) as a world file for --world.
    World(simulate::WorldArgs),
}

/// Run the command line with its arguments (the first names the program) and return the
/// process's exit code: 0, or 2 after one line `error: ...` on stderr. The binary
/// (`src/main.rs`) exits with it; the Python package runs it for `python -m spheropod`.
pub fn run<I: IntoIterator<Item = std::ffi::OsString>>(args: I) -> i32 {
    let args: Vec<std::ffi::OsString> = args.into_iter().collect();
    let parsed = match Cli::try_parse_from(&args) {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand)
            {
                // Help and version go to stdout; a failure to write them leaves nothing to say.
                let _ = e.print();
                return e.exit_code();
            }
            if let Some(message) = value_refusal(&args, &e) {
                eprintln!("error: {} (see 'spheropod --help')", printable(&message));
                return 2;
            }
            // clap's message up to its first blank line (the usage and hints follow), on one line,
            // with the user's texts it quotes shown short.
            let text = with_texts_shown(e).to_string();
            let message: Vec<&str> = text.lines().take_while(|l| !l.trim().is_empty()).map(|l| l.trim()).collect();
            let message = message.join(" ");
            let message = message.trim_start_matches("error: ");
            eprintln!("error: {} (see 'spheropod --help')", printable(message));
            return 2;
        }
    };
    // The lane width for this command only: the Python package runs commands in its own
    // process, whose choice (`spheropod.set_lanes`) is restored after.
    let before = match parsed.lanes.map(|w| crate::simd::choose_lane_width(Some(w))).transpose() {
        Ok(before) => before,
        Err(e) => {
            eprintln!("error: --lanes: {e}");
            return 2;
        }
    };
    let result = match parsed.command {
        Command::Simulate(args) => simulate::simulate(args),
        Command::Grad(args) => simulate::grad(args),
        Command::Optimize(args) => study::optimize(args),
        Command::Study(args) => study::study(args),
        Command::Merge(args) => study::merge(args),
        Command::League(args) => league::league(args),
        Command::Terrain(args) => terrain::terrain(args),
        Command::Report(args) => report::report(args),
        Command::Compare(args) => report::compare(args),
        Command::Animate(args) => report::animate(args),
        Command::World(args) => simulate::world(args),
    };
    if let Some(before) = before {
        crate::simd::choose_lane_width(before).expect("the width it replaces was available");
    }
    match result {
        Ok(()) => 0,
        Err(failure) => {
            eprintln!("error: {}", printable(&failure.to_string()));
            2
        }
    }
}

/// Whether the long flag `flag` (`--label`) of the subcommand `args[1]` takes a value.
fn takes_value(args: &[std::ffi::OsString], flag: &str) -> bool {
    use clap::CommandFactory;
    let (Some(sub), Some(name)) = (args.get(1).and_then(|a| a.to_str()), flag.strip_prefix("--")) else { return false };
    let cli = Cli::command();
    let Some(command) = cli.find_subcommand(sub) else { return false };
    // Bound to a name: the iterator borrows `cli`, which the block's end drops.
    let takes = command.get_arguments().any(|a| a.get_long() == Some(name) && a.get_action().takes_values());
    takes
}

/// A line naming the flag for two refusals where clap names none (issue 35): a value that
/// starts with `-` after a flag that takes one (clap: `unexpected argument '-x' found`), and a
/// value that is not UTF-8 (clap: `invalid UTF-8 was detected in one or more arguments`).
fn value_refusal(args: &[std::ffi::OsString], e: &clap::Error) -> Option<String> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    let show = |text: &str| crate::number::shown(text).to_string();
    match e.kind() {
        ErrorKind::UnknownArgument => {
            let Some(ContextValue::String(found)) = e.get(ContextKind::InvalidArg) else { return None };
            // clap names the flag it read (`-w` of `-w.toml`, a cluster of short flags).
            let i = (2..args.len())
                .find(|&i| args[i].to_str() == Some(found.as_str()))
                .or_else(|| (2..args.len()).find(|&i| args[i].to_str().is_some_and(|a| a.starts_with(found.as_str()))))?;
            let (flag, value) = (args[i - 1].to_str()?, args[i].to_str()?);
            (flag.starts_with("--") && !flag.contains('=') && takes_value(args, flag)).then(|| {
                format!("{flag} takes a value and '{}' starts with '-', so it reads as a flag: write {flag}={}", show(value), show(value))
            })
        }
        ErrorKind::InvalidUtf8 => {
            let i = (1..args.len()).find(|&i| args[i].to_str().is_none())?;
            let text = args[i].to_string_lossy();
            let given = args
                .get(i - 1)
                .and_then(|a| a.to_str())
                .filter(|f| i > 1 && f.starts_with("--") && !f.contains('=') && takes_value(args, f));
            let inline = text.split_once('=').filter(|(f, _)| f.starts_with("--") && takes_value(args, f));
            Some(match (given, inline) {
                (Some(flag), _) => format!("{flag}: its value is not UTF-8 text ('{}')", show(&text)),
                (None, Some((flag, value))) => format!("{flag}: its value is not UTF-8 text ('{}')", show(value)),
                (None, None) => format!("argument {i} is not UTF-8 text ('{}')", show(&text)),
            })
        }
        _ => None,
    }
}

/// clap's error with every text it quotes (a flag's value, an unknown argument or
/// subcommand, as typed) shown as the library's messages show a user's text: escaped
/// ([`printable`]: clap itself drops an escape sequence's `ESC` and keeps the rest), and up to
/// [`crate::number::MAX_SHOWN`] characters, a longer one by its beginning and length
/// ([`crate::number::shown`]). clap wrote a value of 10 000 characters whole, twice over with
/// the parser's message.
fn with_texts_shown(mut e: clap::Error) -> clap::Error {
    use clap::error::ContextValue;
    let show = |text: &String| printable(&crate::number::shown(text).to_string());
    let shown: Vec<_> = e
        .context()
        .filter_map(|(kind, value)| match value {
            ContextValue::String(s) => Some((kind, ContextValue::String(show(s)))),
            ContextValue::Strings(v) => Some((kind, ContextValue::Strings(v.iter().map(show).collect()))),
            _ => None,
        })
        .collect();
    for (kind, value) in shown {
        e.insert(kind, value);
    }
    e
}

/// The error line as it is printed: every control character (a file name's or a flag's text
/// may hold any) shown as an escape, so the message stays one line and cannot move the cursor;
/// and so are the line and paragraph separators, at which Python's `str.splitlines` and many
/// editors break a line, and the bidirectional controls, which reorder it on screen.
/// The Python package escapes its `ValueError` messages with it too.
pub fn printable(message: &str) -> String {
    message
        .chars()
        .flat_map(|c| {
            if c.is_control() {
                c.escape_debug().collect::<Vec<_>>()
            } else if is_line_or_direction_control(c) {
                c.escape_unicode().collect()
            } else {
                vec![c]
            }
        })
        .collect()
}

/// U+2028 and U+2029, and Unicode's bidirectional controls (Bidi_Control: ALM, LRM, RLM, the
/// embeddings and overrides, the isolates).
fn is_line_or_direction_control(c: char) -> bool {
    matches!(c, '\u{2028}' | '\u{2029}' | '\u{061c}' | '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printable_escapes_controls_line_separators_and_direction_controls() {
        assert_eq!(printable("a\nb\u{1b}[2J\u{85}"), "a\\nb\\u{1b}[2J\\u{85}");
        assert_eq!(printable("mo\u{2028}on \u{2029} \u{202e}drow\u{2066}"), "mo\\u{2028}on \\u{2029} \\u{202e}drow\\u{2066}");
        assert_eq!(printable("Mars, 3.71 m/s² \u{a0}é 火星"), "Mars, 3.71 m/s² \u{a0}é 火星");
        assert_eq!("x\u{2028}y".lines().count(), 1, "Rust's lines() does not break there; Python's splitlines() does");
    }
}
