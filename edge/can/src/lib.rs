//! `newheel-can`: newheel's CAN layer, pure. One frame type
//! ([`CanFrame`]), the motor-controller protocols as state machines behind
//! [`AxisDriver`] (ODrive CANSimple in [`odrive`], CiA 402 over CANopen in
//! `cia402`), the slcan (Lawicel) line codec ([`slcan`]), and device
//! emulators ([`emu`]). Frames in, frames out, time passed in.
//!
//! Must never import tokio, zenoh, a serial port, a socket or a thread:
//! the transports and the bus thread live in the wheel agent's hardware
//! shell (`wheel-agent/src/hardware/can/`). CI checks its dependency tree.

pub mod axis;
pub mod cia402;
pub mod emu;
pub mod frame;
pub mod odrive;
pub mod slcan;

pub use axis::{AxisDriver, AxisFault, AxisFeedback, AxisState, Device, Handled};
pub use frame::{CanFrame, CanId, FrameError, Received};
