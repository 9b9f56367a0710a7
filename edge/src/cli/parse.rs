//! Parsers for the comma-separated numbers and `WHEEL:kind` arguments that
//! the commands take. Each error says what was expected.

use newheel_schemas::{FailureKind, WheelId};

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
}
