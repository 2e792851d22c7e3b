//! The `spheropod` command line: a thin clap layer over the library. Every command lives in
//! `src/cli/`; every failure ends as one line `error: ...` on stderr and exit code 2.

pub mod cli;

use clap::{Parser, Subcommand};

/// Differentiable co-design of mass-limited five-sphere legged robots across planetary gravity.
#[derive(Parser)]
#[command(name = "spheropod", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate designs: loss, its five terms and the trajectory metrics.
    Simulate(cli::simulate::SimulateArgs),
    /// Simulate designs and compute the exact gradient of the loss (dL/du and dL/dtheta).
    Grad(cli::simulate::GradArgs),
    /// Run one trial of co-optimisation (SPEC 9) and write its designs, loss curve and verdict.
    Optimize(cli::study::OptimizeArgs),
    /// Run (or resume) the study of SPEC 10 into a SQLite store, in parallel, optionally one shard.
    Study(cli::study::StudyArgs),
    /// Combine study stores (e.g. the shards of one study) into one.
    Merge(cli::study::MergeArgs),
    /// Run every optimisation method on the same starts and budget; write a table and a figure.
    League(cli::league::LeagueArgs),
    /// Analyse a study store: figures (PNG, SVG), tables (CSV, summary.md) and one self-contained index.html.
    Report(cli::report::ReportArgs),
    /// Animate one run as a GIF: a stored trial (--db, --trial) or a design (--design, --gravity, --force-cap).
    Animate(cli::report::AnimateArgs),
}

fn main() {
    run(std::env::args_os());
}

/// The command line from its arguments (the first names the program): what `main` runs, and
/// what the Python package runs for `python -m spheropod` (see python/src/cli.rs).
pub fn run<I: IntoIterator<Item = std::ffi::OsString>>(args: I) {
    let parsed = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand)
            {
                e.exit();
            }
            // clap's message up to its first blank line (the usage and hints follow), on one line.
            let text = e.to_string();
            let message: Vec<&str> = text.lines().take_while(|l| !l.trim().is_empty()).map(|l| l.trim()).collect();
            let message = message.join(" ");
            let message = message.trim_start_matches("error: ");
            eprintln!("error: {} (see 'spheropod --help')", printable(message));
            std::process::exit(2);
        }
    };
    let result = match parsed.command {
        Command::Simulate(args) => cli::simulate::simulate(args),
        Command::Grad(args) => cli::simulate::grad(args),
        Command::Optimize(args) => cli::study::optimize(args),
        Command::Study(args) => cli::study::study(args),
        Command::Merge(args) => cli::study::merge(args),
        Command::League(args) => cli::league::league(args),
        Command::Report(args) => cli::report::report(args),
        Command::Animate(args) => cli::report::animate(args),
    };
    if let Err(failure) = result {
        eprintln!("error: {}", printable(&failure.to_string()));
        std::process::exit(2);
    }
}

/// The error line as it is printed: every control character (a file name's or a flag's text
/// may hold any) shown as an escape, so the message stays one line and cannot move the cursor.
fn printable(message: &str) -> String {
    message.chars().flat_map(|c| if c.is_control() { c.escape_debug().collect::<Vec<_>>() } else { vec![c] }).collect()
}
