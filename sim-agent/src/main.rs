//! `sim-agent`: parses the command line and calls into the library.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    newheel_net::init_logging();
    newheel_sim_agent::cli::main_with(newheel_sim_agent::cli::Cli::parse())
}
