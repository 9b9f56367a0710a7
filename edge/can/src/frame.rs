//! One CAN frame type for every bus and protocol: classic CAN 2.0A/B
//! (11- or 29-bit identifiers, 0 to 8 data bytes, remote frames).

/// Largest standard (11-bit) identifier.
pub const MAX_STANDARD_ID: u16 = 0x7FF;
/// Largest extended (29-bit) identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// A checked CAN identifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CanId {
    /// An 11-bit identifier (CAN 2.0A).
    Standard(u16),
    /// A 29-bit identifier (CAN 2.0B).
    Extended(u32),
}

impl CanId {
    /// A standard identifier, checked.
    ///
    /// # Errors
    ///
    /// [`FrameError::Id`] above 0x7FF.
    pub fn standard(id: u16) -> Result<CanId, FrameError> {
        if id > MAX_STANDARD_ID {
            return Err(FrameError::Id(u32::from(id)));
        }
        Ok(CanId::Standard(id))
    }

    /// An extended identifier, checked.
    ///
    /// # Errors
    ///
    /// [`FrameError::Id`] above 0x1FFF_FFFF.
    pub fn extended(id: u32) -> Result<CanId, FrameError> {
        if id > MAX_EXTENDED_ID {
            return Err(FrameError::Id(id));
        }
        Ok(CanId::Extended(id))
    }

    /// The raw identifier.
    pub fn raw(self) -> u32 {
        match self {
            CanId::Standard(id) => u32::from(id),
            CanId::Extended(id) => id,
        }
    }
}

impl std::fmt::Display for CanId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CanId::Standard(id) => write!(f, "0x{id:03X}"),
            CanId::Extended(id) => write!(f, "0x{id:08X}"),
        }
    }
}

/// Why a frame could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The identifier does not fit its format.
    #[error("CAN id 0x{0:X} does not fit its format (standard ≤ 0x7FF, extended ≤ 0x1FFFFFFF)")]
    Id(u32),
    /// More than 8 data bytes (classic CAN).
    #[error("a classic CAN frame carries at most 8 data bytes, got {0}")]
    Length(usize),
}

/// A classic CAN frame: an identifier, up to 8 data bytes, or a remote
/// (RTR) request for `len` bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: CanId,
    rtr: bool,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A data frame.
    ///
    /// # Errors
    ///
    /// [`FrameError::Length`] for more than 8 bytes.
    pub fn data(id: CanId, data: &[u8]) -> Result<CanFrame, FrameError> {
        if data.len() > 8 {
            return Err(FrameError::Length(data.len()));
        }
        let mut bytes = [0u8; 8];
        bytes[..data.len()].copy_from_slice(data);
        Ok(CanFrame {
            id,
            rtr: false,
            len: data.len() as u8,
            data: bytes,
        })
    }

    /// A data frame from an array of at most 8 bytes (checked when it
    /// compiles).
    pub fn new<const N: usize>(id: CanId, data: [u8; N]) -> CanFrame {
        const { assert!(N <= 8, "a classic CAN frame carries at most 8 data bytes") };
        let mut bytes = [0u8; 8];
        bytes[..N].copy_from_slice(&data);
        CanFrame {
            id,
            rtr: false,
            len: N as u8,
            data: bytes,
        }
    }

    /// A remote (RTR) frame asking for `len` bytes.
    ///
    /// # Errors
    ///
    /// [`FrameError::Length`] for more than 8 bytes.
    pub fn remote(id: CanId, len: usize) -> Result<CanFrame, FrameError> {
        if len > 8 {
            return Err(FrameError::Length(len));
        }
        Ok(CanFrame {
            id,
            rtr: true,
            len: len as u8,
            data: [0; 8],
        })
    }

    /// The identifier.
    pub fn id(&self) -> CanId {
        self.id
    }

    /// A remote request.
    pub fn is_remote(&self) -> bool {
        self.rtr
    }

    /// The data length code: data bytes, or bytes asked for by a remote
    /// frame.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// No data bytes.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The data bytes (empty for a remote frame).
    pub fn bytes(&self) -> &[u8] {
        if self.rtr {
            &[]
        } else {
            &self.data[..usize::from(self.len)]
        }
    }
}

impl std::fmt::Display for CanFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} [{}]", self.id, self.len)?;
        if self.rtr {
            return write!(f, " remote");
        }
        for b in self.bytes() {
            write!(f, " {b:02X}")?;
        }
        Ok(())
    }
}

/// A frame with the time it was received (the receiver's clock, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// When it arrived, s.
    pub t: f64,
    /// The frame.
    pub frame: CanFrame,
}
