//! `--hardware odrive` and `--hardware cia402`: a module's two motor
//! controllers on a CAN bus.
//!
//! One thread owns the bus and the module's pure state machine
//! ([`module::ModuleAxes`]): it takes received frames, polls the axes every
//! [`POLL_PERIOD`], sends the newest actuator command, and keeps the newest
//! reading ready. [`CanHardware`] is the wheel agent's side: `read` takes
//! that reading, `write` leaves the command for the thread (latest wins).
//! Dropping it, on every exit path that runs code (return, error, panic
//! unwinding, the agent's SIGINT/SIGTERM shutdown), stops the thread,
//! which idles both axes and closes the bus before it ends.

pub mod bus;
pub mod config;
pub mod module;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use newheel_can::CanFrame;
use newheel_schemas::{ActuatorCommand, SensorReading};

use self::bus::Bus;
use self::module::ModuleAxes;
use super::Hardware;

/// How often the axes are polled (heartbeat watchdog, requests), s.
pub const POLL_PERIOD: Duration = Duration::from_millis(5);
/// The longest a bus read waits before the thread looks at its inbox.
const READ_WAIT: Duration = Duration::from_millis(1);
/// With no new command from the agent for this long, s, the thread itself
/// stops the drive and holds the steering (the agent's loop stalled).
pub const COMMAND_TIMEOUT_S: f64 = 0.25;

/// Why the hardware could not start.
#[derive(Debug, thiserror::Error)]
pub enum CanHardwareError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    /// The axes did not reach closed-loop control in time.
    #[error("the motor controllers did not start within {timeout_s:.1} s: {missing}")]
    NotReady {
        /// How long it waited, s.
        timeout_s: f64,
        /// What is missing, by axis and node.
        missing: String,
    },
    /// The bus thread ended during start-up.
    #[error("the CAN bus thread ended during start-up")]
    Thread,
    /// The module file does not suit the protocol.
    #[error("the module file: {0}")]
    Config(String),
}

/// What the bus thread and the agent share.
#[derive(Debug)]
struct Shared {
    command: Mutex<Option<ActuatorCommand>>,
    reading: Mutex<SensorReading>,
    stop: AtomicBool,
    /// Frames the bus could not send, and the bus's malformed input.
    send_errors: std::sync::atomic::AtomicU64,
}

/// The module's motors on a CAN bus.
#[derive(Debug)]
pub struct CanHardware {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl CanHardware {
    /// Starts the axes on `bus` and waits until both are in closed-loop
    /// control, at most `startup_timeout`. Times are seconds since
    /// `epoch` (the agent's clock).
    ///
    /// # Errors
    ///
    /// [`CanHardwareError::NotReady`] naming the axis, node and what is
    /// missing ("steer axis node 1: no heartbeat in 1.0 s").
    pub async fn start(
        bus: Box<dyn Bus>,
        axes: ModuleAxes,
        epoch: Instant,
        startup_timeout: Duration,
    ) -> Result<CanHardware, CanHardwareError> {
        let shared = Arc::new(Shared {
            command: Mutex::new(None),
            reading: Mutex::new(SensorReading::default()),
            stop: AtomicBool::new(false),
            send_errors: std::sync::atomic::AtomicU64::new(0),
        });
        let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
        let worker = Worker {
            bus,
            axes,
            epoch,
            shared: shared.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("can-bus".to_owned())
            .spawn(move || worker.run(startup_timeout, ready_tx))
            .map_err(|e| CanHardwareError::Bus(bus::BusError::Io(e)))?;
        let hw = CanHardware {
            shared,
            thread: Some(thread),
        };
        match ready_rx.await {
            Ok(Ok(())) => Ok(hw),
            Ok(Err(missing)) => Err(CanHardwareError::NotReady {
                timeout_s: startup_timeout.as_secs_f64(),
                missing,
            }),
            Err(_) => Err(CanHardwareError::Thread),
        }
    }
}

impl Hardware for CanHardware {
    fn read(&mut self, _now: f64) -> SensorReading {
        self.shared.reading.lock().map(|r| *r).unwrap_or_default()
    }

