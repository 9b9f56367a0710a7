//! The front frame of the line modes (paper V-B, Fig. 8): with a stuck
//! steering the nominal front passes through the mode's centre parallel to
//! the stuck wheel; a command's `vx` moves along it and its `vy` becomes
//! yaw rate.

use nalgebra::Vector2;
use newheel_schemas::{MotionMode, Twist2, Vec2};

use super::solution::ModeSolution;
use crate::geom::wrap_angle;
use crate::model::RobotModel;
use crate::modes::Feasible;

impl ModeSolution {
    /// The relocated front commands are read in, in the line modes
    /// (Ackermann, tricycle, diff and dead drag: the ICR on one axle
    /// line); `None` where commands are in the body frame.
    pub fn front_frame(&self) -> Option<newheel_schemas::FrontFrame> {
        match self.feasible.shape() {
            Feasible::Line { .. } if !matches!(self.mode, MotionMode::Immobile) => {
                Some(newheel_schemas::FrontFrame {
                    origin: Vec2 {
                        x: self.centre.x,
                        y: self.centre.y,
                    },
                    heading: self.front,
                    remap_radius: self.remap_radius,
                })
            }
            _ => None,
        }
    }

    /// The front's heading on an axle line of direction `line` rad: the
    /// mode's front when it lies along that line, else the line itself.
    pub(super) fn front_heading(&self, line: f64) -> f64 {
        if wrap_angle(self.front - line).abs() < 1e-6
            || (wrap_angle(self.front - line).abs() - std::f64::consts::PI).abs() < 1e-6
        {
            self.front
        } else {
            line
        }
    }
}

/// A front-frame command (paper V-B): the speed along the front, m/s, and
/// the yaw rate ω = wz + vy / `remap_radius`, rad/s.
pub fn front_frame_command(cmd: Twist2, remap_radius: f64) -> (f64, f64) {
    let l = if remap_radius.is_finite() && remap_radius > 0.0 {
        remap_radius
    } else {
        1.0
    };
    (cmd.vx, cmd.wz + cmd.vy / l)
}

/// The reach from the mode's `centre` (m) and the lateral-to-yaw length:
/// in the line modes the reach itself, so a full-scale lateral command
/// spins the farthest wheel at the full-scale speed and never past it;
/// elsewhere the characteristic radius. Notes the front frame.
pub(super) fn front_reach(
    model: &RobotModel,
    shape: Feasible,
    mode: MotionMode,
    centre: Vector2<f64>,
    front: f64,
    notes: &mut Vec<String>,
) -> (f64, f64) {
    let centre_reach = model
        .wheels()
        .iter()
        .map(|w| (w.position() - centre).norm())
        .fold(0.0, f64::max);
    let line = matches!(shape, Feasible::Line { .. });
    let remap_radius = if line {
        centre_reach.max(0.05)
    } else {
        model.characteristic_radius()
    };
    if line && !matches!(mode, MotionMode::Immobile) {
        notes.push(format!(
            "front frame: vx along {front:.3} rad through ({:.3}, {:.3}) m; vy becomes yaw rate vy / {remap_radius:.3} m",
            centre.x, centre.y
        ));
    }
    (centre_reach, remap_radius)
}
