//! The driver's commands, faults, feedback and frame handling, against
//! frames written by hand (CiA 301 v4.2, CiA 402-2).

use super::tests::{axis, emcy, frame, heartbeat, make_ready, sent, tpdo1, tpdo2};
use super::*;
use crate::{AxisDriver, AxisFault, AxisState, CanFrame, CanId, Handled};
#[test]
fn set_velocity_sends_controlword_target_and_torque_offset() {
    let mut config = Cia402Config::new(2, Cia402Mode::ProfileVelocity);
    config.rated_torque_nm = 0.5;
    let mut axis = Cia402Axis::new(config).unwrap();
    let t = make_ready(&mut axis, 0);
    let mut out = Vec::new();
    // 1.5 rev/s × 4096 = 6144 = 0x1800 increments/s; 0.25 / 0.5 N·m = 500 ‰.
    axis.set_velocity(t, 1.5, 0.25, &mut out);
    let expected = vec![(0x202, vec![0x0F, 0x00, 0x00, 0x18, 0x00, 0x00, 0xF4, 0x01])];
    assert_eq!(sent(&out), expected);
    out.clear();
    axis.set_velocity(t, -0.5, -0.01, &mut out);
    let v = (-2048i32).to_le_bytes();
    let tq = (-20i16).to_le_bytes();
    let expected = vec![(0x202, vec![0x0F, 0, v[0], v[1], v[2], v[3], tq[0], tq[1]])];
    assert_eq!(sent(&out), expected);
}

#[test]
fn set_velocity_saturates_instead_of_wrapping() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    let mut out = Vec::new();
    axis.set_velocity(t, 1e12, 1e9, &mut out);
    axis.set_velocity(t, -1e300, -1e300, &mut out);
    let max = i32::MAX.to_le_bytes();
    let min = i32::MIN.to_le_bytes();
    let tmax = i16::MAX.to_le_bytes();
    let tmin = i16::MIN.to_le_bytes();
    let expected = vec![
        (
            0x202,
            vec![0x0F, 0, max[0], max[1], max[2], max[3], tmax[0], tmax[1]],
        ),
        (
            0x202,
            vec![0x0F, 0, min[0], min[1], min[2], min[3], tmin[0], tmin[1]],
        ),
    ];
    assert_eq!(sent(&out), expected);
}

#[test]
fn non_finite_commands_send_nothing() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    let mut out = Vec::new();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        axis.set_velocity(t, bad, 0.0, &mut out);
        axis.set_velocity(t, 1.0, bad, &mut out);
    }
    let mut pos = self::axis(3, Cia402Mode::CyclicSyncPosition);
    let t = make_ready(&mut pos, 0);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        pos.set_position(t, bad, 0.0, &mut out);
        pos.set_position(t, 1.0, bad, &mut out);
    }
    assert!(out.is_empty());
}

#[test]
fn commands_before_ready_or_in_the_other_mode_send_nothing() {
    let mut out = Vec::new();
    let mut fresh = axis(2, Cia402Mode::ProfileVelocity);
    fresh.set_velocity(0.0, 1.0, 0.0, &mut out);
    let mut velocity = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut velocity, 0);
    velocity.set_position(t, 1.0, 0.0, &mut out);
    let mut position = axis(3, Cia402Mode::ProfilePosition);
    let t = make_ready(&mut position, 0);
    position.set_velocity(t, 1.0, 0.0, &mut out);
    assert!(out.is_empty());
}

#[test]
fn set_position_in_cyclic_sync_sends_velocity_offset_then_target() {
    let mut axis = axis(5, Cia402Mode::CyclicSyncPosition);
    let t = make_ready(&mut axis, 0);
    let mut out = Vec::new();
    // 2.5 rev = 10240 = 0x2800; 0.25 rev/s = 1024 = 0x400 increments/s.
    axis.set_position(t, 2.5, 0.25, &mut out);
    let expected = vec![
        (0x305, vec![0x00, 0x04, 0x00, 0x00]),
        (0x205, vec![0x0F, 0x00, 0x00, 0x28, 0x00, 0x00]),
    ];
    assert_eq!(sent(&out), expected);
}

