//! The CiA 301 side of [`Cia402Device`]: NMT, the SDO server, PDOs,
//! heartbeat and EMCY.

use super::Cia402Device;
use super::od::{Od, Var, entry_var};
use crate::cia402::{DriveState, cob, nmt, od as index, sdo};
use crate::emu::cia402::EMCY_PDO_LENGTH;
use crate::frame::CanFrame;

impl Cia402Device {
    pub(super) fn reset(&mut self, whole_node: bool) {
        if whole_node {
            self.od = Od::new(self.node);
            self.drive = DriveState::SwitchOnDisabled;
            self.last_controlword = 0;
        } else {
            self.od.reset_communication(self.node);
        }
        self.nmt = nmt::PRE_OPERATIONAL;
        self.boot_message_due = true;
        self.next_heartbeat = None;
        self.tpdo_due = [None; 2];
        self.sent_statusword = None;
    }

    /// NMT node control (CiA 301 §7.2.8.3.1): 2 bytes, command and node
    /// (0 = all).
    pub(super) fn on_nmt(&mut self, bytes: &[u8]) {
        let [command, target] = *bytes else {
            return;
        };
        if target != 0 && target != self.node {
            return;
        }
        match command {
            nmt::START => self.nmt = nmt::OPERATIONAL,
            nmt::STOP => self.nmt = nmt::STOPPED,
            nmt::ENTER_PRE_OPERATIONAL => self.nmt = nmt::PRE_OPERATIONAL,
            nmt::RESET_NODE => self.reset(true),
            nmt::RESET_COMMUNICATION => self.reset(false),
            _ => {}
        }
        if self.nmt != nmt::OPERATIONAL {
            self.tpdo_due = [None; 2];
            self.sent_statusword = None;
        }
    }

    /// The SDO server (CiA 301 §7.2.4.3): expedited download and upload.
    pub(super) fn on_sdo(&mut self, now: f64, bytes: &[u8], out: &mut Vec<CanFrame>) {
        let [command, i0, i1, sub, d0, d1, d2, d3] = *bytes else {
            return;
        };
        if self.nmt == nmt::STOPPED {
            return;
        }
        let index = u16::from_le_bytes([i0, i1]);
        let data = [d0, d1, d2, d3];
        let reply = match command >> 5 {
            1 => self.sdo_download(now, command, index, sub, data),
            2 => self.sdo_upload(index, sub),
            4 => return,
            _ => Err(sdo::ABORT_COMMAND),
        };
        let reply = reply.unwrap_or_else(|code| {
            let [a0, a1, a2, a3] = code.to_le_bytes();
            [sdo::ABORT, i0, i1, sub, a0, a1, a2, a3]
        });
        self.emit(self.cob(cob::SDO_TX), &reply, out);
    }

    pub(super) fn sdo_download(
        &mut self,
        now: f64,
        command: u8,
        index: u16,
        sub: u8,
        data: [u8; 4],
    ) -> Result<[u8; 8], u32> {
        if command & 0x02 == 0 {
            // Segmented transfer: not supported.
            return Err(sdo::ABORT_COMMAND);
        }
        let size = (command & 0x01 != 0).then(|| 4 - ((command >> 2) & 0x03));
        self.od.write(index, sub, u32::from_le_bytes(data), size)?;
        self.after_write(now, index);
        let [i0, i1] = index.to_le_bytes();
        Ok([sdo::DOWNLOAD_RESPONSE, i0, i1, sub, 0, 0, 0, 0])
    }

    pub(super) fn sdo_upload(&mut self, index: u16, sub: u8) -> Result<[u8; 8], u32> {
        self.sync_od();
        let (value, size) = self.od.read(index, sub)?;
        let command = 0x43 | ((4 - size.min(4)) << 2);
        let [i0, i1] = index.to_le_bytes();
        let [v0, v1, v2, v3] = value.to_le_bytes();
        Ok([command, i0, i1, sub, v0, v1, v2, v3])
    }

    pub(super) fn after_write(&mut self, now: f64, written: u16) {
        match written {
            index::CONTROLWORD => self.on_controlword(),
            index::PRODUCER_HEARTBEAT => {
                let period = f64::from(self.od.heartbeat_ms) / 1000.0;
                self.next_heartbeat = (self.od.heartbeat_ms > 0).then_some(now + period);
            }
            0x1800..=0x1801 => self.tpdo_due = [None; 2],
            _ => {}
        }
    }

