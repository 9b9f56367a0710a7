//! The hardware interface of one wheel module, keyed by module id (not
//! robot id) so a module can be moved between robots:
//! `newheel/hw/<wheel>/{command,sensors,coupling}`. The simulator serves it
//! for `--hardware sim`; real modules would serve it from their drivers.

use serde::{Deserialize, Serialize};

use crate::bounds::{
    self, MAX_CURRENT_A, MAX_FORCE_N, MAX_RATE_RADPS, MAX_SPEED_MPS, RangeError, Validate,
};
use crate::geometry::Mount;
use crate::ids::RobotId;

/// Which robot a module is plugged into, and where.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coupling {
    /// The robot; `None` when the module is not plugged into any body (for
    /// example after an ejection).
    pub robot: Option<RobotId>,
    /// The mount on that robot's body.
    pub mount: Mount,
}

/// Fault bits a module's hardware reports about itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FaultBits {
    /// The steering motor reports a fault.
    pub steer: bool,
    /// The drive motor reports a fault.
    pub drive: bool,
}

/// What the local controller tells the motors (`newheel/hw/<wheel>/command`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ActuatorCommand {
    /// Sequence number.
    pub seq: u64,
    /// Controller time, s.
    pub stamp: f64,
    /// Steering-rate command, rad/s.
    pub steer_rate: f64,
    /// Drive rim-speed command, m/s.
    pub drive_speed: f64,
    /// Drive force feed-forward at the contact patch, N.
    pub drive_force: f64,
    /// Steering angle to hold, relative to the mount yaw, rad: for
    /// hardware with its own position loop (ODrive, CiA 402). `None` while
    /// the steering is failed or passive: leave it alone.
    pub steer_target: Option<f64>,
    /// Steering-rate feed-forward of that target, rad/s (the setpoint's).
    pub steer_ff_rate: f64,
}

/// What the module's sensors read (`newheel/hw/<wheel>/sensors`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SensorReading {
    /// Sequence number.
    pub seq: u64,
    /// Hardware time, s.
    pub stamp: f64,
    /// Steering angle relative to the mount yaw, rad.
    pub steer_angle: f64,
    /// Steering rate, rad/s.
    pub steer_rate: f64,
    /// Rim speed, m/s.
    pub wheel_speed: f64,
    /// Drive motor current, A (or torque proxy).
    pub current: f64,
    /// Announced faults.
    pub faults: FaultBits,
    /// Messages from the hardware's bus ignored since start: malformed,
    /// wrong length, unknown id, another node's (0 without a bus).
    pub ignored: u64,
    /// Yaw rate from the module's gyro, rad/s, about the vertical: the
    /// gyro rides on the steering link, so this is the body's yaw rate
    /// plus the steering rate. `None` without a gyro.
    pub gyro_z: Option<f64>,
}

impl Validate for Coupling {
    fn validate(&self) -> Result<(), RangeError> {
        self.mount.check("coupling.mount")
    }
}

impl Validate for ActuatorCommand {
    fn validate(&self) -> Result<(), RangeError> {
        bounds::time("command.stamp", self.stamp)?;
        bounds::magnitude(
            "command.steer_rate",
            self.steer_rate,
            MAX_RATE_RADPS,
            "rad/s",
        )?;
        bounds::magnitude(
            "command.drive_speed",
            self.drive_speed,
            MAX_SPEED_MPS,
            "m/s",
        )?;
        bounds::magnitude("command.drive_force", self.drive_force, MAX_FORCE_N, "N")?;
        if let Some(t) = self.steer_target {
            bounds::magnitude("command.steer_target", t, bounds::MAX_ANGLE_RAD, "rad")?;
        }
        bounds::magnitude(
            "command.steer_ff_rate",
            self.steer_ff_rate,
            MAX_RATE_RADPS,
            "rad/s",
        )
    }
}

impl Validate for SensorReading {
    /// A reading may carry NaN angles or speeds: a sensor that fails says
    /// so, and the wheel's dropout detector must see it. Only infinities
    /// and absurd finite values are refused.
    fn validate(&self) -> Result<(), RangeError> {
        bounds::time("sensors.stamp", self.stamp)?;
        let nan_or = |field: &str, v: f64, max: f64, unit| {
            if v.is_nan() {
                Ok(())
            } else {
                bounds::magnitude(field, v, max, unit)
            }
        };
        nan_or(
            "sensors.steer_angle",
            self.steer_angle,
            bounds::MAX_ANGLE_RAD,
            "rad",
        )?;
        nan_or(
            "sensors.steer_rate",
            self.steer_rate,
            MAX_RATE_RADPS,
            "rad/s",
        )?;
        nan_or(
            "sensors.wheel_speed",
            self.wheel_speed,
            MAX_SPEED_MPS,
            "m/s",
        )?;
        nan_or("sensors.current", self.current, MAX_CURRENT_A, "A")?;
        match self.gyro_z {
            Some(w) => nan_or("sensors.gyro_z", w, MAX_RATE_RADPS, "rad/s"),
            None => Ok(()),
        }
    }
}
