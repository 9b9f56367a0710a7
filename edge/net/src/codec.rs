//! Bridges newheel's codecs ([`newheel_schemas::codec`]) and Zenoh payloads.
//!
//! A message travels as a [`ZBytes`] payload together with an [`Encoding`]
//! that says which [`WireFormat`] it is in:
//!
//! | format   | Zenoh encoding                       |
//! |----------|--------------------------------------|
//! | postcard | `application/octet-stream;postcard`  |
//! | JSON     | `application/json`                   |
//!
//! There is no registered media type for postcard. newheel uses Zenoh's
//! predefined `application/octet-stream` (sent as a small integer id, so
//! cheap on the wire) with the schema `postcard`, so that generic tools see
//! opaque binary and newheel tools see what it is. When decoding, the rule
//! is lenient on purpose: `application/json` and `text/json` (with any
//! schema) mean JSON, **anything else** means postcard. A payload sent
//! without an encoding (Zenoh's default `zenoh/bytes`) is therefore read as
//! postcard, the default format.
//!
//! Every decoder checks the payload length against [`MAX_PAYLOAD_BYTES`]
//! before copying it out of Zenoh's buffers.

use std::borrow::Cow;

use serde::Serialize;
use serde::de::DeserializeOwned;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::query::{Parameters, Query};
use zenoh::sample::{Sample, SampleKind};

use newheel_schemas::{MAX_PAYLOAD_BYTES, Validate, WireFormat, decode, encode};

use super::NetError;

/// The schema newheel puts on `application/octet-stream` for postcard.
pub const POSTCARD_SCHEMA: &str = "postcard";

/// The query parameter a client sets to ask for a JSON reply:
/// `<key>?format=json`.
pub const FORMAT_PARAMETER: &str = "format";

/// The Zenoh encoding newheel sends `format` with (see the
/// [module documentation](self)).
pub fn encoding_for(format: WireFormat) -> Encoding {
    match format {
        WireFormat::Postcard => Encoding::APPLICATION_OCTET_STREAM.with_schema(POSTCARD_SCHEMA),
        WireFormat::Json => Encoding::APPLICATION_JSON,
    }
}

/// The wire format a payload with `encoding` is in: JSON for
/// `application/json` and `text/json` (any schema), postcard otherwise.
pub fn format_of(encoding: &Encoding) -> WireFormat {
    let text: Cow<'static, str> = encoding.into();
    let media_type = text.split(';').next().unwrap_or_default().trim();
    if media_type.eq_ignore_ascii_case("application/json")
        || media_type.eq_ignore_ascii_case("text/json")
    {
        WireFormat::Json
    } else {
        WireFormat::Postcard
    }
}

/// Encodes `value` in `format`, ready for `put(..).encoding(..)` or
/// `reply(..).encoding(..)`.
///
/// # Errors
///
/// [`NetError::Codec`] if serialisation fails;
/// [`NetError::PayloadTooLarge`] if the result exceeds
/// [`MAX_PAYLOAD_BYTES`] (every receiver would refuse it).
pub fn encode_payload<T: Serialize>(
    value: &T,
    format: WireFormat,
) -> Result<(ZBytes, Encoding), NetError> {
    let bytes = encode(value, format)?;
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(NetError::PayloadTooLarge { len: bytes.len() });
    }
    Ok((ZBytes::from(bytes), encoding_for(format)))
}

/// Decodes a payload, in the format its encoding names.
///
/// # Errors
///
/// [`NetError::PayloadTooLarge`] before copying anything if the payload
/// exceeds [`MAX_PAYLOAD_BYTES`]; [`NetError::Codec`] if it does not
/// decode.
pub fn decode_payload<T: DeserializeOwned + Validate>(
    payload: &ZBytes,
    encoding: &Encoding,
) -> Result<T, NetError> {
    let len = payload.len();
    if len > MAX_PAYLOAD_BYTES {
        return Err(NetError::PayloadTooLarge { len });
    }
    // Borrowed when the payload is one contiguous slice, copied otherwise.
    let bytes = payload.to_bytes();
    Ok(decode(&bytes, format_of(encoding))?)
}

/// Decodes the payload of a received sample (a subscriber's, or a query
/// reply's), in the format its encoding names.
///
/// # Errors
///
/// [`NetError::Deleted`] for a delete sample (it has no payload);
/// otherwise those of [`decode_payload`].
pub fn decode_sample<T: DeserializeOwned + Validate>(sample: &Sample) -> Result<T, NetError> {
    if sample.kind() == SampleKind::Delete {
        return Err(NetError::Deleted {
            key: sample.key_expr().to_string(),
        });
    }
    decode_payload(sample.payload(), sample.encoding())
}

