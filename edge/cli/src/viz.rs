//! `newheel viz [ROBOT…|--all] [--bind 127.0.0.1:8765]`: the live view in
//! Foxglove ([`newheel_viz::run`]). Prints the `ws://` URL to open, then
//! serves until Ctrl-C.
//!
//! Exit statuses: 0 stopped by Ctrl-C; 2 a local error (the port is taken,
//! a non-loopback address without `--expose`, no Zenoh session).

use std::net::SocketAddr;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use newheel_net::parse::parse_robot;
use newheel_schemas::RobotId;
use newheel_viz::VizConfig;

use super::remote::{RemoteArgs, print_line, with_session};

/// Arguments of `newheel viz`.
#[derive(Debug, Clone, Args)]
pub struct VizArgs {
    /// The robots to show (e.g. r1 r2); none, or --all: every robot that
    /// appears on the network, as it appears (and gone when it leaves).
    #[arg(value_name = "ROBOT", value_parser = parse_robot, conflicts_with = "all")]
    pub robots: Vec<RobotId>,

    /// Show every robot (the default when no ROBOT is given).
    #[arg(long)]
    pub all: bool,

    /// Where the WebSocket server listens, HOST:PORT. Loopback by default;
    /// the Foxglove app connects to ws://127.0.0.1:8765 unless told
    /// otherwise. Port 0 takes any free port (the URL printed says which).
    #[arg(long, default_value = "127.0.0.1:8765", value_name = "HOST:PORT")]
    pub bind: SocketAddr,

    /// Allow --bind on an address other than loopback. The live view has no
    /// authentication: anyone who reaches the port sees every robot shown
    /// (see SECURITY.md).
    #[arg(long)]
    pub expose: bool,

    /// Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Runs `newheel viz`.
pub fn run(args: &VizArgs) -> Result<ExitCode> {
    if !args.bind.ip().is_loopback() && !args.expose {
        anyhow::bail!(
            "--bind {}: not a loopback address; the live view has no authentication, \
             so binding it elsewhere takes --expose (see SECURITY.md)",
            args.bind
        );
    }
    let cfg = VizConfig {
        robots: args.robots.clone(),
        host: args.bind.ip().to_string(),
        port: args.bind.port(),
    };
    let host = cfg.host.clone();
    with_session(&args.remote.zenoh, |session| async move {
        let shutdown = async {
            let _ = tokio::signal::ctrl_c().await;
        };
        newheel_viz::run(cfg, session, shutdown, |port| {
            let _ = print_line(&format!(
                "live view: ws://{host}:{port} (Foxglove: Open connection → Foxglove WebSocket); Ctrl-C stops it"
            ));
        })
        .await
        .context("the live view")?;
        Ok(ExitCode::SUCCESS)
    })
}
