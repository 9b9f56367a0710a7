//! The CAN buses a module can be on, behind one blocking [`Bus`] trait
//! that a bus thread drives (see [`super`]): Linux SocketCAN, an slcan
//! (Lawicel) USB adapter on a serial port, and an in-process emulated bus
//! with device emulators (for tests, and to try the hardware path without
//! hardware).
//!
//! `--can` takes `socketcan:IFACE`, `slcan:PATH[@BITRATE]` (default
//! 1 Mbit/s) or `emulated:odrive` / `emulated:cia402`.

use std::io::{Read, Write};
use std::time::{Duration, Instant};

use newheel_can::{CanFrame, CanId, Device, slcan};

/// Why a bus failed.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// Opening the interface or port failed.
    #[error("opening {what}")]
    Open {
        /// The interface or port.
        what: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The slcan adapter refused a command.
    #[error("the slcan adapter on {path} refused {command:?} (answered BEL)")]
    Refused {
        /// The port.
        path: String,
        /// The command, without its `\r`.
        command: String,
    },
    /// Reading or writing failed.
    #[error("the CAN bus failed")]
    Io(#[from] std::io::Error),
}

/// A CAN bus, used from one thread: a blocking write and a read that waits
/// at most `timeout`.
pub trait Bus: Send + std::fmt::Debug {
    /// Transmits `frame`.
    ///
    /// # Errors
    ///
    /// The write failed.
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError>;
    /// The next frame received, waiting at most `timeout`; frames it could
    /// not decode are counted in [`Bus::malformed`] and skipped.
    ///
    /// # Errors
    ///
    /// The read failed.
    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BusError>;
    /// Frames or lines received that were not valid CAN frames.
    fn malformed(&self) -> u64;
    /// Leaves the bus (slcan: `C\r`).
    fn close(&mut self) {}
}

/// Where `--can` points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusSpec {
    /// Linux SocketCAN interface, e.g. `can0`.
    SocketCan(String),
    /// An slcan adapter: the serial port and the bitrate, bit/s.
    Slcan {
        /// The serial port, e.g. `/dev/ttyACM0`.
        path: String,
        /// The CAN bitrate, bit/s.
        bitrate: u32,
    },
    /// An in-process bus with two emulated axes of this protocol.
    Emulated(EmulatedKind),
}

/// What the emulated bus emulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EmulatedKind {
    /// One ODrive, two axes.
    Odrive,
    /// Two CiA 402 drives.
    Cia402,
}

impl std::fmt::Display for BusSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BusSpec::SocketCan(iface) => write!(f, "socketcan:{iface}"),
            BusSpec::Slcan { path, bitrate } => write!(f, "slcan:{path}@{bitrate}"),
            BusSpec::Emulated(EmulatedKind::Odrive) => write!(f, "emulated:odrive"),
            BusSpec::Emulated(EmulatedKind::Cia402) => write!(f, "emulated:cia402"),
        }
    }
}

impl std::str::FromStr for BusSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<BusSpec, String> {
        let usage = "expected socketcan:IFACE, slcan:PATH[@BITRATE] or emulated:odrive|cia402";
        let (kind, rest) = s.split_once(':').ok_or_else(|| format!("{s:?}: {usage}"))?;
        match kind {
            "socketcan" if !rest.is_empty() && rest.len() < 16 => {
                Ok(BusSpec::SocketCan(rest.to_owned()))
            }
            "socketcan" => Err(format!(
                "{s:?}: a SocketCAN interface name is 1 to 15 characters"
            )),
            "slcan" => {
                let (path, bitrate) = match rest.rsplit_once('@') {
                    Some((p, b)) => (
                        p,
                        b.parse::<u32>().map_err(|_| {
                            format!("{s:?}: bitrate {b:?} is not a number of bit/s")
                        })?,
                    ),
                    None => (rest, slcan::DEFAULT_BITRATE),
                };
                if path.is_empty() {
                    return Err(format!("{s:?}: the serial port is missing"));
                }
                if slcan::bitrate_command(bitrate).is_none() {
                    return Err(format!(
                        "{s:?}: slcan sets {:?} bit/s only",
                        slcan::BITRATES
                    ));
                }
                Ok(BusSpec::Slcan {
                    path: path.to_owned(),
                    bitrate,
                })
            }
            "emulated" => match rest {
                "odrive" => Ok(BusSpec::Emulated(EmulatedKind::Odrive)),
                "cia402" => Ok(BusSpec::Emulated(EmulatedKind::Cia402)),
                _ => Err(format!("{s:?}: emulated:odrive or emulated:cia402")),
            },
            _ => Err(format!("{s:?}: {usage}")),
        }
    }
}

