//! `wheel-agent`: parses the command line, opens the Zenoh session and runs
//! the agent until Ctrl-C.

use std::process::ExitCode;

use clap::Parser;
use newheel_wheel_agent::args::Args;

// One worker: a wheel agent's loop is one task (plus Zenoh's own runtimes),
// and every extra worker thread costs resident memory (the ≤ 15 MB goal).
// Multi-thread, not current_thread: Zenoh's sync paths need it.
#[tokio::main(flavor = "multi_thread", worker_threads = 1)]
async fn main() -> ExitCode {
    newheel_net::init_logging();
    let args = Args::parse();
    newheel_net::run_agent(
        "wheel-agent",
        args.to_config(),
        &args.zenoh_args(),
        newheel_wheel_agent::run,
    )
    .await
}
