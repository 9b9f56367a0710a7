//! The hostile test of issue 13, replayed against real agent processes: a
//! plain Zenoh session on the same network plays the attacker. Each test
//! is named after the defect it pins; each attack is bounded in count and
//! time, goes only to loopback, and stops by itself.
//!
//! Set `NEWHEEL_TEST_LOGS=1` to see the agents' logs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use newheel_net::{decode_sample, encode_payload};
use newheel_schemas::{
    Command, CommandReply, DriveCommand, FailureFlags, InstanceId, Mount, PROTOCOL_VERSION,
    RobotId, RobotStatus, WheelId, WheelInfo, WheelLimits, WheelSetpoint, WheelState, WireFormat,
    keys,
};
use newheel_tests::net::{Hub, STEP, command, status, wait_status, within};
use newheel_tests::procs::{
    SQUARE, Sub, acked, body, drive, is_online, next_state, peer_flags, rss_mib, signal,
    spawn_logged, square, state_sub, token_instance,
};
use newheel_tests::{ChildGuard, run};
use zenoh::Session;
use zenoh::qos::CongestionControl;

const R: &str = "r1";

fn r() -> RobotId {
    RobotId::new(R).unwrap()
}

fn w(id: &str) -> WheelId {
    WheelId::new(id).unwrap()
}

/// A body and the four square wheels as processes, all online.
async fn robot(hub: &Hub, obs: &Session, extra: &[&str]) -> (ChildGuard, Vec<ChildGuard>) {
    let mut flags = peer_flags(hub);
    flags.extend(extra.iter().map(|s| (*s).to_owned()));
    let b = body(R, &flags);
    let wheels = square(R, &peer_flags(hub));
    wait_status(obs, R, "all four wheels online", |s| {
        SQUARE.iter().all(|(id, _)| is_online(s, id))
    })
    .await;
    (b, wheels)
}

async fn put<T: serde::Serialize>(s: &Session, key: &str, v: &T) {
    let (payload, encoding) = encode_payload(v, WireFormat::Postcard).unwrap();
    within("a put", s.put(key, payload).encoding(encoding))
        .await
        .unwrap();
}

/// The largest |speed| of wheel `id` in its states over `secs`.
async fn peak_speed(sub: &Sub, id: &str, secs: f64) -> f64 {
    let end = Instant::now() + Duration::from_secs_f64(secs);
    let mut peak: f64 = 0.0;
    while let Ok(Ok(s)) = tokio::time::timeout_at(end.into(), sub.recv_async()).await {
        let Some((_, wheel)) = keys::parse_wheel_leaf(s.key_expr().as_str(), "state") else {
            continue;
        };
        if wheel.as_str() == id
            && let Ok(st) = decode_sample::<WheelState>(&s)
        {
            peak = peak.max(st.speed.abs());
        }
    }
    peak
}

fn forged_setpoint(wheel: InstanceId, body: InstanceId) -> WheelSetpoint {
    WheelSetpoint {
        instance: wheel,
        body,
        seq: u64::MAX,
        stamp: 1e300,
        heading: 0.0,
        speed: 0.6,
        heading_rate: 0.0,
        accel: 0.0,
        force: 0.0,
        lifetime: 1e300,
    }
}

/// Regression (forged-setpoint runaway): three setpoints with w1's real
/// instance id, seq 2^64 - 1, stamp and lifetime 1e300 and 0.6 m/s made w1
/// drive for good, ignoring the body, while `newheel stop` answered "ok".
/// Now: out of range is refused at decoding, an in-range forgery with a
/// far sequence jump is refused while the body's stream is live, a
/// setpoint from another body is refused, and `stop` stops w1.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forged_setpoint_runaway_is_refused_and_stop_stops_the_wheel() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let (_body, _wheels) = robot(&hub, &obs, &[]).await;
    let states = state_sub(&obs, R).await;
    let w1 = token_instance(&obs, &format!("newheel/{R}/wheel/w1/alive/*")).await;
    let body_inst = token_instance(&obs, &keys::body_alive_all(&r())).await;
    assert!(acked(
        &command(&obs, R, &drive(0.1), WireFormat::Postcard).await
    ));
    next_state(&states, "w1 driving", |id, s| id == "w1" && s.speed > 0.05).await;

    let key = keys::wheel_setpoint(&r(), &w("w1"));
    let exact = forged_setpoint(w1, body_inst);
    let in_range = WheelSetpoint {
        stamp: 1e8,
        lifetime: 1.0,
        ..exact
    };
    let other_body = WheelSetpoint {
        body: InstanceId(1),
        seq: 1,
        ..in_range
    };
    // Apart enough that each is handled, not overwritten in the wheel's
    // latest-wins slot.
    for sp in [exact, in_range, other_body].iter().cycle().take(9) {
        put(&obs, &key, sp).await;
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let peak = peak_speed(&states, "w1", 0.5).await;
    assert!(peak < 0.2, "w1 ran away at {peak} m/s");

    let reply = command(&obs, R, &Command::Stop, WireFormat::Postcard).await;
    assert!(acked(&reply), "{reply:?}");
    // Stopped (the drive ramps down at its acceleration limit), and stays so.
    next_state(&states, "w1 stopped", |id, s| {
        id == "w1" && s.speed.abs() < 0.01
    })
    .await;
    let after = peak_speed(&states, "w1", 0.5).await;
    assert!(after < 0.01, "w1 moves after stop: {after} m/s");
    let (_, st, _) = next_state(&states, "w1's count", |id, _| id == "w1").await;
    // The three out of range always; most of the rest (a setpoint can
    // still be overwritten in the wheel's latest-wins slot).
    assert!(st.refused >= 6, "refused {}", st.refused);
}

