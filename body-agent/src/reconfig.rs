//! Reconfiguration and the control tick: the model built from the wheels
//! in use, the mode solved for it (what the operator asked for, else the
//! failure strategy), the control core that runs each tick, and the
//! odometry it integrates. Every join, leave, loss, failure, mode request
//! and ejection rebuilds it; nothing restarts.

use nalgebra::Vector2;
use newheel_core::estimate::{
    FusionConfig, Outvote, PoseFilter, WheelOdometryInput, centroid_and_lever, wheel_yaw_variance,
};
use newheel_core::kinematics::{FkOutput, WheelMeasurement};
use newheel_core::model::{BodyParams, RobotModel, Wheel};
use newheel_core::strategy::{ModeError, ModeSolution, TerrainParams, solve_mode};
use newheel_core::tick::{ControlCore, WheelDemand};
use newheel_schemas::{ModeRequest, MotionMode, Pose2, RobotId, Twist2, Vec2, WheelId};

/// What a rebuild did.
#[derive(Debug, Clone, PartialEq)]
pub enum Rebuilt {
    /// No wheel is in use; `had` were before.
    NoWheels {
        /// Wheels in the model before.
        had: usize,
    },
    /// The model would be invalid: the old one is kept.
    Refused(String),
    /// A new model and mode.
    Built {
        /// What it did, for the log.
        summary: String,
        /// The mode, the number of wheels or the ejection advice changed:
        /// worth a fault-log entry.
        notable: bool,
        /// The mode asked for no longer applied: it fell back to auto, why.
        fell_back: Option<String>,
    },
}

/// The reconfiguration part of the body.
#[derive(Debug, Clone)]
pub struct Reconfig {
    robot: RobotId,
    body: BodyParams,
    terrain: TerrainParams,
    control: Option<ControlCore>,
    request: ModeRequest,
    icr: Option<Vec2>,
    mode: MotionMode,
    /// Bumped on every rebuild: the status goes out at once when it
    /// changes.
    revision: u64,
    odom: PoseFilter,
    /// The twist the wheels' forward kinematics last measured.
    measured: Twist2,
    last_tick: Option<f64>,
}

impl Reconfig {
    /// No model yet, for `robot` with `body` on `terrain`.
    pub fn new(robot: RobotId, body: BodyParams, terrain: TerrainParams, gyro: bool) -> Self {
        Reconfig {
            robot,
            body,
            terrain,
            control: None,
            request: ModeRequest::Auto,
            icr: None,
            mode: MotionMode::Immobile,
            revision: 0,
            odom: PoseFilter::new(
                FusionConfig {
                    enabled: gyro,
                    ..FusionConfig::default()
                },
                Pose2::default(),
                0,
            ),
            measured: Twist2::ZERO,
            last_tick: None,
        }
    }

    /// The body's mass properties.
    pub fn body(&self) -> &BodyParams {
        &self.body
    }

    /// The control core in use.
    pub fn control(&self) -> Option<&ControlCore> {
        self.control.as_ref()
    }

    /// The control core in use, to adjust (a steering probe).
    pub fn control_mut(&mut self) -> Option<&mut ControlCore> {
        self.control.as_mut()
    }

    /// The model in use.
    pub fn model(&self) -> Option<&RobotModel> {
        self.control.as_ref().map(ControlCore::model)
    }

    /// The mode solution in use.
    pub fn solution(&self) -> Option<&ModeSolution> {
        self.control.as_ref().map(ControlCore::solution)
    }

    /// The mode in effect.
    pub fn mode(&self) -> MotionMode {
        self.mode
    }

    /// The mode asked for.
    pub fn request(&self) -> ModeRequest {
        self.request
    }

    /// How many times the body has rebuilt (wraps).
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// The odometry pose.
    pub fn pose(&self) -> Pose2 {
        self.odom.pose()
    }

    /// Covariance of the odometry pose: xx, xy, xθ, yy, yθ, θθ (m², m·rad,
    /// rad²).
    pub fn pose_covariance(&self) -> [f64; 6] {
        self.odom.covariance()
    }

    /// The measured twist.
    pub fn measured(&self) -> Twist2 {
        self.measured
    }

    /// Resets the odometry to `pose`.
    pub fn set_pose(&mut self, pose: Pose2) {
        self.odom.reset(pose);
    }

    /// Checks a mode request against the model in use.
    ///
    /// # Errors
    ///
    /// Why the mode cannot apply.
    pub fn check_mode(&self, request: ModeRequest, icr: Option<Vec2>) -> Result<(), ModeError> {
        match self.model() {
            Some(model) => solve_mode(model, request, icr, self.terrain).map(|_| ()),
            None => Ok(()),
        }
    }

    /// Asks for a mode; the next rebuild applies it.
    pub fn request_mode(&mut self, request: ModeRequest, icr: Option<Vec2>) {
        self.request = request;
        self.icr = icr;
    }

