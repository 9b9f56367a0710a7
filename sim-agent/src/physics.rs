//! Planar rigid-body physics of robots on wheel modules. Pure and
//! deterministic: all state in, a fixed time step (1 ms by default).
//!
//! Each step:
//! 1. **Actuators.** Steering rate follows its command through a first-order
//!    response within the rate limit (a failed steering motor holds its
//!    angle). The drive is a **torque-limited speed servo** with the
//!    command's force feed-forward: motor force
//!    `F_m = F_ff + K·(v_cmd − v_rim)`, capped at the module's force limit,
//!    on a rim of reflected inertia [`ROTOR_MASS_KG`]; the tyre passes
//!    `F_c = c·(v_rim − v_ground)` to the ground (slip damping). Solved
//!    implicitly per step, servo and tyre are one soft constraint on the
//!    contact, so the drive force follows the plan's feed-forward and the
//!    speed loop only corrects (a failed drive locks the wheel).
//! 2. **Loads.** The normal load on each attached wheel is the static
//!    distribution over the layout (minimum-norm force and moment balance),
//!    with the centre of mass shifted by the slope's pull at its height.
//!    When that centre leaves the support polygon of the contacts (two
//!    wheels are a line: it always does) the robot **tips**: the flag
//!    latches and the robot stops moving.
//! 3. **External forces.** Gravity along the slope (the world's gravity,
//!    [`crate::terrain::Terrain::gravity`]) and rolling resistance `c_rr·N`
//!    against each rolling wheel's motion.
//!
//! On a soil ([`crate::terrain::Ground::Soil`]) every coefficient of the
//! contact below comes, each step, from the terramechanics tables at the
//! wheel's load, slip and side slip ([`soil_contact`]): the rolling
//! resistance is the soil's compaction resistance, the tyre's slip damping
//! and cornering stiffness are the secants of its thrust and lateral
//! curves, and a locked wheel's drag is the soil's sliding shear and
//! bulldozing.
//! 4. **Contacts**, solved as velocity constraints on the body's three
//!    degrees of freedom, with impulses clamped to their limits
//!    (`physics/solve.rs`):
//!    - a rolling wheel's contact is soft both ways: along the wheel the
//!      servo and tyre in series pull it towards the speed they drive at,
//!      and sideways the lateral force grows with the slip angle at the
//!      tyre's cornering stiffness (both implicit, stable at any step); the
//!      combined force is capped at μ·N (friction circle) and its drive
//!      part at the motor's force limit. While every wheel rolls within its
//!      limits, the constraints are linear and one 3×3 solve gives the
//!      impulses exactly; otherwise sequential impulses (projected
//!      Gauss–Seidel, as rigid-body engines do) clamp them;
//!    - a locked wheel's contact point must not move; its friction is
//!      anisotropic Coulomb, capped at `drag_long·N` along the wheel and
//!      `drag_lat·N` across it (the paper's Fig. 10), so it sticks until
//!      pushed hard enough and then slides, with the force of maximum
//!      dissipation on that ellipse against the sliding velocity;
//!    - a passive caster swivels to its velocity and only rolls.
//! 5. **Integration** of the body's velocity and pose.

use nalgebra::Vector2;
use newheel_core::geom::rotate;
use newheel_core::model::RobotModel;
use newheel_schemas::{
    ActuatorCommand, FaultBits, Mount, Pose2, RobotId, SensorReading, WheelId, WheelLimits,
};

