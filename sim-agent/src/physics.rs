//! Planar rigid-body physics of robots on wheel modules. Pure and
//! deterministic: all state in, a fixed time step (1 ms by default).
//!
//! Each step:
//! 1. **Actuators.** Steering rate follows its command through a first-order
//!    response within the rate limit (a failed steering motor holds its
//!    angle); the drive rim speed follows its command first-order within the
//!    acceleration limit (a failed drive locks the wheel).
//! 2. **Loads.** The normal load on each attached wheel is the static
//!    distribution over the layout (minimum-norm force and moment balance),
//!    with the centre of mass shifted by the slope's pull at its height.
//! 3. **External forces.** Gravity along the slope and rolling resistance
//!    `c_rr·N` against each rolling wheel's motion.
//! 4. **Contacts**, solved as velocity constraints with accumulated,
//!    clamped impulses (sequential impulses, as rigid-body engines do):
//!    - a rolling wheel's contact point must move at its rim speed along the
//!      wheel (rigid), and sideways it is a soft constraint: the lateral
//!      force grows with the slip angle at the tyre's cornering stiffness
//!      (solved implicitly, stable at any step); the combined force is
//!      capped at μ·N (friction circle) and its drive part at the motor's
//!      force limit;
//!    - a locked wheel's contact point must not move; its friction is
//!      anisotropic Coulomb, capped at `drag_long·N` along the wheel and
//!      `drag_lat·N` across it (the paper's Fig. 10), so it sticks until
//!      pushed hard enough and then slides;
//!    - a passive caster swivels to its velocity and only rolls.
//! 5. **Integration** of the body's velocity and pose.

use nalgebra::{Matrix2, Vector2};
use newheel_core::geom::{rotate, unit, wrap_angle};
use newheel_core::model::{GRAVITY, RobotModel};
use newheel_schemas::{
    ActuatorCommand, FaultBits, Mount, Pose2, RobotId, SensorReading, WheelId, WheelLimits,
};

use crate::terrain::Terrain;

/// Steering-rate response time constant, s.
pub const STEER_TAU: f64 = 0.03;
/// Drive-speed response time constant, s.
pub const DRIVE_TAU: f64 = 0.05;
/// Motor torque constant used to report current, N·m/A.
pub const TORQUE_CONSTANT: f64 = 0.1;
/// Contact solver iterations per step.
pub const ITERATIONS: usize = 6;
/// Cornering stiffness of a rolling wheel, per rad of slip angle, as a
/// multiple of its normal load (rubber tyres: 5–15).
pub const CORNERING_STIFFNESS: f64 = 10.0;
/// Longitudinal slip damping of a driven wheel: drive force per m/s of
/// slip speed (rim minus ground), as a multiple of its normal load, s/m.
/// At 0.5 m/s it equals a slip-ratio stiffness of 50, stiff rubber on firm
/// ground, so odometry drifts by about 1 % under a typical drive force.
/// The drive is not a rigid velocity constraint: wheels whose rim speeds
/// disagree by a few mm/s (as they do while steering at a standstill) then
/// cost a few newtons, not the friction limit.
pub const LONGITUDINAL_DAMPING: f64 = 100.0;
/// Below this contact speed, m/s, the slip angle is taken against it (the
/// lateral force becomes a stiff damper instead of dividing by zero).
pub const SLIP_SPEED_FLOOR: f64 = 0.05;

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
    /// Drive force along the wheel of the last step, N.
    pub drive_force: f64,
    /// Mechanical energy spent by its drive motor so far, J.
    pub energy: f64,
    seq: u64,
    impulse: Vector2<f64>,
}

