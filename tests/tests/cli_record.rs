//! `newheel record` against a live robot: a clean stop (--duration) writes
//! the summary; `kill -9` leaves a file readable up to its last chunk;
//! `newheel replay --plot` draws it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::time::Duration;

use newheel_formats::record::Recording;
use newheel_tests::bin;
use newheel_tests::net::{Hub, online, spawn_body, spawn_wheel, wait_status};

const SQUARE: [(f64, f64, f64); 4] = [
    (0.3, 0.3, 0.0),
    (-0.3, 0.3, 0.0),
    (-0.3, -0.3, 0.0),
    (0.3, -0.3, 0.0),
];

fn tmp(name: &str) -> std::path::PathBuf {
    let p = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_file(&p);
    p
}

/// Waits until `check` passes on the recording at `path`, polling.
async fn wait_file(path: &Path, what: &str, check: impl Fn(&Recording) -> bool) -> Recording {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    loop {
        if let Ok(bytes) = std::fs::read(path)
            && let Ok(rec) = Recording::read(&bytes)
            && check(&rec)
        {
            return rec;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "{what}: not within 30 s"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn record_stops_cleanly_survives_kill_and_replays() {
    let hub = Hub::start().await;
    let _body = spawn_body(&hub, "rr").await;
    let mut wheels = Vec::new();
    for (k, m) in SQUARE.iter().enumerate() {
        wheels.push(spawn_wheel(&hub, &format!("w{}", k + 1), "rr", *m).await);
    }
    wait_status(&hub.session, "rr", "4 wheels", |st| online(st).len() == 4).await;
    let drive = tokio::process::Command::new(bin("newheel"))
        .args(["drive", "rr", "0.2", "0", "0.1", "-e", &hub.endpoint])
        .output()
        .await
        .unwrap();
    assert!(drive.status.success(), "{drive:?}");

    // A clean stop after --duration: summary and index, every channel.
    let clean = tmp("clean.mcap");
    let out = tokio::time::timeout(
        Duration::from_secs(60),
        tokio::process::Command::new(bin("newheel"))
            .args(["record", "rr"])
            .arg(&clean)
            .args(["--duration", "1.5", "-e", &hub.endpoint])
            .kill_on_drop(true)
            .output(),
    )
    .await
    .expect("newheel record --duration ends")
    .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let rec = Recording::open(&clean).unwrap();
    assert!(rec.complete, "no summary after a clean stop");
    for topic in [
        "newheel/rr/status",
        "newheel/rr/odom",
        "newheel/rr/events/mode",
        "newheel/rr/wheel/w1/setpoint",
        "newheel/rr/wheel/w4/state",
        "newheel/rr/viz/tf",
        "newheel/rr/viz/scene",
    ] {
        assert!(
            rec.count(topic) > 0,
            "no {topic} in {:?}",
            rec.channels.keys()
        );
    }
    // 1.5 s at 10 Hz status and 50 Hz setpoints, give or take start-up.
    let st = rec.count("newheel/rr/status");
    assert!((8..=17).contains(&st), "{st} statuses in 1.5 s");
    let sp = rec.count("newheel/rr/wheel/w1/setpoint");
    assert!((40..=90).contains(&sp), "{sp} setpoints in 1.5 s");
    assert!(
        rec.messages
            .windows(2)
            .all(|w| w[0].log_time <= w[1].log_time)
    );

    // Replay draws it.
    let svg = tmp("clean.svg");
    let out = std::process::Command::new(bin("newheel"))
        .arg("replay")
        .arg(&clean)
        .arg("--plot")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("foxglove.SceneUpdate") && table.contains("closed cleanly"));
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));

    // kill -9 mid-run: readable up to the last completed chunk.
    let cut = tmp("killed.mcap");
    let mut child = tokio::process::Command::new(bin("newheel"))
        .args(["record", "rr"])
        .arg(&cut)
        .args(["--flush-every", "0.2", "-e", &hub.endpoint])
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let early = wait_file(&cut, "two chunks", |r| {
        r.count("newheel/rr/status") >= 5 && r.count("newheel/rr/wheel/w2/state") > 0
    })
    .await;
    child.start_kill().unwrap(); // SIGKILL
    let status = child.wait().await.unwrap();
    assert!(!status.success());
    let rec = Recording::open(&cut).unwrap();
    assert!(
        !rec.complete,
        "a killed recorder cannot have written the summary"
    );
    assert!(
        rec.messages.len() >= early.messages.len(),
        "{} messages after the kill, {} before",
        rec.messages.len(),
        early.messages.len()
    );
    assert!(rec.count("newheel/rr/wheel/w3/setpoint") > 0);
    let out = std::process::Command::new(bin("newheel"))
        .arg("replay")
        .arg(&cut)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
}
