//! Parsers for the comma-separated numbers, `WHEEL:kind`, ids, mode names
//! and durations that the commands take. Each error says what was expected;
//! clap prints it after the argument's name and exits with status 2.

use std::time::Duration;

use newheel_schemas::{FailureKind, ModeRequest, RobotId, WheelId, keys};

/// Parses `n` comma-separated finite numbers.
pub fn parse_list(s: &str, n: usize, what: &str) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != n {
        return Err(format!("{what}: {n} comma-separated numbers, got {s:?}"));
    }
    parts
        .iter()
        .map(|p| {
            let v: f64 = p
                .parse()
                .map_err(|_| format!("{what}: {p:?} is not a number"))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("{what}: {p:?} is not finite"))
            }
        })
        .collect()
}

/// Parses `X,Y`.
pub fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    let v = parse_list(s, 2, "expected X,Y")?;
    Ok([v[0], v[1]])
}

/// Parses `A,B,C`.
pub fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let v = parse_list(s, 3, "expected three values")?;
    Ok([v[0], v[1], v[2]])
}

/// A `--fail` argument: `WHEEL:steer|drive|both[=ANGLE]`, the optional
/// angle (rad, relative to the mount yaw) being where failed steering is
/// stuck.
#[derive(Debug, Clone, PartialEq)]
pub struct FailSpec {
    /// The wheel.
    pub wheel: WheelId,
    /// What failed.
    pub kind: FailureKind,
    /// Where failed steering is stuck, rad, if given.
    pub angle: Option<f64>,
}

/// Parses `WHEEL:steer|drive|both[=ANGLE]`.
pub fn parse_fail(s: &str) -> Result<FailSpec, String> {
    let (wheel, rest) = s
        .split_once(':')
        .ok_or_else(|| format!("{s:?}: expected WHEEL:steer|drive|both"))?;
    let wheel = WheelId::new(wheel).map_err(|e| e.to_string())?;
    let (kind, angle) = match rest.split_once('=') {
        Some((k, a)) => {
            let a: f64 = a
                .parse()
                .map_err(|_| format!("{s:?}: angle {a:?} is not a number"))?;
            if !a.is_finite() {
                return Err(format!("{s:?}: angle must be finite"));
            }
            (k, Some(a))
        }
        None => (rest, None),
    };
    let kind = FailureKind::parse(kind)
        .ok_or_else(|| format!("{s:?}: {kind:?} is not steer, drive or both"))?;
    Ok(FailSpec { wheel, kind, angle })
}

/// Parses one finite number (e.g. a velocity or a coordinate).
pub fn parse_finite(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{s:?} is not finite"))
    }
}

/// Longest duration any command accepts, s (about 11.6 days).
pub const MAX_SECONDS: f64 = 1.0e6;

/// Parses a positive, finite number of seconds (fractions allowed:
/// `0.5`), at most [`MAX_SECONDS`].
pub fn parse_seconds(s: &str) -> Result<Duration, String> {
    let v = parse_finite(s)?;
    if v <= 0.0 || v > MAX_SECONDS {
        return Err(format!(
            "{s:?}: expected a number of seconds above 0 and at most {MAX_SECONDS}"
        ));
    }
    Duration::try_from_secs_f64(v).map_err(|e| format!("{s:?}: {e}"))
}

/// Parses a robot id (a single key chunk; the reserved `hw` is refused).
pub fn parse_robot(s: &str) -> Result<RobotId, String> {
    let id = RobotId::new(s).map_err(|e| e.to_string())?;
    if !keys::robot_id_allowed(&id) {
        return Err(format!(
            "robot id {s:?} is reserved for the hardware key space (newheel/{s}/...)"
        ));
    }
    Ok(id)
}

/// Parses a wheel id (a single key chunk).
pub fn parse_wheel(s: &str) -> Result<WheelId, String> {
    WheelId::new(s).map_err(|e| e.to_string())
}

/// Parses a mode name: auto, omni, ackermann, tricycle or diff.
pub fn parse_mode(s: &str) -> Result<ModeRequest, String> {
    ModeRequest::parse(s)
        .ok_or_else(|| format!("{s:?} is not auto, omni, ackermann, tricycle or diff"))
}

/// Parses a failure kind: steer, drive or both.
pub fn parse_failure_kind(s: &str) -> Result<FailureKind, String> {
    FailureKind::parse(s).ok_or_else(|| format!("{s:?} is not steer, drive or both"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_check_count_and_finiteness() {
        assert_eq!(parse_triple("0.5, -0.1,2").unwrap(), [0.5, -0.1, 2.0]);
        assert!(parse_triple("1,2").is_err());
        assert!(parse_pair("1,nan").is_err());
        assert!(parse_pair("1,x").is_err());
    }

    #[test]
    fn fail_specs() {
        let f = parse_fail("w3:steer=0.4").unwrap();
        assert_eq!(
            (f.wheel.as_str(), f.kind, f.angle),
            ("w3", FailureKind::Steer, Some(0.4))
        );
        assert_eq!(parse_fail("w1:both").unwrap().kind, FailureKind::Both);
        assert!(parse_fail("w1").is_err());
        assert!(parse_fail("w1:wobble").is_err());
        assert!(parse_fail("w/1:steer").is_err());
    }

    #[test]
    fn seconds_ids_and_names() {
        assert_eq!(parse_seconds("0.3").unwrap(), Duration::from_millis(300));
        assert_eq!(parse_seconds("3").unwrap(), Duration::from_secs(3));
        for bad in ["0", "-1", "nan", "inf", "x", "1e7"] {
            assert!(parse_seconds(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_finite("-0.5").unwrap(), -0.5);
        assert!(parse_finite("NaN").is_err());
        assert_eq!(parse_robot("r1").unwrap().as_str(), "r1");
        let err = parse_robot("r/1").unwrap_err();
        assert!(err.contains("'/'"), "{err}");
        assert!(parse_robot("hw").unwrap_err().contains("reserved"));
        assert!(parse_wheel("w*").is_err());
        assert_eq!(parse_mode("diff").unwrap(), ModeRequest::Diff);
        assert!(parse_mode("fast").is_err());
        assert_eq!(parse_failure_kind("both").unwrap(), FailureKind::Both);
        assert!(parse_failure_kind("wobble").is_err());
    }
}