/// Steering-rate response time constant, s.
pub const STEER_TAU: f64 = 0.03;
/// Drive-speed response time constant, s.
pub const DRIVE_TAU: f64 = 0.05;
/// Motor torque constant used to report current, N·m/A.
pub const TORQUE_CONSTANT: f64 = 0.1;
/// Sequential-impulse sweeps per step, when the direct solve cannot serve
/// (a locked wheel, or a limit reached).
pub const ITERATIONS: usize = 6;
// The tyre's cornering stiffness and slip damping are the ground's
// (`TerrainParams::cornering_stiffness` and `slip_damping`, defaults 10
// per rad and 100 s/m, the same on every preset): the drive is not a rigid
// velocity constraint, so wheels whose rim speeds disagree by a few mm/s
// (as they do while steering at a standstill) cost a few newtons, not the
// friction limit.
/// The drive servo's speed gain, as the speed error, m/s, at which it
/// asks for its whole force limit: a torque-limited speed loop, gain
/// `max_drive_force / SERVO_SPEED_BAND_MPS` N per m/s. Soft enough that
/// the force feed-forward, not the speed error, sets how a drag is shared
/// (the functional wheels carry their planned shares within 20 %), stiff
/// enough that a dead module is found within 0.5 s on sand (at 0.1 m/s it
/// took 0.54 s; at 0.08 m/s 0.28 s).
pub const SERVO_SPEED_BAND_MPS: f64 = 0.08;
/// Reflected inertia of a module's rotor, gearbox and wheel at the rim,
/// kg (J / r²).
pub const ROTOR_MASS_KG: f64 = 0.3;
/// Below this contact speed, m/s, the slip angle is taken against it (the
/// lateral force becomes a stiff damper instead of dividing by zero); the
/// body's tyre model uses the same floor.
pub const SLIP_SPEED_FLOOR: f64 = newheel_core::strategy::drag::TYRE_SLIP_SPEED_FLOOR_MPS;

/// Optional Gaussian sensor noise (standard deviations).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoise {
    /// Steering-angle noise, rad.
    #[serde(default)]
    pub angle: f64,
    /// Rim-speed noise, m/s.
    #[serde(default)]
    pub speed: f64,
}

impl SensorNoise {
    /// Adds noise drawn from `rng` to a reading.
    pub fn apply(&self, r: &mut SensorReading, rng: &mut rand::rngs::StdRng) {
        use rand_distr::{Distribution, Normal};
        if let Ok(n) = Normal::new(0.0, self.angle.max(0.0)) {
            r.steer_angle += n.sample(rng);
        }
        if let Ok(n) = Normal::new(0.0, self.speed.max(0.0)) {
            r.wheel_speed += n.sample(rng);
        }
    }
}

/// A failure the hardware suffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HwFault {
    /// The steering motor has failed.
    pub steer: bool,
    /// The drive motor has failed (the wheel locks).
    pub drive: bool,
    /// The module reports nothing about it.
    pub silent: bool,
}

/// One simulated module.
#[derive(Debug, Clone, PartialEq)]
pub struct Module {
    /// Module id.
    pub id: WheelId,
    /// Capabilities.
    pub limits: WheelLimits,
    /// Where it is mounted (while attached).
    pub mount: Mount,
    /// Still part of its robot.
    pub attached: bool,
    /// World position where it was left after an ejection, m.
    pub left_at: Option<Vector2<f64>>,
    /// Steering angle relative to the mount, rad.
    pub steer: f64,
    /// Steering rate, rad/s.
    pub steer_rate: f64,
    /// Rim speed of the drive, m/s.
    pub rim_speed: f64,
    /// Latest actuator command.
    pub cmd: ActuatorCommand,
    /// Hardware failure.
    pub fault: HwFault,
    /// Normal load, N.
    pub load: f64,
    /// Contact force of the last step, world frame, N.
    pub force: Vector2<f64>,
    /// Drive force along the wheel of the last step (what the ground
    /// took), N.
    pub drive_force: f64,
    /// The drive motor's force at the rim of the last step, N: the tyre's
    /// force plus what spun the rotor up. It differs from `drive_force`
    /// while the tyre slides (the ground takes at most μ·N).
    pub motor_force: f64,
    /// Mechanical energy spent by its drive motor so far, J.
    pub energy: f64,
    /// Its yaw-rate gyro, on the steering link.
    pub gyro: Gyro,
    /// Sinkage into the soil of the last step, m (0 on rigid ground).
    pub sinkage: f64,
    /// The soil contact's table it last used (kept, not looked up each
    /// step).
    soil: Option<std::sync::Arc<crate::terramech::table::SoilTable>>,
    /// Its load located on the soil tables' load axis (kept while the
    /// load holds).
    soil_load: Option<crate::terramech::table::LoadAt>,
    seq: u64,
    impulse: Vector2<f64>,
}

