//! The module layer and the bus thread against the emulated bus: units at
//! the boundary, start-up, commands, faults, and idling on drop.

use super::bus::{BusSpec, EmulatedBus, EmulatedKind};
use super::config::{HwConfig, Protocol};
use super::*;
use crate::agent::CanSetup;
use newheel_can::emu::odrive::OdriveDevice;
use newheel_can::odrive::{OdriveAxis, OdriveConfig, OdriveMode, axis_state};
use newheel_can::{AxisState, CanId};
use newheel_schemas::WheelLimits;
use std::f64::consts::TAU;

const FILE: &str = "[drive]\nnode_id = 0\ngear_ratio = 10.0\n[steer]\nnode_id = 1\ngear_ratio = 50.0\nzero_offset = 3.25\ninvert = true\n";

fn setup(protocol: Protocol, text: &str) -> CanSetup {
    CanSetup {
        protocol,
        bus: BusSpec::Emulated(EmulatedKind::Odrive),
        modules: HwConfig::parse(text, "test.toml", protocol).unwrap(),
        startup_timeout: Duration::from_secs(2),
    }
}

fn odrive_axes() -> ModuleAxes {
    axes_for(&setup(Protocol::Odrive, FILE), &WheelLimits::default()).unwrap()
}

/// Drives `axes` against emulated ODrives for `secs` in 1 ms steps, with
/// `cmd` sent every 20 ms.
fn run(
    axes: &mut ModuleAxes,
    devs: &mut [OdriveDevice],
    from: f64,
    secs: f64,
    cmd: Option<ActuatorCommand>,
) {
    use newheel_can::Device as _;
    let (mut to_dev, mut to_host) = (Vec::new(), Vec::new());
    let steps = (secs / 1e-3).round() as usize;
    for k in 0..=steps {
        let t = from + k as f64 * 1e-3;
        axes.poll(t, &mut to_dev);
        if let Some(c) = cmd
            && k % 20 == 0
        {
            axes.command(t, &c, &mut to_dev);
        }
        for f in to_dev.drain(..) {
            for d in devs.iter_mut() {
                d.on_frame(t, &f, &mut to_host);
            }
        }
        for d in devs.iter_mut() {
            d.step(t, &mut to_host);
        }
        for f in to_host.drain(..) {
            axes.on_frame(t, &f);
        }
    }
}

/// Starts `axes` and delivers the start-up frames to `devs`.
fn start(axes: &mut ModuleAxes, devs: &mut [OdriveDevice]) {
    use newheel_can::Device as _;
    let mut out = Vec::new();
    axes.start(0.0, &mut out);
    for f in &out {
        for d in devs.iter_mut() {
            d.on_frame(0.0, f, &mut Vec::new());
        }
    }
}

fn emulated() -> Vec<OdriveDevice> {
    let mut steer = OdriveDevice::new(1);
    steer.set_position(3.25);
    vec![OdriveDevice::new(0), steer]
}

#[test]
fn units_are_converted_at_the_boundary_through_radius_gear_offset_and_sign() {
    let mut axes = odrive_axes();
    let mut devs = emulated();
    start(&mut axes, &mut devs);
    run(&mut axes, &mut devs, 0.0, 0.1, None);
    assert!(axes.ready(), "{:?}", axes.waiting_for(0.1));
    // Straight ahead at the zero offset.
    assert!(axes.reading().steer_angle.abs() < 1e-9);
    let cmd = ActuatorCommand {
        drive_speed: 0.5,
        drive_force: 20.0,
        steer_target: Some(0.4),
        steer_ff_rate: 0.0,
        ..ActuatorCommand::default()
    };
    run(&mut axes, &mut devs, 0.1, 0.6, Some(cmd));
    let r = axes.reading();
    let radius = WheelLimits::default().radius;
    assert!((r.wheel_speed - 0.5).abs() < 0.01, "{r:?}");
    assert!((r.steer_angle - 0.4).abs() < 1e-3, "{r:?}");
    // The motors, in their own units: the drive at 0.5/(2πr)·10 rev/s
    // with 20 N·r/10 of torque feed-forward; the inverted steering below
    // its zero offset by 0.4/2π·50 rev.
    let (_, vel) = devs[0].motion();
    assert!((vel - 0.5 / (TAU * radius) * 10.0).abs() < 0.05, "{vel}");
    assert!((devs[0].inputs().3 - 20.0 * radius / 10.0).abs() < 1e-5);
    let (pos, _) = devs[1].motion();
    assert!((pos - (3.25 - 0.4 / TAU * 50.0)).abs() < 1e-3, "{pos}");
}

