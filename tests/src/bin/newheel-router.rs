//! `newheel-router -l tcp/127.0.0.1:PORT`: a bare Zenoh router in its own
//! process, for the fault tests when `zenohd` is not installed (see
//! `tests/tests/faults.rs`). It takes newheel's Zenoh flags (router mode
//! unless `--mode` says otherwise; loopback only, multicast off) and routes
//! until it is killed or gets Ctrl-C. It does nothing else.

use clap::Parser;
use newheel_net::{Mode, ZenohArgs};

/// A Zenoh router for tests.
#[derive(Debug, Parser)]
#[command(name = "newheel-router", version)]
struct Args {
    #[command(flatten)]
    zenoh: ZenohArgs,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> std::process::ExitCode {
    newheel_net::init_logging();
    let mut args = Args::parse();
    args.zenoh.mode.get_or_insert(Mode::Router);
    newheel_net::run_agent(
        "newheel-router",
        Ok(()),
        &args.zenoh,
        |(), _session, shutdown| async {
            shutdown.await;
            Ok(())
        },
    )
    .await
}
