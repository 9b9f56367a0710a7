//! The object dictionary subset of the emulated drive, with the CiA 301
//! rules for changing PDO parameters (§7.4.8, §7.5.2.35 to §7.5.2.38).

use crate::cia402::{PDO_INVALID, cob, od, sdo};

/// An object with a value of its own (sub-index 0 only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Var {
    DeviceType,
    ErrorRegister,
    HeartbeatMs,
    ErrorCode,
    Controlword,
    Statusword,
    Mode,
    ModeDisplay,
    PositionActual,
    VelocityActual,
    RatedTorque,
    CurrentActual,
    TargetPosition,
    VelocityOffset,
    TorqueOffset,
    TargetVelocity,
}

impl Var {
    pub(super) fn find(index: u16) -> Option<Var> {
        Some(match index {
            od::DEVICE_TYPE => Var::DeviceType,
            od::ERROR_REGISTER => Var::ErrorRegister,
            od::PRODUCER_HEARTBEAT => Var::HeartbeatMs,
            od::ERROR_CODE => Var::ErrorCode,
            od::CONTROLWORD => Var::Controlword,
            od::STATUSWORD => Var::Statusword,
            od::MODE => Var::Mode,
            od::MODE_DISPLAY => Var::ModeDisplay,
            od::POSITION_ACTUAL => Var::PositionActual,
            od::VELOCITY_ACTUAL => Var::VelocityActual,
            od::RATED_TORQUE => Var::RatedTorque,
            od::CURRENT_ACTUAL => Var::CurrentActual,
            od::TARGET_POSITION => Var::TargetPosition,
            od::VELOCITY_OFFSET => Var::VelocityOffset,
            od::TORQUE_OFFSET => Var::TorqueOffset,
            od::TARGET_VELOCITY => Var::TargetVelocity,
            _ => return None,
        })
    }

    /// Size, bytes.
    pub(super) fn size(self) -> u8 {
        match self {
            Var::ErrorRegister | Var::Mode | Var::ModeDisplay => 1,
            Var::HeartbeatMs
            | Var::ErrorCode
            | Var::Controlword
            | Var::Statusword
            | Var::CurrentActual
            | Var::TorqueOffset => 2,
            Var::DeviceType
            | Var::PositionActual
            | Var::VelocityActual
            | Var::RatedTorque
            | Var::TargetPosition
            | Var::VelocityOffset
            | Var::TargetVelocity => 4,
        }
    }

    fn writable(self) -> bool {
        matches!(
            self,
            Var::HeartbeatMs | Var::Mode | Var::RatedTorque | Var::Controlword
        ) || self.rx_mappable()
    }

    fn rx_mappable(self) -> bool {
        matches!(
            self,
            Var::Controlword
                | Var::TargetPosition
                | Var::VelocityOffset
                | Var::TorqueOffset
                | Var::TargetVelocity
        )
    }

    fn tx_mappable(self) -> bool {
        matches!(
            self,
            Var::ErrorCode
                | Var::Statusword
                | Var::ModeDisplay
                | Var::PositionActual
                | Var::VelocityActual
                | Var::CurrentActual
        )
    }
}

/// The object a PDO mapping entry names, if it is one that PDO direction
/// may map with its own size.
pub(super) fn entry_var(entry: u32, rx: bool) -> Option<Var> {
    let index = u16::try_from(entry >> 16).ok()?;
    let sub = (entry >> 8) & 0xFF;
    let bits = entry & 0xFF;
    let var = Var::find(index)?;
    let mappable = if rx {
        var.rx_mappable()
    } else {
        var.tx_mappable()
    };
    (sub == 0 && bits == u32::from(var.size()) * 8 && mappable).then_some(var)
}

/// One PDO's communication and mapping parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Pdo {
    pub cob_id: u32,
    pub transmission: u8,
    pub inhibit_100us: u16,
    pub event_timer_ms: u16,
    pub count: u8,
    pub entries: [u32; 8],
}

impl Pdo {
    fn new(cob_id: u32, first: Option<u32>) -> Pdo {
        let mut entries = [0; 8];
        let mut count = 0;
        if let Some(entry) = first {
            entries[0] = entry;
            count = 1;
        }
        Pdo {
            cob_id,
            transmission: 0xFF,
            inhibit_100us: 0,
            event_timer_ms: 0,
            count,
            entries,
        }
    }

    /// It exists (COB-ID bit 31 clear).
    pub fn valid(&self) -> bool {
        self.cob_id & PDO_INVALID == 0
    }

