//! Device emulators: motor controllers as they answer on the bus, for tests
//! and for `--can emulated:…`. Each is a [`crate::Device`]: frames in,
//! frames out, time passed in, with a first-order plant behind it and
//! fault injection (an error, or silence).

pub mod cia402;
pub mod odrive;
pub mod slcan;
