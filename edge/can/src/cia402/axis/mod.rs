//! [`Cia402Axis`]: the driver of one CiA 402 drive node.

use super::config::{Cia402Config, Cia402Mode, ConfigError};
use super::protocol::{DriveState, SdoWrite, cob, controlword, startup_writes};
use crate::axis::{AxisDriver, AxisFault, AxisFeedback, AxisState, Handled};
use crate::frame::{CanFrame, CanId};

mod receive;
mod startup;

/// How long the controlword walk waits for the statusword to change before
/// it sends the same command again, s.
pub const COMMAND_RETRY_S: f64 = 0.1;

/// Progress through the SDO downloads of the start-up.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SdoProgress {
    /// Index into the plan of the download in flight.
    step: usize,
    /// When this download was first sent, s.
    first_sent_at: Option<f64>,
    /// When it was last sent, s.
    sent_at: Option<f64>,
    /// Its reply has come.
    acked: bool,
    /// When the last reply (or the start) came, s.
    last_reply_at: f64,
    /// The controlword walk that follows may reset a fault.
    reset_faults: bool,
}

/// The controlword walk to operation enabled.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EnableWalk {
    /// The drive state a command was last sent for, and when, s.
    commanded: Option<(DriveState, f64)>,
    /// A fault statusword is answered by fault reset, not reported (after
    /// `clear_faults`).
    reset_faults: bool,
    /// When the walk began (NMT start or `clear_faults`), s.
    since: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not started, or stopped by `idle` or a fault.
    Stopped,
    /// SDO downloads.
    Configuring(SdoProgress),
    /// Controlword walk.
    Enabling(EnableWalk),
    /// Operation enabled; commands go out.
    Running,
}

/// The newest TPDO values, and the continuous position.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Encoder {
    /// The newest position actual 0x6064, increments.
    raw: Option<i32>,
    /// The position unwrapped across the i32 range, increments.
    counts: i64,
    /// Velocity actual 0x606C, increments/s.
    velocity_counts_s: i32,
    /// Current actual 0x6078, per-mille of rated current.
    current_permille: i16,
    /// When the newest position came, s.
    at: Option<f64>,
    /// Positions received.
    count: u64,
}

impl Encoder {
    fn update_position(&mut self, now: f64, raw: i32) {
        self.counts = match self.raw {
            Some(previous) => self
                .counts
                .saturating_add(i64::from(raw.wrapping_sub(previous))),
            None => i64::from(raw),
        };
        self.raw = Some(raw);
        self.at = Some(now);
        self.count = self.count.saturating_add(1);
    }
}

/// What the RPDOs carry besides the controlword.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    Velocity {
        counts_s: i32,
        torque_permille: i16,
    },
    Position {
        counts: i32,
        velocity_offset_counts_s: i32,
    },
}

/// Rounds and saturates to the i32 range (NaN gives 0; callers pass only
/// finite values).
fn saturate_i32(value: f64) -> i32 {
    value.round() as i32
}

/// Rounds and saturates to the i16 range.
fn saturate_i16(value: f64) -> i16 {
    value.round() as i16
}

/// One CiA 402 drive node as an [`AxisDriver`]: see the [module
/// documentation](super) for the start-up.
///
/// Faults: a fault statusword gives [`AxisFault::Error`] with the newest EMCY
/// error code (0 when none came); an SDO abort during start-up gives
/// [`AxisFault::Error`] with the abort code; leaving operation enabled
/// unasked gives [`AxisFault::LeftClosedLoop`] with the statusword, leaving
/// NMT operational gives it with the NMT state byte; no heartbeat within the
/// timeout gives [`AxisFault::Silent`]. The heartbeat is watched while
/// starting (once 0x1017 is written) and ready, not while idle. Past
/// `startup_timeout_s` the start-up fails: [`AxisFault::Silent`] if an SDO
/// reply or the first statusword never came, [`AxisFault::Error`] if the
/// drive stayed in fault, else [`AxisFault::LeftClosedLoop`] with the
/// statusword it is stuck in.
///
/// Times are seconds on one clock, non-decreasing.
#[derive(Debug, Clone)]
pub struct Cia402Axis {
    config: Cia402Config,
    plan: Vec<SdoWrite>,
    state: AxisState,
    phase: Phase,
    /// Why it failed, for people.
    reason: String,
    /// The SDO downloads went through since the last start.
    configured: bool,
    started_at: f64,
    heartbeat_armed_at: Option<f64>,
    heartbeat_at: Option<f64>,
    nmt_state: Option<u8>,
    statusword: Option<u16>,
    emcy_code: Option<u16>,
    encoder: Encoder,
}

