//! `wheel-agent`: parses the command line, opens the Zenoh session and runs
//! the agent until Ctrl-C.

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use newheel_wheel_agent::args::Args;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> ExitCode {
    newheel_edge::net::init_logging();
    let args = Args::parse();
    match start(args).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wheel-agent: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

async fn start(args: Args) -> anyhow::Result<()> {
    let config = args.to_config()?;
    let session = newheel_edge::net::open_session(&args.zenoh)
        .await
        .context("opening the Zenoh session")?;
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    let result = newheel_wheel_agent::run(config, session.clone(), shutdown).await;
    let _ = session.close().await;
    result
}