    /// Rebuilds the model from `wheels`; `heading` gives each wheel's
    /// measured heading (NaN when unknown) to seed the steering.
    pub fn rebuild(
        &mut self,
        wheels: Vec<Wheel>,
        heading: impl Fn(&WheelId) -> f64,
        reason: &str,
    ) -> Rebuilt {
        self.revision = self.revision.wrapping_add(1);
        let old_mode = self.mode;
        let old_n = self.model().map_or(0, RobotModel::len);
        if wheels.is_empty() {
            self.control = None;
            self.mode = MotionMode::Immobile;
            return Rebuilt::NoWheels { had: old_n };
        }
        let model = match RobotModel::new(self.robot.clone(), self.body.clone(), wheels) {
            Ok(m) => m,
            Err(e) => {
                return Rebuilt::Refused(format!(
                    "reconfiguration ({reason}) refused: {e}; keeping the old model"
                ));
            }
        };
        let (solution, fell_back) = match self.solve(&model) {
            Ok(s) => s,
            Err(e) => return Rebuilt::Refused(format!("auto mode failed: {e}")),
        };
        let headings: Vec<f64> = model.wheels().iter().map(|w| heading(&w.id)).collect();
        self.mode = solution.mode;
        let dof = solution.dof();
        let eject: Vec<String> = solution.eject.iter().map(|(w, _)| w.to_string()).collect();
        let mut control = ControlCore::new(model, solution, self.terrain);
        control.ik_mut().set_last_headings(&headings);
        let n = control.model().len();
        self.control = Some(control);
        self.odom.resize(n);
        let summary = format!(
            "reconfigured ({reason}): {old_n} -> {n} wheels, mode {} ({dof} DOF){}",
            self.mode.as_str(),
            if eject.is_empty() {
                String::new()
            } else {
                format!(", eject recommended: {}", eject.join(", "))
            }
        );
        Rebuilt::Built {
            summary,
            notable: old_mode != self.mode || old_n != n || !eject.is_empty(),
            fell_back,
        }
    }

    /// The mode asked for, else auto when it no longer applies.
    fn solve(&mut self, model: &RobotModel) -> Result<(ModeSolution, Option<String>), ModeError> {
        match solve_mode(model, self.request, self.icr, self.terrain) {
            Ok(s) => Ok((s, None)),
            Err(e) => {
                let why = format!(
                    "mode {} no longer applies ({e}); falling back to auto",
                    self.request.as_str()
                );
                self.request = ModeRequest::Auto;
                self.icr = None;
                Ok((
                    solve_mode(model, ModeRequest::Auto, None, self.terrain)?,
                    Some(why),
                ))
            }
        }
    }

    /// Starts a tick at `now`: the time since the last one, s (0 for the
    /// first, at most 0.1), or `None` for a tick that is not later.
    pub fn begin_tick(&mut self, now: f64) -> Option<f64> {
        let dt = match self.last_tick {
            Some(t) if now > t => (now - t).min(0.1),
            Some(_) => return None,
            None => 0.0,
        };
        self.last_tick = Some(now);
        Some(dt)
    }

    /// One control tick: `wanted` through the mode and the wheels, with
    /// `measured` one entry per wheel of the model and `gyros` each
    /// wheel's latest gyro yaw rate (rad/s, `None` without one). Fuses the
    /// odometry. Returns the realised twist, each wheel's demand with its
    /// id, and a gyro outvoted this tick, or `None` without a model.
    pub fn step(
        &mut self,
        wanted: Twist2,
        measured: &[WheelMeasurement],
        gyros: &[Option<f64>],
        previous: Twist2,
        dt: f64,
    ) -> Option<TickResult> {
        let control = self.control.as_mut()?;
        let dragging = control.solution().drag.is_some();
        let result = control.tick(wanted, measured);
        let realised = result.ik.twist;
        let input = odometry_input(result.model, measured, result.fk, wanted, dragging);
        let fused = self.odom.step(dt, &input, gyros);
        if result.fk.used > 0 {
            self.measured = fused.twist;
        }
        let ids = control.model().wheels().iter().map(|w| w.id.clone());
        let demands = ids.zip(control.demands(previous, dt)).collect();
        Some(TickResult {
            realised,
            demands,
            outvoted: fused.outvoted,
        })
    }
}

/// What one tick gives the body.
#[derive(Debug, Clone)]
pub struct TickResult {
    /// The twist the wheels were told to realise.
    pub realised: Twist2,
    /// Each wheel's demand, with its id.
    pub demands: Vec<(WheelId, WheelDemand)>,
    /// A gyro the consensus outvoted this tick (model wheel index).
    pub outvoted: Option<Outvote>,
}

/// The wheel odometry's part of a fusion step: the fit, the centroid of the
/// wheels it used, how far its yaw rate is to be trusted (residuals, and
/// drag, where wheels slip alike), and whether the robot stands still.
fn odometry_input(
    model: &RobotModel,
    measured: &[WheelMeasurement],
    fk: &FkOutput,
    wanted: Twist2,
    dragging: bool,
) -> WheelOdometryInput {
    let used: Vec<usize> = (0..model.len())
        .filter(|&i| {
            measured
                .get(i)
                .is_some_and(|m| m.valid && m.heading.is_finite())
                && model.wheels()[i].can_drive()
        })
        .collect();
    let points = used.iter().map(|&i| model.wheels()[i].position());
    let (centroid, lever) =
        centroid_and_lever(points.clone().collect::<Vec<_>>()).unwrap_or((Vector2::zeros(), 0.0));
    let rms = if used.is_empty() {
        0.0
    } else {
        (used.iter().map(|&i| fk.residuals[i].powi(2)).sum::<f64>() / used.len() as f64).sqrt()
    };
    let variance = if fk.full_rank {
        wheel_yaw_variance(rms, lever, dragging)
    } else {
        f64::INFINITY
    };
    let still = |t: Twist2| t.vx.abs() + t.vy.abs() + t.wz.abs() < 1e-6;
    let at_rest = used.iter().all(|&i| measured[i].speed.abs() < 1e-3);
    WheelOdometryInput {
        twist: fk.twist,
        centroid,
        yaw_rate_variance: variance,
        stationary: still(wanted) && at_rest && !used.is_empty(),
        valid: fk.used > 0,
    }
}
