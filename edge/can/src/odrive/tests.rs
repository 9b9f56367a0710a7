use super::*;
use crate::axis::Device;
use crate::emu::odrive::OdriveDevice;

fn bytes(f: &CanFrame) -> (u32, Vec<u8>) {
    (f.id().raw(), f.bytes().to_vec())
}

// ODrive "CAN Protocol" (firmware 0.6), "Messages": the id is
// `node_id << 5 | cmd_id`; Set_Controller_Mode (0x0B) carries
// Control_Mode u32 then Input_Mode u32; Set_Axis_State (0x07) carries
// Axis_Requested_State u32; all little-endian.
#[test]
fn start_up_sends_controller_mode_then_closed_loop_as_the_protocol_lays_out() {
    let mut axis = OdriveAxis::new(OdriveConfig::new(3, OdriveMode::Position));
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    assert_eq!(
        out.iter().map(bytes).collect::<Vec<_>>(),
        vec![
            (3 << 5 | 0x0B, vec![3, 0, 0, 0, 1, 0, 0, 0]),
            (3 << 5 | 0x07, vec![8, 0, 0, 0]),
        ]
    );
    let mut drive = OdriveAxis::new(OdriveConfig::new(0, OdriveMode::Velocity));
    out.clear();
    drive.start(0.0, &mut out);
    assert_eq!(bytes(&out[0]), (0x00B, vec![2, 0, 0, 0, 1, 0, 0, 0]));
}

// "Set_Input_Vel" 0x0D: Input_Vel f32 rev/s, Input_Torque_FF f32 N·m.
// "Set_Input_Pos" 0x0C: Input_Pos f32 rev, Vel_FF i16 (factor 0.001 rev/s),
// Torque_FF i16 (factor 0.001 N·m).
#[test]
fn setpoints_are_encoded_with_the_documented_scales() {
    let mut drive = ready(OdriveConfig::new(1, OdriveMode::Velocity));
    let mut out = Vec::new();
    drive.set_velocity(1.0, 2.5, -0.5, &mut out);
    let mut want = 2.5f32.to_le_bytes().to_vec();
    want.extend((-0.5f32).to_le_bytes());
    assert_eq!(bytes(&out[0]), (1 << 5 | 0x0D, want));

    let mut steer = ready(OdriveConfig::new(2, OdriveMode::Position));
    out.clear();
    steer.set_position(1.0, -1.25, 0.1234, &mut out);
    let mut want = (-1.25f32).to_le_bytes().to_vec();
    want.extend(123i16.to_le_bytes());
    want.extend(0i16.to_le_bytes());
    assert_eq!(bytes(&out[0]), (2 << 5 | 0x0C, want));
    // Saturated, not wrapped: 40 rev/s is beyond i16 × 0.001.
    out.clear();
    steer.set_position(1.0, 0.0, 40.0, &mut out);
    assert_eq!(&out[0].bytes()[4..6], &i16::MAX.to_le_bytes());
    // Non-finite sends nothing.
    out.clear();
    steer.set_position(1.0, f64::NAN, 0.0, &mut out);
    drive.set_velocity(1.0, f64::INFINITY, 0.0, &mut out);
    assert!(out.is_empty());
}

fn heartbeat(node: u8, error: u32, state: u8) -> CanFrame {
    let mut b = [0u8; 8];
    b[..4].copy_from_slice(&error.to_le_bytes());
    b[4] = state;
    CanFrame::new(arbitration_id(node, cmd::HEARTBEAT), b)
}

fn ready(cfg: OdriveConfig) -> OdriveAxis {
    let mut axis = OdriveAxis::new(cfg);
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    assert_eq!(
        axis.on_frame(0.01, &heartbeat(cfg.node_id, 0, 8)),
        Handled::Taken
    );
    assert_eq!(axis.state(), &AxisState::Ready);
    axis
}

