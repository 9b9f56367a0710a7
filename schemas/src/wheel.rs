//! What a wheel module advertises, what it is told, and what it reports.

use serde::{Deserialize, Serialize};

use crate::detect::Detection;
use crate::geometry::Mount;
use crate::ids::{InstanceId, RobotId, WheelId};

/// The physical capabilities of one wheel module, fixed by its hardware.
/// All fields are SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WheelLimits {
    /// Wheel radius, m. Must be > 0.
    pub radius: f64,
    /// Largest drive (rim) speed, m/s. Must be > 0.
    pub max_speed: f64,
    /// Largest drive (rim) acceleration, m/s². Must be > 0.
    pub max_accel: f64,
    /// Largest steering rate, rad/s. Must be > 0.
    pub max_steer_rate: f64,
    /// Steering-angle limits `[min, max]`, rad, relative to the mount yaw.
    /// `None` is continuous rotation: the body-wheel link turns without end
    /// (the NeWheel design, section IV-A of the paper).
    pub steer_limits: Option<[f64; 2]>,
    /// Largest drive force at the contact patch, N (motor torque / radius).
    pub max_drive_force: f64,
    /// Mass of the whole module, kg.
    pub mass: f64,
    /// An unpowered caster: it has neither a drive nor a steering motor and
    /// swivels freely.
    pub passive: bool,
}

impl Default for WheelLimits {
    /// A NeWheel-sized module: 0.1 m radius, 1 m/s, 2 m/s², 2π rad/s steering,
    /// continuous rotation, 40 N, 3 kg, powered.
    fn default() -> Self {
        WheelLimits {
            radius: 0.1,
            max_speed: 1.0,
            max_accel: 2.0,
            max_steer_rate: std::f64::consts::TAU,
            steer_limits: None,
            max_drive_force: 40.0,
            mass: 3.0,
            passive: false,
        }
    }
}

/// Which actuators of a module have failed (paper, section III and eq. 8).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FailureFlags {
    /// The steering motor has failed: the wheel is stuck at `steer_angle`.
    pub steer_failed: bool,
    /// Where a failed steering motor is stuck, rad, relative to the mount
    /// yaw. Meaningful only when `steer_failed`.
    pub steer_angle: f64,
    /// The drive motor has failed and the wheel is locked.
    pub drive_failed: bool,
}

impl FailureFlags {
    /// No actuator has failed.
    pub const HEALTHY: FailureFlags = FailureFlags {
        steer_failed: false,
        steer_angle: 0.0,
        drive_failed: false,
    };

    /// Any actuator has failed.
    pub fn any(&self) -> bool {
        self.steer_failed || self.drive_failed
    }
}

/// One failure an operator or a detector can declare.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    /// Steering motor failed; the wheel holds its current angle.
    Steer,
    /// Drive motor failed; the wheel is locked.
    Drive,
    /// Both failed: a dead, dragged wheel.
    Both,
}

impl FailureKind {
    /// Parses `steer`, `drive` or `both`.
    pub fn parse(s: &str) -> Option<FailureKind> {
        match s {
            "steer" => Some(FailureKind::Steer),
            "drive" => Some(FailureKind::Drive),
            "both" => Some(FailureKind::Both),
            _ => None,
        }
    }

    /// The lowercase name.
    pub fn as_str(&self) -> &'static str {
        match self {
            FailureKind::Steer => "steer",
            FailureKind::Drive => "drive",
            FailureKind::Both => "both",
        }
    }

    /// Applies this failure to `flags`, sticking a failed steering motor at
    /// `steer_angle` (rad, relative to mount yaw).
    pub fn apply(&self, flags: &mut FailureFlags, steer_angle: f64) {
        if matches!(self, FailureKind::Steer | FailureKind::Both) {
            flags.steer_failed = true;
            flags.steer_angle = steer_angle;
        }
        if matches!(self, FailureKind::Drive | FailureKind::Both) {
            flags.drive_failed = true;
        }
    }
}

/// A wheel's advertisement, served by its info queryable
/// (`newheel/<robot>/wheel/<wheel>/info`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WheelInfo {
    /// The protocol version the module speaks ([`crate::PROTOCOL_VERSION`]).
    pub protocol: u16,
    /// The module id.
    pub id: WheelId,
    /// The process instance announcing it.
    pub instance: InstanceId,
    /// The robot the module is plugged into.
    pub robot: RobotId,
    /// Where it is mounted on that robot.
    pub mount: Mount,
    /// What the hardware can do.
    pub limits: WheelLimits,
    /// Which actuators have failed.
    pub failures: FailureFlags,
    /// Period of the wheel's state stream, s; the body's watchdog counts in
    /// these periods.
    pub state_period: f64,
    /// Revision of this info; [`WheelState::info_rev`] tells when it changed.
    pub rev: u32,
    /// Failures the module detected in itself, oldest first (at most one
    /// per detector; they latch until the agent restarts).
    #[serde(default)]
    pub detections: Vec<Detection>,
}

/// What the body tells one wheel each control tick
/// (`newheel/<robot>/wheel/<wheel>/setpoint`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WheelSetpoint {
    /// The wheel process this setpoint is for: a wheel ignores setpoints
    /// addressed to another instance (a refused duplicate id never drives).
    pub instance: InstanceId,
    /// Monotonic sequence number from the body agent.
    pub seq: u64,
    /// Body time at which it was computed, s.
    pub stamp: f64,
    /// Target heading of the wheel in the body frame, rad.
    pub heading: f64,
    /// Target signed rim speed, m/s (negative is backwards along `heading`).
    pub speed: f64,
    /// Feed-forward steering rate, rad/s (eq. 2).
    pub heading_rate: f64,
    /// Feed-forward rim acceleration, m/s² (eq. 2).
    pub accel: f64,
    /// Feed-forward drive force the wheel should add to carry its share of a
    /// dragged wheel (eqs. 15-16), N.
    pub force: f64,
    /// How long this setpoint stays valid, s. After that the wheel stops
    /// driving and holds its steering.
    pub lifetime: f64,
}

/// What a wheel reports each period (`newheel/<robot>/wheel/<wheel>/state`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WheelState {
    /// The wheel process reporting (the body ignores states from an
    /// instance it did not admit).
    pub instance: InstanceId,
    /// Monotonic sequence number from the wheel agent.
    pub seq: u64,
    /// Wheel time at which it was sampled, s.
    pub stamp: f64,
    /// Measured heading in the body frame, rad.
    pub heading: f64,
    /// Measured signed rim speed, m/s.
    pub speed: f64,
    /// Measured steering rate, rad/s.
    pub heading_rate: f64,
    /// Drive motor current, A (or an equivalent torque proxy).
    pub current: f64,
    /// The `seq` of the setpoint being tracked, 0 if none yet.
    pub setpoint_seq: u64,
    /// The setpoint has expired and the wheel is holding.
    pub holding: bool,
    /// Current failure flags.
    pub failures: FailureFlags,
    /// Revision of the wheel's `WheelInfo`; it changes whenever the info
    /// does (a new mount, new failure flags), telling the body to fetch it
    /// again.
    pub info_rev: u32,
}
