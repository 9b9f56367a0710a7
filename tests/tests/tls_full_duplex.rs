//! A TLS link carrying traffic both ways at once, as every link between a
//! fleet router and its agents does (states up, setpoints down).
//!
//! Regression (CI, issue 19: the `fleet_acl` test binary aborted with
//! "memory allocation of 140181021853216 bytes failed" inside rustls'
//! `check_error`, on a Zenoh TLS link's write task): zenoh-link-tls 1.10.2
//! reads and writes one rustls connection from two tasks through an
//! `UnsafeCell`, which rustls does not support (eclipse-zenoh/zenoh#2557).
//! Its reader swaps the connection's state out while the writer reads it,
//! and the writer clones torn memory. newheel carries the fix in
//! `edge/zenoh-link-tls` (each direction through `tokio::io::split`'s lock)
//! until upstream ships one. Without it this test aborts its process.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use newheel_net::open_with_config;
use newheel_tests::net::within;
use zenoh::Session;
use zenoh::qos::CongestionControl;

#[path = "common/tls.rs"]
mod tls;
use tls::{certificates, scratch, tls_endpoint};

/// Messages each side sends, bytes each, and the most time it may take.
const MESSAGES: u64 = 20_000;
const PAYLOAD_BYTES: usize = 8 * 1024;
const LIMIT: Duration = Duration::from_secs(60);

fn config(entries: &[(&str, String)]) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    for (key, value) in entries {
        c.insert_json5(key, value).unwrap();
    }
    c
}

/// A subscriber on `key` counting what arrives.
async fn count(
    session: &Session,
    key: &'static str,
) -> (zenoh::pubsub::Subscriber<()>, Arc<AtomicU64>) {
    let n = Arc::new(AtomicU64::new(0));
    let sink = n.clone();
    let sub = session
        .declare_subscriber(key)
        .callback(move |_| {
            sink.fetch_add(1, Ordering::Relaxed);
        })
        .await
        .unwrap();
    (sub, n)
}

/// Puts [`MESSAGES`] on `key` as fast as the link takes them.
async fn flood(session: Session, key: &'static str) {
    let payload = vec![0xA5_u8; PAYLOAD_BYTES];
    let publisher = session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
    for _ in 0..MESSAGES {
        publisher.put(payload.clone()).await.unwrap();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tls_link_carrying_traffic_both_ways_does_not_corrupt_its_connection() {
    let dir = scratch("tls-duplex");
    certificates(&dir, &[]);
    let path = |f: &str| serde_json::to_string(dir.join(f).to_str().unwrap()).unwrap();
    let quiet = [
        ("scouting/multicast/enabled", "false".to_owned()),
        ("scouting/gossip/enabled", "false".to_owned()),
    ];
    let mut listen = vec![
        ("mode", "\"peer\"".to_owned()),
        ("listen/endpoints", r#"["tls/127.0.0.1:0"]"#.to_owned()),
        (
            "adminspace",
            "{ enabled: true, permissions: { read: true, write: false } }".to_owned(),
        ),
        ("transport/link/tls/listen_certificate", path("router.pem")),
        (
            "transport/link/tls/listen_private_key",
            path("router-key.pem"),
        ),
        ("transport/link/tls/root_ca_certificate", path("ca.pem")),
    ];
    listen.extend(quiet.clone());
    let a = within("opening the listener", open_with_config(config(&listen)))
        .await
        .unwrap();
    let endpoint = tls_endpoint(&a).await;
    let mut connect = vec![
        ("mode", "\"client\"".to_owned()),
        (
            "connect/endpoints",
            serde_json::to_string(&[&endpoint]).unwrap(),
        ),
        ("transport/link/tls/root_ca_certificate", path("ca.pem")),
    ];
    connect.extend(quiet);
    let b = within("connecting over TLS", open_with_config(config(&connect)))
        .await
        .unwrap();
    let (_sub_a, at_a) = count(&a, "duplex/b2a").await;
    let (_sub_b, at_b) = count(&b, "duplex/a2b").await;
    // Both subscribers are known on both sides before the flood starts.
    let seen = async {
        while at_a.load(Ordering::Relaxed) == 0 || at_b.load(Ordering::Relaxed) == 0 {
            a.put("duplex/a2b", vec![0_u8]).await.unwrap();
            b.put("duplex/b2a", vec![0_u8]).await.unwrap();
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    };
    within("a first message each way", seen).await;
    let (ab, ba) = (at_b.load(Ordering::Relaxed), at_a.load(Ordering::Relaxed));
    let (to_b, to_a) = (
        tokio::spawn(flood(a.clone(), "duplex/a2b")),
        tokio::spawn(flood(b.clone(), "duplex/b2a")),
    );
    let both = tokio::time::timeout(LIMIT, async { tokio::join!(to_b, to_a) })
        .await
        .expect("both floods finish");
    both.0.unwrap();
    both.1.unwrap();
    // Blocking congestion control: every message arrives, in both
    // directions, over the one link.
    let arrived = || {
        (
            at_b.load(Ordering::Relaxed) - ab,
            at_a.load(Ordering::Relaxed) - ba,
        )
    };
    let all = async {
        // (At least: a first-message probe may still have been in flight.)
        while arrived().0 < MESSAGES || arrived().1 < MESSAGES {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    };
    if tokio::time::timeout(LIMIT, all).await.is_err() {
        let (to_b, to_a) = arrived();
        panic!("a to b {to_b} of {MESSAGES}, b to a {to_a} of {MESSAGES}: the link dropped");
    }
    b.close().await.unwrap();
    a.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
