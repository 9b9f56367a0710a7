//! `newheel attach MODULE ROBOT --mount X,Y,YAW`: plug a module into a
//! robot where the hardware can sense the coupling. Today that is the
//! simulator (`newheel/sim/ctl`): it moves the module there (from wherever
//! it was, attached or lying where it was ejected) and reports the new
//! coupling; the module's agent then announces itself to the robot, and
//! the robot's body takes it into its model without a restart. A real
//! module senses its own coupling and needs no command.
//!
//! Exit statuses: 0 attached; 1 the simulator refused (the reason is
//! printed) or no simulator answered; 2 a local error (bad arguments, no
//! Zenoh session).

use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use newheel_net::parse::{parse_robot, parse_triple, parse_wheel};
use newheel_net::query::sim_request;
use newheel_schemas::{Mount, RobotId, SimReply, SimRequest, Validate, WheelId};

use super::remote::{RemoteArgs, error_chain, print_line, secs, with_session};

/// Arguments of `newheel attach`.
#[derive(Debug, Clone, Args)]
pub struct AttachArgs {
    /// The module (e.g. w5).
    #[arg(value_name = "MODULE", value_parser = parse_wheel)]
    pub wheel: WheelId,

    /// The robot to plug it into (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,

    /// Where on the robot's body: X,Y,YAW in m, m, rad (REP-103 body
    /// frame: x forward, y left). A replacement goes on at the mount of
    /// the module it replaces.
    #[arg(
        long,
        value_name = "X,Y,YAW",
        allow_hyphen_values = true,
        value_parser = parse_triple
    )]
    pub mount: [f64; 3],

    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Runs `newheel attach`.
pub fn run(args: &AttachArgs) -> Result<ExitCode> {
    let request = SimRequest::Attach {
        wheel: args.wheel.clone(),
        robot: args.robot.clone(),
        mount: Mount {
            x: args.mount[0],
            y: args.mount[1],
            yaw: args.mount[2],
        },
    };
    if let Err(e) = request.validate() {
        anyhow::bail!("--mount: {e}");
    }
    let timeout = args.remote.timeout;
    with_session(&args.remote.zenoh, |session| async move {
        match sim_request(&session, &request, timeout).await {
            Ok(Some(SimReply::Ok { detail })) => {
                print_line(&detail)?;
                Ok(ExitCode::SUCCESS)
            }
            Ok(Some(SimReply::Error { reason })) => {
                eprintln!("attach refused: {reason}");
                Ok(ExitCode::from(1))
            }
            Ok(None) => {
                eprintln!(
                    "no simulator answered within {} on newheel/sim/ctl: the coupling of real \
                     modules is sensed by the modules themselves (is `sim-agent serve` running?)",
                    secs(timeout)
                );
                Ok(ExitCode::from(1))
            }
            Err(e) if e.is_remote() => {
                eprintln!("the simulator: {}", error_chain(&e));
                Ok(ExitCode::from(1))
            }
            Err(e) => Err(e.into()),
        }
    })
}
