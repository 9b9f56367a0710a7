//! `newheel urdf --robot FILE.toml | ROBOT`: a robot as URDF on stdout
//! (the convention is documented in [`newheel_formats::urdf`]).
//!
//! `--robot FILE.toml` converts a description file: everything the file
//! says that URDF can carry is there. `ROBOT` exports the live
//! configuration of a running robot from its status (a query on
//! `newheel/<robot>/status`): the wheels it has now (online or not, minus
//! the ejected ones) at their mounts. The status carries no radii, limits
//! or masses, so those are the defaults ([`WheelLimits::default`],
//! [`BodyParams::default`]), and an XML comment at the top of the output
//! says so.
//!
//! Exit statuses: 0 printed; 1 the robot did not answer, its answer is
//! unusable or its wheels make no valid model; 2 a local error (the file
//! cannot be read or is not a valid description, no Zenoh session).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{ArgGroup, Args};
use newheel_schemas::{FailureFlags, RobotId, RobotStatus, WheelLimits};
use zenoh::Session;

use super::remote::{RemoteArgs, error_chain, print_line, status_or_exit, with_session};
use newheel_core::model::{BodyParams, ModelError, RobotModel, Wheel};
use newheel_formats::description::RobotDescription;
use newheel_formats::urdf::to_urdf_string;
use newheel_net::parse::parse_robot;

/// Arguments of `newheel urdf`: exactly one of ROBOT or `--robot`.
#[derive(Debug, Clone, Args)]
#[command(group(
    ArgGroup::new("source")
        .required(true)
        .args(["robot", "file"])
))]
pub struct UrdfArgs {
    /// The robot id (e.g. r1): export its live configuration, queried from
    /// its status. The status carries only each wheel's id and mount, so
    /// the wheel radius, limits and masses are newheel's defaults (radius
    /// 0.1 m, 1 m/s, 2π rad/s steering, continuous steering, 40 N, 3 kg)
    /// and the body is a default 10 kg body; a comment at the top of the
    /// URDF says so. Use --robot FILE.toml for the real values.
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: Option<RobotId>,

    /// Robot description file (TOML; see config/robots/) to convert.
    #[arg(long = "robot", value_name = "FILE.toml")]
    pub file: Option<PathBuf>,