    fn write(&mut self, cmd: &ActuatorCommand, _now: f64) {
        if let Ok(mut slot) = self.shared.command.lock() {
            *slot = Some(*cmd);
        }
    }
}

impl Drop for CanHardware {
    /// Idles both axes and closes the bus (the thread does it and ends).
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The bus thread's state.
#[derive(Debug)]
struct Worker {
    bus: Box<dyn Bus>,
    axes: ModuleAxes,
    epoch: Instant,
    shared: Arc<Shared>,
}

impl Worker {
    fn now(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    fn send(&mut self, frames: &mut Vec<CanFrame>) {
        for f in frames.drain(..) {
            if let Err(e) = self.bus.send(&f) {
                let n = self.shared.send_errors.fetch_add(1, Ordering::Relaxed);
                if n.is_power_of_two() {
                    tracing::warn!("CAN send failed ({} so far): {e:#}", n + 1);
                }
            }
        }
    }

    /// Takes what the bus has for up to [`READ_WAIT`]; `false` when the
    /// bus failed for good.
    fn receive(&mut self) -> bool {
        match self.bus.recv(READ_WAIT) {
            Ok(Some(f)) => {
                let now = self.now();
                self.axes.on_frame(now, &f);
                true
            }
            Ok(None) => true,
            Err(e) => {
                tracing::error!("CAN bus read failed: {e:#}");
                false
            }
        }
    }

    fn publish(&self) {
        let mut r = self.axes.reading();
        r.ignored += self.bus.malformed();
        if let Ok(mut slot) = self.shared.reading.lock() {
            *slot = r;
        }
    }

    /// Sends the agent's newest command; with none for
    /// [`COMMAND_TIMEOUT_S`], a stop (drive 0, steering held).
    fn forward_command(&mut self, now: f64, last: &mut f64, out: &mut Vec<CanFrame>) {
        match self.shared.command.lock().ok().and_then(|mut c| c.take()) {
            Some(cmd) => {
                *last = now;
                self.axes.command(now, &cmd, out);
            }
            None if now - *last > COMMAND_TIMEOUT_S => {
                let stop = ActuatorCommand {
                    stamp: now,
                    ..ActuatorCommand::default()
                };
                self.axes.command(now, &stop, out);
            }
            None => {}
        }
    }

    fn run(
        mut self,
        startup_timeout: Duration,
        ready: tokio::sync::oneshot::Sender<Result<(), String>>,
    ) {
        let mut out = Vec::new();
        let t0 = self.now();
        self.axes.start(t0, &mut out);
        self.send(&mut out);
        let mut ready = Some(ready);
        let mut next_poll = Instant::now();
        let mut last_command = t0;
        while !self.shared.stop.load(Ordering::SeqCst) {
            if !self.receive() {
                std::thread::sleep(POLL_PERIOD);
            }
            if Instant::now() < next_poll {
                continue;
            }
            next_poll = Instant::now() + POLL_PERIOD;
            let now = self.now();
            self.axes.poll(now, &mut out);
            if let Some(tx) =
                ready.take_if(|_| self.axes.ready() || now - t0 >= startup_timeout.as_secs_f64())
            {
                let verdict = match self.axes.waiting_for(now) {
                    None => Ok(()),
                    Some(missing) => Err(missing),
                };
                let failed = verdict.is_err();
                let _ = tx.send(verdict);
                if failed {
                    break;
                }
            }
            if ready.is_none() {
                self.forward_command(now, &mut last_command, &mut out);
            }
            self.send(&mut out);
            self.publish();
        }
        let now = self.now();
        self.axes.idle(now, &mut out);
        self.send(&mut out);
        self.bus.close();
    }
}

/// Opens the bus `setup` names, builds the module's two axes from its file
/// and starts them ([`CanHardware::start`]).
///
/// # Errors
///
/// The bus cannot be opened, or the axes do not start.
pub async fn open(
    setup: &crate::agent::CanSetup,
    limits: &newheel_schemas::WheelLimits,
    epoch: Instant,
) -> Result<CanHardware, CanHardwareError> {
    let axes = axes_for(setup, limits)?;
    let spec = setup.bus.clone();
    let modules = setup.modules;
    let protocol = setup.protocol;
    // Opening a serial port waits for the adapter's answers: off the
    // runtime's threads.
    let bus = tokio::task::spawn_blocking(move || open_bus(&spec, protocol, &modules))
        .await
        .map_err(|_| CanHardwareError::Thread)??;
    CanHardware::start(bus, axes, epoch, setup.startup_timeout).await
}

fn open_bus(
    spec: &bus::BusSpec,
    protocol: config::Protocol,
    modules: &config::HwConfig,
) -> Result<Box<dyn Bus>, bus::BusError> {
    Ok(match spec {
        bus::BusSpec::SocketCan(iface) => Box::new(bus::SocketCanBus::open(iface)?),
        bus::BusSpec::Slcan { path, bitrate } => Box::new(bus::SlcanBus::open(path, *bitrate)?),
        bus::BusSpec::Emulated(kind) => Box::new(bus::EmulatedBus::new(emulated_devices(
            *kind, protocol, modules,
        ))),
    })
}

fn gearing(a: &config::AxisFile) -> module::Gearing {
    module::Gearing {
        ratio: a.gear_ratio,
        invert: a.invert,
        zero_offset_rev: a.zero_offset.unwrap_or(0.0),
    }
}

/// The module's two axes, as the file and protocol say.
fn axes_for(
    setup: &crate::agent::CanSetup,
    limits: &newheel_schemas::WheelLimits,
) -> Result<ModuleAxes, CanHardwareError> {
    let m = &setup.modules;
    let (drive, steer): AxisPair = match setup.protocol {
        config::Protocol::Odrive => {
            use newheel_can::odrive::{OdriveAxis, OdriveConfig, OdriveMode};
            let axis = |a: &config::AxisFile, mode| {
                let mut c = OdriveConfig::new(a.node_id, mode);
                if let Some(t) = a.heartbeat_timeout_s {
                    c.heartbeat_timeout_s = t;
                }
                Box::new(OdriveAxis::new(c))
            };
            (
                axis(&m.drive, OdriveMode::Velocity) as Box<dyn newheel_can::AxisDriver>,
                axis(&m.steer, OdriveMode::Position) as Box<dyn newheel_can::AxisDriver>,
            )
        }
        config::Protocol::Cia402 => cia402_axes(m)?,
    };
    Ok(ModuleAxes::new(
        drive,
        gearing(&m.drive),
        steer,
        gearing(&m.steer),
        limits.radius,
        limits.steer_limits.is_none(),
    ))
}

type AxisPair = (
    Box<dyn newheel_can::AxisDriver>,
    Box<dyn newheel_can::AxisDriver>,
);

/// CiA 402 axes: profile velocity for the drive, cyclic synchronous
/// position (with the velocity offset as feed-forward) for the steering.
fn cia402_axes(m: &config::HwConfig) -> Result<AxisPair, CanHardwareError> {
    use newheel_can::cia402::{Cia402Axis, Cia402Config, Cia402Mode};
    let axis = |a: &config::AxisFile, mode| {
        let mut c = Cia402Config::new(a.node_id, mode);
        c.counts_per_rev = a.counts_per_rev.unwrap_or(c.counts_per_rev);
        c.rated_torque_nm = a.rated_torque_nm.unwrap_or(c.rated_torque_nm);
        c.rated_current_a = a.rated_current_a.unwrap_or(c.rated_current_a);
        if let Some(t) = a.heartbeat_timeout_s {
            c.heartbeat_timeout_s = t;
        }
        Cia402Axis::new(c)
            .map(|a| Box::new(a) as Box<dyn newheel_can::AxisDriver>)
            .map_err(|e| CanHardwareError::Config(e.to_string()))
    };
    Ok((
        axis(&m.drive, Cia402Mode::ProfileVelocity)?,
        axis(&m.steer, Cia402Mode::CyclicSyncPosition)?,
    ))
}

fn cia402_devices(m: &config::HwConfig) -> Vec<Box<dyn newheel_can::Device>> {
    use newheel_can::emu::cia402::Cia402Device;
    vec![
        Box::new(Cia402Device::new(m.drive.node_id)),
        Box::new(Cia402Device::new(m.steer.node_id)),
    ]
}

/// Emulated controllers with the file's node ids, the steering at its
/// zero offset (pointing along the mount yaw).
fn emulated_devices(
    kind: bus::EmulatedKind,
    _protocol: config::Protocol,
    m: &config::HwConfig,
) -> Vec<Box<dyn newheel_can::Device>> {
    match kind {
        bus::EmulatedKind::Odrive => {
            use newheel_can::emu::odrive::OdriveDevice;
            let mut steer = OdriveDevice::new(m.steer.node_id);
            steer.set_position(m.steer.zero_offset.unwrap_or(0.0));
            vec![
                Box::new(OdriveDevice::new(m.drive.node_id)),
                Box::new(steer),
            ]
        }
        bus::EmulatedKind::Cia402 => cia402_devices(m),
    }
}

#[cfg(test)]
mod tests;