impl Cia402Axis {
    /// A driver for the node `config` names, not yet started.
    ///
    /// # Errors
    ///
    /// The [`ConfigError`] of [`Cia402Config::validate`].
    pub fn new(config: Cia402Config) -> Result<Cia402Axis, ConfigError> {
        config.validate()?;
        Ok(Cia402Axis {
            plan: startup_writes(&config),
            config,
            state: AxisState::Starting,
            phase: Phase::Stopped,
            reason: String::new(),
            configured: false,
            started_at: 0.0,
            heartbeat_armed_at: None,
            heartbeat_at: None,
            nmt_state: None,
            statusword: None,
            emcy_code: None,
            encoder: Encoder::default(),
        })
    }

    /// Its configuration.
    pub fn config(&self) -> &Cia402Config {
        &self.config
    }

    /// The SDO downloads the start-up makes, in order.
    pub fn startup_plan(&self) -> &[SdoWrite] {
        &self.plan
    }

    /// The newest statusword 0x6041 (from TPDO1).
    pub fn statusword(&self) -> Option<u16> {
        self.statusword
    }

    /// The power drive system state of the newest statusword.
    pub fn drive_state(&self) -> Option<DriveState> {
        self.statusword.map(DriveState::from_statusword)
    }

    /// The newest NMT state byte from the heartbeat (0x05 operational).
    pub fn nmt_state(&self) -> Option<u8> {
        self.nmt_state
    }

    /// The newest EMCY error code since the last reset, if any.
    pub fn emcy_code(&self) -> Option<u16> {
        self.emcy_code
    }

    fn node_cob(&self, base: u16) -> u16 {
        base + u16::from(self.config.node_id)
    }

    fn send(&self, id: u16, data: &[u8], out: &mut Vec<CanFrame>) {
        if let Ok(frame) = CanId::standard(id).and_then(|id| CanFrame::data(id, data)) {
            out.push(frame);
        }
    }

    fn fail(&mut self, fault: AxisFault, reason: String) {
        self.state = AxisState::Fault(fault);
        self.phase = Phase::Stopped;
        self.reason = reason;
    }

    fn fault_code(&self) -> u32 {
        self.emcy_code.map_or(0, u32::from)
    }

    fn fault_reason(&self, sw: u16) -> String {
        match self.emcy_code {
            Some(code) => {
                format!("drive fault, EMCY error code 0x{code:04X} (statusword 0x{sw:04X})")
            }
            None => format!("drive fault, no EMCY received (statusword 0x{sw:04X})"),
        }
    }

    fn fail_drive_fault(&mut self, sw: u16) {
        let reason = self.fault_reason(sw);
        let code = self.fault_code();
        self.fail(AxisFault::Error { code }, reason);
    }

    /// Targets that hold the axis where it is: zero velocity, or the newest
    /// position actual.
    fn hold_target(&self) -> Target {
        if self.config.mode.is_position() {
            Target::Position {
                counts: self.encoder.raw.unwrap_or(0),
                velocity_offset_counts_s: 0,
            }
        } else {
            Target::Velocity {
                counts_s: 0,
                torque_permille: 0,
            }
        }
    }

    fn send_rpdo1_position(&self, cw: u16, counts: i32, out: &mut Vec<CanFrame>) {
        let [c0, c1] = cw.to_le_bytes();
        let [p0, p1, p2, p3] = counts.to_le_bytes();
        self.send(self.node_cob(cob::RPDO1), &[c0, c1, p0, p1, p2, p3], out);
    }

    fn send_rpdo2(&self, velocity_offset_counts_s: i32, out: &mut Vec<CanFrame>) {
        let bytes = velocity_offset_counts_s.to_le_bytes();
        self.send(self.node_cob(cob::RPDO2), &bytes, out);
    }

