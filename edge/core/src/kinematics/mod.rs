//! Kinematics: inverse (eq. 1), second-order feed-forward (eq. 2), forward
//! kinematics and odometry (eqs. 3, 4, 7). Synchronous and allocation-free
//! per tick when the `*_into` forms are used.

pub mod feedforward;
pub mod fk;
pub mod ik;

pub use feedforward::{WheelFeedForward, wheel_feedforward};
pub use fk::{FkOutput, ForwardKinematics, Odometry, WheelMeasurement, fk_svd_baseline};
pub use ik::{
    ALIGN_FULL_RAD, ALIGN_GATE_RAD, CosineScaling, IkOutput, InverseKinematics, WheelTarget,
    ZERO_SPEED,
};

#[cfg(test)]
mod props;
