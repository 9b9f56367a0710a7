//! The `newheel` CLI: parses arguments and calls into `newheel_edge::cli`.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    newheel_edge::cli::run(newheel_edge::cli::Cli::parse())
}
