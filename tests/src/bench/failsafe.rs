//! The fail-safes a field robot relies on, with real processes on
//! loopback: a body agent killed with `kill -9` (no goodbye: the wheels
//! must stop on their own within their setpoint lifetime), then a new body
//! agent started (it must take the wheels over, although its sequence
//! numbers start from zero again). [`body_failover`] runs it;
//! `tests/tests/faults.rs` checks the behaviour and [`run`] reports the
//! times against their bounds.

use std::time::Instant;

use anyhow::Result;
use newheel_schemas::{WheelLimits, WireFormat};

use super::{Figure, Goal, Size, median, progress};
use crate::net::{Hub, command, online};
use crate::procs::{
    acked, all_wheels, body, drain, drive, next_status, peer_flags, signal, square, state_sub,
    status_sub,
};

/// The drive speed while the body is killed, m/s.
pub const SPEED: f64 = 0.3;
/// The body's setpoint lifetime (its default), s.
pub const SETPOINT_LIFETIME: f64 = 0.25;

/// When the wheels stopped after the kill, and the restart took over.
#[derive(Debug, Clone, Copy)]
pub struct Failover {
    /// From the kill until every wheel holds at under 1 cm/s, s.
    pub stop_s: f64,
    /// What that may take: the setpoint lifetime, the ramp-down at the
    /// acceleration limit, three time constants of the ideal actuator to
    /// fall under 1 cm/s, one state period to show it, s.
    pub stop_bound_s: f64,
    /// From the restart until all four wheels are online again, s.
    pub online_s: f64,
    /// From the restart until every wheel tracks the new body's setpoints
    /// and a drive is acknowledged, s.
    pub resumed_s: f64,
}

/// Starts four wheels and a body for `robot` on `hub`, drives, kills the
/// body after it has run 2 s (well past its sequence's first second),
/// restarts it, and drives again.
///
/// # Errors
///
/// A command was refused.
pub async fn body_failover(hub: &Hub, robot: &str) -> Result<Failover> {
    let s = &hub.session;
    let statuses = status_sub(s, robot).await;
    let states = state_sub(s, robot).await;
    let flags = peer_flags(hub);
    let _wheels = square(robot, &flags);
    let first = body(robot, &flags);
    next_status(&statuses, "4 wheels online", |st| online(st).len() == 4).await;
    anyhow::ensure!(acked(
        &command(s, robot, &drive(SPEED), WireFormat::Postcard).await
    ));
    all_wheels(&states, "driving at speed", |st| {
        !st.holding && st.speed > 0.9 * SPEED
    })
    .await;
    next_status(&statuses, "the first body up for 2 s", |st| st.t > 2.0).await;
    // kill -9: no goodbye, the setpoints just stop coming.
    drain(&states);
    let t0 = Instant::now();
    signal(first.pid(), "-KILL");
    let stopped = all_wheels(&states, "holding at a standstill", |st| {
        st.holding && st.speed.abs() < 0.01
    })
    .await;
    drop(first);
    let limits = WheelLimits::default();
    let stop_bound_s = SETPOINT_LIFETIME + SPEED / limits.max_accel + 3.0 * 0.05 + 0.02;
    // Restart: rediscovers all four and takes a command.
    drain(&statuses);
    drain(&states);
    let t1 = Instant::now();
    let second = body(robot, &flags);
    let (seen, _) = next_status(&statuses, "4 wheels online again", |st| {
        online(st).len() == 4
    })
    .await;
    let reply = command(s, robot, &drive(SPEED), WireFormat::Postcard).await;
    let acked_at = Instant::now();
    anyhow::ensure!(acked(&reply), "{reply:?}");
    let flowing = all_wheels(&states, "tracking a setpoint", |st| !st.holding).await;
    all_wheels(&states, "driving again", |st| st.speed > 0.9 * SPEED).await;
    drop(second);
    Ok(Failover {
        stop_s: (stopped - t0).as_secs_f64(),
        stop_bound_s,
        online_s: (seen - t1).as_secs_f64(),
        resumed_s: (flowing.max(acked_at) - t1).as_secs_f64(),
    })
}

/// The fail-safe times against their bounds, median over a few trials.
///
/// # Errors
///
/// As [`body_failover`].
pub async fn run(size: Size) -> Result<Vec<Figure>> {
    let trials = size.pick(1, 5);
    let (mut stop, mut resumed) = (Vec::new(), Vec::new());
    let mut bound = 0.0;
    for k in 0..trials {
        progress(
            "failsafe",
            &format!("body kill and restart, trial {}/{trials}", k + 1),
        );
        let hub = Hub::start().await;
        let f = body_failover(&hub, &format!("fs{k}")).await?;
        stop.push(f.stop_s * 1e3);
        resumed.push(f.resumed_s * 1e3);
        bound = f.stop_bound_s * 1e3;
    }
    Ok(vec![
        Figure::new(
            "failsafe",
            "body_kill_to_wheels_stopped_ms",
            median(&stop),
            "ms",
            Goal::AtMost(bound),
        ),
        Figure::new(
            "failsafe",
            "body_restart_to_resumed_ms",
            median(&resumed),
            "ms",
            Goal::AtMost(1000.0),
        ),
    ])
}