    /// Its 11-bit identifier.
    pub fn id(&self) -> u16 {
        (self.cob_id & 0x7FF) as u16
    }

    /// The mapped entries.
    pub fn mapped(&self) -> &[u32] {
        let count = usize::from(self.count).min(self.entries.len());
        &self.entries[..count]
    }

    /// Bytes the mapped entries take.
    pub fn mapped_bytes(&self) -> usize {
        self.mapped().iter().map(|e| (e & 0xFF) as usize / 8).sum()
    }

    /// Maps `var`.
    pub fn maps(&self, var: Var, rx: bool) -> bool {
        self.mapped().iter().any(|e| entry_var(*e, rx) == Some(var))
    }

    /// Event-driven (0xFE, 0xFF) rather than synchronous.
    pub fn event_driven(&self) -> bool {
        self.transmission >= 0xFE
    }
}

/// Where an index and sub-index lead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Var(Var),
    Comm { rx: bool, k: usize, sub: u8 },
    Map { rx: bool, k: usize, sub: u8 },
}

impl Slot {
    fn find(index: u16, sub: u8) -> Result<Slot, u32> {
        if let Some(var) = Var::find(index) {
            return if sub == 0 {
                Ok(Slot::Var(var))
            } else {
                Err(sdo::ABORT_NO_SUB)
            };
        }
        let (base, comm, rx) = match index {
            0x1400..=0x1401 => (od::RPDO_COMM, true, true),
            0x1600..=0x1601 => (od::RPDO_MAP, false, true),
            0x1800..=0x1801 => (od::TPDO_COMM, true, false),
            0x1A00..=0x1A01 => (od::TPDO_MAP, false, false),
            _ => return Err(sdo::ABORT_NO_OBJECT),
        };
        let k = usize::from(index - base);
        let exists = match (comm, rx) {
            (true, true) => sub <= 2,
            (true, false) => matches!(sub, 0..=3 | 5),
            (false, _) => sub <= 8,
        };
        match (exists, comm) {
            (false, _) => Err(sdo::ABORT_NO_SUB),
            (true, true) => Ok(Slot::Comm { rx, k, sub }),
            (true, false) => Ok(Slot::Map { rx, k, sub }),
        }
    }

    fn size(self) -> u8 {
        match self {
            Slot::Var(var) => var.size(),
            Slot::Comm { sub: 1, .. } | Slot::Map { sub: 1..=8, .. } => 4,
            Slot::Comm { sub: 3 | 5, .. } => 2,
            Slot::Comm { .. } | Slot::Map { .. } => 1,
        }
    }
}

fn mask(size: u8) -> u32 {
    match size {
        1 => 0xFF,
        2 => 0xFFFF,
        3 => 0xFF_FFFF,
        _ => u32::MAX,
    }
}

/// The values the emulated drive keeps.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Od {
    pub heartbeat_ms: u16,
    pub error_register: u8,
    pub error_code: u16,
    pub controlword: u16,
    pub statusword: u16,
    pub mode: i8,
    pub mode_display: i8,
    pub position_actual: i32,
    pub velocity_actual: i32,
    pub rated_torque: u32,
    pub current_actual: i16,
    pub target_position: i32,
    pub velocity_offset: i32,
    pub torque_offset: i16,
    pub target_velocity: i32,
    pub rpdo: [Pdo; 2],
    pub tpdo: [Pdo; 2],
}

impl Od {
    /// The power-on values: RPDO1 (controlword) and TPDO1 (statusword)
    /// valid on their standard COB-IDs, RPDO2 and TPDO2 invalid.
    pub fn new(node: u8) -> Od {
        let mut od = Od {
            heartbeat_ms: 0,
            error_register: 0,
            error_code: 0,
            controlword: 0,
            statusword: 0,
            mode: 0,
            mode_display: 0,
            position_actual: 0,
            velocity_actual: 0,
            rated_torque: 1000,
            current_actual: 0,
            target_position: 0,
            velocity_offset: 0,
            torque_offset: 0,
            target_velocity: 0,
            rpdo: [Pdo::new(0, None); 2],
            tpdo: [Pdo::new(0, None); 2],
        };
        od.reset_communication(node);
        od
    }

