//! What [`Cia402Axis`] makes of the frames of its node: TPDOs, SDO replies,
//! EMCY, heartbeat.

use super::{Cia402Axis, Phase};
use crate::axis::{AxisFault, AxisState, Handled};
use crate::cia402::protocol::{DriveState, nmt, od, sdo};

impl Cia402Axis {
    pub(super) fn on_tpdo1(&mut self, now: f64, bytes: &[u8]) -> Handled {
        let [s0, s1, p0, p1, p2, p3] = *bytes else {
            return Handled::Malformed("TPDO1 (statusword, position actual) is not 6 bytes");
        };
        if matches!(self.phase, Phase::Configuring(_)) {
            // Its mapping is not (yet) the one written: ignore the values.
            return Handled::Taken;
        }
        let sw = u16::from_le_bytes([s0, s1]);
        self.encoder
            .update_position(now, i32::from_le_bytes([p0, p1, p2, p3]));
        self.statusword = Some(sw);
        self.on_statusword(sw);
        Handled::Taken
    }

    pub(super) fn on_tpdo2(&mut self, bytes: &[u8]) -> Handled {
        let [v0, v1, v2, v3, c0, c1] = *bytes else {
            return Handled::Malformed("TPDO2 (velocity actual, current actual) is not 6 bytes");
        };
        if !matches!(self.phase, Phase::Configuring(_)) {
            self.encoder.velocity_counts_s = i32::from_le_bytes([v0, v1, v2, v3]);
            self.encoder.current_permille = i16::from_le_bytes([c0, c1]);
        }
        Handled::Taken
    }

    fn on_statusword(&mut self, sw: u16) {
        let ds = DriveState::from_statusword(sw);
        match self.phase {
            Phase::Enabling(walk) => {
                if ds == DriveState::OperationEnabled {
                    self.phase = Phase::Running;
                    self.state = AxisState::Ready;
                    self.reason.clear();
                } else if ds == DriveState::Fault && !walk.reset_faults {
                    self.fail_drive_fault(sw);
                }
            }
            Phase::Running => {
                if ds.is_fault() {
                    self.fail_drive_fault(sw);
                } else if ds != DriveState::OperationEnabled {
                    let reason = format!(
                        "left operation enabled: statusword 0x{sw:04X} ({})",
                        ds.name()
                    );
                    let state = u32::from(sw);
                    self.fail(AxisFault::LeftClosedLoop { state }, reason);
                }
            }
            Phase::Stopped => {
                if self.state == AxisState::Idle && ds.is_fault() {
                    self.fail_drive_fault(sw);
                }
            }
            Phase::Configuring(_) => {}
        }
    }

    pub(super) fn on_emcy(&mut self, bytes: &[u8]) -> Handled {
        let [c0, c1, _register, _, _, _, _, _] = *bytes else {
            return Handled::Malformed("EMCY is not 8 bytes");
        };
        let code = u16::from_le_bytes([c0, c1]);
        if code == 0 {
            // Error reset / no error (CiA 301 §7.2.7.3.1).
            self.emcy_code = None;
            return Handled::Taken;
        }
        self.emcy_code = Some(code);
        if self.state == (AxisState::Fault(AxisFault::Error { code: 0 }))
            && let Some(sw) = self.statusword
            && DriveState::from_statusword(sw).is_fault()
        {
            // The fault statusword came first; now its code.
            self.fail_drive_fault(sw);
        }
        Handled::Taken
    }

    pub(super) fn on_heartbeat(&mut self, now: f64, bytes: &[u8]) -> Handled {
        let [byte] = *bytes else {
            return Handled::Malformed("heartbeat is not 1 byte");
        };
        // Bit 7 is node guarding's toggle bit; a heartbeat has it 0.
        let state = byte & 0x7F;
        self.heartbeat_at = Some(now);
        self.nmt_state = Some(state);
        if self.phase == Phase::Running && state != nmt::OPERATIONAL {
            // A reboot (boot-up 0x00) or an NMT command lost our settings.
            self.configured = false;
            let reason = format!(
                "left NMT operational: NMT state 0x{state:02X} ({})",
                nmt::state_name(state)
            );
            let state = u32::from(state);
            self.fail(AxisFault::LeftClosedLoop { state }, reason);
        }
        Handled::Taken
    }

    pub(super) fn on_sdo(&mut self, now: f64, bytes: &[u8]) -> Handled {
        let [command, i0, i1, sub, d0, d1, d2, d3] = *bytes else {
            return Handled::Malformed("SDO reply is not 8 bytes");
        };
        let Phase::Configuring(mut progress) = self.phase else {
            return Handled::Taken;
        };
        let Some(write) = self.plan.get(progress.step).copied() else {
            return Handled::Taken;
        };
        let index = u16::from_le_bytes([i0, i1]);
        if progress.sent_at.is_none() || progress.acked || (index, sub) != (write.index, write.sub)
        {
            // A late reply to an earlier (repeated) request, or unasked.
            return Handled::Taken;
        }
        match command {
            sdo::DOWNLOAD_RESPONSE => {
                progress.acked = true;
                progress.last_reply_at = now;
                self.phase = Phase::Configuring(progress);
                if write.index == od::PRODUCER_HEARTBEAT {
                    self.heartbeat_armed_at = Some(now);
                }
                Handled::Taken
            }
            sdo::ABORT => {
                let code = u32::from_le_bytes([d0, d1, d2, d3]);
                let reason = format!("SDO {} aborted (0x{code:08X})", write.object());
                self.fail(AxisFault::Error { code }, reason);
                Handled::Taken
            }
            _ => Handled::Malformed("SDO reply with an unexpected command specifier"),
        }
    }
}
