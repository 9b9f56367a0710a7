//! The module's motor-controller file (`--hw-config FILE.toml`): which node
//! drives, which steers, and how motor units map to the wheel's.
//!
//! ```toml
//! [drive]
//! node_id = 0
//! gear_ratio = 10.0        # motor revolutions per wheel revolution
//! invert = false
//! [steer]
//! node_id = 1
//! gear_ratio = 50.0
//! zero_offset = 3.25       # motor position, rev, when the wheel points along its mount yaw
//! invert = false
//! ```
//!
//! CiA 402 axes also need `counts_per_rev` (encoder increments per motor
//! revolution) and may give `rated_torque_nm` and `rated_current_a` (the
//! drive's 0x6076 and 0x6075). Every field is checked; an error names the
//! table and the field.

use std::path::Path;

use serde::Deserialize;

/// Why the file was refused.
#[derive(Debug, thiserror::Error)]
pub enum HwConfigError {
    /// It could not be read.
    #[error("reading {path}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// It is not valid TOML for this layout (a missing or unknown field is
    /// named by the parser).
    #[error("{path}: {source}")]
    Parse {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: toml::de::Error,
    },
    /// A field is out of range.
    #[error("{path}: [{table}] {field}: {reason}")]
    Field {
        /// The file.
        path: String,
        /// `drive` or `steer`.
        table: &'static str,
        /// The field.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// One axis as the file gives it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisFile {
    /// CAN node id (ODrive 0 to 63, CANopen 1 to 127).
    pub node_id: u8,
    /// Motor revolutions per wheel (or steering) revolution, > 0.
    pub gear_ratio: f64,
    /// The motor turns the other way round.
    #[serde(default)]
    pub invert: bool,
    /// Steering only: the motor position, rev, when the wheel points along
    /// its mount yaw.
    pub zero_offset: Option<f64>,
    /// CiA 402 only: encoder increments per motor revolution.
    pub counts_per_rev: Option<f64>,
    /// CiA 402 only: the motor's rated torque, N·m (object 0x6076).
    pub rated_torque_nm: Option<f64>,
    /// CiA 402 only: the motor's rated current, A (object 0x6075).
    pub rated_current_a: Option<f64>,
    /// A heartbeat missing this long is a fault, s (default 0.3: three
    /// 100 ms periods).
    pub heartbeat_timeout_s: Option<f64>,
}

/// The whole file.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HwConfig {
    /// The drive motor's axis.
    pub drive: AxisFile,
    /// The steering motor's axis.
    pub steer: AxisFile,
}

/// Which protocol the axes speak (some fields are required by one only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// ODrive CANSimple.
    Odrive,
    /// CiA 402 over CANopen.
    Cia402,
}

impl HwConfig {
    /// Reads and checks `path` for `protocol`.
    ///
    /// # Errors
    ///
    /// A [`HwConfigError`] naming the file, and the table and field.
    pub fn load(path: &Path, protocol: Protocol) -> Result<HwConfig, HwConfigError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| HwConfigError::Io {
            path: shown.clone(),
            source,
        })?;
        HwConfig::parse(&text, &shown, protocol)
    }

    /// Parses and checks `text` (named `path` in errors).
    ///
    /// # Errors
    ///
    /// As [`HwConfig::load`].
    pub fn parse(text: &str, path: &str, protocol: Protocol) -> Result<HwConfig, HwConfigError> {
        let cfg: HwConfig = toml::from_str(text).map_err(|source| HwConfigError::Parse {
            path: path.to_owned(),
            source,
        })?;
        let field = |table, field, reason: String| HwConfigError::Field {
            path: path.to_owned(),
            table,
            field,
            reason,
        };
        for (table, axis) in [("drive", &cfg.drive), ("steer", &cfg.steer)] {
            check_axis(table, axis, protocol).map_err(|(f, r)| field(table, f, r))?;
        }
        if cfg.steer.zero_offset.is_none() {
            return Err(field("steer", "zero_offset", "missing: the motor position, rev, when the wheel points along its mount yaw (see README, calibrating zero_offset)".to_owned()));
        }
        if cfg.drive.zero_offset.is_some() {
            return Err(field(
                "drive",
                "zero_offset",
                "only the steering axis has a zero offset".to_owned(),
            ));
        }
        if cfg.drive.node_id == cfg.steer.node_id {
            return Err(field(
                "steer",
                "node_id",
                format!("the same node as the drive ({})", cfg.drive.node_id),
            ));
        }
        Ok(cfg)
    }
}

fn in_range(v: f64, lo: f64, hi: f64) -> bool {
    v.is_finite() && v > lo && v <= hi
}

