//! The start-up of [`Cia402Axis`] over time: the SDO downloads, NMT start,
//! the controlword walk, the heartbeat watchdog and the start-up timeout.

use super::{COMMAND_RETRY_S, Cia402Axis, EnableWalk, Phase, SdoProgress};
use crate::axis::{AxisFault, AxisState};
use crate::cia402::protocol::{DriveState, SdoWrite, cob, controlword, nmt};
use crate::frame::CanFrame;

impl Cia402Axis {
    pub(super) fn poll_configuring(
        &mut self,
        now: f64,
        mut progress: SdoProgress,
        out: &mut Vec<CanFrame>,
    ) {
        if progress.acked {
            progress.step += 1;
            progress.acked = false;
            progress.sent_at = None;
            progress.first_sent_at = None;
        }
        let Some(write) = self.plan.get(progress.step).copied() else {
            // CiA 301 §7.2.8.3.1.1 start remote node.
            self.send(cob::NMT, &[nmt::START, self.config.node_id], out);
            self.configured = true;
            self.phase = Phase::Enabling(EnableWalk {
                commanded: None,
                reset_faults: progress.reset_faults,
                since: now,
            });
            return;
        };
        let due = progress
            .sent_at
            .is_none_or(|sent| now - sent >= self.config.sdo_timeout_s);
        if due {
            self.send(self.node_cob(cob::SDO_RX), &write.request(), out);
            progress.sent_at = Some(now);
            progress.first_sent_at.get_or_insert(now);
        }
        self.phase = Phase::Configuring(progress);
    }

    pub(super) fn poll_enabling(
        &mut self,
        now: f64,
        mut walk: EnableWalk,
        out: &mut Vec<CanFrame>,
    ) {
        let Some(sw) = self.statusword else {
            return;
        };
        let ds = DriveState::from_statusword(sw);
        let commands: &[u16] = match ds {
            DriveState::SwitchOnDisabled => &[controlword::SHUTDOWN],
            DriveState::ReadyToSwitchOn => &[controlword::SWITCH_ON],
            DriveState::SwitchedOn => &[controlword::ENABLE_OPERATION],
            DriveState::QuickStopActive => &[controlword::DISABLE_VOLTAGE],
            DriveState::Fault if walk.reset_faults => {
                &[controlword::DISABLE_VOLTAGE, controlword::FAULT_RESET]
            }
            _ => return,
        };
        let due = walk
            .commanded
            .is_none_or(|(state, at)| state != ds || now - at >= COMMAND_RETRY_S);
        if due {
            for cw in commands {
                self.send_command(*cw, out);
            }
            walk.commanded = Some((ds, now));
            self.phase = Phase::Enabling(walk);
        }
    }

    pub(super) fn check_heartbeat(&mut self, now: f64) {
        if !matches!(self.state, AxisState::Starting | AxisState::Ready) {
            return;
        }
        let Some(armed) = self.heartbeat_armed_at else {
            return;
        };
        let last = self.heartbeat_at.filter(|at| *at >= armed).unwrap_or(armed);
        let for_s = now - last;
        if for_s > self.config.heartbeat_timeout_s {
            self.configured = false;
            let reason = format!("no heartbeat for {for_s:.2} s");
            self.fail(AxisFault::Silent { for_s }, reason);
        }
    }

    pub(super) fn check_startup_timeout(&mut self, now: f64) {
        let elapsed = now - self.started_at;
        if self.state != AxisState::Starting || elapsed <= self.config.startup_timeout_s {
            return;
        }
        match self.phase {
            Phase::Configuring(progress) => {
                let object = self
                    .plan
                    .get(progress.step)
                    .map_or_else(|| "NMT start".to_string(), SdoWrite::object);
                let waited = now - progress.first_sent_at.unwrap_or(now);
                let reason = format!("no reply to SDO download {object} in {waited:.1} s");
                let for_s = now - progress.last_reply_at;
                self.fail(AxisFault::Silent { for_s }, reason);
            }
            Phase::Enabling(walk) => self.fail_enabling(now, walk, elapsed),
            Phase::Stopped | Phase::Running => {}
        }
    }

    fn fail_enabling(&mut self, now: f64, walk: EnableWalk, elapsed: f64) {
        let Some(sw) = self.statusword else {
            let tpdo1 = self.node_cob(cob::TPDO1);
            let for_s = now - walk.since;
            let reason = format!("no statusword (TPDO1 0x{tpdo1:03X}) in {for_s:.1} s");
            self.fail(AxisFault::Silent { for_s }, reason);
            return;
        };
        let ds = DriveState::from_statusword(sw);
        if ds.is_fault() {
            self.fail_drive_fault(sw);
        } else {
            let reason = format!(
                "statusword 0x{sw:04X} ({}), not operation enabled after {elapsed:.1} s",
                ds.name()
            );
            let state = u32::from(sw);
            self.fail(AxisFault::LeftClosedLoop { state }, reason);
        }
    }

    /// What the start-up waits for at `now`, for people.
    pub(super) fn missing(&self, now: f64) -> String {
        match self.phase {
            Phase::Stopped => "not started".to_string(),
            Phase::Running => "operation enabled".to_string(),
            Phase::Configuring(progress) => {
                let Some(write) = self.plan.get(progress.step) else {
                    return "sending NMT start".to_string();
                };
                match progress.first_sent_at {
                    Some(first) if now - first >= self.config.sdo_timeout_s => format!(
                        "no reply to SDO download {} in {:.1} s",
                        write.object(),
                        now - first
                    ),
                    _ => format!(
                        "configuring, SDO download {} ({} of {})",
                        write.object(),
                        progress.step + 1,
                        self.plan.len()
                    ),
                }
            }
            Phase::Enabling(walk) => self.missing_enable(now, walk),
        }
    }

    fn missing_enable(&self, now: f64, walk: EnableWalk) -> String {
        if let Some(armed) = self.heartbeat_armed_at
            && self.heartbeat_at.is_none_or(|at| at < armed)
        {
            return format!("no heartbeat in {:.1} s", now - armed);
        }
        if let Some(state) = self.nmt_state
            && state != nmt::OPERATIONAL
        {
            return format!(
                "NMT state 0x{state:02X} ({}), not yet operational",
                nmt::state_name(state)
            );
        }
        let Some(sw) = self.statusword else {
            let tpdo1 = self.node_cob(cob::TPDO1);
            return format!(
                "no statusword (TPDO1 0x{tpdo1:03X}) in {:.1} s",
                now - walk.since
            );
        };
        let ds = DriveState::from_statusword(sw);
        if ds.is_fault() && walk.reset_faults {
            format!("statusword 0x{sw:04X} ({}), fault reset sent", ds.name())
        } else {
            format!(
                "statusword 0x{sw:04X} ({}), not yet operation enabled",
                ds.name()
            )
        }
    }
}
