//! The configuration of one CiA 402 drive node.

/// The CiA 402 mode of operation (object 0x6060) the drive runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
pub enum Cia402Mode {
    /// Profile velocity mode (0x6060 = 3): target velocity 0x60FF, torque
    /// offset 0x60B2.
    ProfileVelocity,
    /// Cyclic synchronous position mode (0x6060 = 8): target position
    /// 0x607A, velocity offset 0x60B1.
    CyclicSyncPosition,
    /// Profile position mode (0x6060 = 1): target position 0x607A, taken on
    /// the rising edge of controlword bit 4 (new set-point).
    ProfilePosition,
}

impl Cia402Mode {
    /// The value of object 0x6060 (modes of operation) for this mode.
    pub fn code(self) -> i8 {
        match self {
            Cia402Mode::ProfileVelocity => 3,
            Cia402Mode::CyclicSyncPosition => 8,
            Cia402Mode::ProfilePosition => 1,
        }
    }

    /// The mode whose 0x6060 value is `code`, if it is one of these.
    pub fn from_code(code: i8) -> Option<Cia402Mode> {
        match code {
            3 => Some(Cia402Mode::ProfileVelocity),
            8 => Some(Cia402Mode::CyclicSyncPosition),
            1 => Some(Cia402Mode::ProfilePosition),
            _ => None,
        }
    }

    /// A position mode (targets 0x607A and 0x60B1).
    pub fn is_position(self) -> bool {
        !matches!(self, Cia402Mode::ProfileVelocity)
    }
}

/// Default encoder increments per motor revolution: a 1024-line quadrature
/// encoder. Set [`Cia402Config::counts_per_rev`] to the drive's own.
pub const DEFAULT_COUNTS_PER_REV: f64 = 4096.0;
/// Default heartbeat timeout, s.
pub const DEFAULT_HEARTBEAT_TIMEOUT_S: f64 = 0.3;
/// Default start-up timeout, s.
pub const DEFAULT_STARTUP_TIMEOUT_S: f64 = 5.0;
/// Default producer heartbeat time written to 0x1017, ms.
pub const DEFAULT_HEARTBEAT_PERIOD_MS: u16 = 100;
/// Default TPDO event timer written to 0x1800/0x1801 sub 5, ms.
pub const DEFAULT_TPDO_PERIOD_MS: u16 = 10;
/// Default time to wait for an SDO reply before sending the request again, s.
pub const DEFAULT_SDO_TIMEOUT_S: f64 = 0.1;

/// How to drive one CiA 402 node. Build with [`Cia402Config::new`] and
/// adjust, or deserialize (`node_id`, `mode`, `counts_per_rev` and
/// `rated_torque_nm` are required there, the rest default); check with
/// [`Cia402Config::validate`].
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cia402Config {
    /// CANopen node id, 1..=127.
    pub node_id: u8,
    /// Mode of operation (0x6060).
    pub mode: Cia402Mode,
    /// Encoder increments per motor revolution: the drive's position unit
    /// (0x6064, 0x607A) is 1 increment, its velocity unit (0x606C, 0x60FF,
    /// 0x60B1) 1 increment/s.
    pub counts_per_rev: f64,
    /// The motor's rated torque (the drive's 0x6076), N·m: torque offset
    /// 0x60B2 is in per-mille of it.
    pub rated_torque_nm: f64,
    /// The motor's rated current (the drive's 0x6075), A: current actual
    /// 0x6078 is in per-mille of it.
    #[serde(default = "default_rated_current_a")]
    pub rated_current_a: f64,
    /// Longest gap between two heartbeats before the axis is
    /// [`crate::AxisFault::Silent`], s.
    #[serde(default = "default_heartbeat_timeout_s")]
    pub heartbeat_timeout_s: f64,
    /// Longest time from `start` (or `clear_faults`) to operation enabled,
    /// s; past it the start-up fails.
    #[serde(default = "default_startup_timeout_s")]
    pub startup_timeout_s: f64,
    /// Producer heartbeat time written to the drive's 0x1017, ms.
    #[serde(default = "default_heartbeat_period_ms")]
    pub heartbeat_period_ms: u16,
    /// Event timer of TPDO1 and TPDO2 (0x1800/0x1801 sub 5), ms: how often
    /// the drive sends its feedback.
    #[serde(default = "default_tpdo_period_ms")]
    pub tpdo_period_ms: u16,
    /// Time to wait for an SDO reply before sending the request again, s.
    #[serde(default = "default_sdo_timeout_s")]
    pub sdo_timeout_s: f64,
}

