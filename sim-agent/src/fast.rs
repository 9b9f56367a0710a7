//! Fast lockstep mode: the very same body and wheel state machines the
//! agents run over Zenoh, stepped in one process with the physics. No
//! network, no wall clock: deterministic and as fast as the CPU allows.
//!
//! Physics steps every `dt` (1 ms); every control period (20 ms, the
//! agents' 50 Hz) each wheel core reads its module's sensors, then the body
//! core ticks. The [`Lockstep`] router carries the actions between them;
//! the physics is its [`Plant`], and an ejection request releases the
//! module in the physics.

use newheel_body_agent::{BodyConfig, BodyCore, BodyEvent};
use newheel_core::model::RobotModel;
use newheel_formats::record::Event;
use newheel_schemas::{
    ActuatorCommand, Command, CommandReply, InstanceId, Pose2, WheelId, WheelSetpoint, WheelState,
};
use newheel_wheel_agent::core::{WheelCore, WheelCoreConfig, WheelEvent};
use newheel_wheel_agent::detect::DetectorConfig;

use crate::lockstep::{Lockstep, Plant};
use crate::physics::{self, HwFault, Robot};
use crate::terrain::Terrain;

/// One robot: physics plus the agents' cores.
#[derive(Debug, Clone)]
pub struct SimRobot {
    /// The physical robot.
    pub physics: Robot,
    /// Its body and wheel cores (wheels in the physics' module order).
    pub cores: Lockstep,
}

/// The physics of one robot as the router's plant.
struct PhysicsPlant<'a> {
    robot: &'a mut Robot,
    r: usize,
    taps: &'a mut Option<Vec<(usize, Event)>>,
}

impl Plant for PhysicsPlant<'_> {
    fn actuate(&mut self, k: usize, cmd: ActuatorCommand, _t: f64) {
        self.robot.modules[k].cmd = cmd;
    }

    fn tap_setpoint(&mut self, wheel: &WheelId, sp: &WheelSetpoint) {
        if let Some(taps) = self.taps {
            taps.push((self.r, Event::Setpoint(wheel.clone(), *sp)));
        }
    }

    fn tap_state(&mut self, wheel: &WheelId, st: &WheelState) {
        if let Some(taps) = self.taps {
            taps.push((self.r, Event::State(wheel.clone(), *st)));
        }
    }

    fn release(&mut self, k: usize) -> bool {
        if !self.robot.modules[k].attached {
            return false;
        }
        self.robot.eject(k);
        true
    }
}

/// The lockstep world.
#[derive(Debug, Clone)]
pub struct FastSim {
    /// Ground.
    pub terrain: Terrain,
    /// Simulation time, s.
    pub t: f64,
    /// Physics step, s.
    pub dt: f64,
    /// Control period of the agents, s.
    pub control_period: f64,
    /// The robots.
    pub robots: Vec<SimRobot>,
    /// Sensor noise and its seeded generator, if any.
    pub noise: Option<(crate::physics::SensorNoise, rand::rngs::StdRng)>,
    /// When `Some`, every setpoint and wheel state routed between the cores
    /// is also appended here (robot index, event), for a recorder to drain.
    pub taps: Option<Vec<(usize, Event)>>,
    /// The wheels' own failure detectors for robots added from now on
    /// (`None`: off).
    pub wheel_detectors: Option<DetectorConfig>,
    next_control: f64,
}

impl FastSim {
    /// An empty world.
    pub fn new(terrain: Terrain, dt: f64) -> Self {
        FastSim {
            terrain,
            t: 0.0,
            dt,
            control_period: 0.02,
            robots: Vec::new(),
            noise: None,
            taps: None,
            wheel_detectors: Some(DetectorConfig::default()),
            next_control: 0.0,
        }
    }

    /// Runs `f` on robot `r`'s cores with its physics as the plant.
    fn with<T>(&mut self, r: usize, f: impl FnOnce(&mut Lockstep, &mut dyn Plant, f64) -> T) -> T {
        let t = self.t;
        let SimRobot { physics, cores } = &mut self.robots[r];
        let mut plant = PhysicsPlant {
            robot: physics,
            r,
            taps: &mut self.taps,
        };
        f(cores, &mut plant, t)
    }

