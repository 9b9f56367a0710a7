//! What every motor-controller driver offers: one axis (one motor) as a
//! pure state machine. Frames in, frames out, time passed in; units are the
//! motor's own (revolutions, rev/s, N·m, A), the module layer converts to
//! the wheel's.

use crate::frame::CanFrame;

/// Where an axis is in its life.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisState {
    /// Not yet heard from, or asked to enter closed-loop control and not
    /// yet there.
    Starting,
    /// In closed-loop control (ODrive: axis state 8; CiA 402: operation
    /// enabled) and heard from within its heartbeat timeout.
    Ready,
    /// Idle on purpose (after [`AxisDriver::idle`]).
    Idle,
    /// Failed; the reason says how, for people and the fault log.
    Fault(AxisFault),
}

/// How an axis failed.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisFault {
    /// The controller reports an error (its own code).
    Error {
        /// The controller's error code (ODrive axis error bits; CiA 402
        /// error code 0x603F or the EMCY code).
        code: u32,
    },
    /// It left closed-loop control without being asked to.
    LeftClosedLoop {
        /// The state it reports now (the protocol's own number).
        state: u32,
    },
    /// No heartbeat for longer than the timeout.
    Silent {
        /// Time since the last heartbeat, s.
        for_s: f64,
    },
}

impl std::fmt::Display for AxisFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AxisFault::Error { code } => write!(f, "controller error 0x{code:08X}"),
            AxisFault::LeftClosedLoop { state } => {
                write!(f, "left closed-loop control (state {state})")
            }
            AxisFault::Silent { for_s } => write!(f, "no heartbeat for {for_s:.2} s"),
        }
    }
}

/// The newest encoder and current readings of an axis, motor side.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisFeedback {
    /// Motor position, rev (continuous, not wrapped).
    pub position_rev: f64,
    /// Motor velocity, rev/s.
    pub velocity_rev_s: f64,
    /// Motor current (ODrive Iq) or torque-producing current, A.
    pub current_a: f64,
    /// When the newest encoder reading arrived (receiver's clock), s;
    /// `None` before the first.
    pub at: Option<f64>,
    /// Encoder readings received so far.
    pub count: u64,
}

/// What a driver made of one received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handled {
    /// A frame of this axis, taken.
    Taken,
    /// Not addressed to this axis (another node, another protocol).
    NotOurs,
    /// Addressed to this axis but malformed (wrong length, bad value); the
    /// reason names what.
    Malformed(&'static str),
}

/// One axis of a motor controller.
pub trait AxisDriver: Send + std::fmt::Debug {
    /// Its node id on the bus.
    fn node(&self) -> u8;
    /// Begins the start-up sequence (configure, enter closed loop); call
    /// once, then [`AxisDriver::poll`] regularly.
    fn start(&mut self, now: f64, out: &mut Vec<CanFrame>);
    /// Takes one received frame.
    fn on_frame(&mut self, now: f64, frame: &CanFrame) -> Handled;
    /// Velocity control: `velocity_rev_s` with torque feed-forward
    /// `torque_ff_nm`, motor side. Sends nothing unless [`AxisState::Ready`].
    fn set_velocity(
        &mut self,
        now: f64,
        velocity_rev_s: f64,
        torque_ff_nm: f64,
        out: &mut Vec<CanFrame>,
    );
    /// Position control: `position_rev` with velocity feed-forward
    /// `velocity_ff_rev_s`, motor side. Sends nothing unless ready.
    fn set_position(
        &mut self,
        now: f64,
        position_rev: f64,
        velocity_ff_rev_s: f64,
        out: &mut Vec<CanFrame>,
    );
    /// Periodic work at `now`: the heartbeat watchdog, start-up retries,
    /// requests for values the controller does not stream.
    fn poll(&mut self, now: f64, out: &mut Vec<CanFrame>);
    /// Leaves closed-loop control (motor unpowered, free to turn).
    fn idle(&mut self, now: f64, out: &mut Vec<CanFrame>);
    /// Clears the controller's errors and starts again.
    fn clear_faults(&mut self, now: f64, out: &mut Vec<CanFrame>);
    /// Where the axis is.
    fn state(&self) -> &AxisState;
    /// The newest readings.
    fn feedback(&self) -> AxisFeedback;
    /// While starting: what is still missing at `now`, for people (e.g.
    /// "node 1: no heartbeat in 1.0 s"); `None` once ready.
    fn waiting_for(&self, now: f64) -> Option<String>;
}

/// A device on the bus, as the emulators in [`crate::emu`] are: frames in,
/// frames out, time passed in.
pub trait Device: Send + std::fmt::Debug {
    /// Takes one frame seen on the bus; replies go to `out`.
    fn on_frame(&mut self, now: f64, frame: &CanFrame, out: &mut Vec<CanFrame>);
    /// Advances the device to `now` (its plant, its periodic messages).
    fn step(&mut self, now: f64, out: &mut Vec<CanFrame>);
}
