//! An emulated ODrive axis on the bus (CANSimple, firmware 0.6): the
//! commands [`crate::odrive::OdriveAxis`] sends, the heartbeat every 100 ms
//! and the encoder estimates every 10 ms, an axis that only moves in
//! closed-loop control, and the faults a test injects (an axis error, or
//! silence).
//!
//! The plant: in velocity control the velocity follows its input through a
//! first-order lag (20 ms); in position control the position follows its
//! input through a first-order lag (10 ms) plus the velocity feed-forward.
//! The measured Iq is the torque feed-forward over the torque constant.

use crate::axis::Device;
use crate::frame::CanFrame;
use crate::odrive::{
    INPUT_MODE_PASSTHROUGH, arbitration_id, axis_state, cmd, control_mode, split_id,
};

/// Velocity response time constant, s.
pub const VELOCITY_TAU_S: f64 = 0.02;
/// Position response time constant, s.
pub const POSITION_TAU_S: f64 = 0.01;
/// Heartbeat period, s (the firmware's default).
pub const HEARTBEAT_PERIOD_S: f64 = 0.1;
/// Encoder estimates period, s (the firmware's default).
pub const ENCODER_PERIOD_S: f64 = 0.01;
/// Torque constant of the emulated motor, N·m/A.
pub const TORQUE_CONSTANT_NM_PER_A: f64 = 0.05;
/// The axis error an emergency stop raises (`ESTOP_REQUESTED`).
pub const ERROR_ESTOP_REQUESTED: u32 = 0x0000_4000;

/// One emulated ODrive axis.
#[derive(Debug, Clone)]
pub struct OdriveDevice {
    node: u8,
    state: u32,
    error: u32,
    control_mode: u32,
    input_mode: u32,
    input_pos: f64,
    input_vel: f64,
    vel_ff: f64,
    torque_ff: f64,
    pos: f64,
    vel: f64,
    time: Option<f64>,
    next_heartbeat: f64,
    next_encoder: f64,
    silent: bool,
    /// Every command frame it took, oldest first (for tests).
    pub log: Vec<CanFrame>,
}

fn f32_at(b: &[u8], at: usize) -> Option<f64> {
    let x: [u8; 4] = b.get(at..at + 4)?.try_into().ok()?;
    Some(f64::from(f32::from_le_bytes(x)))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    let x: [u8; 4] = b.get(at..at + 4)?.try_into().ok()?;
    Some(u32::from_le_bytes(x))
}

fn i16_at(b: &[u8], at: usize) -> Option<i16> {
    let x: [u8; 2] = b.get(at..at + 2)?.try_into().ok()?;
    Some(i16::from_le_bytes(x))
}

impl OdriveDevice {
    /// An idle axis at position 0 with node id `node`.
    pub fn new(node: u8) -> Self {
        OdriveDevice {
            node,
            state: axis_state::IDLE,
            error: 0,
            control_mode: control_mode::VELOCITY,
            input_mode: INPUT_MODE_PASSTHROUGH,
            input_pos: 0.0,
            input_vel: 0.0,
            vel_ff: 0.0,
            torque_ff: 0.0,
            pos: 0.0,
            vel: 0.0,
            time: None,
            next_heartbeat: 0.0,
            next_encoder: 0.0,
            silent: false,
            log: Vec::new(),
        }
    }

    /// Puts the encoder at `rev` (a test's starting position).
    pub fn set_position(&mut self, rev: f64) {
        self.pos = rev;
        self.input_pos = rev;
    }

    /// Raises axis error `code`: the axis drops to idle, as the firmware
    /// does.
    pub fn inject_error(&mut self, code: u32) {
        self.error |= code;
        self.state = axis_state::IDLE;
    }

    /// Stops (or resumes) every message it sends.
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// The axis state (1 idle, 8 closed loop).
    pub fn axis_state(&self) -> u32 {
        self.state
    }

    /// The axis error bits.
    pub fn error(&self) -> u32 {
        self.error
    }

    /// Control mode and input mode as last set.
    pub fn modes(&self) -> (u32, u32) {
        (self.control_mode, self.input_mode)
    }

    /// Position, rev, and velocity, rev/s, of the motor.
    pub fn motion(&self) -> (f64, f64) {
        (self.pos, self.vel)
    }

    /// The inputs as last set: position rev, velocity rev/s, velocity
    /// feed-forward rev/s, torque feed-forward N·m.
    pub fn inputs(&self) -> (f64, f64, f64, f64) {
        (self.input_pos, self.input_vel, self.vel_ff, self.torque_ff)
    }

