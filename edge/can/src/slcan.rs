//! The slcan (Lawicel) ASCII protocol that CANable, USBtin and CANUSB
//! adapters speak over a serial port: the encoder for what the host sends
//! and a streaming decoder for what the adapter answers. Pure: bytes in,
//! events out.
//!
//! Host → adapter, each ending in `\r` (Lawicel CAN232/CANUSB manual):
//! - `S0`…`S8` set the bitrate (10 kbit/s … 1 Mbit/s), `O` opens the
//!   channel, `C` closes it;
//! - `tIIILDD…` a standard data frame (3 hex digits of id, 1 of length,
//!   2 per byte), `TIIIIIIIILDD…` an extended one, `rIIIL` / `RIIIIIIIIL`
//!   remote frames.
//!
//! Adapter → host: `\r` (OK) or `\a` (BEL, error) for each command;
//! `z\r` / `Z\r` acknowledge a transmitted frame on adapters that do (others
//! answer `\r` or nothing); received frames arrive in the same `t…\r` form,
//! optionally followed by a 4-digit timestamp, which is ignored.

use crate::frame::{CanFrame, CanId};

/// The bitrates slcan can set, bit/s, by their `S<n>` code.
pub const BITRATES: [u32; 9] = [
    10_000, 20_000, 50_000, 100_000, 125_000, 250_000, 500_000, 800_000, 1_000_000,
];

/// The default bitrate, bit/s.
pub const DEFAULT_BITRATE: u32 = 1_000_000;

/// The longest line the decoder buffers, bytes: an extended frame with 8
/// bytes and a timestamp is 31. A longer line is dropped as malformed.
pub const MAX_LINE: usize = 64;

/// The `S<n>` command for `bitrate`, or `None` if slcan has no code for it.
pub fn bitrate_command(bitrate: u32) -> Option<Vec<u8>> {
    let n = BITRATES.iter().position(|&b| b == bitrate)?;
    Some(format!("S{n}\r").into_bytes())
}

/// The command that opens the channel.
pub const OPEN: &[u8] = b"O\r";
/// The command that closes the channel.
pub const CLOSE: &[u8] = b"C\r";

const HEX: &[u8; 16] = b"0123456789ABCDEF";

/// The line that transmits `frame`.
pub fn encode(frame: &CanFrame) -> Vec<u8> {
    let mut line = Vec::with_capacity(32);
    let (kind, digits) = match (frame.id(), frame.is_remote()) {
        (CanId::Standard(_), false) => (b't', 3),
        (CanId::Extended(_), false) => (b'T', 8),
        (CanId::Standard(_), true) => (b'r', 3),
        (CanId::Extended(_), true) => (b'R', 8),
    };
    line.push(kind);
    let id = frame.id().raw();
    for i in (0..digits).rev() {
        line.push(HEX[((id >> (4 * i)) & 0xF) as usize]);
    }
    line.push(HEX[frame.len() & 0xF]);
    for b in frame.bytes() {
        line.push(HEX[usize::from(b >> 4)]);
        line.push(HEX[usize::from(b & 0xF)]);
    }
    line.push(b'\r');
    line
}

/// What the adapter said.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// A frame received from the bus.
    Frame(CanFrame),
    /// `\r`: the last command was accepted.
    Ok,
    /// `z\r` or `Z\r`: a frame was transmitted.
    Transmitted,
    /// `\a`: the last command was refused.
    Refused,
    /// A line that is not slcan (the reason says why); it is dropped.
    Malformed(&'static str),
}

/// A streaming decoder: feed it bytes as they arrive, take events.
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    line: Vec<u8>,
    overlong: bool,
}

fn hex(b: u8) -> Option<u32> {
    (b as char).to_digit(16)
}

fn hex_number(digits: &[u8]) -> Option<u32> {
    digits
        .iter()
        .try_fold(0u32, |acc, &d| Some(acc << 4 | hex(d)?))
}

/// Parses one line without its `\r`.
fn parse_frame(line: &[u8]) -> Result<CanFrame, &'static str> {
    let (digits, extended, remote) = match line.first() {
        Some(b't') => (3, false, false),
        Some(b'T') => (8, true, false),
        Some(b'r') => (3, false, true),
        Some(b'R') => (8, true, true),
        _ => return Err("unknown line"),
    };
    let id_digits = line.get(1..1 + digits).ok_or("short id")?;
    let raw = hex_number(id_digits).ok_or("bad id digit")?;
    let len = line
        .get(1 + digits)
        .and_then(|&d| hex(d))
        .ok_or("missing length")? as usize;
    if len > 8 {
        return Err("length over 8");
    }
    let id = if extended {
        CanId::extended(raw).map_err(|_| "extended id over 29 bits")?
    } else {
        CanId::standard(raw as u16).map_err(|_| "standard id over 11 bits")?
    };
    let rest = &line[2 + digits..];
    if remote {
        // An optional 4-digit timestamp may follow.
        if !(rest.is_empty() || rest.len() == 4) {
            return Err("trailing characters");
        }
        return CanFrame::remote(id, len).map_err(|_| "length over 8");
    }
    if !(rest.len() == 2 * len || rest.len() == 2 * len + 4) {
        return Err("data does not match the length");
    }
    let mut data = [0u8; 8];
    for (i, pair) in rest[..2 * len].chunks(2).enumerate() {
        data[i] = hex_number(pair).ok_or("bad data digit")? as u8;
    }
    CanFrame::data(id, &data[..len]).map_err(|_| "length over 8")
}

impl Decoder {
    /// A decoder with nothing buffered.
    pub fn new() -> Self {
        Decoder::default()
    }