fn default_rated_current_a() -> f64 {
    1.0
}
fn default_heartbeat_timeout_s() -> f64 {
    DEFAULT_HEARTBEAT_TIMEOUT_S
}
fn default_startup_timeout_s() -> f64 {
    DEFAULT_STARTUP_TIMEOUT_S
}
fn default_heartbeat_period_ms() -> u16 {
    DEFAULT_HEARTBEAT_PERIOD_MS
}
fn default_tpdo_period_ms() -> u16 {
    DEFAULT_TPDO_PERIOD_MS
}
fn default_sdo_timeout_s() -> f64 {
    DEFAULT_SDO_TIMEOUT_S
}

/// Why a [`Cia402Config`] is unusable; each names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// `node_id` outside 1..=127.
    #[error("node_id = {0} is outside 1..=127")]
    NodeId(u8),
    /// A quantity that must be finite and above zero is not.
    #[error("{field} = {value} must be finite and above zero")]
    NotPositive {
        /// The field's name.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A period of 0 ms, which would switch the producer off.
    #[error("{field} = 0 ms would switch it off; it must be at least 1 ms")]
    ZeroPeriod {
        /// The field's name.
        field: &'static str,
    },
    /// A heartbeat timeout no longer than the heartbeat period.
    #[error(
        "heartbeat_timeout_s = {timeout_s} s must be longer than heartbeat_period_ms = {period_ms} ms"
    )]
    HeartbeatTimeout {
        /// The timeout, s.
        timeout_s: f64,
        /// The period, ms.
        period_ms: u16,
    },
}

impl ConfigError {
    /// The name of the field at fault.
    pub fn field(&self) -> &'static str {
        match self {
            ConfigError::NodeId(_) => "node_id",
            ConfigError::NotPositive { field, .. } | ConfigError::ZeroPeriod { field } => field,
            ConfigError::HeartbeatTimeout { .. } => "heartbeat_timeout_s",
        }
    }
}

impl Cia402Config {
    /// A configuration for `node_id` in `mode` with the defaults:
    /// [`DEFAULT_COUNTS_PER_REV`] increments/rev, rated torque 1 N·m, rated
    /// current 1 A, heartbeat 100 ms watched with a 0.3 s timeout, TPDOs
    /// every 10 ms, SDO replies awaited 0.1 s, start-up within 5 s.
    pub fn new(node_id: u8, mode: Cia402Mode) -> Cia402Config {
        Cia402Config {
            node_id,
            mode,
            counts_per_rev: DEFAULT_COUNTS_PER_REV,
            rated_torque_nm: 1.0,
            rated_current_a: default_rated_current_a(),
            heartbeat_timeout_s: DEFAULT_HEARTBEAT_TIMEOUT_S,
            startup_timeout_s: DEFAULT_STARTUP_TIMEOUT_S,
            heartbeat_period_ms: DEFAULT_HEARTBEAT_PERIOD_MS,
            tpdo_period_ms: DEFAULT_TPDO_PERIOD_MS,
            sdo_timeout_s: DEFAULT_SDO_TIMEOUT_S,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    ///
    /// The first field found unusable, as a [`ConfigError`] naming it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(1..=127).contains(&self.node_id) {
            return Err(ConfigError::NodeId(self.node_id));
        }
        let positive = [
            ("counts_per_rev", self.counts_per_rev),
            ("rated_torque_nm", self.rated_torque_nm),
            ("rated_current_a", self.rated_current_a),
            ("heartbeat_timeout_s", self.heartbeat_timeout_s),
            ("startup_timeout_s", self.startup_timeout_s),
            ("sdo_timeout_s", self.sdo_timeout_s),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::NotPositive { field, value });
            }
        }
        if self.heartbeat_period_ms == 0 {
            return Err(ConfigError::ZeroPeriod {
                field: "heartbeat_period_ms",
            });
        }
        if self.tpdo_period_ms == 0 {
            return Err(ConfigError::ZeroPeriod {
                field: "tpdo_period_ms",
            });
        }
        if self.heartbeat_timeout_s <= f64::from(self.heartbeat_period_ms) / 1000.0 {
            return Err(ConfigError::HeartbeatTimeout {
                timeout_s: self.heartbeat_timeout_s,
                period_ms: self.heartbeat_period_ms,
            });
        }
        Ok(())
    }
}
