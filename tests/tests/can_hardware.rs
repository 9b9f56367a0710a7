//! A real `wheel-agent` process drives two emulated ODrive axes over slcan
//! on a pseudo-terminal pair, behind a real body agent: the emulated
//! adapter sits at the far end of the line (as a CANable would on
//! /dev/ttyACM0). No hardware, no kernel module, no root.
//!
//! And SocketCAN, where a `vcan0` interface exists (it needs the vcan
//! kernel module, which this sandbox and most CI machines lack): the test
//! says why it skipped.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use newheel_can::emu::odrive::OdriveDevice;
use newheel_can::emu::slcan::SlcanAdapter;
use newheel_can::odrive::{INPUT_MODE_PASSTHROUGH, axis_state, control_mode};
use newheel_schemas::MotionMode;
use newheel_tests::ChildGuard;
use newheel_tests::net::{Hub, STEP, command};
use newheel_tests::procs::{
    SQUARE, acked, body, drive, next_state, next_status, peer_flags, signal, spawn, state_sub,
    status_sub, wheel,
};
use serialport::{SerialPort, TTYPort};

type Adapter = Arc<Mutex<SlcanAdapter<OdriveDevice>>>;

/// The far end of the serial line: a thread moving bytes between the pty
/// master and the emulated adapter, stepping its devices every 1 ms.
struct Line {
    adapter: Adapter,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Line {
    fn start(mut master: TTYPort, devices: Vec<OdriveDevice>) -> Line {
        let adapter: Adapter = Arc::new(Mutex::new(SlcanAdapter::new(devices)));
        let stop = Arc::new(AtomicBool::new(false));
        master.set_timeout(Duration::from_millis(1)).unwrap();
        let (a, s) = (adapter.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let t0 = Instant::now();
            let mut buf = [0u8; 512];
            let mut out = Vec::new();
            while !s.load(Ordering::SeqCst) {
                let now = t0.elapsed().as_secs_f64();
                match master.read(&mut buf) {
                    Ok(n) => a.lock().unwrap().on_bytes(now, &buf[..n], &mut out),
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                    Err(_) => std::thread::sleep(Duration::from_millis(1)),
                }
                a.lock().unwrap().step(now, &mut out);
                if !out.is_empty() {
                    let _ = master.write_all(&out);
                    out.clear();
                }
            }
        });
        Line {
            adapter,
            stop,
            thread: Some(thread),
        }
    }

    fn with<T>(&self, f: impl FnOnce(&mut SlcanAdapter<OdriveDevice>) -> T) -> T {
        f(&mut self.adapter.lock().unwrap())
    }
}

