//! Zenoh routers as child processes, and the clients of one: what the
//! fault and mesh tests share. Every router listens on 127.0.0.1 with
//! multicast scouting off.

use std::path::PathBuf;
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

use newheel_net::{Mode, ZenohArgs, open_session};
use zenoh::Session;

use crate::net::{STEP, within};
use crate::{ChildGuard, bin};

/// A free loopback port: bind port 0, read it, let it go. Another process
/// could take it between the drop and the router's bind (a race accepted
/// on a test machine: the router then fails to start and the test says
/// so). A router that is restarted, or that others connect to by
/// address, needs a port fixed in advance, which is why port 0 cannot be
/// handed to the router itself.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// Flags for a client of a router at `endpoint`.
pub fn client_flags(endpoint: &str) -> Vec<String> {
    ["--mode", "client", "-e", endpoint]
        .map(String::from)
        .to_vec()
}

/// A client session of the test's, through the router at `endpoint`.
pub async fn client(endpoint: &str) -> Session {
    let args = ZenohArgs {
        mode: Some(Mode::Client),
        connect: vec![endpoint.to_owned()],
        no_default_endpoints: true,
        ..ZenohArgs::default()
    };
    within("opening a client session", open_session(&args))
        .await
        .expect("client session")
}

/// `zenohd` if it is installed (or named by `NEWHEEL_ZENOHD`), else the
/// bare router of this crate, `newheel-router`.
pub fn router_program() -> (PathBuf, Vec<String>) {
    let zenohd = std::env::var_os("NEWHEEL_ZENOHD")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("PATH").and_then(|p| {
                std::env::split_paths(&p)
                    .map(|d| d.join("zenohd"))
                    .find(|f| f.is_file())
            })
        });
    match zenohd {
        // zenohd: no multicast scouting, no plugins, loopback only.
        Some(z) => (
            z,
            [
                "--no-multicast-scouting",
                "--cfg",
                "plugins_loading/enabled:false",
            ]
            .map(String::from)
            .to_vec(),
        ),
        None => (bin("newheel-router"), Vec::new()),
    }
}

/// Starts the router listening on `endpoint` (port `port`), with `extra`
/// flags (e.g. `-e` to another router); returns once it accepts TCP
/// connections.
pub async fn start_router(endpoint: &str, port: u16, extra: &[String]) -> ChildGuard {
    let (program, mut args) = router_program();
    args.extend(["-l".to_owned(), endpoint.to_owned()]);
    args.extend_from_slice(extra);
    let logs = std::env::var_os("NEWHEEL_TEST_LOGS").is_some();
    let child = Process::new(&program)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(if logs {
            Stdio::inherit()
        } else {
            Stdio::null()
        })
        .spawn()
        .unwrap_or_else(|e| panic!("spawning {}: {e}", program.display()));
    let router = ChildGuard(child);
    wait_for_port(port).await;
    router
}

/// Waits until something accepts TCP connections on 127.0.0.1:`port`;
/// panics after [`STEP`].
pub async fn wait_for_port(port: u16) {
    let start = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            start.elapsed() < STEP,
            "nothing listened on 127.0.0.1:{port} within {STEP:?}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}