    fn command(&mut self, command: u16, b: &[u8]) {
        match command {
            cmd::SET_AXIS_STATE => {
                if let Some(s) = u32_at(b, 0) {
                    // An axis with an error refuses closed loop.
                    if s == axis_state::CLOSED_LOOP_CONTROL && self.error != 0 {
                        return;
                    }
                    if s == axis_state::CLOSED_LOOP_CONTROL {
                        self.input_pos = self.pos;
                    }
                    self.state = s;
                }
            }
            cmd::SET_CONTROLLER_MODE => {
                if let (Some(c), Some(i)) = (u32_at(b, 0), u32_at(b, 4)) {
                    self.control_mode = c;
                    self.input_mode = i;
                }
            }
            cmd::SET_INPUT_POS => {
                if let (Some(p), Some(v), Some(t)) = (f32_at(b, 0), i16_at(b, 4), i16_at(b, 6)) {
                    self.input_pos = p;
                    self.vel_ff = f64::from(v) * 1e-3;
                    self.torque_ff = f64::from(t) * 1e-3;
                }
            }
            cmd::SET_INPUT_VEL => {
                if let (Some(v), Some(t)) = (f32_at(b, 0), f32_at(b, 4)) {
                    self.input_vel = v;
                    self.torque_ff = t;
                }
            }
            cmd::ESTOP => self.inject_error(ERROR_ESTOP_REQUESTED),
            cmd::CLEAR_ERRORS => self.error = 0,
            _ => {}
        }
    }

    fn advance(&mut self, now: f64) {
        let dt = match self.time {
            Some(t) if now > t => now - t,
            Some(_) => return,
            None => {
                self.time = Some(now);
                self.next_heartbeat = now;
                self.next_encoder = now;
                return;
            }
        };
        self.time = Some(now);
        if self.state != axis_state::CLOSED_LOOP_CONTROL {
            self.vel = 0.0;
            return;
        }
        if self.control_mode == control_mode::POSITION {
            let k = (dt / POSITION_TAU_S).min(1.0);
            let before = self.pos;
            self.input_pos += self.vel_ff * dt;
            self.pos += (self.input_pos - self.pos) * k;
            self.vel = (self.pos - before) / dt;
        } else {
            let k = (dt / VELOCITY_TAU_S).min(1.0);
            self.vel += (self.input_vel - self.vel) * k;
            self.pos += self.vel * dt;
        }
    }

    fn heartbeat(&self) -> CanFrame {
        let mut b = [0u8; 8];
        b[..4].copy_from_slice(&self.error.to_le_bytes());
        b[4] = self.state as u8;
        CanFrame::new(arbitration_id(self.node, cmd::HEARTBEAT), b)
    }

    fn encoder(&self) -> CanFrame {
        let mut b = [0u8; 8];
        b[..4].copy_from_slice(&(self.pos as f32).to_le_bytes());
        b[4..].copy_from_slice(&(self.vel as f32).to_le_bytes());
        CanFrame::new(arbitration_id(self.node, cmd::GET_ENCODER_ESTIMATES), b)
    }

    fn iq(&self) -> CanFrame {
        let iq = if self.state == axis_state::CLOSED_LOOP_CONTROL {
            self.torque_ff / TORQUE_CONSTANT_NM_PER_A
        } else {
            0.0
        };
        let mut b = [0u8; 8];
        b[..4].copy_from_slice(&(iq as f32).to_le_bytes());
        b[4..].copy_from_slice(&(iq as f32).to_le_bytes());
        CanFrame::new(arbitration_id(self.node, cmd::GET_IQ), b)
    }
}

impl Device for OdriveDevice {
    fn on_frame(&mut self, now: f64, frame: &CanFrame, out: &mut Vec<CanFrame>) {
        let Some((node, command)) = split_id(frame.id()) else {
            return;
        };
        if node != self.node {
            return;
        }
        self.advance(now);
        if frame.is_remote() {
            if command == cmd::GET_IQ && !self.silent {
                out.push(self.iq());
            }
            return;
        }
        self.log.push(*frame);
        self.command(command, frame.bytes());
    }

    fn step(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        self.advance(now);
        if self.silent {
            return;
        }
        if now >= self.next_encoder {
            self.next_encoder = now + ENCODER_PERIOD_S;
            out.push(self.encoder());
        }
        if now >= self.next_heartbeat {
            self.next_heartbeat = now + HEARTBEAT_PERIOD_S;
            out.push(self.heartbeat());
        }
    }
}