/// Decodes the payload a query carries, if it carries one (`Ok(None)` for a
/// plain `get` without payload).
///
/// # Errors
///
/// Those of [`decode_payload`].
pub fn decode_query<T: DeserializeOwned + Validate>(query: &Query) -> Result<Option<T>, NetError> {
    match query.payload() {
        None => Ok(None),
        Some(payload) => {
            let default = Encoding::default();
            let encoding = query.encoding().unwrap_or(&default);
            decode_payload(payload, encoding).map(Some)
        }
    }
}

/// Whether the query asks for a JSON reply: its selector has the parameter
/// `format=json` (case-insensitive), e.g. `newheel/robot/r1/status?format=json`.
pub fn query_wants_json(query: &Query) -> bool {
    parameters_want_json(query.parameters())
}

/// [`query_wants_json`] on bare selector parameters (Zenoh 1.x separates
/// them with `;`: `format=json;x=1`).
pub fn parameters_want_json(parameters: &Parameters<'_>) -> bool {
    parameters
        .get(FORMAT_PARAMETER)
        .is_some_and(|v| v.trim().eq_ignore_ascii_case("json"))
}

/// The format to reply to `query` in: JSON if asked with `format=json`,
/// else postcard.
pub fn reply_format(query: &Query) -> WireFormat {
    if query_wants_json(query) {
        WireFormat::Json
    } else {
        WireFormat::Postcard
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use newheel_schemas::Twist2;

    #[test]
    fn encodings_round_trip_to_formats() {
        for format in [WireFormat::Postcard, WireFormat::Json] {
            assert_eq!(format_of(&encoding_for(format)), format);
        }
        assert_eq!(
            encoding_for(WireFormat::Postcard).to_string(),
            "application/octet-stream;postcard"
        );
        assert_eq!(encoding_for(WireFormat::Json), Encoding::APPLICATION_JSON);
        assert_eq!(
            encoding_for(WireFormat::Json).to_string(),
            "application/json"
        );
    }

    #[test]
    fn json_is_recognised_in_its_spellings_and_everything_else_is_postcard() {
        for json in [
            Encoding::APPLICATION_JSON,
            Encoding::TEXT_JSON,
            Encoding::APPLICATION_JSON.with_schema("newheel.status"),
            Encoding::from("application/json;utf-8"),
            Encoding::from("text/json"),
            Encoding::from("Application/JSON"),
        ] {
            assert_eq!(format_of(&json), WireFormat::Json, "{json}");
        }
        for other in [
            Encoding::default(),
            Encoding::ZENOH_BYTES,
            Encoding::APPLICATION_OCTET_STREAM,
            Encoding::from("application/postcard"),
            Encoding::TEXT_PLAIN,
            Encoding::TEXT_JSON5,
            Encoding::from("application/jsonx"),
        ] {
            assert_eq!(format_of(&other), WireFormat::Postcard, "{other}");
        }
    }

    #[test]
    fn payloads_round_trip_in_both_formats() {
        let t = Twist2 {
            vx: 1.0,
            vy: 2.0,
            wz: -0.5,
        };
        for format in [WireFormat::Postcard, WireFormat::Json] {
            let (payload, encoding) = encode_payload(&t, format).unwrap();
            assert_eq!(decode_payload::<Twist2>(&payload, &encoding).unwrap(), t);
        }
        let (payload, _) = encode_payload(&t, WireFormat::Json).unwrap();
        assert_eq!(
            payload.try_to_string().unwrap(),
            r#"{"vx":1.0,"vy":2.0,"wz":-0.5}"#
        );
    }

    #[test]
    fn wrong_format_is_a_codec_error() {
        let (payload, _) = encode_payload(&Twist2::default(), WireFormat::Postcard).unwrap();
        let err = decode_payload::<Twist2>(&payload, &Encoding::APPLICATION_JSON).unwrap_err();
        assert!(matches!(err, NetError::Codec(_)), "{err:?}");
    }

    #[test]
    fn oversized_payloads_are_refused_both_ways() {
        let big = ZBytes::from(vec![b' '; MAX_PAYLOAD_BYTES + 1]);
        let err = decode_payload::<Twist2>(&big, &Encoding::APPLICATION_JSON).unwrap_err();
        assert!(
            matches!(err, NetError::PayloadTooLarge { len } if len == MAX_PAYLOAD_BYTES + 1),
            "{err:?}"
        );
        let err = encode_payload(&vec![0u8; MAX_PAYLOAD_BYTES], WireFormat::Json).unwrap_err();
        assert!(matches!(err, NetError::PayloadTooLarge { .. }), "{err:?}");
    }

    #[test]
    fn format_parameter_is_read_from_selector_parameters() {
        assert!(parameters_want_json(&Parameters::from("format=json")));
        assert!(parameters_want_json(&Parameters::from("a=1;format=JSON")));
        assert!(!parameters_want_json(&Parameters::from("format=postcard")));
        assert!(!parameters_want_json(&Parameters::from("")));
        assert!(!parameters_want_json(&Parameters::from("json")));
    }
}
