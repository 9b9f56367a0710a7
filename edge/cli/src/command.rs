//! The commands that change a robot: `drive`, `goto [--wait]`, `stop`,
//! `mode`, `fail`, `repair` and `eject`.
//!
//! Each builds a [`Command`], sends it with [`send_command`] (a query on
//! `newheel/<robot>/cmd`) and prints the answer: `r1: ok: <detail>` and exit
//! status 0 on an ack; `r1 refused the command: <reason> (<code>)` on
//! stderr and status 1 on a refusal; status 1 too when nothing answers or
//! the answer is unusable.
//!
//! `goto --wait` then follows the robot's status stream (see `wait.rs`)
//! until the goal is reached (status 0), replaced, or `--wait-timeout`
//! lapses (status 1), or Ctrl-C (status 130, nothing sent: the robot keeps
//! going).

use std::io::IsTerminal as _;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use zenoh::Session;

use newheel_schemas::command::{DriveCommand, FailCommand, GotoCommand, ModeCommand, WheelCommand};
use newheel_schemas::{
    Command, FailureKind, ModeRequest, Pose2, RobotId, Validate, Vec2, WheelId, keys,
};

use super::remote::{
    Outcome, RemoteArgs, error_code_name, print_line, remote_failure, secs, send_command,
    unreachable_hint_for, with_session,
};
use super::status::StatusDecoder;
use super::wait::{Progress, WaitLimits, ZenohStatus, report_wait, wait_for_goal};
use newheel_net::NetError;
use newheel_net::parse::{
    parse_failure_kind, parse_finite, parse_mode, parse_pair, parse_robot, parse_seconds,
    parse_wheel,
};

/// Arguments of `newheel drive`.
#[derive(Debug, Clone, Args)]
pub struct DriveArgs {
    /// The robot id (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,
    /// Forward velocity of the centre of rotation, m/s (body frame;
    /// negative backwards).
    #[arg(value_name = "VX", allow_negative_numbers = true, value_parser = parse_finite)]
    pub vx: f64,
    /// Leftward velocity of the centre of rotation, m/s (body frame;
    /// negative to the right).
    #[arg(value_name = "VY", allow_negative_numbers = true, value_parser = parse_finite)]
    pub vy: f64,
    /// Yaw rate, rad/s (counter-clockwise positive).
    #[arg(value_name = "WZ", allow_negative_numbers = true, value_parser = parse_finite)]
    pub wz: f64,
    /// Stop after this many seconds [default: keep the twist until the
    /// next command: stop, drive or goto].
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub duration: Option<Duration>,
    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Arguments of `newheel goto`.
#[derive(Debug, Clone, Args)]
pub struct GotoArgs {
    /// The robot id (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,
    /// Goal x in the odometry frame, m.
    #[arg(value_name = "X", allow_negative_numbers = true, value_parser = parse_finite)]
    pub x: f64,
    /// Goal y in the odometry frame, m.
    #[arg(value_name = "Y", allow_negative_numbers = true, value_parser = parse_finite)]
    pub y: f64,
    /// Goal heading, rad (counter-clockwise from the odometry frame's +x).
    #[arg(value_name = "THETA", allow_negative_numbers = true, value_parser = parse_finite)]
    pub theta: f64,
    /// After the robot accepts the goal, show its progress (distance in m,
    /// heading error in rad, at most twice a second) until it reports the
    /// goal reached. Exits 1 if the goal is replaced or --wait-timeout
    /// lapses; Ctrl-C exits 130 and leaves the robot going.
    #[arg(long)]
    pub wait: bool,
    /// With --wait: give up after this many seconds [default: 120].
    #[arg(
        long,
        value_name = "SECONDS",
        default_value = "120",
        hide_default_value = true,
        value_parser = parse_seconds
    )]
    pub wait_timeout: Duration,
    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Arguments of the commands that only name a robot (`stop`).
