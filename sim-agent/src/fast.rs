//! Fast lockstep mode: the very same body and wheel state machines the
//! agents run over Zenoh, stepped in one process with the physics. No
//! network, no wall clock: deterministic and as fast as the CPU allows.
//!
//! Physics steps every `dt` (1 ms); every control period (20 ms, the
//! agents' 50 Hz) each wheel core reads its module's sensors, then the body
//! core ticks. Actions are routed synchronously in a fixed order: what a
//! wheel publishes reaches the body at once, a setpoint reaches its wheel at
//! once, an ejection request releases the module in the physics.

use newheel_body_agent::{BodyAction, BodyConfig, BodyCore, BodyEvent};
use newheel_core::model::RobotModel;
use newheel_formats::record::Event;
use newheel_schemas::{Command, CommandReply, Coupling, InstanceId, Mount, Pose2, WheelId};
use newheel_wheel_agent::core::{WheelAction, WheelCore, WheelCoreConfig, WheelEvent};
use newheel_wheel_agent::detect::DetectorConfig;

use crate::physics::{self, HwFault, Robot};
use crate::terrain::Terrain;

/// One robot: physics plus the agents' cores.
#[derive(Debug, Clone)]
pub struct SimRobot {
    /// The physical robot.
    pub physics: Robot,
    /// Its body agent's core.
    pub body: BodyCore,
    /// One wheel core per physical module (same order).
    pub wheels: Vec<WheelCore>,
    out: Vec<BodyAction>,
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