impl Module {
    /// A healthy module at `mount`, straight ahead.
    pub fn new(id: WheelId, limits: WheelLimits, mount: Mount) -> Self {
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
            energy: 0.0,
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
            self.drive_force.abs() * per_newton
        }
    }

    /// What its sensors read at time `t`.
    pub fn sensors(&mut self, t: f64) -> SensorReading {
        self.seq += 1;
        SensorReading {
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

/// Minimum-norm static loads of supports at `pos` for weight `w` at `cog`
/// (negative supports dropped and re-solved).
fn loads(pos: &[Vector2<f64>], cog: Vector2<f64>, w: f64, out: &mut Vec<f64>) {
    use nalgebra::{Matrix3, Vector3};
    let n = pos.len();
    out.clear();
    out.resize(n, 0.0);
    let mut active = vec![true; n];
    for _ in 0..n.max(1) {
        let mut aat = Matrix3::zeros();
        for (p, _) in pos.iter().zip(&active).filter(|(_, a)| **a) {
            let a = Vector3::new(1.0, p.x, p.y);
            aat += a * a.transpose();
        }
        let b = Vector3::new(w, w * cog.x, w * cog.y);
        let lambda = aat
            .try_inverse()
            .map(|i| i * b)
            .or_else(|| aat.pseudo_inverse(1e-12).ok().map(|p| p * b))
            .unwrap_or_else(Vector3::zeros);
        let mut worst: Option<usize> = None;
        for i in 0..n {
            out[i] = if active[i] {
                lambda.dot(&Vector3::new(1.0, pos[i].x, pos[i].y))
            } else {
                0.0
            };
            if out[i] < -1e-9 && worst.is_none_or(|k| out[i] < out[k]) {
                worst = Some(i);
            }
        }
        match worst {
            Some(k) => active[k] = false,
            None => break,
        }
    }
    for l in out.iter_mut() {
        *l = l.max(0.0);
    }
}

/// Advances `robot` on `terrain` by `dt` s.
pub fn step(robot: &mut Robot, terrain: &Terrain, dt: f64) {
    let (mass, cog, inertia) = robot.mass_properties();
    let theta = robot.pose.theta;
    // One sine and cosine of the heading for every rotation of the step.
    let (st, ct) = theta.sin_cos();
    let rot = |v: Vector2<f64>| Vector2::new(ct * v.x - st * v.y, st * v.x + ct * v.y);
    // 1. Actuators.
    for m in robot.modules.iter_mut().filter(|m| m.attached) {
        let lim = m.limits;
        if m.fault.steer || lim.passive {
            m.steer_rate = 0.0;
        } else {
            let want = m
                .cmd
                .steer_rate
                .clamp(-lim.max_steer_rate, lim.max_steer_rate);
            m.steer_rate += (want - m.steer_rate) * (dt / STEER_TAU).min(1.0);
            m.steer += m.steer_rate * dt;
            match lim.steer_limits {
                Some([lo, hi]) if m.steer < lo || m.steer > hi => {
                    m.steer = m.steer.clamp(lo, hi);
                    m.steer_rate = 0.0;
                }
                Some(_) => {}
                None => m.steer = wrap_angle(m.steer),
            }
        }
        if m.drives() {
            let want = m.cmd.drive_speed.clamp(-lim.max_speed, lim.max_speed);
            let dv = ((want - m.rim_speed) * (dt / DRIVE_TAU).min(1.0))
                .clamp(-lim.max_accel * dt, lim.max_accel * dt);
            m.rim_speed += dv;
        } else {
            m.rim_speed = 0.0;
        }
    }
    // 2. Loads: gravity in the body frame; the slope's pull at the centre of
    // mass height moves the load towards the downhill wheels.
    let g_normal = GRAVITY * terrain.slope.cos();
    let g_plane_world = unit(terrain.downhill) * (GRAVITY * terrain.slope.sin());
    let g_plane_body = Vector2::new(
        ct * g_plane_world.x + st * g_plane_world.y,
        -st * g_plane_world.x + ct * g_plane_world.y,
    );
    let eff_cog = cog + g_plane_body * (robot.cog_height / g_normal.max(1e-6));
    let idx: Vec<usize> = (0..robot.modules.len())
        .filter(|&k| robot.modules[k].attached)
        .collect();
    let pos: Vec<Vector2<f64>> = idx
        .iter()
        .map(|&k| Vector2::new(robot.modules[k].mount.x, robot.modules[k].mount.y))
        .collect();
    let ld = match (&robot.level_loads, terrain.slope == 0.0) {
        (Some(cached), true) if cached.len() == pos.len() => cached.clone(),
        _ => {
            let mut ld = Vec::new();
            loads(&pos, eff_cog, mass * g_normal, &mut ld);
            if terrain.slope == 0.0 {
                robot.level_loads = Some(ld.clone());
            }
            ld
        }
    };
    // Velocity of the centre of mass (world).
    let r_cog = rot(cog);
    let mut v = robot.velocity + Vector2::new(-robot.omega * r_cog.y, robot.omega * r_cog.x);
    let mut w = robot.omega;
    // 3. External forces: slope pull, then rolling resistance per wheel.
    v += g_plane_world * dt;
    /// Per-step constants of one contact, precomputed so the solver's inner
    /// loop has no division and no square root unless it clamps.
    struct Contact {
        k: usize,
        r: Vector2<f64>,
        along: Vector2<f64>,
        across: Vector2<f64>,
        /// Rolling wheel (soft constraints, friction circle) or locked one
        /// (rigid, anisotropic Coulomb ellipse).
        drives: bool,
        /// Locked wheel: inverse effective-mass matrix.
        kinv: Matrix2<f64>,
        /// Rolling wheel: longitudinal compliance and 1 / (kl + γl).
        gamma_l: f64,
        inv_l: f64,
        /// Rolling wheel: lateral compliance and 1 / (kt + γ).
        gamma: f64,
        inv_t: f64,
        /// Rolling wheel: drive impulse limit, and the friction circle's
        /// radius and its square, N·s.
        fmax: f64,
        cap: f64,
        cap2: f64,
        /// Locked wheel: inverse semi-axes of the friction ellipse, 1/(N·s).
        inv_al: f64,
        inv_at: f64,
    }
    let (inv_mass, inv_inertia) = (1.0 / mass, 1.0 / inertia);
    let mut contacts: Vec<Contact> = Vec::with_capacity(idx.len());
    for (j, &k) in idx.iter().enumerate() {
        let m = &mut robot.modules[k];
        m.load = ld[j];
        m.impulse = Vector2::zeros();
        let mount = Vector2::new(m.mount.x, m.mount.y);
        let r = rot(mount - cog);
        let world = Vector2::new(robot.pose.x, robot.pose.y) + rot(mount);
        let ground = terrain.at(world.x, world.y);
        let vc = v + Vector2::new(-w * r.y, w * r.x);
        if m.limits.passive && vc.norm() > 1e-6 {
            // A caster trails its velocity.
            m.steer = wrap_angle(vc.y.atan2(vc.x) - theta - m.mount.yaw);
        }
        let heading = theta + m.mount.yaw + m.steer;
        let along = unit(heading);
        let across = Vector2::new(-along.y, along.x);
        if m.drives() || m.limits.passive {
            let vl = vc.dot(&along);
            let rr = ground.rolling * m.load * (vl / vl.abs().max(0.01));
            let f = -along * rr;
            v += f * (dt * inv_mass);
            w += (r.x * f.y - r.y * f.x) * dt * inv_inertia;
        }
        if m.limits.passive {
            continue;
        }
        let rp = Vector2::new(-r.y, r.x);
        let kmat = Matrix2::identity() * inv_mass + rp * rp.transpose() * inv_inertia;
        let drives = m.drives();
        // Effective masses along and across, and the compliances: lateral
        // γ = 1 / (c·dt), c the damping the cornering stiffness gives at
        // this speed; longitudinal from the slip damping.
        let kl = along.dot(&(kmat * along));
        let kt = across.dot(&(kmat * across));
        let damping = CORNERING_STIFFNESS * m.load / vc.norm().max(SLIP_SPEED_FLOOR);
        let gamma = 1.0 / (damping * dt).max(1e-12);
        let gamma_l = 1.0 / (LONGITUDINAL_DAMPING * m.load * dt).max(1e-12);
        let cap = ground.mu * m.load * dt;
        contacts.push(Contact {
            k,
            r,
            along,
            across,
            drives,
            kinv: if drives {
                Matrix2::zeros()
            } else {
                kmat.try_inverse().unwrap_or_else(Matrix2::zeros)
            },
            gamma_l,
            inv_l: 1.0 / (kl + gamma_l),
            gamma,
            inv_t: 1.0 / (kt + gamma),
            fmax: m.limits.max_drive_force * dt,
            cap,
            cap2: cap * cap,
            inv_al: 1.0 / (ground.drag_long * m.load * dt).max(1e-12),
            inv_at: 1.0 / (ground.drag_lat * m.load * dt).max(1e-12),
        });
    }
    // 4. Contact constraints, sequential impulses.
    for _ in 0..ITERATIONS {
        for c in &contacts {
            let m = &mut robot.modules[c.k];
            let vc = v + Vector2::new(-w * c.r.y, w * c.r.x);
            let old = m.impulse;
            let acc = if c.drives {
                // Along and across: soft, the tyre's slip stiffnesses.
                let dl = (m.rim_speed - vc.dot(&c.along) - c.gamma_l * old.x) * c.inv_l;
                let dlat = -(vc.dot(&c.across) + c.gamma * old.y) * c.inv_t;
                let mut acc = old + Vector2::new(dl, dlat);
                acc.x = acc.x.clamp(-c.fmax, c.fmax);
                let n2 = acc.norm_squared();
                if n2 > c.cap2 {
                    acc *= c.cap / n2.sqrt();
                }
                acc
            } else {
                let p_world = c.kinv * (-vc);
                let mut acc = old + Vector2::new(p_world.dot(&c.along), p_world.dot(&c.across));
                let e = (acc.x * c.inv_al).powi(2) + (acc.y * c.inv_at).powi(2);
                if e > 1.0 {
                    acc /= e.sqrt();
                }
                acc
            };
            m.impulse = acc;
            let d = acc - old;
            let p = c.along * d.x + c.across * d.y;
            v += p * inv_mass;
            w += (c.r.x * p.y - c.r.y * p.x) * inv_inertia;
        }
    }
    for c in &contacts {
        let m = &mut robot.modules[c.k];
        m.force = (c.along * m.impulse.x + c.across * m.impulse.y) / dt;
        m.drive_force = m.impulse.x / dt;
        if m.drives() {
            m.energy += (m.drive_force * m.rim_speed).max(0.0) * dt;
        }
    }
    // 5. Integrate: back from the centre of mass to the body origin.
    let r_cog_new_before = Vector2::new(-w * r_cog.y, w * r_cog.x);
    robot.velocity = v - r_cog_new_before;
    robot.omega = w;
    robot.pose.x += robot.velocity.x * dt;
    robot.pose.y += robot.velocity.y * dt;
    robot.pose.theta = wrap_angle(robot.pose.theta + w * dt);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::Preset;
    use newheel_formats::description::RobotDescription;

    fn square() -> Robot {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots/square4.toml");
        let model = RobotDescription::load_model(&path).unwrap();
        Robot::from_model(&model, Pose2::default())
    }

    fn drive_all(r: &mut Robot, speed: f64) {
        for m in &mut r.modules {
            m.cmd.drive_speed = speed;
        }
    }

    #[test]
    fn driving_straight_moves_at_the_rim_speed() {
        let mut r = square();
        drive_all(&mut r, 0.5);
        let t = Terrain::default();
        for _ in 0..2000 {
            step(&mut r, &t, 1e-3);
        }
        assert!((r.velocity.x - 0.5).abs() < 1e-3, "{:?}", r.velocity);
        assert!(r.velocity.y.abs() < 1e-6 && r.omega.abs() < 1e-6);
        // ~0.5 m/s for the last ~1.7 s after the ramp.
        assert!(r.pose.x > 0.8 && r.pose.x < 1.0, "{}", r.pose.x);
    }

    #[test]
    fn loads_sum_to_the_weight() {
        let mut r = square();
        step(&mut r, &Terrain::default(), 1e-3);
        let (m, _, _) = r.mass_properties();
        let sum: f64 = r.modules.iter().map(|m| m.load).sum();
        assert!((sum - m * GRAVITY).abs() < 1e-6);
    }

    /// Regression: with the drive as a rigid velocity constraint, wheels at
    /// different headings whose rims creep at a few mm/s in disagreement
    /// (as they do while steering at a standstill) pushed against each
    /// other at the friction limit. With the tyre's longitudinal slip
    /// compliance they cost a few newtons.
    #[test]
    fn standstill_rim_speed_mismatch_costs_newtons_not_the_friction_limit() {
        let mut r = square();
        for (k, m) in r.modules.iter_mut().enumerate() {
            m.steer = 0.4 * k as f64;
            m.rim_speed = if k % 2 == 0 { 0.002 } else { -0.002 };
            m.cmd.drive_speed = m.rim_speed;
        }
        let t = Terrain::default();
        for _ in 0..200 {
            step(&mut r, &t, 1e-3);
        }
        for m in &r.modules {
            let friction = Terrain::default().at(0.0, 0.0).mu * m.load;
            assert!(
                m.force.norm() < 0.4 * friction,
                "{}: {} N of {} N",
                m.id,
                m.force.norm(),
                friction
            );
        }
    }

    /// A locked wheel dragged sideways costs more force than one dragged
    /// lengthwise (paper Fig. 10).
    #[test]
    fn sideways_drag_costs_more_than_lengthwise() {
        let drag_force = |sideways: bool| {
            let mut r = square();
            r.modules[0].fault.drive = true;
            if sideways {
                r.modules[0].steer = std::f64::consts::FRAC_PI_2;
            }
            drive_all(&mut r, 0.4);
            let t = Terrain::level(Preset::Gravel);
            for _ in 0..1500 {
                step(&mut r, &t, 1e-3);
            }
            r.modules[0].force.norm()
        };
        let (long, lat) = (drag_force(false), drag_force(true));
        assert!(lat > long * 1.2, "sideways {lat} N vs lengthwise {long} N");
    }

    #[test]
    fn coasting_on_sand_stops_sooner_than_on_concrete() {
        let coast = |p: Preset| {
            let mut r = square();
            r.velocity = Vector2::new(1.0, 0.0);
            for m in &mut r.modules {
                m.limits.passive = true;
            }
            let t = Terrain::level(p);
            let mut time = 0.0;
            while r.velocity.norm() > 0.01 && time < 20.0 {
                step(&mut r, &t, 1e-3);
                time += 1e-3;
            }
            time
        };
        let (sand, concrete) = (coast(Preset::Sand), coast(Preset::Concrete));
        assert!(
            sand < concrete / 3.0,
            "sand {sand} s, concrete {concrete} s"
        );
    }

    #[test]
    fn a_steering_wheel_turns_and_a_failed_one_holds() {
        let mut r = square();
        r.modules[1].fault.steer = true;
        for m in &mut r.modules {
            m.cmd.steer_rate = 1.0;
        }
        for _ in 0..500 {
            step(&mut r, &Terrain::default(), 1e-3);
        }
        assert!(r.modules[0].steer > 0.4);
        assert_eq!(r.modules[1].steer, 0.0);
    }

    #[test]
    fn slope_pulls_downhill_and_loads_the_downhill_wheels() {
        let mut r = square();
        for m in &mut r.modules {
            m.limits.passive = true;
        }
        let t = Terrain {
            slope: 0.1,
            downhill: 0.0,
            ..Terrain::default()
        };
        step(&mut r, &t, 1e-3);
        assert!(r.velocity.x > 0.0);
        assert!(
            r.modules[0].load > r.modules[1].load,
            "front (downhill) wheels carry more"
        );
    }

    #[test]
    fn ejected_module_stays_behind() {
        let mut r = square();
        r.eject(0);
        let left = r.module_world(0);
        drive_all(&mut r, 0.5);
        for _ in 0..1000 {
            step(&mut r, &Terrain::default(), 1e-3);
        }
        assert_eq!(r.module_world(0), left);
        assert!(r.pose.x > 0.2);
    }
}
