//! The two codecs: postcard (compact, the default on the wire) and JSON
//! (for any language; Zenoh encoding `application/json`).
//!
//! Decoding is strict: an oversized payload is refused before it is
//! decoded, and postcard refuses trailing bytes.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::bounds::{RangeError, Validate};

/// Largest payload any newheel decoder accepts, bytes. The biggest message,
/// a 64-wheel status with a full fault log, is well under this.
pub const MAX_PAYLOAD_BYTES: usize = 64 * 1024;

/// The two wire formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum WireFormat {
    /// postcard, the compact binary default.
    #[default]
    Postcard,
    /// JSON, externally tagged snake_case.
    Json,
}

/// Why a payload could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    /// The payload is larger than [`MAX_PAYLOAD_BYTES`].
    #[error("payload is {len} bytes; the limit is {MAX_PAYLOAD_BYTES}")]
    TooLarge {
        /// Its length.
        len: usize,
    },
    /// postcard could not decode or encode it.
    #[error("postcard: {0}")]
    Postcard(#[from] postcard::Error),
    /// JSON could not decode or encode it.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
    /// postcard decoded a value but bytes were left over.
    #[error("{extra} trailing bytes after the message")]
    Trailing {
        /// How many bytes were left.
        extra: usize,
    },
    /// It decoded, but a field is out of range ([`crate::bounds`]).
    #[error(transparent)]
    Range(#[from] RangeError),
}

/// Encodes `value` in `format`.
pub fn encode<T: Serialize>(value: &T, format: WireFormat) -> Result<Vec<u8>, CodecError> {
    Ok(match format {
        WireFormat::Postcard => postcard::to_stdvec(value)?,
        WireFormat::Json => serde_json::to_vec(value)?,
    })
}

/// Decodes `bytes` as `format`, refusing oversized payloads, trailing
/// bytes and values out of range: what decodes is also valid.
pub fn decode<T: DeserializeOwned + Validate>(
    bytes: &[u8],
    format: WireFormat,
) -> Result<T, CodecError> {
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(CodecError::TooLarge { len: bytes.len() });
    }
    let value: T = match format {
        WireFormat::Postcard => {
            let (value, rest) = postcard::take_from_bytes(bytes)?;
            if !rest.is_empty() {
                return Err(CodecError::Trailing { extra: rest.len() });
            }
            value
        }
        WireFormat::Json => serde_json::from_slice(bytes)?,
    };
    value.validate()?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::command::{Command, DriveCommand, GotoCommand};

    #[test]
    fn json_is_externally_tagged_snake_case() {
        let c: Command = decode(
            br#"{"goto": {"x": 5.0, "y": 5.0, "theta": 3.14}}"#,
            WireFormat::Json,
        )
        .unwrap();
        assert_eq!(
            c,
            Command::Goto(GotoCommand {
                x: 5.0,
                y: 5.0,
                theta: 3.14
            })
        );
        let c: Command = decode(br#""stop""#, WireFormat::Json).unwrap();
        assert_eq!(c, Command::Stop);
        let c: Command = decode(
            br#"{"drive": {"vx": 0.2, "vy": 0.0, "wz": 0.1}}"#,
            WireFormat::Json,
        )
        .unwrap();
        assert!(matches!(
            c,
            Command::Drive(DriveCommand { duration: None, .. })
        ));
    }

    #[test]
    fn postcard_round_trips_and_refuses_trailing_bytes() {
        let c = Command::Drive(DriveCommand {
            vx: 0.1,
            vy: -0.2,
            wz: 0.3,
            duration: Some(2.0),
        });
        let mut bytes = encode(&c, WireFormat::Postcard).unwrap();
        assert_eq!(decode::<Command>(&bytes, WireFormat::Postcard).unwrap(), c);
        bytes.push(0);
        assert!(matches!(
            decode::<Command>(&bytes, WireFormat::Postcard),
            Err(CodecError::Trailing { extra: 1 })
        ));
    }

    #[test]
    fn oversized_payloads_are_refused_before_decoding() {
        let big = vec![b' '; MAX_PAYLOAD_BYTES + 1];
        assert!(matches!(
            decode::<Command>(&big, WireFormat::Json),
            Err(CodecError::TooLarge { .. })
        ));
    }
}

/// Regression: `skip_serializing_if` on an optional field silently breaks
/// postcard, which is not self-describing (a status with a fault that had
/// no wheel failed to decode with `DeserializeBadOption`). Every message
/// with optional fields must round-trip through postcard with them absent
/// and present.
#[cfg(test)]
mod regression_skip_serializing_if_breaks_postcard {
    use super::*;
    use crate::command::{Command, DriveCommand, ModeCommand, ModeRequest};
    use crate::ids::RobotId;
    use crate::status::{Fault, RobotStatus};
    use crate::{MotionMode, Pose2, Twist2, Vec2};

    fn round_trip<
        T: Serialize + serde::de::DeserializeOwned + Validate + PartialEq + std::fmt::Debug,
    >(
        v: T,
    ) {
        for f in [WireFormat::Postcard, WireFormat::Json] {
            let bytes = encode(&v, f).unwrap();
            assert_eq!(decode::<T>(&bytes, f).unwrap(), v, "{f:?}");
        }
    }

    #[test]
    fn optional_fields_round_trip_absent_and_present() {
        for duration in [None, Some(1.5)] {
            round_trip(Command::Drive(DriveCommand {
                vx: 0.1,
                vy: 0.0,
                wz: 0.0,
                duration,
            }));
        }
        for icr in [None, Some(Vec2 { x: 1.0, y: 2.0 })] {
            round_trip(Command::Mode(ModeCommand {
                mode: ModeRequest::Diff,
                icr,
            }));
        }
        let status = RobotStatus {
            pose_covariance: [0.0; 6],
            front: None,
            protocol: crate::PROTOCOL_VERSION,
            robot: RobotId::new("r").unwrap(),
            t: 1.0,
            requested_mode: ModeRequest::Auto,
            mode: MotionMode::Omni,
            dof: 3,
            icr: None,
            pose: Pose2::default(),
            twist: Twist2::ZERO,
            goal: None,
            goal_reached: false,
            wheels: vec![],
            eject_recommended: vec![],
            ejected: vec![],
            faults: vec![Fault {
                t: 0.5,
                wheel: None,
                kind: None,
                message: "x".into(),
                detection: None,
            }],
            instance: crate::InstanceId(9),
            refused: crate::Refusals::default(),
        };
        round_trip(status);
    }
}