    /// The communication objects back to their power-on values.
    pub fn reset_communication(&mut self, node: u8) {
        let n = u32::from(node);
        let controlword = crate::cia402::mapping_entry(od::CONTROLWORD, 0, 16);
        let statusword = crate::cia402::mapping_entry(od::STATUSWORD, 0, 16);
        self.heartbeat_ms = 0;
        self.rpdo = [
            Pdo::new(u32::from(cob::RPDO1) + n, Some(controlword)),
            Pdo::new(PDO_INVALID | (u32::from(cob::RPDO2) + n), None),
        ];
        self.tpdo = [
            Pdo::new(u32::from(cob::TPDO1) + n, Some(statusword)),
            Pdo::new(PDO_INVALID | (u32::from(cob::TPDO2) + n), None),
        ];
    }

    /// The raw value of `var` (two's complement in its size).
    pub fn get(&self, var: Var) -> u32 {
        let raw = match var {
            Var::DeviceType => 0x0002_0192,
            Var::ErrorRegister => u32::from(self.error_register),
            Var::HeartbeatMs => u32::from(self.heartbeat_ms),
            Var::ErrorCode => u32::from(self.error_code),
            Var::Controlword => u32::from(self.controlword),
            Var::Statusword => u32::from(self.statusword),
            Var::Mode => u32::from(self.mode.to_le_bytes()[0]),
            Var::ModeDisplay => u32::from(self.mode_display.to_le_bytes()[0]),
            Var::PositionActual => u32::from_le_bytes(self.position_actual.to_le_bytes()),
            Var::VelocityActual => u32::from_le_bytes(self.velocity_actual.to_le_bytes()),
            Var::RatedTorque => self.rated_torque,
            Var::CurrentActual => u32::from(u16::from_le_bytes(self.current_actual.to_le_bytes())),
            Var::TargetPosition => u32::from_le_bytes(self.target_position.to_le_bytes()),
            Var::VelocityOffset => u32::from_le_bytes(self.velocity_offset.to_le_bytes()),
            Var::TorqueOffset => u32::from(u16::from_le_bytes(self.torque_offset.to_le_bytes())),
            Var::TargetVelocity => u32::from_le_bytes(self.target_velocity.to_le_bytes()),
        };
        raw & mask(var.size())
    }

    /// Sets `var` from its raw value, without access checks (PDO data).
    pub fn set(&mut self, var: Var, raw: u32) {
        let [b0, b1, b2, b3] = raw.to_le_bytes();
        match var {
            Var::HeartbeatMs => self.heartbeat_ms = u16::from_le_bytes([b0, b1]),
            Var::Controlword => self.controlword = u16::from_le_bytes([b0, b1]),
            Var::Mode => self.mode = i8::from_le_bytes([b0]),
            Var::RatedTorque => self.rated_torque = raw,
            Var::TargetPosition => self.target_position = i32::from_le_bytes([b0, b1, b2, b3]),
            Var::VelocityOffset => self.velocity_offset = i32::from_le_bytes([b0, b1, b2, b3]),
            Var::TorqueOffset => self.torque_offset = i16::from_le_bytes([b0, b1]),
            Var::TargetVelocity => self.target_velocity = i32::from_le_bytes([b0, b1, b2, b3]),
            // Read-only: the device computes them.
            Var::DeviceType
            | Var::ErrorRegister
            | Var::ErrorCode
            | Var::Statusword
            | Var::ModeDisplay
            | Var::PositionActual
            | Var::VelocityActual
            | Var::CurrentActual => {}
        }
    }

    /// An SDO upload: the value and its size, bytes.
    pub fn read(&self, index: u16, sub: u8) -> Result<(u32, u8), u32> {
        let slot = Slot::find(index, sub)?;
        let value = match slot {
            Slot::Var(var) => self.get(var),
            Slot::Comm { rx, k, sub } => {
                let pdo = self.pdo(rx, k).ok_or(sdo::ABORT_NO_OBJECT)?;
                match sub {
                    0 if rx => 2,
                    0 => 5,
                    1 => pdo.cob_id,
                    2 => u32::from(pdo.transmission),
                    3 => u32::from(pdo.inhibit_100us),
                    _ => u32::from(pdo.event_timer_ms),
                }
            }
            Slot::Map { rx, k, sub } => {
                let pdo = self.pdo(rx, k).ok_or(sdo::ABORT_NO_OBJECT)?;
                match sub {
                    0 => u32::from(pdo.count),
                    _ => usize::from(sub)
                        .checked_sub(1)
                        .and_then(|i| pdo.entries.get(i))
                        .copied()
                        .unwrap_or(0),
                }
            }
        };
        Ok((value, slot.size()))
    }

