//! The `spheropod` command line: a thin clap layer over the library. Every command lives in
//! `src/cli/`; every failure ends as one line `error: ...` on stderr and exit code 2.

mod cli;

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
}

fn main() {
    let parsed = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand) {
                e.exit();
            }
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("invalid arguments").trim_start_matches("error: ");
            eprintln!("error: {first} (see 'spheropod --help')");
            std::process::exit(2);
        }
    };
    let result = match parsed.command {
        Command::Simulate(args) => cli::simulate::simulate(args),
        Command::Grad(args) => cli::simulate::grad(args),
    };
    if let Err(failure) = result {
        eprintln!("error: {failure}");
        std::process::exit(2);
    }
}
