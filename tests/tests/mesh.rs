//! A fleet across a mesh of Zenoh routers (issue 18): three routers in a
//! chain on loopback (A ← B ← C: a router per site, each connecting to
//! the next), agents as clients of their local router, and the `newheel`
//! CLI attached to the far end, C.
//!
//! - robot `ma`: body and four modules on router A;
//! - robot `mx`: body on router A, its modules on router C (a body in the
//!   control room, the modules on the field router two hops away).
//!
//! The test checks that the CLI on C lists both robots and reaches `ma`
//! two routers away (status, goto --wait); that a module moves from `ma`
//! (on A) to `mx` (on C); and that killing the middle router isolates the
//! sides cleanly (`mx`'s modules stop once their setpoints expire, `ma`
//! drives on, C no longer sees `ma`) and that everything recovers when B
//! returns on its port. Every process is a child killed by pid when its
//! guard drops. The times are printed
//! (`cargo test --release -p newheel-tests --test mesh -- --nocapture`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Output;
use std::time::Instant;

use newheel_schemas::WireFormat;
use newheel_tests::net::{command, online, status, wait_status};
use newheel_tests::procs::{acked, body, drive, next_state, signal, state_sub, wheel};
use newheel_tests::routers::{client, client_flags, free_port, start_router};
use newheel_tests::{ChildGuard, bin, repo_root};

const SQUARE: [(f64, f64, f64); 4] = [
    (0.3, 0.3, 0.0),
    (-0.3, 0.3, 0.0),
    (-0.3, -0.3, 0.0),
    (0.3, -0.3, 0.0),
];

