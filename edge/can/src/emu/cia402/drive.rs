//! The CiA 402 side of [`Cia402Device`]: the power drive system state
//! machine driven by the controlword, and the plant.

use super::{COAST_TAU_S, Cia402Device, FAULT_REACTION_S, POSITION_TAU_S, VELOCITY_TAU_S};
use crate::cia402::{Cia402Mode, DriveState, controlword};

impl Cia402Device {
    /// The controlword's effect: fault reset on the rising edge of bit 7,
    /// the state transitions, the profile position set-point on the rising
    /// edge of bit 4.
    pub(super) fn on_controlword(&mut self) {
        let cw = self.od.controlword;
        let rising = |bit: u16| cw & bit != 0 && self.last_controlword & bit == 0;
        let fault_reset = rising(controlword::FAULT_RESET);
        let new_set_point = rising(controlword::NEW_SET_POINT);
        self.last_controlword = cw;
        match self.drive {
            DriveState::Fault => {
                if fault_reset {
                    // Transition 15; EMCY error reset (code 0).
                    self.drive = DriveState::SwitchOnDisabled;
                    self.od.error_code = 0;
                    self.od.error_register = 0;
                    self.emcy_queue.push([0; 8]);
                }
                return;
            }
            DriveState::FaultReactionActive => return,
            _ => {}
        }
        let before = self.drive;
        self.drive = next_state(before, cw);
        if self.drive == DriveState::OperationEnabled {
            if before != DriveState::OperationEnabled {
                self.pp_target = (self.position.round() as i64) as i32;
            }
            if new_set_point {
                self.pp_target = self.od.target_position;
            }
        }
    }

    pub(super) fn integrate(&mut self, dt: f64) {
        let mode = Cia402Mode::from_code(self.od.mode);
        let enabled = self.drive == DriveState::OperationEnabled;
        match mode.filter(|_| enabled) {
            Some(Cia402Mode::ProfileVelocity) => {
                let target = f64::from(self.od.target_velocity);
                self.velocity += (target - self.velocity) * (1.0 - (-dt / VELOCITY_TAU_S).exp());
                self.position += self.velocity * dt;
            }
            Some(Cia402Mode::CyclicSyncPosition | Cia402Mode::ProfilePosition) => {
                // The error in the 32-bit position space, as the drive sees
                // it, plus the fraction of an increment the counter hides.
                let whole = self.position.round();
                let actual = (whole as i64) as i32;
                let error = f64::from(self.target_position_counts().wrapping_sub(actual))
                    - (self.position - whole);
                let before = self.position;
                let offset = f64::from(self.od.velocity_offset);
                self.position += error * (1.0 - (-dt / POSITION_TAU_S).exp()) + offset * dt;
                self.velocity = (self.position - before) / dt;
            }
            None => {
                self.velocity *= (-dt / COAST_TAU_S).exp();
                self.position += self.velocity * dt;
            }
        }
    }

    pub(super) fn advance_drive(&mut self, now: f64) {
        if !self.booted {
            // Power on: transition 1, and the boot-up message.
            self.booted = true;
            self.boot_message_due = true;
            self.drive = DriveState::SwitchOnDisabled;
        }
        if self.drive == DriveState::FaultReactionActive {
            match self.fault_reaction_until {
                None => self.fault_reaction_until = Some(now + FAULT_REACTION_S),
                Some(until) if now >= until => self.drive = DriveState::Fault,
                Some(_) => {}
            }
        }
    }
}

/// The power drive system transitions (CiA 402-2, PDS finite state
/// automaton, transitions 2 to 12) for controlword `cw`.
fn next_state(state: DriveState, cw: u16) -> DriveState {
    let shutdown = cw & 0x87 == 0x06;
    let switch_on = cw & 0x8F == 0x07;
    let enable = cw & 0x8F == 0x0F;
    let disable_voltage = cw & 0x82 == 0x00;
    let quick_stop = cw & 0x86 == 0x02;
    match state {
        DriveState::SwitchOnDisabled if shutdown => DriveState::ReadyToSwitchOn,
        DriveState::ReadyToSwitchOn if switch_on => DriveState::SwitchedOn,
        DriveState::ReadyToSwitchOn | DriveState::SwitchedOn if enable => {
            DriveState::OperationEnabled
        }
        DriveState::OperationEnabled if switch_on => DriveState::SwitchedOn,
        DriveState::SwitchedOn | DriveState::OperationEnabled if shutdown => {
            DriveState::ReadyToSwitchOn
        }
        DriveState::ReadyToSwitchOn | DriveState::SwitchedOn if disable_voltage || quick_stop => {
            DriveState::SwitchOnDisabled
        }
        DriveState::OperationEnabled | DriveState::QuickStopActive if disable_voltage => {
            DriveState::SwitchOnDisabled
        }
        DriveState::OperationEnabled if quick_stop => DriveState::QuickStopActive,
        other => other,
    }
}
