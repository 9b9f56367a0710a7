//! Faults, with real processes (issue 6): a wheel agent killed, the body
//! agent killed and restarted, the router restarted under client-mode
//! agents, a wheel frozen and thawed.
//!
//! Every agent is a child process of the test (a [`ChildGuard`] kills it
//! if the test fails); faults are injected with `kill -KILL`, `-STOP` and
//! `-CONT` on its pid. Every listener and connection is on 127.0.0.1 and
//! multicast scouting stays off. The times measured are printed on stderr
//! (`cargo test --release -p newheel-tests --test faults -- --nocapture`).
//!
//! Set `NEWHEEL_TEST_LOGS=1` to see the agents' logs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use newheel_schemas::{Command, GotoCommand, WireFormat};
use newheel_tests::bench::failsafe::body_failover;
use newheel_tests::net::{Hub, STEP, command, online, status, wait_status, within};
use newheel_tests::procs::{
    acked, all_wheels, body, drain, drive, is_online, next_state, next_status, peer_flags, signal,
    square, state_sub, status_sub,
};
use newheel_tests::routers::{client, client_flags, free_port, start_router};
use newheel_wheel_agent::core::DEFAULT_STATE_PERIOD;

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killed_wheel_agent_body_reconfigures_and_reaches_the_goal() {
    const R: &str = "fk1";
    let hub = Hub::start().await;
    let s = &hub.session;
    let statuses = status_sub(s, R).await;
    let flags = peer_flags(&hub);
    let mut wheels = square(R, &flags);
    let _body = body(R, &flags);
    next_status(&statuses, "4 wheels online", |st| online(st).len() == 4).await;

    // A short goal straight ahead; kill w4 as soon as the robot moves.
    let goal = GotoCommand {
        x: 0.5,
        y: 0.0,
        theta: 0.0,
    };
    assert!(acked(
        &command(s, R, &Command::Goto(goal), WireFormat::Postcard).await
    ));
    next_status(&statuses, "moving", |st| st.pose.x > 0.05).await;
    let w4 = wheels.pop().unwrap();
    let t0 = Instant::now();
    signal(w4.pid(), "-KILL");
    let (at, st) = next_status(&statuses, "w4 offline", |st| !is_online(st, "w4")).await;
    eprintln!(
        "faults: wheel kill -9 -> reconfigured in {:.1} ms",
        ms(at - t0)
    );
    // Reconfigured: three wheels online, the model rebuilt on them (still
    // holonomic), and the goal not yet reached when it happened.
    assert_eq!(online(&st), vec!["w1", "w2", "w3"], "{st:#?}");
    assert_eq!(st.dof, 3, "{st:#?}");
    assert!(!st.goal_reached, "reached before the fault: {st:#?}");
    assert!(st.pose.x < goal.x - 0.05, "{st:#?}");

    // With ideal hardware the odometry is from the wheel states: the body's
    // own judgement of the goal, at the planner's 2 cm / 0.02 rad.
    let (at, st) = next_status(&statuses, "the goal reached on 3 wheels", |st| {
        st.goal_reached
    })
    .await;
    eprintln!(
        "faults: goal reached on 3 wheels {:.1} ms after the kill",
        ms(at - t0)
    );
    assert_eq!(online(&st), vec!["w1", "w2", "w3"], "{st:#?}");
    let (dx, dy) = (st.pose.x - goal.x, st.pose.y - goal.y);
    assert!(dx.hypot(dy) < 0.03, "pose {:?} vs goal {goal:?}", st.pose);
    assert!(st.pose.theta.abs() < 0.03, "pose {:?}", st.pose);
    drop(w4);
}