    /// An SDO download of `value` (`size` bytes when the request said).
    pub fn write(&mut self, index: u16, sub: u8, value: u32, size: Option<u8>) -> Result<(), u32> {
        let slot = Slot::find(index, sub)?;
        if size.is_some_and(|s| s != slot.size()) {
            return Err(sdo::ABORT_LENGTH);
        }
        let value = value & mask(slot.size());
        match slot {
            Slot::Var(var) => self.write_var(var, value),
            Slot::Comm { rx, k, sub } => {
                let pdo = self.pdo_mut(rx, k).ok_or(sdo::ABORT_NO_OBJECT)?;
                write_comm(pdo, rx, sub, value)
            }
            Slot::Map { rx, k, sub } => {
                let pdo = self.pdo_mut(rx, k).ok_or(sdo::ABORT_NO_OBJECT)?;
                write_map(pdo, rx, sub, value)
            }
        }
    }

    fn write_var(&mut self, var: Var, value: u32) -> Result<(), u32> {
        if !var.writable() {
            return Err(sdo::ABORT_READ_ONLY);
        }
        if var == Var::Mode && !matches!(value, 1 | 3 | 8) {
            return Err(sdo::ABORT_VALUE);
        }
        self.set(var, value);
        Ok(())
    }

    fn pdo(&self, rx: bool, k: usize) -> Option<&Pdo> {
        if rx {
            self.rpdo.get(k)
        } else {
            self.tpdo.get(k)
        }
    }

    fn pdo_mut(&mut self, rx: bool, k: usize) -> Option<&mut Pdo> {
        if rx {
            self.rpdo.get_mut(k)
        } else {
            self.tpdo.get_mut(k)
        }
    }
}

/// 0x1400/0x1800: the COB-ID may change only while the PDO is invalid;
/// 29-bit identifiers are not supported; reserved transmission types are
/// refused.
fn write_comm(pdo: &mut Pdo, rx: bool, sub: u8, value: u32) -> Result<(), u32> {
    match sub {
        0 => Err(sdo::ABORT_READ_ONLY),
        1 => {
            let id = value & 0x1FFF_FFFF;
            let becomes_valid = value & PDO_INVALID == 0;
            if value & 0x2000_0000 != 0 || id > 0x7FF {
                return Err(sdo::ABORT_VALUE);
            }
            if pdo.valid() && becomes_valid && id != u32::from(pdo.id()) {
                return Err(sdo::ABORT_VALUE);
            }
            pdo.cob_id = value;
            Ok(())
        }
        2 => {
            // Reserved: 0xF1..=0xFB; 0xFC and 0xFD (RTR only) are TPDO types.
            let reserved = if rx { 0xF1..=0xFD } else { 0xF1..=0xFB };
            let transmission = (value & 0xFF) as u8;
            if reserved.contains(&transmission) {
                return Err(sdo::ABORT_VALUE);
            }
            pdo.transmission = transmission;
            Ok(())
        }
        3 => {
            pdo.inhibit_100us = (value & 0xFFFF) as u16;
            Ok(())
        }
        _ => {
            pdo.event_timer_ms = (value & 0xFFFF) as u16;
            Ok(())
        }
    }
}

/// 0x1600/0x1A00: entries change only while the PDO is invalid and sub 0 is
/// 0; sub 0 changes only while the PDO is invalid, and only to a count of
/// mappable entries that fit in 8 bytes.
fn write_map(pdo: &mut Pdo, rx: bool, sub: u8, value: u32) -> Result<(), u32> {
    if pdo.valid() {
        return Err(sdo::ABORT_UNSUPPORTED);
    }
    if sub == 0 {
        let count = usize::try_from(value).unwrap_or(usize::MAX);
        let entries = pdo.entries.get(..count).ok_or(sdo::ABORT_VALUE)?;
        if entries.iter().any(|e| entry_var(*e, rx).is_none()) {
            return Err(sdo::ABORT_NOT_MAPPABLE);
        }
        let bits: u32 = entries.iter().map(|e| e & 0xFF).sum();
        if bits > 64 {
            return Err(sdo::ABORT_PDO_LENGTH);
        }
        pdo.count = u8::try_from(count).unwrap_or(0);
        return Ok(());
    }
    if pdo.count != 0 {
        return Err(sdo::ABORT_UNSUPPORTED);
    }
    if entry_var(value, rx).is_none() {
        return Err(sdo::ABORT_NOT_MAPPABLE);
    }
    let slot = usize::from(sub)
        .checked_sub(1)
        .and_then(|i| pdo.entries.get_mut(i))
        .ok_or(sdo::ABORT_NO_SUB)?;
    *slot = value;
    Ok(())
}
