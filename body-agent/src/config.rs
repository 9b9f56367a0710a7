//! How one body agent is tuned. SI units throughout.

use newheel_core::detect::BodyDetectorConfig;
use newheel_core::model::BodyParams;
use newheel_core::planner::PlannerConfig;
use newheel_core::strategy::TerrainParams;
use newheel_schemas::bounds::DEFAULT_SETPOINT_LIFETIME_S;
use newheel_schemas::{InstanceId, RobotId};

use crate::discovery::FetchPolicy;

/// Tuning of one body agent. SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyConfig {
    /// The robot.
    pub robot: RobotId,
    /// This body agent's process: it goes into every setpoint, and wheels
    /// follow only the body whose token they see.
    pub instance: InstanceId,
    /// Control period, s (50 Hz).
    pub tick_period: f64,
    /// A wheel whose state is older than this many of its periods is lost.
    pub watchdog_periods: f64,
    /// Lifetime stamped on every setpoint, s, within
    /// [`newheel_schemas::bounds::SETPOINT_LIFETIME_S`] (the wheel grants no more than its own
    /// maximum either).
    pub setpoint_lifetime: f64,
    /// A `cmd_vel` twist older than this stops the robot, s.
    pub cmd_vel_timeout: f64,
    /// Body acceleration limits for teleop and drive commands, m/s².
    pub max_accel: f64,
    /// Body yaw acceleration limit for teleop and drive commands, rad/s².
    pub max_yaw_accel: f64,
    /// Largest accepted commanded speed, m/s: a drive or `cmd_vel` over it
    /// is refused. What the robot then does is further limited to the
    /// planner's `max_speed`, the body's speed limit in every mode.
    pub max_speed: f64,
    /// Largest accepted commanded yaw rate, rad/s (likewise limited to the
    /// planner's `max_yaw_rate`).
    pub max_yaw_rate: f64,
    /// Go-to planner tuning, and the body's speed limits.
    pub planner: PlannerConfig,
    /// Ground assumed by the failure strategy.
    pub terrain: TerrainParams,
    /// Body mass properties.
    pub body: BodyParams,
    /// The body's failure detectors; `None` turns them off (wheels' own
    /// detections are still acted on).
    pub detection: Option<BodyDetectorConfig>,
    /// Eject a wheel as soon as the strategy recommends it (more drag than
    /// the others can carry, or no feasible motion with it).
    pub auto_eject: bool,
    /// Fuse the modules' gyros with the wheel odometry (false: wheel
    /// least squares only, the `--no-gyro` behaviour).
    pub gyro: bool,
    /// How the wheels' info is fetched.
    pub fetch: FetchPolicy,
    /// Publish the status this often, s, and on every reconfiguration and
    /// command; `None` never (the simulator's fast mode reads it directly).
    pub status_period: Option<f64>,
}

impl BodyConfig {
    /// Defaults for `robot`.
    pub fn new(robot: RobotId) -> Self {
        BodyConfig {
            robot,
            instance: InstanceId(1),
            tick_period: 0.02,
            watchdog_periods: 3.0,
            setpoint_lifetime: DEFAULT_SETPOINT_LIFETIME_S,
            cmd_vel_timeout: 0.5,
            max_accel: 1.0,
            max_yaw_accel: 3.0,
            max_speed: 5.0,
            max_yaw_rate: 10.0,
            planner: PlannerConfig::default(),
            terrain: TerrainParams::default(),
            body: BodyParams::default(),
            detection: Some(BodyDetectorConfig::default()),
            auto_eject: false,
            gyro: true,
            fetch: FetchPolicy::default(),
            status_period: Some(0.1),
        }
    }
}
