//! The `sim-agent` binary (not yet implemented: it exits with an error).

use std::process::ExitCode;

fn main() -> ExitCode {
    eprintln!("sim-agent: not implemented yet");
    ExitCode::from(2)
}
