//! `newheel attach` as a user runs it (issue 18): against `sim-agent
//! serve` with two robots whose agents run as separate processes, a
//! module is moved from one robot to the other and both bodies
//! reconfigure; a refused attach and a missing simulator exit 1 with the
//! reason. Everything on 127.0.0.1; every process is killed by pid when
//! its guard drops.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Output;

use newheel_tests::net::{online, wait_status};
use newheel_tests::procs::spawn;
use newheel_tests::routers::{client, free_port, wait_for_port};
use newheel_tests::{ChildGuard, bin, robot_file};

const SECOND: &str = r#"
id = "ra2"
mass = 12.0

[[wheels]]
id = "x1"
x = 0.35
y = 0.0
radius = 0.1

[[wheels]]
id = "x2"
x = -0.175
y = 0.3
radius = 0.1

[[wheels]]
id = "x3"
x = -0.175
y = -0.3
radius = 0.1
"#;

fn newheel(endpoint: &str, args: &[&str]) -> Output {
    std::process::Command::new(bin("newheel"))
        .args(args)
        .args(["-e", endpoint])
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

/// The agents of one robot as processes on the simulator's router.
fn agents(robot: &str, wheels: &[&str], endpoint: &str) -> Vec<ChildGuard> {
    let zenoh = ["-e", endpoint, "-l", "tcp/127.0.0.1:0"].map(String::from);
    let mut v = vec![spawn(
        "body-agent",
        &[["--robot", robot].map(String::from).as_slice(), &zenoh].concat(),
    )];
    for w in wheels {
        let args = [
            ["--id", w, "--hardware", "sim"]
                .map(String::from)
                .as_slice(),
            &zenoh,
        ]
        .concat();
        v.push(spawn("wheel-agent", &args));
    }
    v
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn attach_moves_a_module_to_another_robot_and_both_bodies_reconfigure() {
    let dir = std::env::temp_dir().join(format!("newheel-attach-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let second = dir.join("ra2.toml");
    std::fs::write(&second, SECOND).unwrap();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let square = robot_file("square4");
    let _sim = spawn(
        "sim-agent",
        &[
            "serve".to_owned(),
            "--robot".to_owned(),
            square.display().to_string(),
            "--robot".to_owned(),
            second.display().to_string(),
            "--listen".to_owned(),
            endpoint.clone(),
        ],
    );
    // The sim's router must be up before the agents connect.
    wait_for_port(port).await;
    let s = client(&endpoint).await;
    let _r1 = agents("r1", &["w1", "w2", "w3", "w4"], &endpoint);
    let _r2 = agents("ra2", &["x1", "x2", "x3"], &endpoint);
    wait_status(&s, "r1", "r1's 4 modules", |st| online(st).len() == 4).await;
    wait_status(&s, "ra2", "ra2's 3 modules", |st| online(st).len() == 3).await;

    let out = newheel(&endpoint, &["attach", "w4", "ra2", "--mount", "-0.35,0,0"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("w4 attached to ra2"), "{}", text(&out));
    wait_status(&s, "ra2", "w4 joined ra2", |st| {
        online(st) == ["w4", "x1", "x2", "x3"]
    })
    .await;
    wait_status(&s, "r1", "w4 gone from r1", |st| {
        online(st) == ["w1", "w2", "w3"]
    })
    .await;

    // Refused: the simulator has no such module; exit 1 with its reason.
    let out = newheel(&endpoint, &["attach", "w9", "ra2", "--mount", "0,0,0"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(text(&out).contains("no module w9"), "{}", text(&out));
    // Refused before anything is sent: a mount out of range (exit 2).
    let out = newheel(&endpoint, &["attach", "w4", "ra2", "--mount", "1e9,0,0"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn attach_without_a_simulator_exits_1_and_says_why() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = newheel(
        &endpoint,
        &[
            "attach",
            "w5",
            "r1",
            "--mount",
            "0.3,0.3,0",
            "--timeout",
            "0.5",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        text(&out).contains("no simulator answered"),
        "{}",
        text(&out)
    );
}