#[test]
fn set_position_in_profile_position_pulses_new_set_point() {
    let mut axis = axis(5, Cia402Mode::ProfilePosition);
    let t = make_ready(&mut axis, 0);
    let mut out = Vec::new();
    axis.set_position(t, -1.0, 0.0, &mut out);
    let p = (-4096i32).to_le_bytes();
    // CiA 402-2 profile position: bit 5 change set immediately, the rising
    // edge of bit 4 new set-point takes the target.
    let expected = vec![
        (0x305, vec![0, 0, 0, 0]),
        (0x205, vec![0x2F, 0x00, p[0], p[1], p[2], p[3]]),
        (0x205, vec![0x3F, 0x00, p[0], p[1], p[2], p[3]]),
    ];
    assert_eq!(sent(&out), expected);
}

#[test]
fn idle_sends_disable_voltage_and_stays_idle_in_switch_on_disabled() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    let mut out = Vec::new();
    axis.idle(t, &mut out);
    assert_eq!(sent(&out), vec![(0x202, vec![0, 0, 0, 0, 0, 0, 0, 0])]);
    assert_eq!(axis.state(), &AxisState::Idle);
    axis.on_frame(t, &tpdo1(2, 0x0250, 0));
    axis.poll(t + 1.0, &mut out);
    assert_eq!(
        axis.state(),
        &AxisState::Idle,
        "no watchdog, no walk when idle"
    );
    assert_eq!(axis.waiting_for(t), None);
    axis.on_frame(t, &tpdo1(2, 0x0218, 0));
    assert!(matches!(
        axis.state(),
        AxisState::Fault(AxisFault::Error { .. })
    ));
}

#[test]
fn clear_faults_sends_0x00_then_0x80_then_walks_to_ready() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let mut t = make_ready(&mut axis, 0);
    axis.on_frame(t, &emcy(2, 0x2310));
    axis.on_frame(t, &tpdo1(2, 0x0218, 0));
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::Error { code: 0x2310 })
    );
    let mut out = Vec::new();
    axis.clear_faults(t, &mut out);
    let expected = vec![
        (0x202, vec![0x00, 0, 0, 0, 0, 0, 0, 0]),
        (0x202, vec![0x80, 0, 0, 0, 0, 0, 0, 0]),
    ];
    assert_eq!(sent(&out), expected);
    assert_eq!(axis.state(), &AxisState::Starting);
    out.clear();
    // The fault statusword still in flight: not a new fault.
    axis.on_frame(t, &tpdo1(2, 0x0218, 0));
    axis.poll(t + 0.01, &mut out);
    assert!(out.is_empty());
    assert_eq!(axis.state(), &AxisState::Starting);
    for (sw, cw) in [(0x0250u16, 0x06u8), (0x0231, 0x07), (0x0233, 0x0F)] {
        axis.on_frame(t, &heartbeat(2, 0x05));
        axis.on_frame(t, &tpdo1(2, sw, 0));
        t += 0.001;
        axis.poll(t, &mut out);
        assert_eq!(sent(&out), vec![(0x202, vec![cw, 0, 0, 0, 0, 0, 0, 0])]);
        out.clear();
    }
    axis.on_frame(t, &tpdo1(2, 0x0237, 0));
    assert_eq!(axis.state(), &AxisState::Ready);
}

#[test]
fn emcy_after_the_fault_statusword_fills_in_the_code() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    axis.on_frame(t, &tpdo1(2, 0x0208, 0));
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::Error { code: 0 })
    );
    assert_eq!(
        axis.waiting_for(t).as_deref(),
        Some("node 2: drive fault, no EMCY received (statusword 0x0208)")
    );
    axis.on_frame(t, &emcy(2, 0x7500));
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::Error { code: 0x7500 })
    );
    assert_eq!(
        axis.waiting_for(t).as_deref(),
        Some("node 2: drive fault, EMCY error code 0x7500 (statusword 0x0208)")
    );
}