    /// Adds a robot built from `model` at `pose` with a body configured by
    /// `body` (its mass properties are taken from the model); its wheels
    /// announce themselves and the body discovers them as over the network.
    pub fn add_robot(&mut self, model: &RobotModel, pose: Pose2, mut body: BodyConfig) -> usize {
        body.body = model.body().clone();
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
            body: core,
            wheels,
            out: Vec::new(),
        });
        let r = self.robots.len() - 1;
        for k in 0..model.len() {
            let m = &self.robots[r].physics.modules[k];
            let c = Coupling {
                robot: Some(model.id().clone()),
                mount: m.mount,
            };
            let mut acts = Vec::new();
            self.robots[r].wheels[k].handle(self.t, WheelEvent::Coupling(c), &mut acts);
            self.route_wheel(r, k, acts);
        }
        r
    }

    fn route_wheel(&mut self, r: usize, k: usize, acts: Vec<WheelAction>) {
        let t = self.t;
        let sr = &mut self.robots[r];
        let mut joined = false;
        for a in acts {
            match a {
                WheelAction::Warn(_) => {}
                WheelAction::Actuate(cmd) => sr.physics.modules[k].cmd = cmd,
                WheelAction::PublishState { state, .. } => {
                    let wheel = sr.wheels[k].id().clone();
                    if let Some(taps) = &mut self.taps {
                        taps.push((r, Event::State(wheel.clone(), state)));
                    }
                    sr.body
                        .handle(t, BodyEvent::WheelState { wheel, state }, &mut sr.out);
                }
                WheelAction::Join { info, .. } => {
                    joined = true;
                    sr.body.handle(
                        t,
                        BodyEvent::WheelAlive {
                            wheel: info.id.clone(),
                            instance: info.instance,
                        },
                        &mut sr.out,
                    );
                }
                WheelAction::Leave { .. } => {
                    let wheel = sr.wheels[k].id().clone();
                    let instance = sr.wheels[k].config().instance;
                    sr.body
                        .handle(t, BodyEvent::WheelGone { wheel, instance }, &mut sr.out);
                }
                WheelAction::UpdateInfo(_) => {}
            }
        }
        if joined {
            // On joining, a wheel agent sees its robot's body token (a
            // liveliness subscriber with history).
            let body = sr.body.config().instance;
            let mut acts = Vec::new();
            sr.wheels[k].handle(t, WheelEvent::BodyAlive(body), &mut acts);
            self.route_wheel(r, k, acts);
        }
        self.route_body(r);
    }

    fn index(&self, r: usize, wheel: &WheelId) -> Option<usize> {
        self.robots[r].wheels.iter().position(|w| w.id() == wheel)
    }

    fn route_body(&mut self, r: usize) {
        loop {
            let acts = std::mem::take(&mut self.robots[r].out);
            if acts.is_empty() {
                return;
            }
            for a in acts {
                match a {
                    BodyAction::FetchInfo { wheel, .. } => {
                        if let Some(info) = self
                            .index(r, &wheel)
                            .and_then(|k| self.robots[r].wheels[k].info())
                        {
                            let sr = &mut self.robots[r];
                            sr.body
                                .handle(self.t, BodyEvent::WheelInfo(info), &mut sr.out);
                        }
                    }
                    BodyAction::Setpoint { wheel, setpoint } => {
                        if let Some(taps) = &mut self.taps {
                            taps.push((r, Event::Setpoint(wheel.clone(), setpoint)));
                        }
                        if let Some(k) = self.index(r, &wheel) {
                            let mut acts = Vec::new();
                            self.robots[r].wheels[k].handle(
                                self.t,
                                WheelEvent::Setpoint(setpoint),
                                &mut acts,
                            );
                            for act in acts {
                                match act {
                                    WheelAction::Actuate(cmd) => {
                                        self.robots[r].physics.modules[k].cmd = cmd
                                    }
                                    WheelAction::PublishState { state, .. } => {
                                        let sr = &mut self.robots[r];
                                        let wheel = sr.wheels[k].id().clone();
                                        if let Some(taps) = &mut self.taps {
                                            taps.push((r, Event::State(wheel.clone(), state)));
                                        }
                                        sr.body.handle(
                                            self.t,
                                            BodyEvent::WheelState { wheel, state },
                                            &mut sr.out,
                                        );
                                    }
                                    _ => {}
                                }
                            }
                        }
                    }
                    BodyAction::Release { wheel } => self.eject(r, &wheel),
                    BodyAction::Log(_) | BodyAction::Warn(_) => {}
                }
            }
        }
    }

    /// Releases a module from robot `r`: it stays where it is, its coupling
    /// is cleared and its agent withdraws.
    pub fn eject(&mut self, r: usize, wheel: &WheelId) {
        let Some(k) = self.index(r, wheel) else {
            return;
        };
        if !self.robots[r].physics.modules[k].attached {
            return;
        }
        self.robots[r].physics.eject(k);
        let mut acts = Vec::new();
        self.robots[r].wheels[k].handle(
            self.t,
            WheelEvent::Coupling(Coupling {
                robot: None,
                mount: Mount::default(),
            }),
            &mut acts,
        );
        self.route_wheel(r, k, acts);
    }

    /// Makes a module's hardware fail (announced or silent).
    pub fn fail(&mut self, r: usize, wheel: &WheelId, fault: HwFault) -> bool {
        match self.index(r, wheel) {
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
        if let Some(k) = self.index(r, wheel) {
            self.robots[r].physics.modules[k].fault = HwFault::default();
            let mut acts = Vec::new();
            self.robots[r].wheels[k].handle(self.t, WheelEvent::ClearDetections, &mut acts);
            self.route_wheel(r, k, acts);
        }
    }

    /// Adds Gaussian sensor noise drawn from a generator seeded with `seed`.
    pub fn set_noise(&mut self, noise: crate::physics::SensorNoise, seed: u64) {
        use rand::SeedableRng;
        self.noise = Some((noise, rand::rngs::StdRng::seed_from_u64(seed)));
    }

    /// Sends a command to robot `r`'s body.
    pub fn command(&mut self, r: usize, cmd: Command) -> CommandReply {
        let sr = &mut self.robots[r];
        let reply = sr.body.command(self.t, cmd, &mut sr.out);
        self.route_body(r);
        reply
    }

    /// Puts robot `r` back at `pose`, at rest, with its odometry reset.
    pub fn reset(&mut self, r: usize, pose: Pose2) {
        self.robots[r].physics.reset(pose);
        self.robots[r].body.set_pose(pose);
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
        for k in 0..self.robots[r].wheels.len() {
            let mut s = self.robots[r].physics.modules[k].sensors(t);
            if let Some((noise, rng)) = &mut self.noise {
                noise.apply(&mut s, rng);
            }
            let mut acts = Vec::new();
            self.robots[r].wheels[k].handle(t, WheelEvent::Sensors(s), &mut acts);
            self.route_wheel(r, k, acts);
        }
        let sr = &mut self.robots[r];
        sr.body.handle(t, BodyEvent::Tick, &mut sr.out);
        self.route_body(r);
    }

    /// Runs for `secs` of simulated time.
    pub fn run_for(&mut self, secs: f64) {
        let end = self.t + secs;
        while self.t < end - 1e-12 {
            self.step();
        }
    }
}
