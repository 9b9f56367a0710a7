//! The `newheel` CLI against a running robot, as an operator runs it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Stdio;
use std::time::Duration;

use newheel_tests::bin;
use newheel_tests::net::{Hub, online, spawn_body, spawn_wheel, wait_status};
use tokio::io::{AsyncBufReadExt, BufReader};

const SQUARE: [(f64, f64, f64); 4] = [
    (0.3, 0.3, 0.0),
    (-0.3, 0.3, 0.0),
    (-0.3, -0.3, 0.0),
    (0.3, -0.3, 0.0),
];

struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

async fn newheel(hub: &Hub, args: &[&str]) -> Out {
    let mut cmd = tokio::process::Command::new(bin("newheel"));
    cmd.args(args)
        .args(["-e", &hub.endpoint])
        .kill_on_drop(true);
    let out = tokio::time::timeout(Duration::from_secs(60), cmd.output())
        .await
        .unwrap_or_else(|_| panic!("newheel {args:?} hung"))
        .unwrap();
    Out {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn robots_status_and_commands_from_the_cli() {
    let hub = Hub::start().await;
    let _body = spawn_body(&hub, "rq").await;
    let mut wheels = Vec::new();
    for (k, m) in SQUARE.iter().enumerate() {
        wheels.push(spawn_wheel(&hub, &format!("w{}", k + 1), "rq", *m).await);
    }
    wait_status(&hub.session, "rq", "4 wheels", |st| online(st).len() == 4).await;

    let o = newheel(&hub, &["robots"]).await;
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains("rq") && o.stdout.contains("4/4"),
        "{}",
        o.stdout
    );
    let o = newheel(&hub, &["robots", "--json"]).await;
    let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    let r = v
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["robot"] == "rq")
        .unwrap_or_else(|| panic!("{v}"));
    assert_eq!(r["wheels"].as_array().unwrap().len(), 4);

    let o = newheel(&hub, &["status", "rq"]).await;
    assert_eq!(o.code, 0, "{}", o.stderr);
    for needle in ["omni", "w1", "w2", "w3", "w4"] {
        assert!(
            o.stdout.contains(needle),
            "status lacks {needle}: {}",
            o.stdout
        );
    }
    let o = newheel(&hub, &["status", "rq", "--json"]).await;
    let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(v["robot"], "rq");
    assert_eq!(v["dof"], 3);

    // Commands.
    let o = newheel(&hub, &["fail", "rq", "w3", "steer"]).await;
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stdout.contains("ackermann"), "{}", o.stdout);
    let o = newheel(&hub, &["repair", "rq", "w3"]).await;
    assert_eq!(o.code, 0);
    let o = newheel(&hub, &["mode", "rq", "diff"]).await;
    assert!(o.stdout.contains("diff"), "{}", o.stdout);
    let o = newheel(&hub, &["mode", "rq", "auto"]).await;
    assert_eq!(o.code, 0);
    let o = newheel(
        &hub,
        &["drive", "rq", "-0.2", "0", "0.1", "--duration", "0.5"],
    )
    .await;
    assert_eq!(o.code, 0, "{}", o.stderr);
    let o = newheel(&hub, &["stop", "rq"]).await;
    assert_eq!(o.code, 0);
    let o = newheel(
        &hub,
        &[
            "goto",
            "rq",
            "0.3",
            "0.1",
            "0.2",
            "--wait",
            "--wait-timeout",
            "40",
        ],
    )
    .await;
    assert_eq!(o.code, 0, "goto --wait: {}\n{}", o.stdout, o.stderr);
    let st = wait_status(&hub.session, "rq", "reached", |st| st.goal_reached).await;
    assert!((st.pose.x - 0.3).hypot(st.pose.y - 0.1) < 0.05);

    // Refusals and silence: clear messages, exit 1.
    let o = newheel(&hub, &["eject", "rq", "nope"]).await;
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("refused") && o.stderr.contains("nope"),
        "{}",
        o.stderr
    );
    let o = newheel(&hub, &["status", "ghost", "--timeout", "0.5"]).await;
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("ghost"), "{}", o.stderr);
    let o = newheel(
        &hub,
        &["drive", "ghost", "0.1", "0", "0", "--timeout", "0.5"],
    )
    .await;
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("no answer"), "{}", o.stderr);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn status_watch_streams_updates_and_faults() {
    let hub = Hub::start().await;
    let _body = spawn_body(&hub, "rw").await;
    let mut wheels = Vec::new();
    for (k, m) in SQUARE.iter().enumerate() {
        wheels.push(spawn_wheel(&hub, &format!("w{}", k + 1), "rw", *m).await);
    }
    wait_status(&hub.session, "rw", "4 wheels", |st| online(st).len() == 4).await;
    let mut child = tokio::process::Command::new(bin("newheel"))
        .args(["status", "rw", "--watch", "-e", &hub.endpoint])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    // The first update line (after any note about earlier faults).
    let first = tokio::time::timeout(Duration::from_secs(15), async {
        loop {
            let l = lines.next_line().await.unwrap().unwrap();
            if l.contains("omni") {
                return l;
            }
        }
    })
    .await
    .unwrap();
    assert!(first.contains("4/4"), "{first}");
    // A failure shows up as a FAULT line while watching.
    let o = newheel(&hub, &["fail", "rw", "w2", "drive"]).await;
    assert_eq!(o.code, 0);
    let fault = tokio::time::timeout(Duration::from_secs(15), async {
        loop {
            let l = lines.next_line().await.unwrap().unwrap();
            if l.contains("FAULT") && l.contains("w2") {
                return l;
            }
        }
    })
    .await
    .unwrap();
    assert!(fault.contains("drive"), "{fault}");
    let _ = child.kill().await;
}