/// Regression (forged-state lock-out): three states with w1's admitted
/// instance, seq 2^63 and stamp 1e300 made the body drop every later real
/// state of w1 until its agent restarted.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forged_state_lockout_the_wheel_stays_online_and_followed() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let (_body, _wheels) = robot(&hub, &obs, &[]).await;
    let w1 = token_instance(&obs, &format!("newheel/{R}/wheel/w1/alive/*")).await;
    let forged = WheelState {
        yaw_rate: None,
        hw_ignored: 0,
        instance: w1,
        seq: 1 << 63,
        stamp: 1e300,
        heading: 1.0,
        speed: 0.0,
        heading_rate: 0.0,
        current: 0.0,
        setpoint_seq: 0,
        holding: false,
        failures: FailureFlags::HEALTHY,
        info_rev: 1,
        refused: 0,
    };
    let key = keys::wheel_state(&r(), &w("w1"));
    // Out of range (refused when decoded), then in range with the far
    // jump, sprayed so that some are the newest when the body drains its
    // latest-wins map of states.
    for _ in 0..3 {
        put(&obs, &key, &forged).await;
    }
    let in_range = WheelState {
        stamp: 1e8,
        ..forged
    };
    for _ in 0..50 {
        put(&obs, &key, &in_range).await;
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    assert!(acked(
        &command(&obs, R, &drive(0.1), WireFormat::Postcard).await
    ));
    // The body keeps taking w1's real states: it sees w1 roll.
    let s = wait_status(&obs, R, "w1 online and rolling", |s| {
        s.wheels
            .iter()
            .any(|w| w.id.as_str() == "w1" && w.online && w.speed > 0.05)
    })
    .await;
    assert!(s.refused.states >= 4, "{:?}", s.refused);
    // Lock-out was for good; a lost-and-back under load is not. A second
    // later w1 is still followed.
    let later = wait_status(&obs, R, "a second later", |x| x.t > s.t + 1.0).await;
    assert!(
        later
            .wheels
            .iter()
            .any(|w| w.id.as_str() == "w1" && w.online && w.speed > 0.05),
        "{later:#?}"
    );
}

fn fake_info(id: &str, inst: InstanceId, f: impl FnOnce(&mut WheelInfo)) -> WheelInfo {
    let mut info = WheelInfo {
        protocol: PROTOCOL_VERSION,
        id: w(id),
        instance: inst,
        robot: r(),
        mount: Mount {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        },
        limits: WheelLimits::default(),
        failures: FailureFlags::HEALTHY,
        state_period: 0.02,
        rev: 1,
        detections: vec![],
    };
    f(&mut info);
    info
}