// "Heartbeat" 0x01: Axis_Error u32, Axis_State u8, Procedure_Result u8,
// Trajectory_Done_Flag u8.
#[test]
fn heartbeats_make_the_axis_ready_and_then_report_its_faults() {
    let mut axis = OdriveAxis::new(OdriveConfig::new(4, OdriveMode::Velocity));
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    assert_eq!(
        axis.waiting_for(1.0).unwrap(),
        "node 4: no heartbeat in 1.0 s"
    );
    axis.on_frame(0.05, &heartbeat(4, 0, 1));
    assert_eq!(axis.state(), &AxisState::Starting);
    assert!(axis.waiting_for(0.05).unwrap().contains("axis state 1"));
    // Retried every 0.5 s while idle.
    out.clear();
    axis.poll(0.2, &mut out);
    assert!(out.is_empty());
    axis.poll(0.5, &mut out);
    assert_eq!(out.len(), 2);
    axis.on_frame(0.55, &heartbeat(4, 0, 8));
    assert_eq!(axis.state(), &AxisState::Ready);
    assert!(axis.waiting_for(0.55).is_none());
    // Leaving closed loop unasked is a fault, and it stays.
    axis.on_frame(0.65, &heartbeat(4, 0, 1));
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::LeftClosedLoop { state: 1 })
    );
    axis.on_frame(0.75, &heartbeat(4, 0, 8));
    assert!(matches!(axis.state(), AxisState::Fault(_)));
    // An axis error.
    let mut axis = ready(OdriveConfig::new(4, OdriveMode::Velocity));
    axis.on_frame(0.1, &heartbeat(4, 0x40, 8));
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::Error { code: 0x40 })
    );
}

#[test]
fn a_missing_heartbeat_is_a_fault_after_the_timeout() {
    let mut axis = ready(OdriveConfig::new(5, OdriveMode::Velocity));
    let mut out = Vec::new();
    axis.poll(0.3, &mut out);
    assert_eq!(axis.state(), &AxisState::Ready);
    axis.poll(0.32, &mut out);
    let AxisState::Fault(AxisFault::Silent { for_s }) = axis.state() else {
        panic!("{:?}", axis.state())
    };
    assert!((for_s - 0.31).abs() < 1e-9);
}

#[test]
fn other_nodes_and_malformed_frames_are_told_apart() {
    let mut axis = ready(OdriveConfig::new(6, OdriveMode::Velocity));
    assert_eq!(axis.on_frame(0.1, &heartbeat(7, 0x1, 1)), Handled::NotOurs);
    assert_eq!(axis.state(), &AxisState::Ready);
    let short = CanFrame::data(arbitration_id(6, cmd::GET_ENCODER_ESTIMATES), &[0; 4]).unwrap();
    assert!(matches!(axis.on_frame(0.1, &short), Handled::Malformed(_)));
    let nan = CanFrame::new(arbitration_id(6, cmd::GET_ENCODER_ESTIMATES), {
        let mut b = [0u8; 8];
        b[..4].copy_from_slice(&f32::NAN.to_le_bytes());
        b
    });
    assert!(matches!(axis.on_frame(0.1, &nan), Handled::Malformed(_)));
    assert_eq!(axis.feedback().count, 0);
    let ext = CanFrame::data(CanId::Extended(6 << 5 | 1), &[0; 8]).unwrap();
    assert_eq!(axis.on_frame(0.1, &ext), Handled::NotOurs);
    let unknown = CanFrame::data(arbitration_id(6, 0x1F), &[0; 8]).unwrap();
    assert_eq!(axis.on_frame(0.1, &unknown), Handled::NotOurs);
}

/// Runs `axis` against `dev` on a loopback bus for `until` s in 1 ms steps,
/// calling `each(t, axis, out)` every step for commands.
fn run(
    axis: &mut OdriveAxis,
    dev: &mut OdriveDevice,
    from: f64,
    until: f64,
    each: &mut dyn FnMut(f64, &mut OdriveAxis, &mut Vec<CanFrame>),
) {
    let mut to_dev = Vec::new();
    let mut to_host = Vec::new();
    let steps = ((until - from) / 1e-3).round() as usize;
    for k in 0..=steps {
        let t = from + k as f64 * 1e-3;
        axis.poll(t, &mut to_dev);
        each(t, axis, &mut to_dev);
        for f in to_dev.drain(..) {
            dev.on_frame(t, &f, &mut to_host);
        }
        dev.step(t, &mut to_host);
        for f in to_host.drain(..) {
            axis.on_frame(t, &f);
        }
    }
}