impl Module {
    /// A healthy module at `mount`, straight ahead.
    pub fn new(id: WheelId, limits: WheelLimits, mount: Mount) -> Self {
        let gyro = Gyro::new(GyroModel::default(), gyro::module_seed(id.as_str(), 0));
        Module {
            id,
            limits,
            mount,
            attached: true,
            left_at: None,
            steer: 0.0,
            steer_rate: 0.0,
            rim_speed: 0.0,
            cmd: ActuatorCommand::default(),
            fault: HwFault::default(),
            load: 0.0,
            force: Vector2::zeros(),
            drive_force: 0.0,
            motor_force: 0.0,
            energy: 0.0,
            gyro,
            sinkage: 0.0,
            soil: None,
            soil_load: None,
            seq: 0,
            impulse: Vector2::zeros(),
        }
    }

    /// Its drive works (not failed, not passive).
    pub fn drives(&self) -> bool {
        !self.fault.drive && !self.limits.passive
    }

    /// The drive motor's current, A. A failed drive is a seized one (the
    /// wheel locks): commanded to turn, the motor stalls and its driver
    /// holds it at the current limit (the stall current,
    /// `max_drive_force × radius ÷ TORQUE_CONSTANT`); with both actuators
    /// failed the module's power stage is dead and draws nothing.
    pub fn current(&self) -> f64 {
        let per_newton = self.limits.radius / TORQUE_CONSTANT;
        if self.fault.drive {
            if self.fault.steer || self.cmd.drive_speed.abs() < 1e-3 {
                0.0
            } else {
                self.limits.max_drive_force * per_newton
            }
        } else {
            self.motor_force.abs() * per_newton
        }
    }

    /// What its sensors read at time `t` on a body turning at
    /// `body_yaw_rate` rad/s.
    pub fn sensors(&mut self, t: f64, body_yaw_rate: f64) -> SensorReading {
        self.seq += 1;
        let gyro_z = self.gyro.read(t, body_yaw_rate + self.steer_rate);
        SensorReading {
            gyro_z: Some(gyro_z),
            ignored: 0,
            seq: self.seq,
            stamp: t,
            steer_angle: self.steer,
            steer_rate: self.steer_rate,
            wheel_speed: self.rim_speed,
            current: self.current(),
            faults: if self.fault.silent {
                FaultBits::default()
            } else {
                FaultBits {
                    steer: self.fault.steer,
                    drive: self.fault.drive,
                }
            },
        }
    }
}

/// One simulated robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Robot id.
    pub id: RobotId,
    /// Body mass without modules, kg.
    pub body_mass: f64,
    /// Body inertia about the body's own centre of mass, kg·m².
    pub body_inertia: f64,
    /// Body centre of mass, body frame, m.
    pub body_cog: Vector2<f64>,
    /// Height of the centre of mass above ground, m.
    pub cog_height: f64,
    /// Pose of the body origin, world frame.
    pub pose: Pose2,
    /// Velocity of the body origin, world frame, m/s.
    pub velocity: Vector2<f64>,
    /// Yaw rate, rad/s.
    pub omega: f64,
    /// Its modules (ejected ones stay, detached).
    pub modules: Vec<Module>,
    /// Normal loads of the attached modules on level ground, cached: they
    /// change only when a module comes or goes.
    level_loads: Option<Vec<f64>>,
    /// The robot has tipped over: its centre of mass (shifted by a slope's
    /// pull) left the support polygon of its contacts. It latches, and a
    /// tipped robot no longer moves.
    pub tipped: bool,
}