#[test]
fn emcy_error_reset_clears_the_code() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    axis.on_frame(t, &emcy(2, 0x3210));
    assert_eq!(axis.emcy_code(), Some(0x3210));
    assert_eq!(axis.state(), &AxisState::Ready, "an EMCY alone is no fault");
    axis.on_frame(t, &emcy(2, 0x0000));
    assert_eq!(axis.emcy_code(), None);
}

#[test]
fn leaving_operation_enabled_unasked_is_left_closed_loop() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    axis.on_frame(t, &tpdo1(2, 0x0217, 0)); // quick stop active
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::LeftClosedLoop { state: 0x0217 })
    );
    assert_eq!(
        axis.waiting_for(t).as_deref(),
        Some("node 2: left operation enabled: statusword 0x0217 (quick stop active)")
    );
}

#[test]
fn heartbeat_leaving_operational_is_left_closed_loop() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    axis.on_frame(t, &heartbeat(2, 0x00)); // boot-up: it reset
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::LeftClosedLoop { state: 0x00 })
    );
    // clear_faults now starts over from the SDO downloads.
    let mut out = Vec::new();
    axis.clear_faults(t, &mut out);
    assert_eq!(out.len(), 3);
    assert_eq!(
        sent(&out[2..]),
        vec![(0x602, vec![0x2F, 0x60, 0x60, 0x00, 0x03, 0, 0, 0])]
    );
}

#[test]
fn feedback_converts_increments_and_per_mille() {
    let mut config = Cia402Config::new(2, Cia402Mode::ProfileVelocity);
    config.counts_per_rev = 1000.0;
    config.rated_current_a = 8.0;
    let mut axis = Cia402Axis::new(config).unwrap();
    let t = make_ready(&mut axis, 2500);
    axis.on_frame(t + 0.01, &tpdo2(2, -1500, 250));
    let fb = axis.feedback();
    assert_eq!(fb.position_rev, 2.5);
    assert_eq!(fb.velocity_rev_s, -1.5);
    assert_eq!(fb.current_a, 2.0);
    assert!((fb.at.unwrap() - (t - 0.001)).abs() < 1e-9);
    assert_eq!(fb.count, 4);
}

#[test]
fn position_feedback_is_continuous_across_the_i32_wrap() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, i32::MAX - 10);
    axis.on_frame(t, &tpdo1(2, 0x0237, i32::MIN + 9)); // 20 increments on
    let expected = (f64::from(i32::MAX) + 10.0) / DEFAULT_COUNTS_PER_REV;
    assert!((axis.feedback().position_rev - expected).abs() < 1e-9);
}

#[test]
fn wrong_dlc_on_our_cob_ids_is_malformed() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    for (id, len) in [
        (0x182, 5),
        (0x182, 8),
        (0x282, 4),
        (0x582, 7),
        (0x082, 2),
        (0x702, 0),
        (0x702, 2),
    ] {
        let data = vec![0u8; len];
        let handled = axis.on_frame(t, &frame(id, &data));
        assert!(
            matches!(handled, Handled::Malformed(_)),
            "0x{id:03X} with {len} bytes: {handled:?}"
        );
    }
    assert_eq!(axis.state(), &AxisState::Ready);
}

#[test]
fn other_nodes_and_other_protocols_are_not_ours() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    let others = [
        tpdo1(3, 0x0208, 0),
        heartbeat(3, 0x00),
        emcy(1, 0x2310),
        frame(0x583, &[0x80, 0x60, 0x60, 0, 0, 0, 0, 0]),
        frame(0x000, &[0x81, 0x00]),                      // NMT
        frame(0x080, &[]),                                // SYNC
        frame(0x202, &[0; 8]),                            // our own RPDO1
        frame(0x602, &[0x2F, 0x60, 0x60, 0, 3, 0, 0, 0]), // our own SDO request
        frame(0x382, &[0; 8]),                            // TPDO3, not mapped by us
        CanFrame::remote(CanId::standard(0x182).unwrap(), 6).unwrap(),
        CanFrame::data(CanId::extended(0x182).unwrap(), &[0; 6]).unwrap(),
    ];
    for other in others {
        assert_eq!(axis.on_frame(t, &other), Handled::NotOurs, "{other}");
    }
    assert_eq!(axis.state(), &AxisState::Ready);
}