/// An slcan adapter on a serial port.
pub struct SlcanBus {
    path: String,
    port: Box<dyn serialport::SerialPort>,
    decoder: slcan::Decoder,
    events: std::collections::VecDeque<slcan::Event>,
    malformed: u64,
    buf: Vec<u8>,
}

impl std::fmt::Debug for SlcanBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SlcanBus")
            .field("path", &self.path)
            .field("malformed", &self.malformed)
            .finish_non_exhaustive()
    }
}

impl SlcanBus {
    /// Opens `path`, sets `bitrate` and opens the CAN channel: `C\r` (in
    /// case it was left open), `S<n>\r`, `O\r`. An adapter that answers
    /// BEL to `S` or `O` is an error; one that answers nothing within
    /// 0.5 s is accepted (some do not answer).
    ///
    /// # Errors
    ///
    /// The port cannot be opened, or the adapter refuses.
    pub fn open(path: &str, bitrate: u32) -> Result<SlcanBus, BusError> {
        let port = serialport::new(path, 115_200)
            .timeout(Duration::from_millis(1))
            .open()
            .map_err(|e| BusError::Open {
                what: path.to_owned(),
                source: e.into(),
            })?;
        let mut bus = SlcanBus {
            path: path.to_owned(),
            port,
            decoder: slcan::Decoder::new(),
            events: std::collections::VecDeque::new(),
            malformed: 0,
            buf: vec![0; 256],
        };
        bus.port.write_all(slcan::CLOSE)?;
        bus.answer(Duration::from_millis(100))?;
        let set = slcan::bitrate_command(bitrate).unwrap_or_else(|| b"S8\r".to_vec());
        for command in [set.as_slice(), slcan::OPEN] {
            bus.port.write_all(command)?;
            if bus.answer(Duration::from_millis(500))? == Some(false) {
                return Err(BusError::Refused {
                    path: bus.path.clone(),
                    command: String::from_utf8_lossy(&command[..command.len() - 1]).into_owned(),
                });
            }
        }
        Ok(bus)
    }

    /// Waits for the answer to a command: `Some(true)` OK, `Some(false)`
    /// refused, `None` none within `wait`. Frames that arrive meanwhile
    /// are kept.
    fn answer(&mut self, wait: Duration) -> Result<Option<bool>, BusError> {
        let until = Instant::now() + wait;
        loop {
            let reply = self
                .events
                .iter()
                .position(|e| matches!(e, slcan::Event::Ok | slcan::Event::Refused));
            if let Some(i) = reply {
                return Ok(Some(matches!(
                    self.events.remove(i),
                    Some(slcan::Event::Ok)
                )));
            }
            if Instant::now() >= until {
                return Ok(None);
            }
            self.fill()?;
        }
    }

    /// Reads what is there (waiting at most the port's 1 ms timeout).
    fn fill(&mut self) -> Result<(), BusError> {
        match self.port.read(&mut self.buf) {
            Ok(n) => {
                let mut out = Vec::new();
                self.decoder.feed(&self.buf[..n], &mut out);
                self.events.extend(out);
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => Ok(()),
            Err(e) => Err(e.into()),
        }
    }
}

impl Bus for SlcanBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        self.port.write_all(&slcan::encode(frame))?;
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BusError> {
        let until = Instant::now() + timeout;
        loop {
            while let Some(e) = self.events.pop_front() {
                match e {
                    slcan::Event::Frame(f) => return Ok(Some(f)),
                    slcan::Event::Malformed(_) => self.malformed += 1,
                    // Acknowledgements (or their absence) and refusals of
                    // transmits: nothing to act on.
                    slcan::Event::Ok | slcan::Event::Transmitted | slcan::Event::Refused => {}
                }
            }
            self.fill()?;
            if self.events.is_empty() && Instant::now() >= until {
                return Ok(None);
            }
        }
    }