impl Robot {
    /// A robot from a model at `pose`, at rest.
    pub fn from_model(model: &RobotModel, pose: Pose2) -> Self {
        let b = model.body();
        // The body's own inertia: the model's total minus the modules' and
        // the body's offset terms, recomputed here about the body cog.
        let cog = Vector2::new(b.cog.x, b.cog.y);
        let total_cog = model.total_cog();
        let modules_i: f64 = model
            .wheels()
            .iter()
            .map(|w| w.limits.mass * (w.position() - total_cog).norm_squared())
            .sum();
        let body_i =
            (model.total_inertia() - modules_i - b.mass * (cog - total_cog).norm_squared())
                .max(1e-3);
        Robot {
            id: model.id().clone(),
            body_mass: b.mass,
            body_inertia: body_i,
            body_cog: cog,
            cog_height: 0.2,
            pose,
            velocity: Vector2::zeros(),
            omega: 0.0,
            level_loads: None,
            tipped: false,
            modules: model
                .wheels()
                .iter()
                .map(|w| {
                    let mut m = Module::new(w.id.clone(), w.limits, w.mount);
                    m.steer = if w.failures.steer_failed {
                        w.failures.steer_angle
                    } else {
                        0.0
                    };
                    m
                })
                .collect(),
        }
    }

    /// Mass, centre of mass (body frame) and inertia about it, of the body
    /// with its attached modules.
    pub fn mass_properties(&self) -> (f64, Vector2<f64>, f64) {
        let mut m = self.body_mass;
        let mut c = self.body_cog * self.body_mass;
        for md in self.modules.iter().filter(|m| m.attached) {
            m += md.limits.mass;
            c += Vector2::new(md.mount.x, md.mount.y) * md.limits.mass;
        }
        let c = c / m;
        let mut i = self.body_inertia + self.body_mass * (self.body_cog - c).norm_squared();
        for md in self.modules.iter().filter(|m| m.attached) {
            i += md.limits.mass * (Vector2::new(md.mount.x, md.mount.y) - c).norm_squared();
        }
        (m, c, i)
    }

    /// World position of a module's contact point.
    pub fn module_world(&self, k: usize) -> Vector2<f64> {
        let m = &self.modules[k];
        if let (false, Some(p)) = (m.attached, m.left_at) {
            return p;
        }
        Vector2::new(self.pose.x, self.pose.y)
            + rotate(Vector2::new(m.mount.x, m.mount.y), self.pose.theta)
    }

    /// Releases module `k`: it stays where it is and stops being part of
    /// the robot.
    pub fn eject(&mut self, k: usize) {
        let at = self.module_world(k);
        self.level_loads = None;
        let m = &mut self.modules[k];
        m.attached = false;
        m.left_at = Some(at);
        m.force = Vector2::zeros();
        m.rim_speed = 0.0;
        m.steer_rate = 0.0;
    }

    /// Plugs a fresh module in at `mount` (a replacement); returns its
    /// index.
    pub fn add_module(&mut self, id: WheelId, limits: WheelLimits, mount: Mount) -> usize {
        self.modules.push(Module::new(id, limits, mount));
        self.level_loads = None;
        self.modules.len() - 1
    }

    /// Forgets the cached loads (after modules were added or removed).
    pub fn invalidate_loads(&mut self) {
        self.level_loads = None;
    }

    /// Puts the robot at `pose`, at rest (a scenario reset).
    pub fn reset(&mut self, pose: Pose2) {
        self.pose = pose;
        self.velocity = Vector2::zeros();
        self.omega = 0.0;
        for m in self.modules.iter_mut().filter(|m| m.attached) {
            m.rim_speed = 0.0;
            m.steer_rate = 0.0;
        }
    }
}

pub mod gyro;
mod soil_contact;
mod solve;
mod step;

pub use gyro::{Gyro, GyroModel};
pub use step::step;

#[cfg(test)]
mod tests;