    /// Timeout and Zenoh connection (for ROBOT).
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Runs `newheel urdf`.
pub fn run(args: &UrdfArgs) -> Result<ExitCode> {
    match (&args.file, &args.robot) {
        (Some(path), _) => {
            let model = RobotDescription::load_model(path)?;
            let text = to_urdf_string(&model)
                .with_context(|| format!("exporting {} as URDF", path.display()))?;
            print_line(&text)?;
            Ok(ExitCode::SUCCESS)
        }
        (None, Some(robot)) => with_session(&args.remote.zenoh, |session| async move {
            live(&session, robot, args).await
        }),
        // clap's group makes one of the two required.
        (None, None) => anyhow::bail!("give a robot id or --robot FILE.toml"),
    }
}

async fn live(session: &Session, robot: &RobotId, args: &UrdfArgs) -> Result<ExitCode> {
    let timeout = args.remote.timeout;
    let status = match status_or_exit(session, robot, timeout).await? {
        Ok(status) => status,
        Err(code) => return Ok(code),
    };
    if status.wheels.is_empty() {
        eprintln!("robot {robot} has no wheels: there is nothing to export");
        return Ok(ExitCode::from(1));
    }
    let model = match live_model(&status) {
        Ok(model) => model,
        Err(e) => {
            eprintln!(
                "robot {robot}: its wheels make no valid model: {}",
                error_chain(&e)
            );
            return Ok(ExitCode::from(1));
        }
    };
    let text = to_urdf_string(&model).context("exporting the live configuration as URDF")?;
    print_line(&format!("{}\n{text}", live_comment(&status)))?;
    Ok(ExitCode::SUCCESS)
}

/// The model of a robot's live configuration: its status's wheels (minus
/// any ejected one) at their mounts, with default limits and a default
/// body, healthy (URDF does not carry failures).
///
/// # Errors
///
/// [`ModelError`] if the wheels make no valid model (none, or two on one
/// spot).
pub fn live_model(status: &RobotStatus) -> Result<RobotModel, ModelError> {
    let wheels = status
        .wheels
        .iter()
        .filter(|w| !status.ejected.contains(&w.id))
        .map(|w| Wheel {
            id: w.id.clone(),
            mount: w.mount,
            limits: WheelLimits::default(),
            failures: FailureFlags::HEALTHY,
        })
        .collect();
    RobotModel::new(status.robot.clone(), BodyParams::default(), wheels)
}

/// The XML comment that heads a live export: where it comes from and which
/// values are defaults.
pub fn live_comment(status: &RobotStatus) -> String {
    let d = WheelLimits::default();
    let mut o = format!(
        "newheel urdf: the live configuration of robot {} (body time {:.2} s): ",
        status.robot, status.t
    );
    let ids: Vec<&str> = status.wheels.iter().map(|w| w.id.as_str()).collect();
    let _ = write!(o, "wheels {}", ids.join(", "));
    let offline: Vec<&str> = status
        .wheels
        .iter()
        .filter(|w| !w.online)
        .map(|w| w.id.as_str())
        .collect();
    if !offline.is_empty() {
        let _ = write!(o, " (offline: {})", offline.join(", "));
    }
    let _ = write!(
        o,
        ". The status carries only wheel ids and mounts: every wheel has the \
         default radius {} m, max speed {} m/s, steering rate {:.4} rad/s, \
         continuous steering, drive force {} N and mass {} kg; the body is a \
         default {} kg body.",
        d.radius,
        d.max_speed,
        d.max_steer_rate,
        d.max_drive_force,
        d.mass,
        BodyParams::default().mass
    );
    // "--" may not appear inside an XML comment (ids may hold '-').
    while o.contains("--") {
        o = o.replace("--", "- -");
    }
    format!("<!-- {o} -->")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Cli, Command};
    use clap::Parser;
    use newheel_net::testkit::sample_status;

    #[test]
    fn the_live_model_has_the_status_mounts_and_default_limits() {
        let status = sample_status("t1");
        let m = live_model(&status).unwrap();
        assert_eq!(m.len(), status.wheels.len());
        for (w, s) in m.wheels().iter().zip(&status.wheels) {
            assert_eq!((&w.id, w.mount), (&s.id, s.mount));
            assert_eq!(w.limits, WheelLimits::default());
        }
        let text = format!("{}\n{}", live_comment(&status), to_urdf_string(&m).unwrap());
        let back = newheel_formats::urdf::from_urdf_str(&text).unwrap();
        assert_eq!(back.len(), m.len());
        assert!(text.starts_with("<!-- newheel urdf: the live configuration of robot t1"));
        assert!(text.contains("(offline: w3)"), "{text}");
    }

    #[test]
    fn ejected_wheels_are_left_out_and_comments_stay_valid() {
        let mut status = sample_status("t1");
        status.ejected.push(status.wheels[2].id.clone());
        assert_eq!(live_model(&status).unwrap().len(), 2);
        status.wheels[0].id = newheel_schemas::WheelId::new("a--b").unwrap();
        let c = live_comment(&status);
        assert!(
            c.contains("a- -b") && !c[4..c.len() - 3].contains("--"),
            "{c}"
        );
        status.wheels.clear();
        assert!(live_model(&status).is_err());
    }

    #[test]
    fn exactly_one_source_is_accepted() {
        let parse = |args: &[&str]| Cli::try_parse_from(args);
        match parse(&["newheel", "urdf", "--robot", "f.toml"])
            .unwrap()
            .command
        {
            Command::Urdf(a) => assert!(a.file.is_some() && a.robot.is_none()),
            other => panic!("{other:?}"),
        }
        match parse(&["newheel", "urdf", "r1", "--timeout", "0.5"])
            .unwrap()
            .command
        {
            Command::Urdf(a) => assert_eq!(a.robot.unwrap().as_str(), "r1"),
            other => panic!("{other:?}"),
        }
        assert!(parse(&["newheel", "urdf"]).is_err());
        assert!(parse(&["newheel", "urdf", "r1", "--robot", "f.toml"]).is_err());
    }
}