#[test]
fn against_the_emulator_velocity_position_error_and_recovery() {
    let mut drive = OdriveAxis::new(OdriveConfig::new(0, OdriveMode::Velocity));
    let mut dev = OdriveDevice::new(0);
    let mut out = Vec::new();
    drive.start(0.0, &mut out);
    for f in out.drain(..) {
        dev.on_frame(0.0, &f, &mut Vec::new());
    }
    run(&mut drive, &mut dev, 0.0, 0.2, &mut |_, _, _| {});
    assert_eq!(drive.state(), &AxisState::Ready);
    assert_eq!(
        dev.modes(),
        (control_mode::VELOCITY, INPUT_MODE_PASSTHROUGH)
    );
    run(&mut drive, &mut dev, 0.2, 0.5, &mut |t, a, out| {
        a.set_velocity(t, 4.0, 0.2, out)
    });
    let fb = drive.feedback();
    assert!((fb.velocity_rev_s - 4.0).abs() < 0.05, "{fb:?}");
    assert!(
        (fb.current_a - 0.2 / crate::emu::odrive::TORQUE_CONSTANT_NM_PER_A).abs() < 1e-3,
        "{fb:?}"
    );
    assert_eq!(dev.inputs().3, 0.2f32 as f64);
    // An injected axis error becomes a fault; clearing recovers.
    dev.inject_error(0x800);
    run(&mut drive, &mut dev, 0.5, 0.7, &mut |_, _, _| {});
    assert_eq!(
        drive.state(),
        &AxisState::Fault(AxisFault::Error { code: 0x800 })
    );
    let mut out = Vec::new();
    drive.clear_faults(0.7, &mut out);
    for f in out.drain(..) {
        dev.on_frame(0.7, &f, &mut Vec::new());
    }
    run(&mut drive, &mut dev, 0.7, 0.9, &mut |_, _, _| {});
    assert_eq!(drive.state(), &AxisState::Ready);
    // Silence.
    dev.set_silent(true);
    run(&mut drive, &mut dev, 0.9, 1.3, &mut |_, _, _| {});
    assert!(matches!(
        drive.state(),
        AxisState::Fault(AxisFault::Silent { .. })
    ));
    // Idle.
    let mut out = Vec::new();
    drive.idle(1.3, &mut out);
    dev.set_silent(false);
    for f in out.drain(..) {
        dev.on_frame(1.3, &f, &mut Vec::new());
    }
    assert_eq!(dev.axis_state(), axis_state::IDLE);
    assert_eq!(drive.state(), &AxisState::Idle);

    let mut steer = OdriveAxis::new(OdriveConfig::new(1, OdriveMode::Position));
    let mut dev = OdriveDevice::new(1);
    dev.set_position(0.5);
    steer.start(0.0, &mut out);
    for f in out.drain(..) {
        dev.on_frame(0.0, &f, &mut Vec::new());
    }
    run(&mut steer, &mut dev, 0.0, 0.5, &mut |t, a, out| {
        a.set_position(t, 2.0, 0.0, out)
    });
    assert!(
        (steer.feedback().position_rev - 2.0).abs() < 1e-3,
        "{:?}",
        steer.feedback()
    );
}

proptest::proptest! {
    #[test]
    fn arbitrary_frames_never_panic_the_driver_or_the_emulator(
        raw in 0u16..0x800, data in proptest::collection::vec(proptest::num::u8::ANY, 0..=8), remote in proptest::bool::ANY,
    ) {
        let id = CanId::Standard(raw);
        let f = if remote { CanFrame::remote(id, data.len()).unwrap() } else { CanFrame::data(id, &data).unwrap() };
        let mut axis = ready(OdriveConfig::new((raw >> 5) as u8 & 63, OdriveMode::Velocity));
        let _ = axis.on_frame(0.1, &f);
        let mut dev = OdriveDevice::new((raw >> 5) as u8);
        let mut out = Vec::new();
        dev.on_frame(0.1, &f, &mut out);
        dev.step(0.2, &mut out);
        let fb = axis.feedback();
        proptest::prop_assert!(fb.position_rev.is_finite() && fb.velocity_rev_s.is_finite());
    }
}