#[test]
fn continuous_steering_takes_the_short_way_round() {
    let mut axes = odrive_axes();
    let mut devs = emulated();
    start(&mut axes, &mut devs);
    let near_pi = |a| ActuatorCommand {
        steer_target: Some(a),
        ..ActuatorCommand::default()
    };
    run(&mut axes, &mut devs, 0.0, 0.5, Some(near_pi(3.0)));
    let before = devs[1].motion().0;
    // From 3.0 rad to −3.0 rad is 0.28 rad forward, not 6 rad back.
    run(&mut axes, &mut devs, 0.5, 0.5, Some(near_pi(-3.0)));
    let moved = (devs[1].motion().0 - before).abs() / 50.0 * TAU;
    assert!(moved < 0.3, "the steering turned {moved} rad");
    assert!((axes.reading().steer_angle + 3.0).abs() < 1e-3);
}

#[test]
fn axis_faults_are_announced_in_the_fault_bits_and_frames_not_ours_are_counted() {
    let mut axes = odrive_axes();
    let mut devs = emulated();
    start(&mut axes, &mut devs);
    run(&mut axes, &mut devs, 0.0, 0.1, None);
    let other = CanFrame::data(CanId::Standard(9 << 5 | 1), &[0; 8]).unwrap();
    let short = CanFrame::data(CanId::Standard(0x009), &[0; 4]).unwrap();
    assert_eq!(axes.on_frame(0.1, &other), newheel_can::Handled::NotOurs);
    assert!(matches!(
        axes.on_frame(0.1, &short),
        newheel_can::Handled::Malformed(_)
    ));
    assert_eq!(axes.reading().ignored, 2);
    devs[0].inject_error(0x800);
    run(&mut axes, &mut devs, 0.1, 0.2, None);
    let r = axes.reading();
    assert!(r.faults.drive && !r.faults.steer, "{r:?}");
    devs[1].set_silent(true);
    run(&mut axes, &mut devs, 0.3, 0.4, None);
    assert!(axes.reading().faults.steer);
}

