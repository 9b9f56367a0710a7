//! The key-expression space. Every key newheel uses is built here and
//! nowhere else; schemas/README.md documents who publishes and subscribes
//! on each, with payload type, rate and QoS.
//!
//! ```text
//! newheel/<robot>/cmd                          queryable   Command -> CommandReply
//! newheel/<robot>/cmd_vel                      put         DriveCommand (teleop stream)
//! newheel/<robot>/status                       queryable + put  RobotStatus
//! newheel/<robot>/body/<instance>              liveliness  the body agent
//! newheel/<robot>/wheel/<wheel>/alive/<inst>   liveliness  a wheel agent
//! newheel/<robot>/wheel/<wheel>/info           queryable   WheelInfo
//! newheel/<robot>/wheel/<wheel>/setpoint       put         WheelSetpoint
//! newheel/<robot>/wheel/<wheel>/state          put         WheelState
//! newheel/hw/<wheel>/command                   put         ActuatorCommand
//! newheel/hw/<wheel>/sensors                   put         SensorReading
//! newheel/hw/<wheel>/coupling                  put         Coupling
//! newheel/hw/<wheel>/release                   put         RobotId (eject request)
//! newheel/sim/truth/<robot>                    put         Pose2 (ground truth)
//! newheel/sim/ctl                              queryable   SimRequest -> SimReply
//! ```
//!
//! `hw` is reserved: no robot may be called `hw`.
//!
//! Recordings (MCAP) use these keys as topic names, plus topics that exist
//! only in recordings:
//!
//! ```text
//! newheel/<robot>/odom                         Odometry (from status)
//! newheel/<robot>/events/mode                  ModeChange
//! newheel/<robot>/events/fault                 Fault (one per new fault)
//! newheel/<robot>/viz/tf                       foxglove.FrameTransform
//! newheel/<robot>/viz/odom_pose                foxglove.PoseInFrame
//! newheel/<robot>/viz/truth_pose               foxglove.PoseInFrame
//! newheel/<robot>/viz/scene                    foxglove.SceneUpdate
//! ```

use crate::ids::{InstanceId, RobotId, WheelId};

/// The root of every newheel key.
pub const ROOT: &str = "newheel";

/// `newheel/<robot>/cmd`: the command queryable.
pub fn cmd(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/cmd")
}

/// `newheel/<robot>/cmd_vel`: the streaming teleop twist.
pub fn cmd_vel(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/cmd_vel")
}

/// `newheel/<robot>/status`: status queryable and periodic publication.
pub fn status(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/status")
}

/// `newheel/<robot>/body/<instance>`: the body agent's liveliness token.
pub fn body_alive(robot: &RobotId, instance: InstanceId) -> String {
    format!("{ROOT}/{robot}/body/{}", instance.to_chunk())
}

