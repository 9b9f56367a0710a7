//! The lockstep action router: one body core and its wheel cores, the very
//! state machines the agents run over Zenoh, wired together in one process
//! with no network. What a wheel publishes reaches the body at once, a
//! setpoint reaches its wheel at once, in a fixed order, so a run is
//! deterministic.
//!
//! What stands for the hardware is a [`Plant`]: the simulator's physics
//! (fast mode), or ideal actuators (the body's lockstep tests). It is the
//! only thing that differs between them.

use newheel_body_agent::{BodyAction, BodyCore, BodyEvent};
use newheel_schemas::{
    ActuatorCommand, Command, CommandReply, Coupling, Mount, WheelId, WheelSetpoint, WheelState,
};
use newheel_wheel_agent::core::{WheelAction, WheelCore, WheelEvent};

/// What stands for a robot's modules.
pub trait Plant {
    /// Module `k` is told to move.
    fn actuate(&mut self, k: usize, cmd: ActuatorCommand, t: f64);

    /// Module `k`'s states reach the body (false: a frozen link).
    fn delivers(&self, _k: usize) -> bool {
        true
    }

    /// A setpoint passed from the body to wheel `wheel` (for recorders).
    fn tap_setpoint(&mut self, _wheel: &WheelId, _sp: &WheelSetpoint) {}

    /// A state passed from wheel `wheel` to the body (for recorders).
    fn tap_state(&mut self, _wheel: &WheelId, _st: &WheelState) {}

    /// The body asks to release module `k`. Returns whether the module
    /// comes off (its agent then sees no coupling).
    fn release(&mut self, _k: usize) -> bool {
        false
    }
}

/// One robot's cores.
#[derive(Debug, Clone)]
pub struct Lockstep {
    /// The body agent's core.
    pub body: BodyCore,
    /// One wheel core per module, in the plant's order.
    pub wheels: Vec<WheelCore>,
    out: Vec<BodyAction>,
    /// Emptied action buffers kept for reuse: routing is re-entrant (a
    /// body's setpoint makes its wheel act), and a buffer each time would
    /// be an allocation per message.
    spare_body: Vec<Vec<BodyAction>>,
    spare_wheel: Vec<Vec<WheelAction>>,
}

impl Lockstep {
    /// `body` and `wheels`, not yet coupled.
    pub fn new(body: BodyCore, wheels: Vec<WheelCore>) -> Self {
        Lockstep {
            body,
            wheels,
            out: Vec::new(),
            spare_body: Vec::new(),
            spare_wheel: Vec::new(),
        }
    }

    /// The index of wheel `id`.
    pub fn index(&self, id: &WheelId) -> Option<usize> {
        self.wheels.iter().position(|w| w.id() == id)
    }

    /// Hands `ev` to wheel `k` at `t` and routes what follows.
    pub fn wheel_event(&mut self, plant: &mut dyn Plant, t: f64, k: usize, ev: WheelEvent) {
        let mut acts = self.spare_wheel.pop().unwrap_or_default();
        self.wheels[k].handle(t, ev, &mut acts);
        self.route_wheel(plant, t, k, &mut acts);
        self.spare_wheel.push(acts);
    }

    /// Hands `ev` to the body at `t` and routes what follows.
    pub fn body_event(&mut self, plant: &mut dyn Plant, t: f64, ev: BodyEvent) {
        self.body.handle(t, ev, &mut self.out);
        self.route_body(plant, t);
    }

    /// Sends a command to the body at `t`.
    pub fn command(&mut self, plant: &mut dyn Plant, t: f64, cmd: Command) -> CommandReply {
        let reply = self.body.command(t, cmd, &mut self.out);
        self.route_body(plant, t);
        reply
    }

    /// Plugs wheel `k` into the body's robot at `mount`.
    pub fn couple(&mut self, plant: &mut dyn Plant, t: f64, k: usize, mount: Mount) {
        let robot = Some(self.body.config().robot.clone());
        self.wheel_event(plant, t, k, WheelEvent::Coupling(Coupling { robot, mount }));
    }

    /// Unplugs wheel `k`.
    pub fn decouple(&mut self, plant: &mut dyn Plant, t: f64, k: usize) {
        let c = Coupling {
            robot: None,
            mount: Mount::default(),
        };
        self.wheel_event(plant, t, k, WheelEvent::Coupling(c));
    }

    fn route_wheel(
        &mut self,
        plant: &mut dyn Plant,
        t: f64,
        k: usize,
        acts: &mut Vec<WheelAction>,
    ) {
        let mut joined = false;
        for a in acts.drain(..) {
            match a {
                WheelAction::Actuate(cmd) => plant.actuate(k, cmd, t),
                WheelAction::PublishState { state, .. } => {
                    if plant.delivers(k) {
                        let wheel = self.wheels[k].id().clone();
                        plant.tap_state(&wheel, &state);
                        self.body
                            .handle(t, BodyEvent::WheelState { wheel, state }, &mut self.out);
                    }
                }
                WheelAction::Join { info, .. } => {
                    joined = true;
                    let (wheel, instance) = (info.id.clone(), info.instance);
                    let ev = BodyEvent::WheelAlive { wheel, instance };
                    self.body.handle(t, ev, &mut self.out);
                }
                WheelAction::Leave { .. } => {
                    let wheel = self.wheels[k].id().clone();
                    let instance = self.wheels[k].config().instance;
                    let ev = BodyEvent::WheelGone { wheel, instance };
                    self.body.handle(t, ev, &mut self.out);
                }
                WheelAction::UpdateInfo(_) | WheelAction::Warn(_) => {}
            }
        }
        if joined {
            // On joining, a wheel agent sees its robot's body token (a
            // liveliness subscriber with history).
            let body = self.body.config().instance;
            self.wheel_event(plant, t, k, WheelEvent::BodyAlive(body));
        }
        self.route_body(plant, t);
    }

    fn route_body(&mut self, plant: &mut dyn Plant, t: f64) {
        while !self.out.is_empty() {
            let spare = self.spare_body.pop().unwrap_or_default();
            let mut batch = std::mem::replace(&mut self.out, spare);
            for a in batch.drain(..) {
                self.perform(plant, t, a);
            }
            self.spare_body.push(batch);
        }
    }

    fn perform(&mut self, plant: &mut dyn Plant, t: f64, action: BodyAction) {
        match action {
            BodyAction::FetchInfo { wheel, .. } => {
                if let Some(info) = self.index(&wheel).and_then(|k| self.wheels[k].info()) {
                    self.body
                        .handle(t, BodyEvent::WheelInfo(info), &mut self.out);
                }
            }
            BodyAction::Setpoint { wheel, setpoint } => {
                plant.tap_setpoint(&wheel, &setpoint);
                if let Some(k) = self.index(&wheel) {
                    self.wheel_event(plant, t, k, WheelEvent::Setpoint(setpoint));
                }
            }
            BodyAction::Release { wheel } => {
                if let Some(k) = self.index(&wheel)
                    && plant.release(k)
                {
                    self.decouple(plant, t, k);
                }
            }
            BodyAction::PublishStatus(_)
            | BodyAction::Reply { .. }
            | BodyAction::RefuseToRun(_)
            | BodyAction::Log(_)
            | BodyAction::Warn(_) => {}
        }
    }
}