    fn malformed(&self) -> u64 {
        self.malformed
    }

    fn close(&mut self) {
        let _ = self.port.write_all(slcan::CLOSE);
        let _ = self.port.flush();
    }
}

/// A Linux SocketCAN interface.
#[derive(Debug)]
pub struct SocketCanBus {
    socket: socketcan::CanSocket,
    malformed: u64,
}

impl SocketCanBus {
    /// Opens interface `iface`.
    ///
    /// # Errors
    ///
    /// No such interface, or no permission.
    pub fn open(iface: &str) -> Result<SocketCanBus, BusError> {
        use socketcan::Socket as _;
        let socket = socketcan::CanSocket::open(iface).map_err(|source| BusError::Open {
            what: format!("SocketCAN interface {iface}"),
            source,
        })?;
        Ok(SocketCanBus {
            socket,
            malformed: 0,
        })
    }
}

fn to_socketcan(frame: &CanFrame) -> Option<socketcan::CanFrame> {
    use socketcan::EmbeddedFrame as _;
    let id: socketcan::Id = match frame.id() {
        CanId::Standard(raw) => socketcan::StandardId::new(raw)?.into(),
        CanId::Extended(raw) => socketcan::ExtendedId::new(raw)?.into(),
    };
    if frame.is_remote() {
        socketcan::CanFrame::new_remote(id, frame.len())
    } else {
        socketcan::CanFrame::new(id, frame.bytes())
    }
}

fn from_socketcan(frame: &socketcan::CanFrame) -> Option<CanFrame> {
    use socketcan::EmbeddedFrame as _;
    let id = match frame.id() {
        socketcan::Id::Standard(s) => CanId::Standard(s.as_raw()),
        socketcan::Id::Extended(e) => CanId::Extended(e.as_raw()),
    };
    match frame {
        socketcan::CanFrame::Data(_) => CanFrame::data(id, frame.data()).ok(),
        socketcan::CanFrame::Remote(_) => CanFrame::remote(id, frame.dlc()).ok(),
        socketcan::CanFrame::Error(_) => None,
    }
}

impl Bus for SocketCanBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        use socketcan::Socket as _;
        if let Some(f) = to_socketcan(frame) {
            self.socket.write_frame_insist(&f)?;
        }
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BusError> {
        use socketcan::Socket as _;
        match self.socket.read_frame_timeout(timeout) {
            Ok(f) => match from_socketcan(&f) {
                Some(f) => Ok(Some(f)),
                None => {
                    self.malformed += 1;
                    Ok(None)
                }
            },
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e.into()),
        }
    }

    fn malformed(&self) -> u64 {
        self.malformed
    }
}

/// An in-process bus: what the host sends reaches every device at once,
/// and devices are stepped on the wall clock in 1 ms steps.
#[derive(Debug)]
pub struct EmulatedBus {
    devices: Vec<Box<dyn Device>>,
    started: Instant,
    pending: std::collections::VecDeque<CanFrame>,
}

impl EmulatedBus {
    /// A bus with `devices` on it.
    pub fn new(devices: Vec<Box<dyn Device>>) -> Self {
        EmulatedBus {
            devices,
            started: Instant::now(),
            pending: std::collections::VecDeque::new(),
        }
    }

    fn now(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }
}

impl Bus for EmulatedBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let now = self.now();
        let mut out = Vec::new();
        for d in &mut self.devices {
            d.on_frame(now, frame, &mut out);
        }
        self.pending.extend(out);
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BusError> {
        if self.pending.is_empty() {
            std::thread::sleep(timeout.min(Duration::from_millis(1)));
            let now = self.now();
            let mut out = Vec::new();
            for d in &mut self.devices {
                d.step(now, &mut out);
            }
            self.pending.extend(out);
        }
        Ok(self.pending.pop_front())
    }

    fn malformed(&self) -> u64 {
        0
    }
}
