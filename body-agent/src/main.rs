//! `body-agent`: parses the command line, opens the Zenoh session and runs
//! the agent until Ctrl-C.

use std::process::ExitCode;

use clap::Parser;
use newheel_body_agent::args::Args;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> ExitCode {
    newheel_net::init_logging();
    let args = Args::parse();
    newheel_net::run_agent(
        "body-agent",
        args.to_config(),
        &args.zenoh,
        newheel_body_agent::run,
    )
    .await
}
