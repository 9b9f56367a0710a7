//! The attachment rmw_zenoh puts on every sample (since 0.2.4 on Jazzy):
//! 33 bytes in zenoh-ext serialization, an `i64` sequence number (per
//! publisher, from 1), an `i64` source time (ns since the Unix epoch), a
//! length byte 16 and the 16-byte GID. rmw_zenoh drops samples without one
//! ("Unable to obtain attachment"), and so does newheel.
//!
//! The GID is XXH3-128 (seed 0) of the entity's liveliness key, the low
//! 64 bits first, each half little-endian (`attachment_helpers.cpp`,
//! `liveliness_utils.cpp`).

/// The attachment's length, bytes.
pub const LEN: usize = 33;

/// One sample's attachment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// Sequence number, from 1, per publisher.
    pub sequence: i64,
    /// Source time, ns since the Unix epoch.
    pub source_time_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

/// Why bytes are not an attachment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AttachmentError {
    /// Not 33 bytes.
    #[error("an rmw_zenoh attachment is {LEN} bytes, got {0}")]
    Length(usize),
    /// The GID's length byte is not 16.
    #[error("the GID's length byte is {0}, not 16")]
    GidLength(u8),
}

impl Attachment {
    /// The 33 bytes.
    pub fn to_bytes(&self) -> [u8; LEN] {
        let mut b = [0u8; LEN];
        b[..8].copy_from_slice(&self.sequence.to_le_bytes());
        b[8..16].copy_from_slice(&self.source_time_ns.to_le_bytes());
        b[16] = 16;
        b[17..].copy_from_slice(&self.gid);
        b
    }

    /// Reads 33 bytes.
    ///
    /// # Errors
    ///
    /// [`AttachmentError`] for another length or GID length.
    pub fn from_bytes(b: &[u8]) -> Result<Attachment, AttachmentError> {
        if b.len() != LEN {
            return Err(AttachmentError::Length(b.len()));
        }
        if b[16] != 16 {
            return Err(AttachmentError::GidLength(b[16]));
        }
        let mut seq = [0u8; 8];
        seq.copy_from_slice(&b[..8]);
        let mut ts = [0u8; 8];
        ts.copy_from_slice(&b[8..16]);
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&b[17..]);
        Ok(Attachment {
            sequence: i64::from_le_bytes(seq),
            source_time_ns: i64::from_le_bytes(ts),
            gid,
        })
    }
}

/// The GID of the entity whose liveliness token is `token`.
pub fn gid_of(token: &str) -> [u8; 16] {
    let h = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
    let mut gid = [0u8; 16];
    gid[..8].copy_from_slice(&(h as u64).to_le_bytes());
    gid[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    gid
}