#[derive(Debug, Clone, Args)]
pub struct RobotArgs {
    /// The robot id (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,
    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Arguments of `newheel mode`.
#[derive(Debug, Clone, Args)]
pub struct ModeArgs {
    /// The robot id (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,
    /// auto (the failure strategy picks), omni (3 DOF), ackermann (ICR on
    /// one wheel's axle line), tricycle (ICR on the rear axle line) or diff
    /// (ICR on the lateral line through the wheel centroid).
    #[arg(value_name = "MODE", value_parser = parse_mode)]
    pub mode: ModeRequest,
    /// Centre of rotation X,Y in the body frame, m: in omni mode the point
    /// twists are taken about, in ackermann, tricycle and diff modes a
    /// point on the axle line [default: the mode's own].
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true, value_parser = parse_pair)]
    pub icr: Option<[f64; 2]>,
    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Arguments of `newheel fail`.
#[derive(Debug, Clone, Args)]
pub struct FailArgs {
    /// The robot id (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,
    /// The wheel id (e.g. w3).
    #[arg(value_name = "WHEEL", value_parser = parse_wheel)]
    pub wheel: WheelId,
    /// What failed: steer (the wheel holds its angle), drive (the wheel is
    /// locked) or both (a dead, dragged wheel).
    #[arg(value_name = "KIND", value_parser = parse_failure_kind)]
    pub kind: FailureKind,
    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Arguments of `newheel repair` and `newheel eject`.
#[derive(Debug, Clone, Args)]
pub struct WheelArgs {
    /// The robot id (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,
    /// The wheel id (e.g. w3).
    #[arg(value_name = "WHEEL", value_parser = parse_wheel)]
    pub wheel: WheelId,
    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

impl DriveArgs {
    /// The command sent.
    pub fn command(&self) -> Command {
        Command::Drive(DriveCommand {
            vx: self.vx,
            vy: self.vy,
            wz: self.wz,
            duration: self.duration.map(|d| d.as_secs_f64()),
        })
    }
}

impl GotoArgs {
    /// The goal.
    pub fn goal(&self) -> Pose2 {
        Pose2 {
            x: self.x,
            y: self.y,
            theta: self.theta,
        }
    }

    /// The command sent.
    pub fn command(&self) -> Command {
        Command::Goto(GotoCommand {
            x: self.x,
            y: self.y,
            theta: self.theta,
        })
    }
}

impl ModeArgs {
    /// The command sent.
    pub fn command(&self) -> Command {
        Command::Mode(ModeCommand {
            mode: self.mode,
            icr: self.icr.map(|[x, y]| Vec2 { x, y }),
        })
    }
}

impl FailArgs {
    /// The command sent.
    pub fn command(&self) -> Command {
        Command::Fail(FailCommand {
            wheel: self.wheel.clone(),
            kind: self.kind,
        })
    }
}

impl WheelArgs {
    /// The `repair` command.
    pub fn repair(&self) -> Command {
        Command::Repair(WheelCommand {
            wheel: self.wheel.clone(),
        })
    }

