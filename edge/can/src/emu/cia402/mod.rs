//! [`Cia402Device`]: an emulated CiA 402 drive on CANopen, for tests.
//!
//! It answers expedited SDO downloads and uploads for a subset of the
//! object dictionary (abort 0x06020000 for other objects), keeps the PDO
//! communication and mapping parameters it is given under the CiA 301
//! rules and decodes RPDOs and builds TPDOs from them, follows NMT, runs
//! the CiA 402 power drive system state machine from the controlword, and
//! moves a plant:
//!
//! - profile velocity: velocity first-order towards the target velocity,
//!   time constant 20 ms;
//! - cyclic synchronous position: position first-order towards the target
//!   position, time constant 10 ms, plus the velocity offset;
//! - profile position: the same towards the target taken on the rising edge
//!   of controlword bit 4 (new set-point);
//! - not operation enabled: the motor coasts (velocity decays, 50 ms).
//!
//! Once NMT operational, each valid event-driven TPDO goes out every event
//! timer period and, when it maps the statusword, whenever that changes;
//! synchronous TPDOs go out on SYNC. The heartbeat goes out every 0x1017
//! ms (after the boot-up message), in every NMT state.

mod comms;
mod drive;
mod od;

use self::od::Od;
use crate::axis::Device;
use crate::cia402::{Cia402Mode, DriveState, cob, controlword, nmt};
use crate::frame::{CanFrame, CanId};

/// Velocity time constant of the plant, s.
pub const VELOCITY_TAU_S: f64 = 0.020;
/// Position time constant of the plant, s.
pub const POSITION_TAU_S: f64 = 0.010;
/// Coasting time constant when not operation enabled, s.
pub const COAST_TAU_S: f64 = 0.050;
/// How long fault reaction active lasts before fault, s.
pub const FAULT_REACTION_S: f64 = 0.005;
/// EMCY error code for an RPDO shorter than its mapping (CiA 301: PDO not
/// processed due to length error).
pub const EMCY_PDO_LENGTH: u16 = 0x8210;
/// Statusword bit 4: voltage enabled.
const SW_VOLTAGE_ENABLED: u16 = 0x0010;
/// Statusword bit 9: remote (controlled over the bus).
const SW_REMOTE: u16 = 0x0200;
/// Statusword bit 12 in profile position: set-point acknowledge.
const SW_SET_POINT_ACK: u16 = 0x1000;

/// An emulated CiA 402 drive node (see the [module documentation](self)).
#[derive(Debug, Clone)]
pub struct Cia402Device {
    node: u8,
    od: Od,
    nmt: u8,
    booted: bool,
    boot_message_due: bool,
    silent: bool,
    drive: DriveState,
    last_controlword: u16,
    pp_target: i32,
    position: f64,
    velocity: f64,
    last_t: Option<f64>,
    next_heartbeat: Option<f64>,
    tpdo_due: [Option<f64>; 2],
    sync_count: [u8; 2],
    sent_statusword: Option<u16>,
    fault_reaction_until: Option<f64>,
    emcy_queue: Vec<[u8; 8]>,
}

impl Cia402Device {
    /// A drive with node id `node` (1..=127 on a real bus), powered on:
    /// NMT pre-operational, its boot-up message and switch on disabled on
    /// the first [`Device::step`].
    pub fn new(node: u8) -> Cia402Device {
        Cia402Device {
            node,
            od: Od::new(node),
            nmt: nmt::PRE_OPERATIONAL,
            booted: false,
            boot_message_due: false,
            silent: false,
            drive: DriveState::NotReadyToSwitchOn,
            last_controlword: 0,
            pp_target: 0,
            position: 0.0,
            velocity: 0.0,
            last_t: None,
            next_heartbeat: None,
            tpdo_due: [None; 2],
            sync_count: [0; 2],
            sent_statusword: None,
            fault_reaction_until: None,
            emcy_queue: Vec::new(),
        }
    }

    /// Its node id.
    pub fn node(&self) -> u8 {
        self.node
    }

    /// Faults with `code`: EMCY 0x080 + node with that error code (and the
    /// error register's generic bit) on the next step, fault reaction active
    /// for [`FAULT_REACTION_S`], then fault until a fault reset.
    pub fn inject_fault(&mut self, code: u16) {
        self.od.error_code = code;
        self.od.error_register |= 0x01;
        self.drive = DriveState::FaultReactionActive;
        self.fault_reaction_until = None;
        let [c0, c1] = code.to_le_bytes();
        self.emcy_queue
            .push([c0, c1, self.od.error_register, 0, 0, 0, 0, 0]);
    }

    /// Silent: it sends nothing at all (it still takes frames and runs).
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// Silent.
    pub fn is_silent(&self) -> bool {
        self.silent
    }

    /// Mode of operation 0x6060.
    pub fn mode(&self) -> i8 {
        self.od.mode
    }

    /// Target velocity 0x60FF, increments/s.
    pub fn target_velocity_counts(&self) -> i32 {
        self.od.target_velocity
    }

    /// The position target in force, increments: 0x607A in cyclic
    /// synchronous position, the one taken on the last new set-point in
    /// profile position.
    pub fn target_position_counts(&self) -> i32 {
        if self.od.mode == Cia402Mode::ProfilePosition.code() {
            self.pp_target
        } else {
            self.od.target_position
        }
    }

    /// Velocity offset 0x60B1, increments/s.
    pub fn velocity_offset_counts_s(&self) -> i32 {
        self.od.velocity_offset
    }