/// Regression (fake wheels with finite nonsense): a fake wheel with mount
/// x = 1e9, max_speed 1e300 or a state period of 1e-9 s was admitted (the
/// last one lost and back 200 times a second, each time reconfiguring).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fake_wheels_with_finite_nonsense_are_never_admitted() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let (_body, _wheels) = robot(&hub, &obs, &[]).await;
    let fakes = [
        fake_info("w7", InstanceId(7), |i| i.mount.x = 1e9),
        fake_info("w8", InstanceId(8), |i| i.limits.max_speed = 1e300),
        fake_info("w9", InstanceId(9), |i| i.state_period = 1e-9),
    ];
    let mut held = Vec::new();
    for info in fakes {
        let (payload, encoding) = encode_payload(&info, WireFormat::Postcard).unwrap();
        let key = keys::wheel_info(&r(), &info.id);
        let queryable = within(
            "a fake info queryable",
            obs.declare_queryable(key.clone()).callback(move |q| {
                let _ = zenoh::Wait::wait(
                    q.reply(key.as_str(), payload.clone())
                        .encoding(encoding.clone()),
                );
            }),
        )
        .await
        .unwrap();
        let token = within(
            "a fake token",
            obs.liveliness()
                .declare_token(keys::wheel_alive(&r(), &info.id, info.instance)),
        )
        .await
        .unwrap();
        held.push((queryable, token));
    }
    let s = wait_status(&obs, R, "three announcements refused", |s| {
        s.refused.announcements >= 3
    })
    .await;
    let ids: Vec<&str> = s.wheels.iter().map(|w| w.id.as_str()).collect();
    assert_eq!(ids, ["w1", "w2", "w3", "w4"], "{s:#?}");
    assert_eq!(s.dof, 3);
    drop(held);
}

/// Regression (NaN state accepted): a NaN state was taken and showed its
/// wheel online with `heading: null`. It is dropped and counted, and it
/// never brings a lost wheel back online.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn nan_state_is_dropped_counted_and_never_marks_a_wheel_online() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let (_body, wheels) = robot(&hub, &obs, &[]).await;
    let w1 = token_instance(&obs, &format!("newheel/{R}/wheel/w1/alive/*")).await;
    let pid = wheels[0].pid();
    signal(pid, "-STOP");
    wait_status(&obs, R, "w1 lost", |s| !is_online(s, "w1")).await;
    let key = keys::wheel_state(&r(), &w("w1"));
    for k in 0..50u64 {
        let nan = WheelState {
            yaw_rate: None,
            hw_ignored: 0,
            instance: w1,
            seq: 1_000_000 + k,
            stamp: 1.0,
            heading: f64::NAN,
            speed: f64::NAN,
            heading_rate: 0.0,
            current: 0.0,
            setpoint_seq: 0,
            holding: false,
            failures: FailureFlags::HEALTHY,
            info_rev: 1,
            refused: 0,
        };
        put(&obs, &key, &nan).await;
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let s = wait_status(&obs, R, "NaN states counted", |s| s.refused.states >= 50).await;
    assert!(!is_online(&s, "w1"), "a NaN state brought w1 back: {s:#?}");
    signal(pid, "-CONT");
    let s = wait_status(&obs, R, "w1 back", |s| is_online(s, "w1")).await;
    let h = s
        .wheels
        .iter()
        .find(|w| w.id.as_str() == "w1")
        .unwrap()
        .heading;
    assert!(h.is_finite(), "{h}");
}

fn lost_faults(s: &RobotStatus) -> usize {
    s.faults
        .iter()
        .filter(|f| f.message.contains(" lost"))
        .count()
}

/// Regression (one big payload stalls the body): Zenoh reassembled a
/// 400 MB query before newheel's 64 KiB check, the body grew by 360 MB,
/// stalled 600 ms and dropped all four wheels at once. The transport now
/// drops it fragment by fragment.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_100_mb_query_neither_stalls_the_body_nor_drops_a_wheel() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let (body, wheels) = robot(&hub, &obs, &[]).await;
    let before = status(&obs, R).await.expect("a status");
    let (body_rss, wheel_rss) = (rss_mib(body.pid()), rss_mib(wheels[0].pid()));
    let big = vec![b' '; 100 << 20];
    let attacker = hub.peer().await;
    let replies = within(
        "a 100 MB query",
        attacker
            .get(keys::cmd(&r()))
            .payload(big.clone())
            .timeout(Duration::from_secs(5)),
    )
    .await
    .unwrap();
    let answered = within("the query's end", async {
        let mut n = 0;
        while let Ok(r) = replies.recv_async().await {
            n += usize::from(r.result().is_ok());
        }
        n
    })
    .await;
    within(
        "a 100 MB put on w1's setpoint",
        attacker
            .put(keys::wheel_setpoint(&r(), &w("w1")), big)
            .congestion_control(CongestionControl::Block),
    )
    .await
    .unwrap();
    drop(attacker);
    // A status from after the attack, every wheel still there.
    let after = wait_status(&obs, R, "a fresh status", |s| s.t > before.t + 1.0).await;
    assert!(
        SQUARE.iter().all(|(id, _)| is_online(&after, id)),
        "{after:#?}"
    );
    assert_eq!(
        lost_faults(&after),
        lost_faults(&before),
        "{:#?}",
        after.faults
    );
    assert_eq!(answered, 0, "the oversized query reached the body");
    let grew = rss_mib(body.pid()) - body_rss;
    assert!(grew < 50.0, "the body grew by {grew:.0} MiB");
    let grew = rss_mib(wheels[0].pid()) - wheel_rss;
    assert!(grew < 30.0, "w1 grew by {grew:.0} MiB");
}