/// `newheel/<robot>/body/*`: every body agent of a robot.
pub fn body_alive_all(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/body/*")
}

/// `newheel/*/body/*`: every body agent on the network.
pub fn all_bodies() -> String {
    format!("{ROOT}/*/body/*")
}

/// `newheel/<robot>/wheel/<wheel>/alive/<instance>`: a wheel's liveliness.
pub fn wheel_alive(robot: &RobotId, wheel: &WheelId, instance: InstanceId) -> String {
    format!("{ROOT}/{robot}/wheel/{wheel}/alive/{}", instance.to_chunk())
}

/// `newheel/<robot>/wheel/*/alive/*`: every wheel token of a robot.
pub fn wheel_alive_all(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/wheel/*/alive/*")
}

/// `newheel/<robot>/wheel/<wheel>/info`: a wheel's advertisement.
pub fn wheel_info(robot: &RobotId, wheel: &WheelId) -> String {
    format!("{ROOT}/{robot}/wheel/{wheel}/info")
}

/// `newheel/<robot>/wheel/<wheel>/setpoint`.
pub fn wheel_setpoint(robot: &RobotId, wheel: &WheelId) -> String {
    format!("{ROOT}/{robot}/wheel/{wheel}/setpoint")
}

/// `newheel/<robot>/wheel/<wheel>/state`.
pub fn wheel_state(robot: &RobotId, wheel: &WheelId) -> String {
    format!("{ROOT}/{robot}/wheel/{wheel}/state")
}

/// `newheel/<robot>/wheel/*/state`: every wheel state of a robot.
pub fn wheel_state_all(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/wheel/*/state")
}

/// `newheel/*/wheel/*/setpoint`: every setpoint of every robot (fleet
/// monitoring).
pub fn all_wheel_setpoints() -> String {
    format!("{ROOT}/*/wheel/*/setpoint")
}

/// `newheel/**`: everything newheel (access-control rules).
pub fn all() -> String {
    format!("{ROOT}/**")
}

/// `newheel/<robot>/**`: everything of one robot (access-control rules).
pub fn robot_all(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/**")
}

/// `newheel/<robot>/wheel/<wheel>/alive/*`: every token of one wheel.
pub fn wheel_alive_any(robot: &RobotId, wheel: &WheelId) -> String {
    format!("{ROOT}/{robot}/wheel/{wheel}/alive/*")
}

/// `newheel/sim/**`: the simulator's own keys.
pub fn sim_all() -> String {
    format!("{ROOT}/sim/**")
}

/// `newheel/hw/**`: every module's hardware keys.
pub fn hw_all() -> String {
    format!("{ROOT}/{HW}/**")
}

/// The robot id the hardware space uses; refused as a robot id by
/// [`robot_id_allowed`].
pub const HW: &str = "hw";

/// A robot id may not collide with the reserved `hw` and `sim` chunks.
pub fn robot_id_allowed(robot: &RobotId) -> bool {
    robot.as_str() != HW && robot.as_str() != "sim"
}

/// `newheel/hw/<wheel>/command`: actuator commands to a module.
pub fn hw_command(wheel: &WheelId) -> String {
    format!("{ROOT}/{HW}/{wheel}/command")
}

/// `newheel/hw/<wheel>/sensors`: a module's sensor readings.
pub fn hw_sensors(wheel: &WheelId) -> String {
    format!("{ROOT}/{HW}/{wheel}/sensors")
}

/// `newheel/hw/<wheel>/coupling`: which robot a module is plugged into.
pub fn hw_coupling(wheel: &WheelId) -> String {
    format!("{ROOT}/{HW}/{wheel}/coupling")
}

/// `newheel/hw/<wheel>/release`: the body asks the module's coupling to
/// release it (an ejection). The payload is the `RobotId` asking.
pub fn hw_release(wheel: &WheelId) -> String {
    format!("{ROOT}/{HW}/{wheel}/release")
}

/// `newheel/hw/*/release`: every release request.
pub fn hw_release_all() -> String {
    format!("{ROOT}/{HW}/*/release")
}

/// Parses `newheel/hw/<wheel>/<leaf>`.
pub fn parse_hw_leaf(key: &str, leaf: &str) -> Option<WheelId> {
    let mut it = key.split('/');
    let (root, hw, wheel, l) = (it.next()?, it.next()?, it.next()?, it.next()?);
    if it.next().is_some() || root != ROOT || hw != HW || l != leaf {
        return None;
    }
    WheelId::new(wheel).ok()
}

/// `newheel/hw/*/command`: every module's actuator commands.
pub fn hw_command_all() -> String {
    format!("{ROOT}/{HW}/*/command")
}

/// `newheel/sim/ctl`: the simulator's control queryable.
pub fn sim_ctl() -> String {
    format!("{ROOT}/sim/ctl")
}

/// `newheel/sim/truth/<robot>`: the simulator's ground-truth pose.
pub fn sim_truth(robot: &RobotId) -> String {
    format!("{ROOT}/sim/truth/{robot}")
}

/// `newheel/<robot>/odom`: recordings only, the odometry of each status.
pub fn odom(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/odom")
}

/// `newheel/<robot>/events/mode`: recordings only, each mode change.
pub fn mode_events(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/events/mode")
}

/// `newheel/<robot>/events/fault`: recordings only, each new fault.
pub fn fault_events(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/events/fault")
}

