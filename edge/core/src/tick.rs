//! One control tick as the body agent runs it: project the wanted twist
//! onto the feasible set (the mode solve of the tick), inverse kinematics
//! with cosine scaling against the measured headings, forward kinematics
//! from the measurements, and the drag force shares when a wheel is being
//! dragged. Allocation-free after the first tick. [`ControlCore::demands`]
//! then gives each wheel what the body sends it: heading, speed, the
//! feed-forward of eq. 2 and its share of a dragged wheel's load.

use nalgebra::Vector2;
use newheel_schemas::Twist2;

use crate::geom::{point_velocity, unit};
use crate::kinematics::{
    FkOutput, ForwardKinematics, IkOutput, InverseKinematics, WheelMeasurement, wheel_feedforward,
};
use crate::model::RobotModel;
use crate::strategy::{DragProblem, ModeSolution, TerrainParams, level_loads};

/// The control core of one configuration.
#[derive(Debug, Clone)]
pub struct ControlCore {
    model: RobotModel,
    solution: ModeSolution,
    ik: InverseKinematics,
    fk: ForwardKinematics,
    drag: Option<DragProblem>,
    ik_out: IkOutput,
    fk_out: FkOutput,
    dirs: Vec<(f64, f64)>,
    forces: Vec<f64>,
}

/// What one tick produced.
#[derive(Debug, Clone, Copy)]
pub struct TickOutput<'a> {
    /// The model the tick ran on.
    pub model: &'a RobotModel,
    /// The feasible twist that was commanded (before desaturation).
    pub commanded: Twist2,
    /// Wheel targets; `ik.twist` is the twist after desaturation.
    pub ik: &'a IkOutput,
    /// The fitted body twist and residuals.
    pub fk: &'a FkOutput,
    /// Feed-forward drive force per wheel along its target heading, N, in
    /// the same sign convention as its speed (zeros unless a wheel is being
    /// dragged).
    pub forces: &'a [f64],
}

/// What one wheel is told after a tick (the setpoint without its
/// addressing, sequence and lifetime). SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelDemand {
    /// Target heading, body frame, rad.
    pub heading: f64,
    /// Target signed rim speed, m/s.
    pub speed: f64,
    /// Feed-forward steering rate, rad/s (eq. 2; 0 when it cannot steer).
    pub heading_rate: f64,
    /// Feed-forward rim acceleration, m/s² (eq. 2; 0 when it cannot drive).
    pub accel: f64,
    /// Its share of a dragged wheel's load, N (eqs. 15-16).
    pub force: f64,
}

impl ControlCore {
    /// The core for `model` in mode `solution` on `terrain`.
    pub fn new(model: RobotModel, solution: ModeSolution, terrain: TerrainParams) -> Self {
        let ik = InverseKinematics::new(&model);
        let fk = ForwardKinematics::new(&model);
        let drag = solution
            .drag
            .as_ref()
            .map(|_| DragProblem::new(&model, &level_loads(&model), terrain));
        let n = model.len();
        ControlCore {
            model,
            solution,
            ik,
            fk,
            drag,
            ik_out: IkOutput::default(),
            fk_out: FkOutput::default(),
            dirs: Vec::with_capacity(n),
            forces: vec![0.0; n],
        }
    }

    /// The model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The mode.
    pub fn solution(&self) -> &ModeSolution {
        &self.solution
    }

    /// The inverse kinematics (to seed headings after a reconfiguration).
    pub fn ik_mut(&mut self) -> &mut InverseKinematics {
        &mut self.ik
    }

    /// The last tick's target heading (rad), target speed (m/s) and FK
    /// residual (m/s) of wheel `i`; NaN heading before the first tick.
    pub fn last_outputs(&self, i: usize) -> (f64, f64, f64) {
        let t = self.ik_out.wheels.get(i);
        (
            t.map_or(f64::NAN, |t| t.heading),
            t.map_or(0.0, |t| t.speed),
            self.fk_out.residuals.get(i).copied().unwrap_or(0.0),
        )
    }

    /// Each wheel's command after the last tick, in model order: its
    /// target, with the feed-forward of the realised twist's change from
    /// `previous` (the twist realised the tick before) over `dt` s.
    pub fn demands(&self, previous: Twist2, dt: f64) -> impl Iterator<Item = WheelDemand> + '_ {
        let realised = self.ik_out.twist;
        let dtwist = if dt > 0.0 {
            Twist2 {
                vx: (realised.vx - previous.vx) / dt,
                vy: (realised.vy - previous.vy) / dt,
                wz: (realised.wz - previous.wz) / dt,
            }
        } else {
            Twist2::ZERO
        };
        self.model
            .wheels()
            .iter()
            .zip(&self.ik_out.wheels)
            .zip(&self.forces)
            .map(move |((w, t), force)| {
                let ff = wheel_feedforward(realised, dtwist, w.mount.x, w.mount.y, t.flipped);
                WheelDemand {
                    heading: t.heading,
                    speed: t.speed,
                    heading_rate: if w.can_steer() { ff.heading_rate } else { 0.0 },
                    accel: if w.can_drive() { ff.accel } else { 0.0 },
                    force: *force,
                }
            })
    }

    /// One tick. `twist` is the wanted body twist about the origin;
    /// `measured` has one entry per wheel in model order (invalid entries
    /// are left out of the fit and of cosine scaling).
    pub fn tick(&mut self, twist: Twist2, measured: &[WheelMeasurement]) -> TickOutput<'_> {
        let commanded = self.solution.feasible.project(twist);
        self.fk.solve_into(measured, &mut self.fk_out);
        // Cosine scaling uses only valid measurements.
        self.dirs.clear();
        self.dirs.extend(
            self.fk_out
                .dirs
                .iter()
                .zip(measured)
                .map(|(d, m)| if m.valid { *d } else { (f64::NAN, f64::NAN) }),
        );
        self.ik
            .solve_into(commanded, Some(&self.dirs), &mut self.ik_out);
        if let Some(problem) = &self.drag {
            self.forces.iter_mut().for_each(|f| *f = 0.0);
            let t = self.ik_out.twist;
            if t.vx.abs() + t.vy.abs() + t.wz.abs() > 1e-9 {
                let (f, m) = problem.external(t.wz, |p| point_velocity(t, p));
                if let Some(shares) = problem.allocator.allocate(f, m) {
                    for ((idx, _, _), share) in problem.functional.iter().zip(shares) {
                        let target = &self.ik_out.wheels[*idx];
                        let along: Vector2<f64> = unit(target.heading);
                        self.forces[*idx] = share.dot(&along);
                    }
                }
            }
        }
        TickOutput {
            model: &self.model,
            commanded,
            ik: &self.ik_out,
            fk: &self.fk_out,
            forces: &self.forces,
        }
    }
}
