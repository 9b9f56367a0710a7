//! Resident memory of agent processes at steady state: a body-agent and
//! four wheel-agent processes (the release binaries) driving a robot on
//! loopback, read from `/proc/<pid>/status` after they have run a while.
//! Beside the resident set (the goal), its anonymous part: heap and stacks,
//! the memory that is the agent's own. The rest is the executable's and the
//! libraries' file pages, clean, shared by every agent started from the same
//! binary, and more or less of it is mapped depending on the page cache.

use std::time::Duration;

use anyhow::{Result, bail};
use newheel_schemas::{Command, CommandReply, DriveCommand, WireFormat};

use super::fleet::{rss_mb, status_mb};
use super::{Figure, Goal, Size, median, progress};
use crate::net::{Hub, command, spawn_body_process, spawn_wheel_process, wait_status};

const ROBOT: &str = "mem";

/// Runs the benchmark.
pub async fn run(size: Size) -> Result<Vec<Figure>> {
    let hub = Hub::start().await;
    let body = spawn_body_process(&hub, ROBOT, &[]);
    let wheels: Vec<_> = [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)]
        .iter()
        .enumerate()
        .map(|(k, (x, y))| spawn_wheel_process(&hub, &format!("w{}", k + 1), ROBOT, (*x, *y, 0.0)))
        .collect();
    wait_status(&hub.session, ROBOT, "four wheels online", |s| {
        s.wheels.iter().filter(|w| w.online).count() == 4
    })
    .await;
    let reply = command(
        &hub.session,
        ROBOT,
        &Command::Drive(DriveCommand {
            vx: 0.2,
            vy: 0.0,
            wz: 0.1,
            duration: Some(60.0),
        }),
        WireFormat::Postcard,
    )
    .await;
    if !matches!(reply, CommandReply::Ack { .. }) {
        bail!("the robot refused to drive: {reply:?}");
    }
    let settle = Duration::from_secs(size.pick(3, 10));
    progress("memory", &format!("steady state for {settle:?}"));
    tokio::time::sleep(settle).await;
    let body_mb = rss_mb(&body.pid().to_string());
    let wheel_mb: Vec<f64> = wheels
        .iter()
        .map(|w| rss_mb(&w.pid().to_string()))
        .collect();
    let worst = wheel_mb.iter().copied().fold(f64::NAN, f64::max);
    let body_anon_mb = status_mb(&body.pid().to_string(), "RssAnon:");
    let wheel_anon_mb: Vec<f64> = wheels
        .iter()
        .map(|w| status_mb(&w.pid().to_string(), "RssAnon:"))
        .collect();
    Ok(vec![
        Figure::new("memory", "body_agent_rss_mb", body_mb, "MB", Goal::None),
        Figure::new(
            "memory",
            "body_agent_rss_anon_mb",
            body_anon_mb,
            "MB",
            Goal::None,
        ),
        Figure::new(
            "memory",
            "wheel_agent_rss_anon_mb_median",
            median(&wheel_anon_mb),
            "MB",
            Goal::None,
        ),
        Figure::new(
            "memory",
            "wheel_agent_rss_mb_median",
            median(&wheel_mb),
            "MB",
            Goal::AtMost(15.0),
        ),
        Figure::new(
            "memory",
            "wheel_agent_rss_mb_max",
            worst,
            "MB",
            Goal::AtMost(15.0),
        ),
    ])
}