/// Also the regression test for "restarted body ignored as stale": the
/// wheels dropped a restarted body's setpoints (its sequence and clock start
/// from zero again) for as long as the dead body had run; the first body
/// therefore runs well over a second before it is killed. How long the
/// stop and the take-over took is `newheel-bench failsafe`'s figure.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killed_body_agent_wheels_stop_and_a_restarted_body_is_not_ignored_as_stale() {
    let hub = Hub::start().await;
    let f = body_failover(&hub, "fk2").await.unwrap();
    eprintln!(
        "faults: body kill -9 -> all 4 wheels holding in {:.1} ms (bound {:.0} ms); restart -> 4 online {:.1} ms, resumed {:.1} ms",
        f.stop_s * 1e3,
        f.stop_bound_s * 1e3,
        f.online_s * 1e3,
        f.resumed_s * 1e3
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn router_restart_client_agents_reconnect_and_the_robot_recovers() {
    const R: &str = "fk3";
    // A free port: bind port 0, read it, let it go. Another process could
    // take it between the drop and the router's bind (a race we accept on
    // a test machine; the router then fails to start and the test says
    // so). The restart needs a fixed port, which is why port 0 cannot be
    // handed to the router itself.
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router = start_router(&endpoint, port, &[]).await;
    let flags = client_flags(&endpoint);
    let _wheels = square(R, &flags);
    let _body = body(R, &flags);
    {
        let s = client(&endpoint).await;
        let statuses = status_sub(&s, R).await;
        next_status(&statuses, "4 wheels online", |st| online(st).len() == 4).await;
        assert!(acked(
            &command(&s, R, &drive(0.2), WireFormat::Postcard).await
        ));
        next_status(&statuses, "moving", |st| st.twist.vx > 0.15).await;
        let _ = within("closing the client", s.close()).await;
    }

    // The router dies without a goodbye. Once its port refuses
    // connections its sockets are closed, and every client has seen its
    // connection reset (on loopback, at once).
    signal(router.pid(), "-KILL");
    drop(router);
    let deadline = Instant::now() + STEP;
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
        assert!(Instant::now() < deadline, "the router's port still answers");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let t0 = Instant::now();
    let _router = start_router(&endpoint, port, &[]).await;
    let listening = t0.elapsed();

    // No manual action: the agents reconnect by themselves and the body
    // sees its four wheels again.
    let s = client(&endpoint).await;
    let start = Instant::now();
    let mut last = None;
    let answered = loop {
        if let Some(st) = status(&s, R).await {
            if online(&st).len() == 4 {
                break Instant::now();
            }
            last = Some(st);
        }
        assert!(
            start.elapsed() < STEP,
            "no status with 4 wheels online after the router restart; last: {last:#?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    // Commands work: the robot drives again, its wheels following.
    let statuses = status_sub(&s, R).await;
    let states = state_sub(&s, R).await;
    assert!(acked(
        &command(&s, R, &Command::Stop, WireFormat::Postcard).await
    ));
    assert!(acked(&command(&s, R, &drive(-0.2), WireFormat::Json).await));
    let (moving, _) = next_status(&statuses, "driving backwards", |st| st.twist.vx < -0.15).await;
    all_wheels(&states, "tracking a setpoint", |st| {
        !st.holding && st.speed.abs() > 0.15
    })
    .await;
    eprintln!(
        "faults: router restart -> listening {:.1} ms, status with 4 online {:.1} ms, driving {:.1} ms",
        ms(listening),
        ms(answered - t0),
        ms(moving - t0)
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frozen_wheel_is_dropped_by_the_watchdog_and_rejoins_when_thawed() {
    const R: &str = "fk4";
    let hub = Hub::start().await;
    let s = &hub.session;
    let statuses = status_sub(s, R).await;
    let states = state_sub(s, R).await;
    let flags = peer_flags(&hub);
    let wheels = square(R, &flags);
    let _body = body(R, &flags);
    next_status(&statuses, "4 wheels online", |st| online(st).len() == 4).await;
    assert!(acked(
        &command(s, R, &drive(0.2), WireFormat::Postcard).await
    ));
    let (_, before, _) = next_state(&states, "w4 tracking", |w, st| {
        w == "w4" && st.setpoint_seq > 0 && !st.holding
    })
    .await;

    let w4 = &wheels[3];
    drain(&statuses);
    let t0 = Instant::now();
    signal(w4.pid(), "-STOP");
    let (at, st) = next_status(&statuses, "w4 offline", |st| !is_online(st, "w4")).await;
    let dropped = (at - t0).as_secs_f64();
    // The watchdog drops a wheel silent for 3 of its state periods, counted
    // from the arrival of its last state (which came before the SIGSTOP);
    // it looks every 5 ms; plus the load margin.
    // (How soon is `newheel-bench discovery`'s freeze figure.)
    eprintln!(
        "faults: wheel SIGSTOP -> offline in {:.1} ms (3 state periods: {:.0} ms)",
        dropped * 1e3,
        3e3 * DEFAULT_STATE_PERIOD
    );
    assert_eq!(online(&st), vec!["w1", "w2", "w3"], "{st:#?}");

    // Thawed, it rejoins: online again, and applying the body's new
    // setpoints (its setpoint_seq advances past what it had when frozen).
    drain(&states);
    let t1 = Instant::now();
    signal(w4.pid(), "-CONT");
    let (back, st) = next_status(&statuses, "w4 online again", |st| is_online(st, "w4")).await;
    assert_eq!(online(&st).len(), 4, "{st:#?}");
    let (_, first, _) = next_state(&states, "w4 applying a new setpoint", |w, st| {
        w == "w4" && st.setpoint_seq > before.setpoint_seq
    })
    .await;
    let (_, later, applied) = next_state(&states, "w4's setpoints advancing", |w, st| {
        w == "w4" && st.setpoint_seq > first.setpoint_seq && !st.holding
    })
    .await;
    eprintln!(
        "faults: wheel SIGCONT -> online {:.1} ms, setpoints advancing {:.1} ms (seq {} -> {})",
        ms(back - t1),
        ms(applied - t1),
        before.setpoint_seq,
        later.setpoint_seq
    );
}

/// Regression (the demo on a loaded 2-core machine: the body dropped all
/// four wheels at once, "lost (no state for 81 ms)" four times within a
/// millisecond, and rediscovered them): a body frozen for 150 ms (SIGSTOP,
/// then SIGCONT) finds every wheel silent in the same instant, which is
/// its own stall, not four failures. It holds, and resumes with every
/// wheel and no reconfiguration.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_frozen_for_150_ms_resumes_with_every_wheel_and_no_reconfiguration() {
    const R: &str = "fz4";
    let hub = Hub::start().await;
    let s = &hub.session;
    let statuses = status_sub(s, R).await;
    let states = state_sub(s, R).await;
    let flags = peer_flags(&hub);
    let _wheels = square(R, &flags);
    let body = body(R, &flags);
    next_status(&statuses, "4 wheels online", |st| online(st).len() == 4).await;
    assert!(acked(
        &command(s, R, &drive(0.2), WireFormat::Postcard).await
    ));
    let (_, before, _) = next_state(&states, "w1 tracking", |w, st| {
        w == "w1" && st.setpoint_seq > 0 && !st.holding
    })
    .await;
    let t_before = status(s, R).await.expect("status").t;

    signal(body.pid(), "-STOP");
    // The stall itself (what is injected, not a wait for a condition):
    // longer than the body's watchdog (3 state periods, 60 ms), shorter
    // than the wheels' setpoint lifetime (they keep driving meanwhile).
    tokio::time::sleep(Duration::from_millis(150)).await;
    drain(&statuses);
    signal(body.pid(), "-CONT");

    // Setpoints flow again: the wheels apply new ones and drive on.
    let (_, after, _) = next_state(&states, "w1 applying new setpoints", |w, st| {
        w == "w1" && st.setpoint_seq > before.setpoint_seq + 5 && !st.holding
    })
    .await;
    // A stall the body saw has ended (a thaw whose states arrived before
    // the body's first tick needed no hold at all).
    let st = wait_status(s, R, "no hold in progress", |st| {
        let logged = |what: &str| {
            st.faults
                .iter()
                .any(|f| f.t >= t_before && f.message.starts_with(what))
        };
        logged("link or body stall") == logged("stall over")
    })
    .await;
    let new: Vec<&str> = st
        .faults
        .iter()
        .filter(|f| f.t >= t_before)
        .map(|f| f.message.as_str())
        .collect();
    eprintln!(
        "faults: body SIGSTOP 150 ms -> setpoint seq {} -> {}; logged {new:?}",
        before.setpoint_seq, after.setpoint_seq
    );
    assert_eq!(online(&st), vec!["w1", "w2", "w3", "w4"], "{st:#?}");
    assert!(
        new.iter()
            .all(|m| !m.contains(" lost: ") && !m.starts_with("reconfigured")),
        "the stall was taken for wheel failures: {new:?}"
    );
    assert_eq!(st.mode, newheel_schemas::MotionMode::Omni);
    // Every status published since the thaw had all four wheels.
    while let Ok(Some(sample)) = statuses.try_recv() {
        let st: newheel_schemas::RobotStatus = newheel_net::decode_sample(&sample).unwrap();
        assert_eq!(online(&st).len(), 4, "a status after the thaw: {st:#?}");
    }
}