impl Drop for Line {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

const DRIVE_NODE: u8 = 0;
const STEER_NODE: u8 = 1;
const DRIVE_GEAR: f64 = 10.0;
const STEER_GEAR: f64 = 50.0;
const ZERO_OFFSET: f64 = 3.25;
fn radius() -> f64 {
    newheel_schemas::WheelLimits::default().radius
}

fn module_file() -> std::path::PathBuf {
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("odrive-module.toml");
    std::fs::write(
        &path,
        format!(
            "[drive]\nnode_id = {DRIVE_NODE}\ngear_ratio = {DRIVE_GEAR}\n\n[steer]\nnode_id = {STEER_NODE}\ngear_ratio = {STEER_GEAR}\nzero_offset = {ZERO_OFFSET}\n"
        ),
    )
    .unwrap();
    path
}

fn can_wheel(port: &str, flags: &[String]) -> ChildGuard {
    let (id, (x, y, yaw)) = SQUARE[0];
    let mut args: Vec<String> = [
        "--id",
        id,
        "--robot",
        "rc",
        "--mount",
        &format!("{x},{y},{yaw}"),
        "--hardware",
        "odrive",
        "--can",
        &format!("slcan:{port}"),
        "--hw-config",
        module_file().to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec();
    args.extend_from_slice(flags);
    spawn("wheel-agent", &args)
}

/// Waits until `pred` holds of the adapter, at most [`STEP`].
async fn until(line: &Line, what: &str, pred: impl Fn(&SlcanAdapter<OdriveDevice>) -> bool) {
    let deadline = Instant::now() + STEP;
    while !line.with(|a| pred(a)) {
        assert!(
            Instant::now() < deadline,
            "the emulated bus never saw {what}"
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_odrive_module_over_slcan_reads_its_encoders_fails_announced_and_idles_on_sigterm() {
    let (master, slave) = TTYPort::pair().expect("openpty");
    let port = slave.name().expect("the pty has a name");
    let mut steer = OdriveDevice::new(STEER_NODE);
    steer.set_position(ZERO_OFFSET);
    let line = Line::start(master, vec![OdriveDevice::new(DRIVE_NODE), steer]);

    let hub = Hub::start().await;
    let flags = peer_flags(&hub);
    let statuses = status_sub(&hub.session, "rc").await;
    let states = state_sub(&hub.session, "rc").await;
    let mut agents: Vec<ChildGuard> = SQUARE[1..]
        .iter()
        .map(|(id, m)| wheel(id, "rc", *m, &flags))
        .collect();
    let can = can_wheel(&port, &flags);
    agents.push(body("rc", &flags));
    next_status(&statuses, "4 wheels online in omni", |st| {
        st.wheels.iter().filter(|w| w.online).count() == 4 && st.mode == MotionMode::Omni
    })
    .await;

    // Opened at 1 Mbit/s; both axes in closed loop, in the modes newheel
    // uses: position control for the steering, velocity for the drive.
    line.with(|a| {
        assert_eq!(&a.commands()[..3], ["C", "S8", "O"]);
        assert_eq!(a.bitrate(), Some(1_000_000));
        assert_eq!(
            a.devices[0].modes(),
            (control_mode::VELOCITY, INPUT_MODE_PASSTHROUGH)
        );
        assert_eq!(
            a.devices[1].modes(),
            (control_mode::POSITION, INPUT_MODE_PASSTHROUGH)
        );
        assert_eq!(a.devices[0].axis_state(), axis_state::CLOSED_LOOP_CONTROL);
        assert_eq!(a.devices[1].axis_state(), axis_state::CLOSED_LOOP_CONTROL);
    });

    // Driving: the drive axis gets a velocity, and the wheel's speed and
    // heading come back from the encoders.
    assert!(acked(
        &command(
            &hub.session,
            "rc",
            &drive(0.2),
            newheel_schemas::WireFormat::Postcard
        )
        .await
    ));
    // Settled: the wheel's reported speed and the emulated motor's
    // velocity, back through the gear and the radius, both at 0.2 m/s
    // (during the run-up the drive loop overshoots, so one sample of
    // either is not enough).
    let deadline = Instant::now() + STEP;
    let (st, steer_pos) = loop {
        let (_, st, _) = next_state(&states, "a w1 state", |w, _| w == "w1").await;
        let (motor_vel, steer_pos) =
            line.with(|a| (a.devices[0].motion().1, a.devices[1].motion().0));
        let rim = motor_vel / DRIVE_GEAR * std::f64::consts::TAU * radius();
        if (st.speed - 0.2).abs() < 0.005 && (rim - 0.2).abs() < 0.005 {
            break (st, steer_pos);
        }
        assert!(
            Instant::now() < deadline,
            "never settled at 0.2 m/s: state {} m/s, motor {motor_vel} rev/s = {rim} m/s",
            st.speed
        );
    };
    let heading = std::f64::consts::TAU * (steer_pos - ZERO_OFFSET) / STEER_GEAR;
    assert!(
        (st.heading - heading).abs() < 0.01,
        "state heading {} vs encoder {heading}",
        st.heading
    );
    assert!(
        st.heading.abs() < 0.05,
        "driving straight ahead: {}",
        st.heading
    );

    // Another node's heartbeat, a frame with a wrong length for ours and a
    // line that is not slcan: ignored, counted in the module's state.
    line.with(|a| a.inject(b"t1E18000000000800000\rt0094AABBCCDD\rtXYZ\r"));
    let (_, st, _) = next_state(&states, "w1 counting 3 ignored messages", |w, st| {
        w == "w1" && st.hw_ignored >= 3
    })
    .await;
    assert!(
        !st.failures.drive_failed && !st.failures.steer_failed,
        "{st:?}"
    );

    // An axis error on the drive: an announced drive failure and a new mode.
    line.with(|a| a.devices[0].inject_error(0x0000_0800));
    next_state(&states, "w1 drive failed", |w, st| {
        w == "w1" && st.failures.drive_failed
    })
    .await;
    let (_, s) = next_status(&statuses, "a mode for a dragged wheel", |st| {
        st.mode != MotionMode::Omni
    })
    .await;
    assert!(
        s.wheels
            .iter()
            .any(|w| w.id.as_str() == "w1" && w.drive_failed && !w.steer_failed),
        "{:?}",
        s.wheels
    );

    // The steering controller falls silent: a steering failure.
    line.with(|a| a.devices[1].set_silent(true));
    next_state(&states, "w1 steering failed", |w, st| {
        w == "w1" && st.failures.steer_failed
    })
    .await;

    // SIGTERM: both axes idle, the adapter closed, before the agent ends.
    signal(can.pid(), "-TERM");
    until(&line, "both axes idle and the channel closed", |a| {
        a.devices.iter().all(|d| d.axis_state() == axis_state::IDLE)
            && a.commands().last().is_some_and(|c| c == "C")
    })
    .await;
    drop(slave);
}

/// Where `vcan0` exists (`ip link add dev vcan0 type vcan`, root and the
/// vcan module), a frame sent through the agent's SocketCAN bus comes back
/// on a second socket. Elsewhere it says why it skipped.
#[test]
fn socketcan_bus_round_trip_on_vcan0_where_it_exists() {
    if !std::path::Path::new("/sys/class/net/vcan0").exists() {
        eprintln!(
            "skipped: no vcan0 interface here (it needs the vcan kernel module and root to create; slcan over a pty covers the drivers)"
        );
        return;
    }
    use newheel_can::{CanFrame, CanId};
    use newheel_wheel_agent::hardware::can::bus::{Bus, SocketCanBus};
    let mut a = SocketCanBus::open("vcan0").unwrap();
    let mut b = SocketCanBus::open("vcan0").unwrap();
    let f = CanFrame::data(CanId::Standard(0x123), &[1, 2, 3]).unwrap();
    a.send(&f).unwrap();
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        if let Some(got) = b.recv(Duration::from_millis(50)).unwrap()
            && got == f
        {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the frame never came back on vcan0"
        );
    }
}