    /// The RPDOs for controlword `cw` and `target`: RPDO1 in velocity mode;
    /// RPDO2 (velocity offset) then RPDO1 in the position modes.
    fn send_targets(&self, cw: u16, target: Target, out: &mut Vec<CanFrame>) {
        match target {
            Target::Velocity {
                counts_s,
                torque_permille,
            } => {
                let [c0, c1] = cw.to_le_bytes();
                let [v0, v1, v2, v3] = counts_s.to_le_bytes();
                let [t0, t1] = torque_permille.to_le_bytes();
                let data = [c0, c1, v0, v1, v2, v3, t0, t1];
                self.send(self.node_cob(cob::RPDO1), &data, out);
            }
            Target::Position {
                counts,
                velocity_offset_counts_s,
            } => {
                self.send_rpdo2(velocity_offset_counts_s, out);
                self.send_rpdo1_position(cw, counts, out);
            }
        }
    }

    fn send_command(&self, cw: u16, out: &mut Vec<CanFrame>) {
        self.send_targets(cw, self.hold_target(), out);
    }

    /// Begins the whole start-up: SDO downloads, NMT start, controlword walk.
    fn begin(&mut self, now: f64, reset_faults: bool, out: &mut Vec<CanFrame>) {
        self.state = AxisState::Starting;
        self.reason.clear();
        self.started_at = now;
        self.configured = false;
        self.heartbeat_armed_at = None;
        self.heartbeat_at = None;
        self.nmt_state = None;
        self.statusword = None;
        let progress = SdoProgress {
            step: 0,
            first_sent_at: None,
            sent_at: None,
            acked: false,
            last_reply_at: now,
            reset_faults,
        };
        self.poll_configuring(now, progress, out);
    }
}

impl AxisDriver for Cia402Axis {
    fn node(&self) -> u8 {
        self.config.node_id
    }

    /// Begins the start-up (see the [module documentation](super)); calling
    /// it again starts over from the first SDO download.
    fn start(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        self.emcy_code = None;
        self.begin(now, false, out);
    }

    /// TPDO1/TPDO2, SDO replies, EMCY and heartbeat of this node are
    /// [`Handled::Taken`] (a wrong length is [`Handled::Malformed`]); remote
    /// and extended frames and every other COB-ID are [`Handled::NotOurs`].
    /// TPDO values are ignored until the start-up has mapped the TPDOs.
    fn on_frame(&mut self, now: f64, frame: &CanFrame) -> Handled {
        let CanId::Standard(id) = frame.id() else {
            return Handled::NotOurs;
        };
        if frame.is_remote() {
            return Handled::NotOurs;
        }
        let bytes = frame.bytes();
        match id.wrapping_sub(u16::from(self.config.node_id)) {
            cob::TPDO1 => self.on_tpdo1(now, bytes),
            cob::TPDO2 => self.on_tpdo2(bytes),
            cob::SDO_TX => self.on_sdo(now, bytes),
            cob::EMCY => self.on_emcy(bytes),
            cob::HEARTBEAT => self.on_heartbeat(now, bytes),
            _ => Handled::NotOurs,
        }
    }

    /// Sends RPDO1 with controlword 0x0F, target velocity
    /// `velocity_rev_s × counts_per_rev` increments/s and torque offset
    /// `torque_ff_nm / rated_torque_nm` in per-mille, each rounded and
    /// saturated to its integer range. Nothing unless ready, in profile
    /// velocity mode, and both inputs finite.
    fn set_velocity(
        &mut self,
        _now: f64,
        velocity_rev_s: f64,
        torque_ff_nm: f64,
        out: &mut Vec<CanFrame>,
    ) {
        if self.state != AxisState::Ready
            || self.config.mode != Cia402Mode::ProfileVelocity
            || !velocity_rev_s.is_finite()
            || !torque_ff_nm.is_finite()
        {
            return;
        }
        let target = Target::Velocity {
            counts_s: saturate_i32(velocity_rev_s * self.config.counts_per_rev),
            torque_permille: saturate_i16(torque_ff_nm / self.config.rated_torque_nm * 1000.0),
        };
        self.send_targets(controlword::ENABLE_OPERATION, target, out);
    }