/// `newheel/<robot>/viz/<leaf>`: recordings only, the Foxglove scene
/// channels (`tf`, `odom_pose`, `truth_pose`, `scene`).
pub fn viz(robot: &RobotId, leaf: &str) -> String {
    format!("{ROOT}/{robot}/viz/{leaf}")
}

/// `newheel/<robot>/wheel/*/setpoint`: every wheel setpoint of a robot.
pub fn wheel_setpoint_all(robot: &RobotId) -> String {
    format!("{ROOT}/{robot}/wheel/*/setpoint")
}

/// A wheel liveliness key, parsed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WheelAliveKey {
    /// The robot.
    pub robot: RobotId,
    /// The wheel.
    pub wheel: WheelId,
    /// The announcing process.
    pub instance: InstanceId,
}

/// Parses `newheel/<robot>/wheel/<wheel>/alive/<instance>`; `None` for any
/// other key or for ids that do not check.
pub fn parse_wheel_alive(key: &str) -> Option<WheelAliveKey> {
    let mut it = key.split('/');
    let (root, robot, w, wheel, alive, inst) = (
        it.next()?,
        it.next()?,
        it.next()?,
        it.next()?,
        it.next()?,
        it.next()?,
    );
    if it.next().is_some() || root != ROOT || w != "wheel" || alive != "alive" {
        return None;
    }
    Some(WheelAliveKey {
        robot: RobotId::new(robot).ok()?,
        wheel: WheelId::new(wheel).ok()?,
        instance: InstanceId::from_chunk(inst)?,
    })
}

/// Parses a body agent's liveliness key `newheel/<robot>/body/<instance>`.
pub fn parse_body_alive(key: &str) -> Option<(RobotId, InstanceId)> {
    let mut it = key.split('/');
    let (root, robot, body, inst) = (it.next()?, it.next()?, it.next()?, it.next()?);
    if it.next().is_some() || root != ROOT || body != "body" {
        return None;
    }
    Some((RobotId::new(robot).ok()?, InstanceId::from_chunk(inst)?))
}

/// Parses the wheel id out of `newheel/<robot>/wheel/<wheel>/<leaf>`.
pub fn parse_wheel_leaf(key: &str, leaf: &str) -> Option<(RobotId, WheelId)> {
    let mut it = key.split('/');
    let (root, robot, w, wheel, l) = (it.next()?, it.next()?, it.next()?, it.next()?, it.next()?);
    if it.next().is_some() || root != ROOT || w != "wheel" || l != leaf {
        return None;
    }
    Some((RobotId::new(robot).ok()?, WheelId::new(wheel).ok()?))
}

/// Parses the robot id out of `newheel/<robot>/status`.
pub fn parse_status(key: &str) -> Option<RobotId> {
    let mut it = key.split('/');
    let (root, robot, leaf) = (it.next()?, it.next()?, it.next()?);
    if it.next().is_some() || root != ROOT || leaf != "status" {
        return None;
    }
    RobotId::new(robot).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wheel_alive_round_trips() {
        let r = RobotId::new("r1").unwrap();
        let w = WheelId::new("w3").unwrap();
        let k = wheel_alive(&r, &w, InstanceId(42));
        let p = parse_wheel_alive(&k).unwrap();
        assert_eq!((p.robot, p.wheel, p.instance), (r, w, InstanceId(42)));
    }

    #[test]
    fn parsers_refuse_other_keys() {
        assert!(parse_wheel_alive("newheel/r1/wheel/w1/info").is_none());
        assert!(parse_wheel_alive("newheel/r1/wheel/w1/alive/xx").is_none());
        assert!(parse_wheel_alive("other/r1/wheel/w1/alive/000000000000002a").is_none());
        assert!(parse_wheel_leaf("newheel/r1/wheel/w1/state/x", "state").is_none());
        assert_eq!(
            parse_status("newheel/r9/status"),
            Some(RobotId::new("r9").unwrap())
        );
        assert!(parse_status("newheel/r9/status/x").is_none());
    }
}
