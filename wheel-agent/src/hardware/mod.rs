//! The hardware behind a wheel agent: a trait, the built-in ideal
//! actuator model (`--hardware ideal`), the simulator's interface over
//! Zenoh (`--hardware sim`), and motor controllers on a CAN bus
//! (`--hardware odrive|cia402`, [`can`]).

pub mod can;
mod ideal;
mod sim;

pub use ideal::IdealHardware;
pub use sim::SimHardware;

use newheel_schemas::{ActuatorCommand, SensorReading};

/// A module's motors and sensors. Synchronous: implementations keep the
/// newest reading ready and send commands without waiting.
pub trait Hardware: Send {
    /// The newest sensor reading at time `now` s.
    fn read(&mut self, now: f64) -> SensorReading;
    /// Commands the motors at time `now` s.
    fn write(&mut self, cmd: &ActuatorCommand, now: f64);
}