    /// The `eject` command.
    pub fn eject(&self) -> Command {
        Command::Eject(WheelCommand {
            wheel: self.wheel.clone(),
        })
    }
}

/// Sends `command` to `robot` and reports the answer (see the
/// [module documentation](self) for the messages and exit statuses).
pub fn run(remote: &RemoteArgs, robot: &RobotId, command: &Command) -> Result<ExitCode> {
    // The robot would refuse it; say so without asking.
    command
        .validate()
        .map_err(|e| anyhow::anyhow!("{e} (the robot would refuse it)"))?;
    with_session(&remote.zenoh, |session| async move {
        command_and_report(&session, robot, command, remote.timeout).await
    })
}

/// Sends and prints; `Ok(SUCCESS)` only on an ack.
async fn command_and_report(
    session: &Session,
    robot: &RobotId,
    command: &Command,
    timeout: Duration,
) -> Result<ExitCode> {
    match send_command(session, robot, command, timeout).await {
        Ok(Outcome::Ack(detail)) => {
            if detail.is_empty() {
                print_line(&format!("{robot}: ok"))?;
            } else {
                print_line(&format!("{robot}: ok: {detail}"))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Ok(Outcome::Refused(code, reason)) => {
            eprintln!(
                "{robot} refused the command: {reason} ({})",
                error_code_name(code)
            );
            Ok(ExitCode::from(1))
        }
        Ok(Outcome::NoAnswer) => {
            eprintln!(
                "no answer from robot {robot} on {} within {}: {}",
                keys::cmd(robot),
                secs(timeout),
                unreachable_hint_for(session).await
            );
            Ok(ExitCode::from(1))
        }
        Err(e) => remote_failure(robot, e),
    }
}

/// Runs `newheel goto`, with or without `--wait`.
pub fn run_goto(args: &GotoArgs) -> Result<ExitCode> {
    if !args.wait {
        return run(&args.remote, &args.robot, &args.command());
    }
    args.command()
        .validate()
        .map_err(|e| anyhow::anyhow!("{e} (the robot would refuse it)"))?;
    with_session(&args.remote.zenoh, |session| async move {
        let robot = &args.robot;
        // Subscribe first so that no status after the ack is missed.
        let key = keys::status(robot);
        let subscriber = session
            .declare_subscriber(key.as_str())
            .await
            .map_err(|e| NetError::zenoh(format!("subscribing to {key}"), e))?;
        let bodies_key = keys::body_alive_all(robot);
        let bodies = session
            .liveliness()
            .declare_subscriber(bodies_key.as_str())
            .await
            .map_err(|e| NetError::zenoh(format!("watching {bodies_key}"), e))?;
        let code =
            command_and_report(&session, robot, &args.command(), args.remote.timeout).await?;
        if code != ExitCode::SUCCESS {
            return Ok(code);
        }
        let limits = WaitLimits {
            silence: args
                .remote
                .timeout
                .max(WaitLimits::new(args.wait_timeout).silence),
            ..WaitLimits::new(args.wait_timeout)
        };
        let mut progress = Progress::new(std::io::stdout().is_terminal());
        let ctrl_c = async { tokio::signal::ctrl_c().await.context("waiting for Ctrl-C") };
        let mut decoder =
            StatusDecoder::with_fallback(session.clone(), robot.clone(), args.remote.timeout);
        let mut source = ZenohStatus {
            statuses: &subscriber,
            bodies: Some(&bodies),
            decoder: &mut decoder,
        };
        let outcome =
            wait_for_goal(&mut source, args.goal(), limits, &mut progress, ctrl_c).await?;
        progress.finish()?;
        Ok(report_wait(robot, args.goal(), &outcome, args.wait_timeout))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use newheel_net::testkit::{STEP, robot};
    use tokio::time::timeout;

    #[test]
    fn commands_are_built_from_the_arguments() {
        use clap::Parser;
        let cli = crate::Cli::try_parse_from([
            "newheel",
            "drive",
            "r1",
            "-0.5",
            "0",
            "-0.25",
            "--duration",
            "2",
        ])
        .unwrap();
        let crate::Command::Drive(d) = cli.command else {
            panic!("not drive")
        };
        assert_eq!(
            d.command(),
            Command::Drive(DriveCommand {
                vx: -0.5,
                vy: 0.0,
                wz: -0.25,
                duration: Some(2.0)
            })
        );
        assert_eq!(d.remote.timeout, Duration::from_secs(3));

        let cli = crate::Cli::try_parse_from([
            "newheel",
            "mode",
            "r1",
            "ackermann",
            "--icr",
            "-0.3,0",
            "--timeout",
            "0.5",
            "-e",
            "tcp/127.0.0.1:7448",
        ])
        .unwrap();
        let crate::Command::Mode(m) = cli.command else {
            panic!("not mode")
        };
        assert_eq!(
            m.command(),
            Command::Mode(ModeCommand {
                mode: ModeRequest::Ackermann,
                icr: Some(Vec2 { x: -0.3, y: 0.0 })
            })
        );
        assert_eq!(m.remote.timeout, Duration::from_millis(500));
        assert_eq!(
            m.remote.zenoh.connect,
            vec!["tcp/127.0.0.1:7448".to_owned()]
        );

        let cli =
            crate::Cli::try_parse_from(["newheel", "goto", "r1", "-1", "2.5", "-3.14"]).unwrap();
        let crate::Command::Goto(g) = cli.command else {
            panic!("not goto")
        };
        assert_eq!(
            g.goal(),
            Pose2 {
                x: -1.0,
                y: 2.5,
                theta: -3.14
            }
        );
        assert!(!g.wait);
        assert_eq!(g.wait_timeout, Duration::from_secs(120));

        let cli = crate::Cli::try_parse_from(["newheel", "fail", "r1", "w3", "both"]).unwrap();
        let crate::Command::Fail(f) = cli.command else {
            panic!("not fail")
        };
        assert_eq!(
            f.command(),
            Command::Fail(FailCommand {
                wheel: WheelId::new("w3").unwrap(),
                kind: FailureKind::Both
            })
        );
    }

    #[test]
    fn bad_arguments_are_refused_with_a_reason() {
        use clap::Parser;
        for (args, needle) in [
            (vec!["newheel", "stop", "r/1"], "contains '/'"),
            (vec!["newheel", "eject", "r1", "w*"], "contains '*'"),
            (
                vec!["newheel", "fail", "r1", "w3", "wobble"],
                "not steer, drive or both",
            ),
            (vec!["newheel", "mode", "r1", "fast"], "not auto, omni"),
            (
                vec!["newheel", "drive", "r1", "1", "nan", "0"],
                "not finite",
            ),
            (vec!["newheel", "stop", "r1", "--timeout", "0"], "above 0"),
        ] {
            let err = crate::Cli::try_parse_from(&args).unwrap_err();
            let text = err.to_string();
            assert!(text.contains(needle), "{args:?}: {text}");
        }
    }

    /// The whole runner, with its own runtime and session, as `main` calls
    /// it: acks exit 0, refusals and silence 1, local errors are errors.
    #[test]
    fn the_runner_maps_answers_to_exit_statuses() {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        let (body, locators, serve) = runtime.block_on(async {
            let body = timeout(
                STEP,
                newheel_net::open_session(&newheel_net::ZenohArgs::loopback_test(true, vec![])),
            )
            .await
            .unwrap()
            .unwrap();
            let locators = timeout(STEP, newheel_net::listening_locators(&body))
                .await
                .unwrap()
                .unwrap();
            let serve = newheel_net::testkit::fake_body(&body, "t1").await;
            (body, locators, serve)
        });
        let remote = |timeout: Duration, connect: Vec<String>| RemoteArgs {
            timeout,
            zenoh: newheel_net::ZenohArgs::loopback_test(false, connect),
        };
        let ok = remote(Duration::from_secs(5), locators.clone());
        assert_eq!(
            run(&ok, &robot("t1"), &Command::Stop).unwrap(),
            ExitCode::SUCCESS
        );
        let eject = Command::Eject(WheelCommand {
            wheel: WheelId::new("w9").unwrap(),
        });
        assert_eq!(run(&ok, &robot("t1"), &eject).unwrap(), ExitCode::from(1));
        let short = remote(Duration::from_millis(300), locators);
        assert_eq!(
            run(&short, &robot("t9"), &Command::Stop).unwrap(),
            ExitCode::from(1)
        );
        let broken = remote(Duration::from_millis(300), vec!["nonsense/endpoint".into()]);
        assert!(run(&broken, &robot("t1"), &Command::Stop).is_err());

        runtime.block_on(async {
            serve.abort();
            timeout(STEP, body.close()).await.unwrap().unwrap();
        });
    }
}