    /// Takes `bytes`, appending what they complete to `out`.
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<Event>) {
        for &b in bytes {
            match b {
                0x07 => {
                    self.line.clear();
                    self.overlong = false;
                    out.push(Event::Refused);
                }
                b'\r' | b'\n' => {
                    if self.overlong {
                        out.push(Event::Malformed("line too long"));
                    } else if b == b'\r' {
                        out.push(self.line_event());
                    }
                    self.line.clear();
                    self.overlong = false;
                }
                _ if self.line.len() >= MAX_LINE => self.overlong = true,
                _ => self.line.push(b),
            }
        }
    }

    fn line_event(&self) -> Event {
        match self.line.as_slice() {
            [] => Event::Ok,
            [b'z'] | [b'Z'] => Event::Transmitted,
            line => match parse_frame(line) {
                Ok(f) => Event::Frame(f),
                Err(why) => Event::Malformed(why),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn events(bytes: &[u8]) -> Vec<Event> {
        let mut d = Decoder::new();
        let mut out = Vec::new();
        d.feed(bytes, &mut out);
        out
    }

    // Lawicel CANUSB manual, "t" and "T" commands: `t10021133` sends id
    // 0x100, 2 bytes 0x11 0x33.
    #[test]
    fn standard_and_extended_frames_encode_as_the_manual_shows() {
        let f = CanFrame::data(CanId::Standard(0x100), &[0x11, 0x33]).unwrap();
        assert_eq!(encode(&f), b"t10021133\r");
        let f = CanFrame::data(CanId::Extended(0x0000_0100), &[0x11, 0x33]).unwrap();
        assert_eq!(encode(&f), b"T0000010021133\r");
        let f = CanFrame::remote(CanId::Standard(0x014), 8).unwrap();
        assert_eq!(encode(&f), b"r0148\r");
        let f = CanFrame::data(CanId::Standard(0x7FF), &[]).unwrap();
        assert_eq!(encode(&f), b"t7FF0\r");
    }

    #[test]
    fn bitrate_commands_cover_the_nine_codes() {
        assert_eq!(bitrate_command(1_000_000).unwrap(), b"S8\r");
        assert_eq!(bitrate_command(10_000).unwrap(), b"S0\r");
        assert!(bitrate_command(333_333).is_none());
    }

    #[test]
    fn the_decoder_reads_frames_acks_and_errors_split_anywhere() {
        let stream = b"\rz\rt12380102030405060708\r\x07Z\rT1FFFFFFF0\rr0148\rt0012AABB1234\r";
        let want = events(stream);
        assert_eq!(
            want,
            vec![
                Event::Ok,
                Event::Transmitted,
                Event::Frame(
                    CanFrame::data(CanId::Standard(0x123), &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap()
                ),
                Event::Refused,
                Event::Transmitted,
                Event::Frame(CanFrame::data(CanId::Extended(0x1FFF_FFFF), &[]).unwrap()),
                Event::Frame(CanFrame::remote(CanId::Standard(0x014), 8).unwrap()),
                // A timestamp after the data is ignored.
                Event::Frame(CanFrame::data(CanId::Standard(0x001), &[0xAA, 0xBB]).unwrap()),
            ]
        );
        // Byte by byte gives the same.
        let mut d = Decoder::new();
        let mut out = Vec::new();
        for b in stream {
            d.feed(&[*b], &mut out);
        }
        assert_eq!(out, want);
    }

    #[test]
    fn malformed_lines_are_reported_and_the_stream_recovers() {
        let out = events(b"t12\rt1239\rtXYZ0\rT2FFFFFFF0\rt1231AA\rq\rt1231AA55\r");
        assert_eq!(out[0], Event::Malformed("short id"));
        assert_eq!(out[1], Event::Malformed("length over 8"));
        assert_eq!(out[2], Event::Malformed("bad id digit"));
        assert_eq!(out[3], Event::Malformed("extended id over 29 bits"));
        assert_eq!(
            out[4],
            Event::Frame(CanFrame::data(CanId::Standard(0x123), &[0xAA]).unwrap())
        );
        assert_eq!(out[5], Event::Malformed("unknown line"));
        assert_eq!(out[6], Event::Malformed("data does not match the length"));
    }

    #[test]
    fn an_endless_line_is_capped_not_buffered() {
        let mut d = Decoder::new();
        let mut out = Vec::new();
        d.feed(&vec![b'1'; 100_000], &mut out);
        assert!(d.line.len() <= MAX_LINE);
        d.feed(b"\rt0010\r", &mut out);
        assert_eq!(out[0], Event::Malformed("line too long"));
        assert_eq!(
            out[1],
            Event::Frame(CanFrame::data(CanId::Standard(1), &[]).unwrap())
        );
    }

    proptest::proptest! {
        #[test]
        fn every_frame_survives_encode_then_decode(
            ext in proptest::bool::ANY,
            raw in 0u32..=0x1FFF_FFFF,
            remote in proptest::bool::ANY,
            data in proptest::collection::vec(proptest::num::u8::ANY, 0..=8),
        ) {
            let id = if ext { CanId::Extended(raw) } else { CanId::Standard((raw & 0x7FF) as u16) };
            let f = if remote { CanFrame::remote(id, data.len()).unwrap() } else { CanFrame::data(id, &data).unwrap() };
            proptest::prop_assert_eq!(events(&encode(&f)), vec![Event::Frame(f)]);
        }

        #[test]
        fn arbitrary_bytes_never_panic_the_decoder(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..512)) {
            let mut d = Decoder::new();
            let mut out = Vec::new();
            d.feed(&bytes, &mut out);
            proptest::prop_assert!(d.line.len() <= MAX_LINE);
        }
    }
}