fn ep(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// The shipped site configurations.
fn site(file: &str) -> String {
    repo_root()
        .join("config/zenoh/fleet")
        .join(file)
        .to_string_lossy()
        .into_owned()
}

/// Runs `newheel ARGS` as a client of the router at `endpoint`, with the
/// shipped site-client configuration.
fn cli(endpoint: &str, args: &[&str]) -> Output {
    std::process::Command::new(bin("newheel"))
        .args(args)
        .args(["-c", &site("site-client.json5"), "-e", endpoint])
        .output()
        .expect("running newheel")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Router flags: the shipped site-router configuration, connecting to
/// the upstream site's router if any.
fn router_flags(upstream: Option<u16>) -> Vec<String> {
    let mut f = vec!["-c".to_owned(), site("site-router.json5")];
    if let Some(p) = upstream {
        f.extend(["-e".to_owned(), ep(p)]);
    }
    f
}

/// The chain A ← B ← C, and their ports (B's to restart it).
async fn chain() -> ([ChildGuard; 3], [u16; 3]) {
    let ports = [free_port(), free_port(), free_port()];
    let a = start_router(&ep(ports[0]), ports[0], &router_flags(None)).await;
    let b = start_router(&ep(ports[1]), ports[1], &router_flags(Some(ports[0]))).await;
    let c = start_router(&ep(ports[2]), ports[2], &router_flags(Some(ports[1]))).await;
    ([a, b, c], ports)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_three_router_chain_carries_the_fleet_and_heals_when_the_middle_returns() {
    let ([_a, b, _c], ports) = chain().await;
    let (on_a, on_c) = (client_flags(&ep(ports[0])), client_flags(&ep(ports[2])));
    let mut agents = vec![body("ma", &on_a), body("mx", &on_a)];
    for (k, m) in SQUARE.iter().take(3).enumerate() {
        agents.push(wheel(&format!("ma{}", k + 1), "ma", *m, &on_a));
        agents.push(wheel(&format!("mx{}", k + 1), "mx", *m, &on_c));
    }
    let mover = wheel("mv", "ma", SQUARE[3], &on_a);
    let far = client(&ep(ports[2])).await;
    let near = client(&ep(ports[0])).await;
    wait_status(&far, "ma", "4 modules, seen from C", |st| {
        online(st).len() == 4
    })
    .await;
    wait_status(&far, "mx", "3 modules on C", |st| online(st).len() == 3).await;

    // The CLI on C sees and commands a robot two routers away.
    let robots = cli(&ep(ports[2]), &["robots", "--json"]);
    assert!(robots.status.success(), "{}", text(&robots));
    let listed: Vec<newheel_schemas::RobotStatus> = serde_json::from_slice(&robots.stdout).unwrap();
    let mut ids: Vec<&str> = listed.iter().map(|s| s.robot.as_str()).collect();
    ids.sort_unstable();
    assert_eq!(ids, ["ma", "mx"], "{}", text(&robots));
    let st = cli(&ep(ports[2]), &["status", "ma"]);
    assert!(
        st.status.success() && text(&st).contains("ma"),
        "{}",
        text(&st)
    );
    let t0 = Instant::now();
    let goto = cli(
        &ep(ports[2]),
        &[
            "goto",
            "ma",
            "0.3",
            "0",
            "0",
            "--wait",
            "--wait-timeout",
            "30",
        ],
    );
    assert!(goto.status.success(), "{}", text(&goto));
    eprintln!(
        "mesh: goto over two routers arrived in {:.1} s",
        t0.elapsed().as_secs_f64()
    );

    // A module moves from ma (router A) to mx (router C).
    drop(mover);
    wait_status(&far, "ma", "mv gone from ma", |st| {
        online(st) == ["ma1", "ma2", "ma3"]
    })
    .await;
    let _moved = wheel("mv", "mx", SQUARE[3], &on_c);
    wait_status(&far, "mx", "mv joined mx", |st| online(st).len() == 4).await;

    // Both drive; then the middle router dies.
    let states = state_sub(&far, "mx").await;
    for r in ["ma", "mx"] {
        assert!(
            acked(&command(&far, r, &drive(0.2), WireFormat::Postcard).await),
            "{r}"
        );
    }
    next_state(&states, "mx driving", |_, st| {
        !st.holding && st.speed.abs() > 0.1
    })
    .await;
    signal(b.pid(), "-KILL");
    let killed = Instant::now();
    // mx's modules lose their body: each stops once its last setpoint
    // expires (they say so by holding).
    let mut stopped = std::collections::BTreeSet::new();
    while stopped.len() < 4 {
        let (w, _, _) = next_state(&states, "mx's modules holding", |w, st| {
            !stopped.contains(w) && st.holding
        })
        .await;
        stopped.insert(w);
    }
    eprintln!(
        "mesh: middle router killed -> mx's 4 modules holding in {:.0} ms (setpoint lifetime 250 ms)",
        killed.elapsed().as_secs_f64() * 1e3
    );
    // Side A drives on; C no longer reaches it.
    let st = wait_status(&near, "ma", "ma still driving on A", |st| st.twist.vx > 0.1).await;
    assert_eq!(online(&st).len(), 3, "{st:#?}");
    assert!(status(&far, "ma").await.is_none(), "C still reaches ma");

    // B comes back on its port: C and A reconnect, mx gets its modules
    // back and drives again.
    let b2 = start_router(&ep(ports[1]), ports[1], &router_flags(Some(ports[0]))).await;
    let back = Instant::now();
    wait_status(&far, "ma", "ma reachable from C again", |st| {
        online(st).len() == 3
    })
    .await;
    wait_status(&far, "mx", "mx whole again", |st| online(st).len() == 4).await;
    eprintln!(
        "mesh: middle router back -> both sides whole in {:.1} s",
        back.elapsed().as_secs_f64()
    );
    assert!(acked(
        &command(&far, "mx", &drive(0.2), WireFormat::Postcard).await
    ));
    next_state(&states, "mx driving again", |_, st| {
        !st.holding && st.speed.abs() > 0.1
    })
    .await;
    drop(b2);
    drop(agents);
}
