//! `newheel robots [--json]`: the robots on the network.
//!
//! Robots are found by their body agents' liveliness tokens
//! (`newheel/<robot>/body/<instance>`, a liveliness `get` on
//! `newheel/*/body/*`); each robot's status is then queried, all robots at
//! once, and printed as one table row (or one element of a JSON array).

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use tokio::task::JoinSet;
use tokio::time::Instant;
use zenoh::Session;

use newheel_schemas::{RobotId, RobotStatus, keys};

use super::remote::{
    RemoteArgs, connection_summary, error_chain, print_line, query_status, secs, with_session,
};
use newheel_net::NetError;

/// Arguments of `newheel robots`.
#[derive(Debug, Clone, Args)]
pub struct RobotsArgs {
    /// Print a JSON array of the robots' RobotStatus messages (metres,
    /// radians, seconds) instead of a table; `[]` when none is found.
    #[arg(long)]
    pub json: bool,

    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// The robot id in a body agent's liveliness key
/// `newheel/<robot>/body/<instance>`; `None` for any other key.
pub fn parse_body_key(key: &str) -> Option<RobotId> {
    keys::parse_body_alive(key).map(|(robot, _)| robot)
}

/// The robots whose body agents hold a liveliness token, sorted, each once
/// (a robot with two body agents is a misconfiguration the body agents
/// report themselves). Waits at most `timeout` for the answers.
///
/// # Errors
///
/// [`NetError::Zenoh`] if the liveliness query cannot be sent.
pub async fn find_robots(session: &Session, timeout: Duration) -> Result<Vec<RobotId>, NetError> {
    // Right after a session opens, its routes to peers it is still meshing
    // with may be incomplete and a liveliness query can come back empty or
    // partial. Ask until two answers agree (or a robot-less network has
    // stayed silent until the timeout).
    let deadline = Instant::now() + timeout;
    let mut last: Option<BTreeSet<RobotId>> = None;
    loop {
        let remaining = deadline.saturating_duration_since(Instant::now());
        let found = query_bodies(session, remaining.min(Duration::from_secs(1))).await?;
        let settled = !found.is_empty() && last.as_ref() == Some(&found);
        if settled || Instant::now() >= deadline {
            return Ok(found.into_iter().collect());
        }
        last = Some(found);
        tokio::time::sleep(Duration::from_millis(150)).await;
    }
}

async fn query_bodies(session: &Session, timeout: Duration) -> Result<BTreeSet<RobotId>, NetError> {
    let selector = keys::all_bodies();
    let replies = session
        .liveliness()
        .get(selector.as_str())
        .timeout(timeout.max(Duration::from_millis(50)))
        .await
        .map_err(|e| NetError::zenoh(format!("liveliness query on {selector}"), e))?;
    let deadline = Instant::now() + timeout + Duration::from_millis(500);
    let mut robots = BTreeSet::new();
    while let Ok(Ok(reply)) = tokio::time::timeout_at(deadline, replies.recv_async()).await {
        // Error replies (Zenoh's "Timeout" among them) carry no token.
        let Ok(sample) = reply.result() else { continue };
        let key = sample.key_expr().as_str();
        match parse_body_key(key) {
            Some(robot) => {
                robots.insert(robot);
            }
            None => tracing::debug!("ignoring liveliness token {key}"),
        }
    }
    Ok(robots)
}

/// Runs `newheel robots`.
pub fn run(args: &RobotsArgs) -> Result<ExitCode> {
    with_session(&args.remote.zenoh, |session| async move {
        let timeout = args.remote.timeout;
        let robots = find_robots(&session, timeout).await?;
        if robots.is_empty() {
            // Fix (robots with nothing reachable exited 0 silently): an
            // empty network is an answer; an unreachable one is an error.
            let reachable = session.info().peers_zid().await.count()
                + session.info().routers_zid().await.count();
            let summary = connection_summary(&session, &args.remote.zenoh).await;
            if args.json {
                print_line("[]")?;
            }
            if reachable == 0 {
                eprintln!(
                    "nothing reachable ({summary}): is a Zenoh router or a body agent running there? (connect elsewhere with -e tcp/HOST:PORT)"
                );
                return Ok(ExitCode::from(1));
            }
            if !args.json {
                print_line(&format!(
                    "no robots found on the network (connected to {summary})"
                ))?;
            }
            return Ok(ExitCode::SUCCESS);
        }

        let mut queries = JoinSet::new();
        for (i, robot) in robots.iter().enumerate() {
            let (session, robot) = (session.clone(), robot.clone());
            queries.spawn(async move { (i, query_status(&session, &robot, timeout).await) });
        }
        let mut rows: Vec<Row> = robots.iter().map(|_| Row::Silent).collect();
        while let Some(joined) = queries.join_next().await {
            let (i, result) = joined.context("a status query task failed")?;
            let row = match result {
                Ok(Some(status)) => Row::Status(Box::new(status)),
                Ok(None) => Row::Silent,
                Err(e) if e.is_remote() => Row::Failed(error_chain(&e)),
                Err(e) => return Err(e.into()),
            };
            if let Some(slot) = rows.get_mut(i) {
                *slot = row;
            }
        }

        for (robot, row) in robots.iter().zip(&rows) {
            match row {
                Row::Status(_) => {}
                Row::Silent => eprintln!(
                    "robot {robot}: its body agent is alive but sent no status within {}",
                    secs(timeout)
                ),
                Row::Failed(why) => eprintln!("robot {robot}: {why}"),
            }
        }
        if args.json {
            let statuses: Vec<&RobotStatus> = rows
                .iter()
                .filter_map(|r| match r {
                    Row::Status(s) => Some(s.as_ref()),
                    _ => None,
                })
                .collect();
            print_line(&serde_json::to_string_pretty(&statuses).context("encoding the statuses")?)?;
        } else {
            print_line(table(&robots, &rows).trim_end())?;
        }
        Ok(ExitCode::SUCCESS)
    })
}

/// What is known of one robot.
#[derive(Debug, Clone)]
enum Row {
    Status(Box<RobotStatus>),
    Silent,
    Failed(String),
}

fn table(robots: &[RobotId], rows: &[Row]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{:<16} {:<14} {:>3} {:>7} {:>9} {:>9} {:>8}  goal",
        "robot", "mode", "DOF", "wheels", "x m", "y m", "θ rad"
    );
    for (robot, row) in robots.iter().zip(rows) {
        match row {
            Row::Status(s) => {
                let online = s.wheels.iter().filter(|w| w.online).count();
                let goal = match (s.goal, s.goal_reached) {
                    (Some(_), true) => "reached",
                    (Some(_), false) => "going",
                    (None, _) => "-",
                };
                let _ = writeln!(
                    o,
                    "{:<16} {:<14} {:>3} {:>7} {:>9.3} {:>9.3} {:>8.3}  {}",
                    robot.as_str(),
                    s.mode.as_str(),
                    s.dof,
                    format!("{online}/{}", s.wheels.len()),
                    s.pose.x,
                    s.pose.y,
                    s.pose.theta,
                    goal
                );
            }
            Row::Silent => {
                let _ = writeln!(o, "{:<16} (no status)", robot.as_str());
            }
            Row::Failed(_) => {
                let _ = writeln!(o, "{:<16} (unreadable status)", robot.as_str());
            }
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use newheel_net::testkit::{STEP, pair, robot, sample_status};
    use newheel_schemas::InstanceId;
    use tokio::time::timeout;

    #[test]
    fn body_keys_parse() {
        assert_eq!(
            parse_body_key("newheel/r1/body/000000000000002a"),
            Some(robot("r1"))
        );
        for other in [
            "newheel/r1/status",
            "newheel/r1/body",
            "newheel/r1/body/",
            "newheel/r1/body/x/y",
            "other/r1/body/x",
            "newheel/-r/body/x",
        ] {
            assert_eq!(parse_body_key(other), None, "{other}");
        }
    }

    #[test]
    fn the_table_has_a_row_per_robot() {
        let robots = vec![robot("r1"), robot("r2")];
        let rows = vec![Row::Status(Box::new(sample_status("r1"))), Row::Silent];
        let text = table(&robots, &rows);
        let r1 = text.lines().find(|l| l.starts_with("r1 ")).unwrap();
        assert!(
            r1.contains("ackermann") && r1.contains("2/3") && r1.contains("going"),
            "{r1}"
        );
        assert!(text.contains("r2               (no status)"), "{text}");
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn robots_are_found_by_their_body_tokens() {
        let (a, b) = pair().await;
        let wait = Duration::from_secs(2);
        assert!(
            timeout(STEP, find_robots(&b, wait))
                .await
                .unwrap()
                .unwrap()
                .is_empty()
        );
        let mut tokens = Vec::new();
        for (id, inst) in [("t1", 1), ("t1", 2), ("t0", 3)] {
            let key = keys::body_alive(&robot(id), InstanceId(inst));
            tokens.push(
                timeout(STEP, a.liveliness().declare_token(key))
                    .await
                    .unwrap()
                    .unwrap(),
            );
        }
        let found = timeout(STEP, async {
            loop {
                let found = find_robots(&b, wait).await.unwrap();
                if found.len() == 2 {
                    break found;
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        })
        .await
        .unwrap();
        assert_eq!(found, vec![robot("t0"), robot("t1")]);
        drop(tokens);
        timeout(STEP, b.close()).await.unwrap().unwrap();
        timeout(STEP, a.close()).await.unwrap().unwrap();
    }
}