#[test]
fn tpdos_during_configuring_are_ignored() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    assert_eq!(axis.on_frame(0.001, &tpdo1(2, 0x0208, 77)), Handled::Taken);
    assert_eq!(axis.statusword(), None);
    assert_eq!(axis.feedback().count, 0);
    assert_eq!(axis.state(), &AxisState::Starting);
}

#[test]
fn validate_names_the_field_at_fault() {
    let base = Cia402Config::new(2, Cia402Mode::ProfileVelocity);
    assert_eq!(base.validate(), Ok(()));
    type Change = fn(&mut Cia402Config);
    let cases: Vec<(&str, Change)> = vec![
        ("node_id", |c| c.node_id = 0),
        ("node_id", |c| c.node_id = 128),
        ("counts_per_rev", |c| c.counts_per_rev = 0.0),
        ("rated_torque_nm", |c| c.rated_torque_nm = f64::NAN),
        ("rated_current_a", |c| c.rated_current_a = -1.0),
        ("heartbeat_timeout_s", |c| {
            c.heartbeat_timeout_s = f64::INFINITY
        }),
        ("heartbeat_timeout_s", |c| c.heartbeat_timeout_s = 0.1),
        ("startup_timeout_s", |c| c.startup_timeout_s = 0.0),
        ("sdo_timeout_s", |c| c.sdo_timeout_s = -0.1),
        ("heartbeat_period_ms", |c| c.heartbeat_period_ms = 0),
        ("tpdo_period_ms", |c| c.tpdo_period_ms = 0),
    ];
    for (field, change) in cases {
        let mut config = base.clone();
        change(&mut config);
        let err = config.validate().unwrap_err();
        assert_eq!(err.field(), field);
        assert!(err.to_string().contains(field), "{err}");
        let again = Cia402Axis::new(config).unwrap_err();
        assert_eq!(again.to_string(), err.to_string());
    }
}

#[test]
fn mode_deserializes_by_name_and_codes_match_cia402() {
    use serde::Deserialize;
    use serde::de::IntoDeserializer;
    use serde::de::value::{Error, StrDeserializer};
    for (name, code) in [
        ("ProfileVelocity", 3),
        ("CyclicSyncPosition", 8),
        ("ProfilePosition", 1),
    ] {
        let de: StrDeserializer<Error> = name.into_deserializer();
        let mode = Cia402Mode::deserialize(de).unwrap();
        assert_eq!(mode.code(), code);
        assert_eq!(Cia402Mode::from_code(code), Some(mode));
    }
}

#[test]
fn drive_state_decodes_the_p402_masks() {
    let cases = [
        (0x0000, DriveState::NotReadyToSwitchOn),
        (0x0250, DriveState::SwitchOnDisabled),
        (0x0231, DriveState::ReadyToSwitchOn),
        (0x0233, DriveState::SwitchedOn),
        (0x0237, DriveState::OperationEnabled),
        (0x1637, DriveState::OperationEnabled),
        (0x0217, DriveState::QuickStopActive),
        (0x021F, DriveState::FaultReactionActive),
        (0x0218, DriveState::Fault),
        (0x0208, DriveState::Fault),
        (0x0001, DriveState::Unknown),
    ];
    for (sw, state) in cases {
        assert_eq!(DriveState::from_statusword(sw), state, "0x{sw:04X}");
        if state != DriveState::Unknown {
            let bits = state.statusword_bits();
            assert_eq!(DriveState::from_statusword(bits), state);
        }
    }
}

#[test]
fn clear_faults_while_ready_sends_nothing() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let t = make_ready(&mut axis, 0);
    let mut out = Vec::new();
    axis.clear_faults(t, &mut out);
    assert!(out.is_empty());
    assert_eq!(axis.state(), &AxisState::Ready);
}

#[test]
fn poll_with_a_non_finite_time_does_nothing() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    out.clear();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        axis.poll(bad, &mut out);
    }
    assert!(out.is_empty());
    assert_eq!(axis.state(), &AxisState::Starting);
}
