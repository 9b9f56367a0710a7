//! `newheel viz` as a user runs it (issue 18), checked with a client that
//! speaks Foxglove's WebSocket protocol (`foxglove.sdk.v1`) as the
//! Foxglove app does: two robots on a loopback hub, the CLI's live view on
//! port 0 (its URL read from what it prints), the advertised channels
//! (the recorder's own, for both robots), scene updates decoded for both,
//! and one robot leaving: its channels are unadvertised.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader};
use std::process::{Command as Process, Stdio};

use futures_util::{SinkExt, StreamExt};
use newheel_tests::net::{Agent, Hub, STEP, online, spawn_body_on, spawn_wheel_on, wait_status};
use newheel_tests::{ChildGuard, bin};
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::Message as Ws;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

const TRIANGLE: [(f64, f64, f64); 3] = [(0.3, 0.0, 0.0), (-0.15, 0.26, 0.0), (-0.15, -0.26, 0.0)];

async fn robot(hub: &Hub, id: &str) -> (Agent, Vec<Agent>) {
    let body = spawn_body_on(hub.peer().await, id);
    let mut wheels = Vec::new();
    for (k, m) in TRIANGLE.iter().enumerate() {
        wheels.push(spawn_wheel_on(
            hub.peer().await,
            &format!("w{}", k + 1),
            id,
            *m,
        ));
    }
    (body, wheels)
}

/// Starts `newheel viz --all` on port 0 and returns it with its URL.
fn viz(hub: &Hub) -> (ChildGuard, String) {
    let mut child = Process::new(bin("newheel"))
        .args(["viz", "--all", "--bind", "127.0.0.1:0", "-e", &hub.endpoint])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawning newheel viz");
    let stdout = child.stdout.take().expect("its stdout");
    let guard = ChildGuard(child);
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .expect("its first line");
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("ws://127.0.0.1:"))
        .unwrap_or_else(|| panic!("no ws:// URL in {line:?}"))
        .to_owned();
    (guard, url)
}

type Client =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The next message, within [`STEP`].
async fn next(ws: &mut Client, what: &str) -> Ws {
    match tokio::time::timeout(STEP, ws.next()).await {
        Ok(Some(Ok(m))) => m,
        other => panic!("waiting for {what}: {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_live_view_serves_both_robots_and_drops_the_one_that_leaves() {
    let hub = Hub::start().await;
    let (body1, _w1) = robot(&hub, "vz1").await;
    let (body2, _w2) = robot(&hub, "vz2").await;
    for r in ["vz1", "vz2"] {
        wait_status(&hub.session, r, "3 wheels", |st| online(st).len() == 3).await;
    }
    let (_viz, url) = viz(&hub);
    let mut req = url.as_str().into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, resp) = tokio::time::timeout(STEP, tokio_tungstenite::connect_async(req))
        .await
        .expect("connecting in time")
        .expect("connecting");
    assert_eq!(
        resp.headers().get("sec-websocket-protocol").unwrap(),
        "foxglove.sdk.v1"
    );

    // Advertised: the recorder's channels, for both robots.
    let mut topics: BTreeMap<String, (u64, String)> = BTreeMap::new();
    let want = |r: &str| {
        [
            format!("newheel/{r}/viz/scene"),
            format!("newheel/{r}/viz/tf"),
            format!("newheel/{r}/status"),
        ]
    };
    let wanted: Vec<String> = want("vz1").into_iter().chain(want("vz2")).collect();
    while !wanted.iter().all(|t| topics.contains_key(t)) {
        if let Ws::Text(t) = next(&mut ws, "the channels' advertisements").await {
            let v: Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().unwrap() {
                    let topic = c["topic"].as_str().unwrap().to_owned();
                    let schema = c["schemaName"].as_str().unwrap().to_owned();
                    assert_eq!(c["encoding"], "json", "{c}");
                    topics.insert(topic, (c["id"].as_u64().unwrap(), schema));
                }
            }
        }
    }
    assert_eq!(topics["newheel/vz1/viz/scene"].1, "foxglove.SceneUpdate");
    assert_eq!(topics["newheel/vz2/viz/tf"].1, "foxglove.FrameTransform");
    assert_eq!(topics["newheel/vz1/status"].1, "newheel.RobotStatus");

    // Subscribe to both scenes; decode an update of each.
    let scene = |r: &str| topics[&format!("newheel/{r}/viz/scene")].0;
    let subs = json!({"op": "subscribe", "subscriptions": [
        {"id": 1, "channelId": scene("vz1")},
        {"id": 2, "channelId": scene("vz2")},
    ]});
    ws.send(Ws::Text(subs.to_string().into())).await.unwrap();
    let mut seen = BTreeSet::new();
    while seen.len() < 2 {
        if let Ws::Binary(b) = next(&mut ws, "scene updates").await {
            assert_eq!(b[0], 0x01, "message data");
            let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
            let update: Value = serde_json::from_slice(&b[13..]).unwrap();
            let entities = update["entities"].as_array().unwrap();
            let robot = if sub == 1 { "vz1" } else { "vz2" };
            assert!(!entities.is_empty(), "{update}");
            assert_eq!(
                entities[0]["frame_id"],
                format!("{robot}/base_link"),
                "{update}"
            );
            seen.insert(sub);
        }
    }

    // vz2's body leaves: its channels are unadvertised, vz1's stay.
    body2.stop().await;
    let gone = loop {
        if let Ws::Text(t) = next(&mut ws, "vz2's channels unadvertised").await {
            let v: Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "unadvertise" {
                let ids: BTreeSet<u64> = v["channelIds"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|i| i.as_u64().unwrap())
                    .collect();
                if ids.contains(&scene("vz2")) {
                    break ids;
                }
            }
        }
    };
    assert!(!gone.contains(&scene("vz1")), "vz1's scene went too");
    body1.stop().await;
}
