//! An emulated slcan (Lawicel) USB adapter with devices behind it: the
//! far end of a serial line in tests. It answers `S<n>`, `O` and `C` with
//! `\r`, passes `t`/`T`/`r`/`R` frames to its devices while open (answering
//! `z\r`/`Z\r` when `acks` is set, as some adapters do), answers BEL to
//! anything else, and writes what the devices send in the same form.
//! Pure: bytes in, bytes out, time passed in.

use crate::axis::Device;
use crate::slcan;

/// The adapter and its bus.
#[derive(Debug)]
pub struct SlcanAdapter<D: Device> {
    /// The devices on the bus.
    pub devices: Vec<D>,
    /// Acknowledge transmits with `z\r` / `Z\r`.
    pub acks: bool,
    line: Vec<u8>,
    open: bool,
    bitrate: Option<u32>,
    commands: Vec<String>,
    injected: Vec<u8>,
}

impl<D: Device> SlcanAdapter<D> {
    /// A closed adapter with `devices` behind it.
    pub fn new(devices: Vec<D>) -> Self {
        SlcanAdapter {
            devices,
            acks: false,
            line: Vec::new(),
            open: false,
            bitrate: None,
            commands: Vec::new(),
            injected: Vec::new(),
        }
    }

    /// The channel is open (after `O`, before `C`).
    pub fn is_open(&self) -> bool {
        self.open
    }

    /// The bitrate set with `S<n>`, bit/s.
    pub fn bitrate(&self) -> Option<u32> {
        self.bitrate
    }

    /// Every non-frame command received (`S8`, `O`, `C`, …), in order.
    pub fn commands(&self) -> &[String] {
        &self.commands
    }

    /// Takes bytes from the host; answers go to `out`.
    pub fn on_bytes(&mut self, now: f64, bytes: &[u8], out: &mut Vec<u8>) {
        for &b in bytes {
            if b != b'\r' {
                if self.line.len() < slcan::MAX_LINE {
                    self.line.push(b);
                }
                continue;
            }
            let line = std::mem::take(&mut self.line);
            self.command(now, &line, out);
        }
    }

    fn command(&mut self, now: f64, line: &[u8], out: &mut Vec<u8>) {
        match line.first() {
            Some(b't' | b'T' | b'r' | b'R') => {
                let mut events = Vec::new();
                let mut d = slcan::Decoder::new();
                d.feed(line, &mut events);
                d.feed(b"\r", &mut events);
                match events.first() {
                    Some(slcan::Event::Frame(f)) if self.open => {
                        let mut replies = Vec::new();
                        for dev in &mut self.devices {
                            dev.on_frame(now, f, &mut replies);
                        }
                        if self.acks {
                            out.extend_from_slice(if line[0].is_ascii_lowercase() {
                                b"z\r"
                            } else {
                                b"Z\r"
                            });
                        }
                        for r in &replies {
                            out.extend(slcan::encode(r));
                        }
                    }
                    _ => out.push(0x07),
                }
            }
            Some(b'S') if line.len() == 2 => {
                self.commands
                    .push(String::from_utf8_lossy(line).into_owned());
                match (line[1] as char)
                    .to_digit(10)
                    .and_then(|n| slcan::BITRATES.get(n as usize))
                {
                    Some(&rate) if !self.open => {
                        self.bitrate = Some(rate);
                        out.push(b'\r');
                    }
                    _ => out.push(0x07),
                }
            }
            Some(b'O') if line.len() == 1 => {
                self.commands.push("O".to_owned());
                self.open = true;
                out.push(b'\r');
            }
            Some(b'C') if line.len() == 1 => {
                self.commands.push("C".to_owned());
                self.open = false;
                out.push(b'\r');
            }
            _ => {
                self.commands
                    .push(String::from_utf8_lossy(line).into_owned());
                out.push(0x07);
            }
        }
    }

    /// Puts raw bytes on the line with the next [`SlcanAdapter::step`]
    /// (another node's frames, garbage), as a test's fault.
    pub fn inject(&mut self, bytes: &[u8]) {
        self.injected.extend_from_slice(bytes);
    }

    /// Advances the devices to `now`; what they send goes to `out` while
    /// the channel is open, after anything injected.
    pub fn step(&mut self, now: f64, out: &mut Vec<u8>) {
        out.append(&mut self.injected);
        let mut frames = Vec::new();
        for dev in &mut self.devices {
            dev.step(now, &mut frames);
        }
        if self.open {
            for f in &frames {
                out.extend(slcan::encode(f));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emu::odrive::OdriveDevice;
    use crate::frame::{CanFrame, CanId};

    #[test]
    fn the_adapter_opens_passes_frames_and_closes() {
        let mut a = SlcanAdapter::new(vec![OdriveDevice::new(0)]);
        let mut out = Vec::new();
        a.on_bytes(0.0, b"S8\rO\r", &mut out);
        assert_eq!(out, b"\r\r");
        assert!(a.is_open());
        assert_eq!(a.bitrate(), Some(1_000_000));
        out.clear();
        a.acks = true;
        a.on_bytes(
            0.0,
            &slcan::encode(&CanFrame::remote(CanId::Standard(0x014), 8).unwrap()),
            &mut out,
        );
        assert!(
            out.starts_with(b"z\rt0148"),
            "{:?}",
            String::from_utf8_lossy(&out)
        );
        out.clear();
        a.step(0.0, &mut out);
        assert!(
            out.starts_with(b"t009"),
            "{:?}",
            String::from_utf8_lossy(&out)
        );
        out.clear();
        a.on_bytes(0.0, b"C\rX\r", &mut out);
        assert_eq!(out, b"\r\x07");
        assert_eq!(a.commands(), ["S8", "O", "C", "X"]);
        out.clear();
        a.step(0.1, &mut out);
        assert!(out.is_empty(), "closed: nothing on the line");
    }
}