    pub(super) fn on_rpdo(&mut self, k: usize, bytes: &[u8]) {
        let Some(pdo) = self.od.rpdo.get(k).copied() else {
            return;
        };
        if bytes.len() < pdo.mapped_bytes() {
            let [c0, c1] = EMCY_PDO_LENGTH.to_le_bytes();
            self.emcy_queue
                .push([c0, c1, self.od.error_register, 0, 0, 0, 0, 0]);
            return;
        }
        let mut offset = 0;
        let mut controlword_written = false;
        for entry in pdo.mapped() {
            let Some(var) = entry_var(*entry, true) else {
                continue;
            };
            let size = usize::from(var.size());
            let Some(field) = bytes.get(offset..offset + size) else {
                return;
            };
            let mut raw = [0u8; 4];
            raw[..size].copy_from_slice(field);
            self.od.set(var, u32::from_le_bytes(raw));
            offset += size;
            controlword_written |= var == Var::Controlword;
        }
        if controlword_written {
            self.on_controlword();
        }
    }

    pub(super) fn on_sync(&mut self, out: &mut Vec<CanFrame>) {
        if self.nmt != nmt::OPERATIONAL {
            return;
        }
        for k in 0..self.od.tpdo.len() {
            let pdo = self.od.tpdo[k];
            if !pdo.valid() || pdo.transmission > 240 {
                continue;
            }
            self.sync_count[k] = self.sync_count[k].saturating_add(1);
            if self.sync_count[k] >= pdo.transmission.max(1) {
                self.sync_count[k] = 0;
                self.send_tpdo(k, out);
            }
        }
    }

    pub(super) fn send_tpdo(&self, k: usize, out: &mut Vec<CanFrame>) {
        let Some(pdo) = self.od.tpdo.get(k) else {
            return;
        };
        let mut data = Vec::with_capacity(8);
        for entry in pdo.mapped() {
            if let Some(var) = entry_var(*entry, false) {
                let bytes = self.od.get(var).to_le_bytes();
                data.extend_from_slice(&bytes[..usize::from(var.size())]);
            }
        }
        self.emit(pdo.id(), &data, out);
    }

    /// TPDOs that map the statusword, when it changed.
    pub(super) fn send_state_change(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        let sw = self.od.statusword;
        if self.nmt != nmt::OPERATIONAL || self.sent_statusword == Some(sw) {
            return;
        }
        for k in 0..self.od.tpdo.len() {
            let pdo = self.od.tpdo[k];
            if pdo.valid() && pdo.event_driven() && pdo.maps(Var::Statusword, false) {
                self.send_tpdo(k, out);
                if pdo.event_timer_ms > 0 {
                    // CiA 301: the event timer restarts with each transmission.
                    self.tpdo_due[k] = Some(now + f64::from(pdo.event_timer_ms) / 1000.0);
                }
            }
        }
        self.sent_statusword = Some(sw);
    }

    pub(super) fn send_timed_tpdos(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        if self.nmt != nmt::OPERATIONAL {
            return;
        }
        for k in 0..self.od.tpdo.len() {
            let pdo = self.od.tpdo[k];
            if !pdo.valid() || !pdo.event_driven() || pdo.event_timer_ms == 0 {
                self.tpdo_due[k] = None;
                continue;
            }
            let period = f64::from(pdo.event_timer_ms) / 1000.0;
            match self.tpdo_due[k] {
                None => self.tpdo_due[k] = Some(now + period),
                Some(due) if now + 1e-9 >= due => {
                    self.send_tpdo(k, out);
                    let next = if now - due >= period { now } else { due };
                    self.tpdo_due[k] = Some(next + period);
                }
                Some(_) => {}
            }
        }
    }

    pub(super) fn send_heartbeat(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        if self.boot_message_due {
            self.boot_message_due = false;
            self.emit(self.cob(cob::HEARTBEAT), &[nmt::BOOT_UP], out);
        }
        if self.od.heartbeat_ms == 0 {
            self.next_heartbeat = None;
            return;
        }
        let period = f64::from(self.od.heartbeat_ms) / 1000.0;
        match self.next_heartbeat {
            None => self.next_heartbeat = Some(now + period),
            Some(due) if now + 1e-9 >= due => {
                self.emit(self.cob(cob::HEARTBEAT), &[self.nmt], out);
                let next = if now - due >= period { now } else { due };
                self.next_heartbeat = Some(next + period);
            }
            Some(_) => {}
        }
    }

    pub(super) fn flush_emcy(&mut self, out: &mut Vec<CanFrame>) {
        let queue = std::mem::take(&mut self.emcy_queue);
        if self.nmt == nmt::STOPPED {
            return;
        }
        for data in queue {
            self.emit(self.cob(cob::EMCY), &data, out);
        }
    }
}