/// Regression (logs can be flooded): 100,000 NaN `cmd_vel` puts in 0.2 s
/// wrote 18,700 WARN lines, and every fake token one more.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn log_rate_limit_a_flood_of_refusals_is_a_few_lines_with_counts() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let dir = std::env::temp_dir().join(format!("newheel-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("body.log");
    let mut flags = peer_flags(&hub);
    flags.extend(["--robot".to_owned(), R.to_owned()]);
    let _body = spawn_logged("body-agent", &flags, &log);
    let _wheels = square(R, &peer_flags(&hub));
    wait_status(&obs, R, "online", |s| {
        SQUARE.iter().all(|(id, _)| is_online(s, id))
    })
    .await;
    let nan = DriveCommand {
        vx: f64::NAN,
        vy: 0.0,
        wz: 0.0,
        duration: None,
    };
    let (payload, encoding) = encode_payload(&nan, WireFormat::Postcard).unwrap();
    let key = keys::cmd_vel(&r());
    let publisher = within("a publisher", obs.declare_publisher(key))
        .await
        .unwrap();
    for _ in 0..20_000 {
        within(
            "a cmd_vel put",
            publisher.put(payload.clone()).encoding(encoding.clone()),
        )
        .await
        .unwrap();
    }
    // Fake tokens too: each one's info fetch fails.
    let mut tokens = Vec::new();
    for k in 0..30u64 {
        let t = obs.liveliness().declare_token(keys::wheel_alive(
            &r(),
            &w(&format!("fake{k}")),
            InstanceId(k + 1),
        ));
        tokens.push(within("a fake token", t).await.unwrap());
    }
    let s = wait_status(&obs, R, "the flood counted", |s| {
        s.refused.cmd_vel >= 1_000 && s.refused.announcements >= 30
    })
    .await;
    // The summaries are written once their second has passed: wait for
    // the cmd_vel one.
    let deadline = Instant::now() + STEP;
    let text = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if text.contains("cmd_vel twists in the last") {
            break text;
        }
        assert!(Instant::now() < deadline, "no summary line in:\n{text}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let refusals: Vec<&str> = text.lines().filter(|l| l.contains("refused")).collect();
    assert!(
        refusals.len() <= 10,
        "{} refusal lines for {:?}:\n{}",
        refusals.len(),
        s.refused,
        refusals.join("\n")
    );
    assert!(
        refusals
            .iter()
            .any(|l| l.contains("cmd_vel twists in the last")),
        "{text}"
    );
    drop(tokens);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Waits for a child to exit; its code and stderr.
fn wait_exit(mut child: std::process::Child) -> (i32, String) {
    let deadline = Instant::now() + STEP;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                use std::io::Read;
                let _ = e.read_to_string(&mut err);
            }
            return (status.code().unwrap_or(-1), err);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("the child did not exit within {STEP:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn goto_wait(hub: &Hub) -> std::process::Child {
    std::process::Command::new(newheel_tests::bin("newheel"))
        .args(["goto", R, "5", "0", "0", "--wait", "-e", &hub.endpoint])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Regression (`goto --wait` on a dead robot): it waited out the whole
/// 120 s when every wheel was gone or the body was dead, printing "mode
/// immobile" 216 times. It gives up now, saying which.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn goto_wait_on_a_dead_robot_gives_up_with_the_reason() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let (body, wheels) = robot(&hub, &obs, &[]).await;
    let child = goto_wait(&hub);
    wait_status(&obs, R, "the goal taken", |s| s.goal.is_some()).await;
    drop(wheels);
    let s = wait_status(&obs, R, "immobile, the goal dropped", |s| {
        s.dof == 0 && s.goal.is_none()
    })
    .await;
    assert!(
        s.faults.iter().any(|f| f.message.contains("abandoned")),
        "{:#?}",
        s.faults
    );
    let (code, err) = tokio::task::spawn_blocking(move || wait_exit(child))
        .await
        .unwrap();
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("immobile"), "{err}");
    assert!(err.matches("mode immobile").count() <= 1, "{err}");

    // A body that dies under a waiting goto.
    let _wheels = square(R, &peer_flags(&hub));
    wait_status(&obs, R, "wheels back", |s| {
        SQUARE.iter().all(|(id, _)| is_online(s, id))
    })
    .await;
    let child = goto_wait(&hub);
    wait_status(&obs, R, "the goal taken", |s| s.goal.is_some()).await;
    signal(body.pid(), "-KILL");
    let (code, err) = tokio::task::spawn_blocking(move || wait_exit(child))
        .await
        .unwrap();
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("went away") || err.contains("no status"),
        "{err}"
    );
}