#[test]
fn no_new_command_for_a_quarter_second_stops_the_drive() {
    let mut axes = odrive_axes();
    let mut devs = emulated();
    start(&mut axes, &mut devs);
    let go = ActuatorCommand {
        drive_speed: 0.5,
        ..ActuatorCommand::default()
    };
    run(&mut axes, &mut devs, 0.0, 0.3, Some(go));
    assert!(devs[0].inputs().1 > 1.0);
    // The worker's rule, as the worker applies it.
    let shared = Arc::new(Shared {
        command: Mutex::new(None),
        reading: Mutex::new(SensorReading::default()),
        stop: AtomicBool::new(false),
        send_errors: std::sync::atomic::AtomicU64::new(0),
    });
    let mut w = Worker {
        bus: Box::new(EmulatedBus::new(Vec::new())),
        axes,
        epoch: Instant::now(),
        shared,
    };
    let mut last = 0.3;
    let mut frames = Vec::new();
    w.forward_command(0.5, &mut last, &mut frames);
    assert!(frames.is_empty(), "within the timeout nothing is sent");
    w.forward_command(0.6, &mut last, &mut frames);
    for f in &frames {
        use newheel_can::Device as _;
        devs[0].on_frame(0.6, f, &mut Vec::new());
    }
    assert_eq!(devs[0].inputs().1, 0.0, "the drive was told to stop");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bus_thread_starts_both_axes_reads_commands_and_idles_on_drop() {
    let s = setup(Protocol::Odrive, FILE);
    let mut hw = open(&s, &WheelLimits::default(), Instant::now())
        .await
        .unwrap();
    let cmd = ActuatorCommand {
        drive_speed: 0.3,
        steer_target: Some(0.0),
        ..ActuatorCommand::default()
    };
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        hw.write(&cmd, 0.0);
        let r = hw.read(0.0);
        if (r.wheel_speed - 0.3).abs() < 0.01 {
            assert!(r.seq > 0 && !r.faults.drive && !r.faults.steer, "{r:?}");
            break;
        }
        assert!(Instant::now() < deadline, "never reached 0.3 m/s: {r:?}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    drop(hw);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_missing_axis_fails_start_up_naming_the_axis_and_node() {
    let axes = odrive_axes();
    // Only the drive answers.
    let bus = Box::new(EmulatedBus::new(vec![Box::new(OdriveDevice::new(0))]));
    let err = CanHardware::start(bus, axes, Instant::now(), Duration::from_millis(300))
        .await
        .unwrap_err()
        .to_string();
    assert!(err.contains("steer axis node 1: no heartbeat in"), "{err}");
    assert!(!err.contains("drive axis"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cia402_drives_start_and_follow_on_the_emulated_bus() {
    let text = FILE
        .replace("node_id = 0", "node_id = 2")
        .replace(
            "gear_ratio = 10.0",
            "gear_ratio = 10.0\ncounts_per_rev = 4096.0",
        )
        .replace(
            "gear_ratio = 50.0",
            "gear_ratio = 50.0\ncounts_per_rev = 4096.0",
        );
    let mut s = setup(Protocol::Cia402, &text);
    s.bus = BusSpec::Emulated(EmulatedKind::Cia402);
    let mut hw = open(&s, &WheelLimits::default(), Instant::now())
        .await
        .unwrap();
    let cmd = ActuatorCommand {
        drive_speed: 0.3,
        steer_target: Some(-3.25 * TAU / 50.0),
        ..ActuatorCommand::default()
    };
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        hw.write(&cmd, 0.0);
        let r = hw.read(0.0);
        if (r.wheel_speed - 0.3).abs() < 0.01 {
            break;
        }
        assert!(Instant::now() < deadline, "never reached 0.3 m/s: {r:?}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

#[test]
fn bus_specs_parse_with_a_default_bitrate_and_clear_errors() {
    assert_eq!(
        "slcan:/dev/ttyACM0".parse::<BusSpec>().unwrap(),
        BusSpec::Slcan {
            path: "/dev/ttyACM0".into(),
            bitrate: 1_000_000
        }
    );
    assert_eq!(
        "slcan:/dev/ttyACM0@500000".parse::<BusSpec>().unwrap(),
        BusSpec::Slcan {
            path: "/dev/ttyACM0".into(),
            bitrate: 500_000
        }
    );
    assert_eq!(
        "socketcan:can0".parse::<BusSpec>().unwrap(),
        BusSpec::SocketCan("can0".into())
    );
    assert!(
        "slcan:/dev/x@123"
            .parse::<BusSpec>()
            .unwrap_err()
            .contains("sets")
    );
    assert!("can0".parse::<BusSpec>().unwrap_err().contains("expected"));
    assert!("socketcan:".parse::<BusSpec>().is_err());
    assert_eq!(
        "slcan:/dev/ttyACM0@500000"
            .parse::<BusSpec>()
            .unwrap()
            .to_string(),
        "slcan:/dev/ttyACM0@500000"
    );
}

#[test]
fn an_idle_request_reaches_both_emulated_axes() {
    let mut axes = odrive_axes();
    let mut devs = emulated();
    start(&mut axes, &mut devs);
    run(&mut axes, &mut devs, 0.0, 0.1, None);
    let mut out = Vec::new();
    axes.idle(0.1, &mut out);
    for f in &out {
        use newheel_can::Device as _;
        for d in devs.iter_mut() {
            d.on_frame(0.1, f, &mut Vec::new());
        }
    }
    assert!(devs.iter().all(|d| d.axis_state() == axis_state::IDLE));
    assert_eq!(axes.states(), (&AxisState::Idle, &AxisState::Idle));
    let _ = OdriveAxis::new(OdriveConfig::new(0, OdriveMode::Velocity));
}