    /// Sends RPDO2 (velocity offset, increments/s) then RPDO1 (controlword,
    /// target position in increments), rounded and saturated to i32. Cyclic
    /// synchronous position: one RPDO1 with 0x0F. Profile position: RPDO1
    /// with 0x2F then 0x3F, a rising edge of new set-point (bit 4) with
    /// change set immediately (bit 5). Nothing unless ready, in a position
    /// mode, and both inputs finite.
    fn set_position(
        &mut self,
        _now: f64,
        position_rev: f64,
        velocity_ff_rev_s: f64,
        out: &mut Vec<CanFrame>,
    ) {
        if self.state != AxisState::Ready
            || !self.config.mode.is_position()
            || !position_rev.is_finite()
            || !velocity_ff_rev_s.is_finite()
        {
            return;
        }
        let counts = saturate_i32(position_rev * self.config.counts_per_rev);
        let offset = saturate_i32(velocity_ff_rev_s * self.config.counts_per_rev);
        self.send_rpdo2(offset, out);
        let enable = controlword::ENABLE_OPERATION;
        if self.config.mode == Cia402Mode::ProfilePosition {
            let immediately = enable | controlword::CHANGE_SET_IMMEDIATELY;
            self.send_rpdo1_position(immediately, counts, out);
            self.send_rpdo1_position(immediately | controlword::NEW_SET_POINT, counts, out);
        } else {
            self.send_rpdo1_position(enable, counts, out);
        }
    }

    /// The heartbeat watchdog, the start-up timeout, the next SDO download
    /// (or its repetition after `sdo_timeout_s`), the next controlword of the
    /// walk (or its repetition after [`COMMAND_RETRY_S`]). A non-finite
    /// `now` is ignored.
    fn poll(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        if !now.is_finite() {
            return;
        }
        self.check_heartbeat(now);
        self.check_startup_timeout(now);
        match self.phase {
            Phase::Configuring(progress) => self.poll_configuring(now, progress, out),
            Phase::Enabling(walk) => self.poll_enabling(now, walk, out),
            Phase::Stopped | Phase::Running => {}
        }
    }

    /// Sends controlword disable voltage 0x00 (holding targets) and becomes
    /// [`AxisState::Idle`]; any start-up in progress stops.
    fn idle(&mut self, _now: f64, out: &mut Vec<CanFrame>) {
        self.send_command(controlword::DISABLE_VOLTAGE, out);
        self.phase = Phase::Stopped;
        self.state = AxisState::Idle;
        self.reason.clear();
    }

    /// Sends controlword 0x00 then 0x80 (a rising edge of fault reset) and
    /// starts again: the controlword walk if the start-up had configured the
    /// drive and it stayed in NMT operational, else the whole start-up
    /// (after a heartbeat loss, an NMT state change or an SDO failure).
    /// Either way a fault statusword is answered by fault reset until the
    /// start-up timeout. Nothing while [`AxisState::Ready`]: there is no
    /// fault, and disabling would drop the motor's torque.
    fn clear_faults(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        if self.state == AxisState::Ready {
            return;
        }
        self.emcy_code = None;
        self.send_command(controlword::DISABLE_VOLTAGE, out);
        self.send_command(controlword::FAULT_RESET, out);
        if self.configured {
            self.state = AxisState::Starting;
            self.reason.clear();
            self.started_at = now;
            self.phase = Phase::Enabling(EnableWalk {
                commanded: Some((DriveState::Fault, now)),
                reset_faults: true,
                since: now,
            });
        } else {
            self.begin(now, true, out);
        }
    }

    fn state(&self) -> &AxisState {
        &self.state
    }

    fn feedback(&self) -> AxisFeedback {
        let cpr = self.config.counts_per_rev;
        AxisFeedback {
            position_rev: self.encoder.counts as f64 / cpr,
            velocity_rev_s: f64::from(self.encoder.velocity_counts_s) / cpr,
            current_a: f64::from(self.encoder.current_permille) / 1000.0
                * self.config.rated_current_a,
            at: self.encoder.at,
            count: self.encoder.count,
        }
    }

    /// While starting, what is missing ("node 2: no heartbeat in 1.0 s");
    /// after a fault, why it failed ("node 2: SDO 0x6060 aborted
    /// (0x06090011)"); `None` when ready or idle.
    fn waiting_for(&self, now: f64) -> Option<String> {
        let node = self.config.node_id;
        match &self.state {
            AxisState::Ready | AxisState::Idle => None,
            AxisState::Fault(_) => Some(format!("node {node}: {}", self.reason)),
            AxisState::Starting => Some(format!("node {node}: {}", self.missing(now))),
        }
    }
}