/// Regression (lifetime bound): `body-agent --setpoint-lifetime 3600` was
/// accepted. Both agents refuse a lifetime over 1 s, naming the flag.
#[test]
fn lifetime_bound_agents_refuse_lifetimes_over_one_second() {
    let out = run(
        "body-agent",
        &[
            "--robot",
            R,
            "--setpoint-lifetime",
            "3600",
            "-e",
            "tcp/127.0.0.1:1",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("--setpoint-lifetime"), "{err}");
    let out = run(
        "wheel-agent",
        &[
            "--id",
            "w1",
            "--max-setpoint-lifetime",
            "3600",
            "-e",
            "tcp/127.0.0.1:1",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("--max-setpoint-lifetime"), "{err}");
}

/// Regression (two bodies started at once: the earlier one exited): one
/// body keeps the robot, and it is the one with the lower instance id,
/// which orders by start time to the microsecond.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_bodies_started_at_once_the_later_refuses_to_run() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let spawn = || {
        std::process::Command::new(newheel_tests::bin("body-agent"))
            .args([
                "--robot",
                "r2",
                "-e",
                &hub.endpoint,
                "-l",
                "tcp/127.0.0.1:0",
            ])
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut a = spawn();
    let mut b = spawn();
    let deadline = Instant::now() + STEP;
    let (loser, survivor) = loop {
        if a.try_wait().unwrap().is_some() {
            break (a, b);
        }
        if b.try_wait().unwrap().is_some() {
            break (b, a);
        }
        assert!(Instant::now() < deadline, "both bodies are still running");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    let survivor = ChildGuard(survivor);
    let (code, err) = wait_exit(loser);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("started earlier") || err.contains("refusing to start a second"),
        "{err}"
    );
    let theirs = err
        .split("this one (instance ")
        .nth(1)
        .and_then(|t| t.get(..16))
        .and_then(InstanceId::from_chunk)
        .expect("the loser's instance in its message");
    let kept = token_instance(&obs, "newheel/r2/body/*").await;
    assert!(kept < theirs, "kept {kept}, refused {theirs}");
    drop(survivor);
}

/// A command reply's reason, for messages.
fn reason(r: &CommandReply) -> &str {
    match r {
        CommandReply::Error { reason, .. } => reason,
        CommandReply::Ack { detail } => detail,
    }
}

/// Regression (finite nonsense accepted, over the wire): an ICR of 1e300
/// and a goal heading of 1e300 rad were taken by the body process.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn far_icr_and_absurd_goals_are_refused_by_the_body_process() {
    let hub = Hub::start().await;
    let obs = hub.peer().await;
    let (_body, _wheels) = robot(&hub, &obs, &[]).await;
    for (json, field) in [
        (
            r#"{"mode": {"mode": "omni", "icr": {"x": 1e300, "y": 0}}}"#,
            "mode.icr.x",
        ),
        (
            r#"{"goto": {"x": 1, "y": 1, "theta": 1e300}}"#,
            "goto.theta",
        ),
    ] {
        let reply = newheel_tests::net::send_raw(
            &obs,
            R,
            json.as_bytes().to_vec(),
            zenoh::bytes::Encoding::APPLICATION_JSON,
        )
        .await;
        assert!(
            matches!(
                &reply,
                CommandReply::Error {
                    code: newheel_schemas::ErrorCode::OutOfRange,
                    ..
                }
            ),
            "{reply:?}"
        );
        assert!(reason(&reply).contains(field), "{reply:?}");
        assert!(reason(&reply).len() < 160, "{reply:?}");
    }
    let s = status(&obs, R).await.unwrap();
    assert_eq!(s.mode, newheel_schemas::MotionMode::Omni);
    assert!(s.goal.is_none());
}
