//! The `newheel` command-line tool. `src/bin/newheel.rs` only parses the
//! arguments and calls [`run`]; one file per command group lives here.

mod parse;
mod solve;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use parse::{parse_fail, parse_list, parse_pair, parse_triple};
pub use solve::{SolveArgs, SolveReport, solve_report};

/// newheel: control modular robots built from steerable powered wheels.
///
/// Frames and units follow ROS REP-103: x forward, y left, yaw
/// counter-clockwise; metres, radians, seconds.
#[derive(Debug, Parser)]
#[command(name = "newheel", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Offline dry run: the steady-state wheel commands for a twist on a
    /// robot description, with the mode and feasible DOF.
    ///
    /// Example: newheel solve --robot config/robots/square4.toml --twist 0.5,0,0.2 --fail w3:steer
    Solve(SolveArgs),
}

/// Writes `text` and a newline to stdout. A closed pipe (`newheel ... |
/// head`) is not an error.
pub fn emit(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::Error::new(e).context("writing to stdout"))
        }
        _ => Ok(()),
    }
}

/// Runs a parsed command line and returns the process exit code. Errors are
/// printed to stderr with their whole cause chain.
pub fn run(cli: Cli) -> ExitCode {
    let result = match cli.command {
        Command::Solve(args) => solve::run(&args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