    /// Adds a robot built from `model` at `pose` with a body configured by
    /// `body` (its mass properties are taken from the model); its wheels
    /// announce themselves and the body discovers them as over the network.
    pub fn add_robot(&mut self, model: &RobotModel, pose: Pose2, mut body: BodyConfig) -> usize {
        body.body = model.body().clone();
        // Nobody listens for statuses in lockstep: read them directly.
        body.status_period = None;
        let physics = Robot::from_model(model, pose);
        let mut core = BodyCore::new(body);
        core.set_pose(pose);
        let wheels = model
            .wheels()
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let mut cfg =
                    WheelCoreConfig::new(w.id.clone(), InstanceId(k as u64 + 1), w.limits);
                cfg.detection = self.wheel_detectors;
                WheelCore::new(cfg)
            })
            .collect();
        self.robots.push(SimRobot {
            physics,
            cores: Lockstep::new(core, wheels),
        });
        let r = self.robots.len() - 1;
        for k in 0..model.len() {
            let mount = self.robots[r].physics.modules[k].mount;
            self.with(r, |c, p, t| c.couple(p, t, k, mount));
        }
        r
    }

    /// Releases a module from robot `r`: it stays where it is, its coupling
    /// is cleared and its agent withdraws.
    pub fn eject(&mut self, r: usize, wheel: &WheelId) {
        let Some(k) = self.robots[r].cores.index(wheel) else {
            return;
        };
        if !self.robots[r].physics.modules[k].attached {
            return;
        }
        self.robots[r].physics.eject(k);
        self.with(r, |c, p, t| c.decouple(p, t, k));
    }

    /// Plugs a fresh module `wheel` of the kind of `replaces` into robot
    /// `r` at `replaces`' mount: a new physical module and a new agent,
    /// which announces itself to the body as any joining module does.
    /// `false` if `replaces` is unknown or `wheel` exists already.
    pub fn attach(&mut self, r: usize, wheel: &WheelId, replaces: &WheelId) -> bool {
        let cores = &self.robots[r].cores;
        let (Some(old), None) = (cores.index(replaces), cores.index(wheel)) else {
            return false;
        };
        let (limits, mount) = {
            let m = &self.robots[r].physics.modules[old];
            (m.limits, m.mount)
        };
        let k = self.robots[r]
            .physics
            .add_module(wheel.clone(), limits, mount);
        let mut cfg = WheelCoreConfig::new(wheel.clone(), InstanceId(k as u64 + 1), limits);
        cfg.detection = self.wheel_detectors;
        self.robots[r].cores.wheels.push(WheelCore::new(cfg));
        self.with(r, |c, p, t| c.couple(p, t, k, mount));
        true
    }

    /// Makes a module's hardware fail (announced or silent).
    pub fn fail(&mut self, r: usize, wheel: &WheelId, fault: HwFault) -> bool {
        match self.robots[r].cores.index(wheel) {
            Some(k) => {
                let m = &mut self.robots[r].physics.modules[k];
                m.fault.steer |= fault.steer;
                m.fault.drive |= fault.drive;
                m.fault.silent = fault.silent;
                true
            }
            None => false,
        }
    }

    /// Repairs a module's hardware (a repaired module's agent restarts, so
    /// its latched detections clear too).
    pub fn repair(&mut self, r: usize, wheel: &WheelId) {
        if let Some(k) = self.robots[r].cores.index(wheel) {
            self.robots[r].physics.modules[k].fault = HwFault::default();
            self.with(r, |c, p, t| {
                c.wheel_event(p, t, k, WheelEvent::ClearDetections)
            });
        }
    }

    /// Adds Gaussian sensor noise drawn from a generator seeded with `seed`.
    pub fn set_noise(&mut self, noise: crate::physics::SensorNoise, seed: u64) {
        use rand::SeedableRng;
        self.noise = Some((noise, rand::rngs::StdRng::seed_from_u64(seed)));
    }

    /// Sends a command to robot `r`'s body.
    pub fn command(&mut self, r: usize, cmd: Command) -> CommandReply {
        self.with(r, |c, p, t| c.command(p, t, cmd))
    }

    /// Puts robot `r` back at `pose`, at rest, with its odometry reset.
    pub fn reset(&mut self, r: usize, pose: Pose2) {
        self.robots[r].physics.reset(pose);
        self.robots[r].cores.body.set_pose(pose);
    }

    /// One physics step, and a control step when one is due.
    pub fn step(&mut self) {
        if self.t + 1e-12 >= self.next_control {
            self.next_control += self.control_period;
            for r in 0..self.robots.len() {
                self.control(r);
            }
        }
        for sr in &mut self.robots {
            physics::step(&mut sr.physics, &self.terrain, self.dt);
        }
        self.t += self.dt;
    }

    fn control(&mut self, r: usize) {
        let t = self.t;
        for k in 0..self.robots[r].cores.wheels.len() {
            let omega = self.robots[r].physics.omega;
            let mut s = self.robots[r].physics.modules[k].sensors(t, omega);
            if let Some((noise, rng)) = &mut self.noise {
                noise.apply(&mut s, rng);
            }
            self.with(r, |c, p, t| c.wheel_event(p, t, k, WheelEvent::Sensors(s)));
        }
        self.with(r, |c, p, t| c.body_event(p, t, BodyEvent::Tick));
    }

    /// Runs for `secs` of simulated time.
    pub fn run_for(&mut self, secs: f64) {
        let end = self.t + secs;
        while self.t < end - 1e-12 {
            self.step();
        }
    }
}
