//! CDR as rmw_zenoh carries it: a 4-byte encapsulation header (`00 01 00
//! 00`, CDR little-endian) and the body, aligned from the body's start.
//! Decoding is lenient where Fast-CDR is sloppy (non-zero padding,
//! trailing bytes) and strict where it matters (the header, the size cap,
//! every field present).

use serde::Serialize;
use serde::de::DeserializeOwned;

/// The CDR little-endian encapsulation header.
pub const HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The largest message decoded, bytes (a URDF of 256 wheels fits).
pub const MAX_BYTES: usize = 1 << 20;

/// Why bytes are not a message.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// Shorter than the header, or another encapsulation (big-endian CDR,
    /// XCDR2…).
    #[error("not little-endian CDR (header {0:02x?})")]
    Header(Vec<u8>),
    /// Over [`MAX_BYTES`].
    #[error("{0} bytes, over the {MAX_BYTES}-byte cap")]
    TooLarge(usize),
    /// The body does not decode as the type.
    #[error("bad CDR body")]
    Body(#[source] cdr_encoding::Error),
}

/// Encodes `value` with the header.
///
/// # Errors
///
/// A value serde cannot write as CDR (none of this module's types).
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, byteorder_le::LE>(value).map_err(CdrError::Body)?;
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&HEADER);
    out.extend(body);
    Ok(out)
}

/// Decodes a message; trailing bytes after it are accepted (Fast-CDR pads).
///
/// # Errors
///
/// [`CdrError`]: wrong header, too large, or a body that does not decode.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() > MAX_BYTES {
        return Err(CdrError::TooLarge(bytes.len()));
    }
    if bytes.len() < 4 || bytes[..2] != HEADER[..2] {
        return Err(CdrError::Header(bytes[..bytes.len().min(4)].to_vec()));
    }
    let (value, _) =
        cdr_encoding::from_bytes::<T, byteorder_le::LE>(&bytes[4..]).map_err(CdrError::Body)?;
    Ok(value)
}

/// The byte order, from the crate cdr-encoding uses.
mod byteorder_le {
    pub use byteorder::LittleEndian as LE;
}