    /// Torque offset 0x60B2, per-mille of rated torque.
    pub fn torque_offset_permille(&self) -> i16 {
        self.od.torque_offset
    }

    /// Controlword 0x6040, as last written.
    pub fn controlword(&self) -> u16 {
        self.od.controlword
    }

    /// The power drive system state.
    pub fn state(&self) -> DriveState {
        self.drive
    }

    /// The statusword 0x6041 it reports.
    pub fn statusword(&self) -> u16 {
        self.statusword_now()
    }

    /// Its NMT state byte (0x05 operational, 0x7F pre-operational, 0x04
    /// stopped).
    pub fn nmt_state(&self) -> u8 {
        self.nmt
    }

    /// Error code 0x603F.
    pub fn error_code(&self) -> u16 {
        self.od.error_code
    }

    /// Producer heartbeat time 0x1017, ms.
    pub fn heartbeat_ms(&self) -> u16 {
        self.od.heartbeat_ms
    }

    /// The plant's position, increments (continuous).
    pub fn position_counts(&self) -> f64 {
        self.position
    }

    /// The plant's velocity, increments/s.
    pub fn velocity_counts_s(&self) -> f64 {
        self.velocity
    }

    /// Moves the plant to `counts` (e.g. near the i32 limit).
    pub fn set_position_counts(&mut self, counts: f64) {
        if counts.is_finite() {
            self.position = counts;
        }
    }

    /// The mapping entries of RPDO `k + 1` (empty for a `k` it lacks).
    pub fn rpdo_mapping(&self, k: usize) -> &[u32] {
        self.od.rpdo.get(k).map_or(&[], |p| p.mapped())
    }

    /// The mapping entries of TPDO `k + 1`.
    pub fn tpdo_mapping(&self, k: usize) -> &[u32] {
        self.od.tpdo.get(k).map_or(&[], |p| p.mapped())
    }

    /// The COB-ID parameter (sub 1) of RPDO `k + 1`.
    pub fn rpdo_cob_id(&self, k: usize) -> Option<u32> {
        self.od.rpdo.get(k).map(|p| p.cob_id)
    }

    /// The COB-ID parameter (sub 1) of TPDO `k + 1`.
    pub fn tpdo_cob_id(&self, k: usize) -> Option<u32> {
        self.od.tpdo.get(k).map(|p| p.cob_id)
    }

    /// Transmission type and event timer (ms) of TPDO `k + 1`.
    pub fn tpdo_timing(&self, k: usize) -> Option<(u8, u16)> {
        self.od
            .tpdo
            .get(k)
            .map(|p| (p.transmission, p.event_timer_ms))
    }

    fn emit(&self, id: u16, data: &[u8], out: &mut Vec<CanFrame>) {
        if self.silent {
            return;
        }
        if let Ok(frame) = CanId::standard(id).and_then(|id| CanFrame::data(id, data)) {
            out.push(frame);
        }
    }

    fn cob(&self, base: u16) -> u16 {
        base + u16::from(self.node)
    }

    fn statusword_now(&self) -> u16 {
        let mut sw = self.drive.statusword_bits() | SW_REMOTE;
        if self.drive != DriveState::NotReadyToSwitchOn {
            sw |= SW_VOLTAGE_ENABLED;
        }
        let pp = self.od.mode == Cia402Mode::ProfilePosition.code();
        if pp
            && self.drive == DriveState::OperationEnabled
            && self.od.controlword & controlword::NEW_SET_POINT != 0
        {
            sw |= SW_SET_POINT_ACK;
        }
        sw
    }

    /// The object dictionary's actual values from the drive and the plant.
    fn sync_od(&mut self) {
        self.od.statusword = self.statusword_now();
        // A 32-bit position counter wraps, as a real one does.
        self.od.position_actual = (self.position.round() as i64) as i32;
        self.od.velocity_actual = self.velocity.round() as i32;
        let velocity_mode = self.od.mode == Cia402Mode::ProfileVelocity.code();
        self.od.current_actual = if velocity_mode && self.drive == DriveState::OperationEnabled {
            self.od.torque_offset
        } else {
            0
        };
        self.od.mode_display = self.od.mode;
    }
}

impl Device for Cia402Device {
    fn on_frame(&mut self, now: f64, frame: &CanFrame, out: &mut Vec<CanFrame>) {
        let CanId::Standard(id) = frame.id() else {
            return;
        };
        if frame.is_remote() {
            return;
        }
        let bytes = frame.bytes();
        if id == cob::NMT {
            self.on_nmt(bytes);
        } else if id == cob::SYNC {
            if bytes.is_empty() {
                self.on_sync(out);
            }
        } else if id == self.cob(cob::SDO_RX) {
            self.on_sdo(now, bytes, out);
        } else if self.nmt == nmt::OPERATIONAL
            && let Some(k) = self.od.rpdo.iter().position(|p| p.valid() && p.id() == id)
        {
            self.on_rpdo(k, bytes);
        }
        self.sync_od();
        self.flush_emcy(out);
        self.send_state_change(now, out);
    }

    fn step(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        self.advance_drive(now);
        if let Some(last) = self.last_t {
            let dt = now - last;
            if dt > 0.0 && dt.is_finite() {
                self.integrate(dt);
            }
        }
        if now.is_finite() && self.last_t.is_none_or(|last| now > last) {
            self.last_t = Some(now);
        }
        self.sync_od();
        self.flush_emcy(out);
        self.send_heartbeat(now, out);
        self.send_state_change(now, out);
        self.send_timed_tpdos(now, out);
    }
}

#[cfg(test)]
mod tests;