fn check_axis(
    table: &'static str,
    a: &AxisFile,
    protocol: Protocol,
) -> Result<(), (&'static str, String)> {
    let max_node = match protocol {
        Protocol::Odrive => 63,
        Protocol::Cia402 => 127,
    };
    let min_node = u8::from(protocol == Protocol::Cia402);
    if a.node_id < min_node || a.node_id > max_node {
        return Err((
            "node_id",
            format!("must be {min_node} to {max_node}, got {}", a.node_id),
        ));
    }
    if !in_range(a.gear_ratio, 0.0, 1e4) {
        return Err((
            "gear_ratio",
            format!(
                "must be in (0, 10000] motor rev per wheel rev, got {}",
                a.gear_ratio
            ),
        ));
    }
    if let Some(z) = a.zero_offset
        && !(z.is_finite() && z.abs() <= 1e6)
    {
        return Err((
            "zero_offset",
            format!("must be a finite motor position within ±1e6 rev, got {z}"),
        ));
    }
    if let Some(t) = a.heartbeat_timeout_s
        && !in_range(t, 0.0, 10.0)
    {
        return Err((
            "heartbeat_timeout_s",
            format!("must be in (0, 10] s, got {t}"),
        ));
    }
    check_protocol_fields(table, a, protocol)?;
    for (name, v) in [
        ("rated_torque_nm", a.rated_torque_nm),
        ("rated_current_a", a.rated_current_a),
    ] {
        if let Some(v) = v
            && !in_range(v, 0.0, 1e5)
        {
            return Err((name, format!("must be in (0, 100000], got {v}")));
        }
    }
    Ok(())
}

/// The fields one protocol needs and the other must not have.
fn check_protocol_fields(
    table: &'static str,
    a: &AxisFile,
    protocol: Protocol,
) -> Result<(), (&'static str, String)> {
    match protocol {
        Protocol::Cia402 => match a.counts_per_rev {
            Some(c) if in_range(c, 0.0, 1e9) => {}
            Some(c) => return Err(("counts_per_rev", format!("must be in (0, 1e9], got {c}"))),
            None => {
                return Err((
                    "counts_per_rev",
                    "missing: CiA 402 positions and velocities are in encoder increments"
                        .to_owned(),
                ));
            }
        },
        Protocol::Odrive => {
            for (name, v) in [
                ("counts_per_rev", a.counts_per_rev),
                ("rated_torque_nm", a.rated_torque_nm),
                ("rated_current_a", a.rated_current_a),
            ] {
                if v.is_some() {
                    return Err((
                        name,
                        format!(
                            "is a CiA 402 setting; ODrive axes work in rev, rev/s and N·m ({table})"
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "[drive]\nnode_id = 0\ngear_ratio = 10.0\n[steer]\nnode_id = 1\ngear_ratio = 50.0\nzero_offset = 3.25\ninvert = true\n";

    #[test]
    fn the_issue_s_example_file_parses() {
        let c = HwConfig::parse(GOOD, "m.toml", Protocol::Odrive).unwrap();
        assert_eq!(c.drive.node_id, 0);
        assert!(!c.drive.invert && c.steer.invert);
        assert_eq!(c.steer.zero_offset, Some(3.25));
    }

    #[test]
    fn bad_or_missing_fields_are_named() {
        let err = |text: &str, p| HwConfig::parse(text, "m.toml", p).unwrap_err().to_string();
        assert!(
            err(
                &GOOD.replace("gear_ratio = 10.0", "gear_ratio = -1"),
                Protocol::Odrive
            )
            .contains("[drive] gear_ratio")
        );
        assert!(
            err(&GOOD.replace("zero_offset = 3.25\n", ""), Protocol::Odrive)
                .contains("[steer] zero_offset: missing")
        );
        assert!(
            err(
                &GOOD.replace("node_id = 1", "node_id = 64"),
                Protocol::Odrive
            )
            .contains("[steer] node_id: must be 0 to 63")
        );
        assert!(
            err(
                &GOOD.replace("node_id = 1", "node_id = 0"),
                Protocol::Odrive
            )
            .contains("the same node")
        );
        assert!(
            err(
                &GOOD.replace("node_id = 0", "node_id = 2"),
                Protocol::Cia402
            )
            .contains("[drive] counts_per_rev: missing")
        );
        assert!(err(GOOD, Protocol::Cia402).contains("[drive] node_id: must be 1 to 127"));
        let e = err(
            &GOOD.replace("invert = true", "invrt = true"),
            Protocol::Odrive,
        );
        assert!(e.contains("invrt"), "{e}");
        let e = err("[drive]\nnode_id = 0\n", Protocol::Odrive);
        assert!(e.contains("gear_ratio") || e.contains("steer"), "{e}");
        assert!(
            err(
                &GOOD.replace("gear_ratio = 50.0", "gear_ratio = nan"),
                Protocol::Odrive
            )
            .contains("gear_ratio")
        );
    }
}
