//! The driver against frames written by hand from CiA 301 v4.2 and CiA
//! 402-2 (IEC 61800-7-201): exact bytes of every frame it sends.

use super::*;
use crate::{AxisDriver, AxisFault, AxisState, CanFrame, CanId, Handled};

pub(super) fn frame(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::data(CanId::standard(id).unwrap(), data).unwrap()
}

pub(super) fn id_of(frame: &CanFrame) -> u16 {
    u16::try_from(frame.id().raw()).unwrap()
}

pub(super) fn sent(out: &[CanFrame]) -> Vec<(u16, Vec<u8>)> {
    out.iter().map(|f| (id_of(f), f.bytes().to_vec())).collect()
}

/// CiA 301 §7.2.4.3.3 SDO download initiate response: scs 3 (0x60), the
/// multiplexer echoed, 4 reserved bytes.
pub(super) fn download_ok(node: u8, request: &CanFrame) -> CanFrame {
    let b = request.bytes();
    frame(
        0x580 + u16::from(node),
        &[0x60, b[1], b[2], b[3], 0, 0, 0, 0],
    )
}

/// CiA 301 §7.2.4.3.17 SDO abort transfer: cs 0x80, multiplexer, abort code.
pub(super) fn abort(node: u8, request: &CanFrame, code: u32) -> CanFrame {
    let b = request.bytes();
    let c = code.to_le_bytes();
    let data = [0x80, b[1], b[2], b[3], c[0], c[1], c[2], c[3]];
    frame(0x580 + u16::from(node), &data)
}

/// TPDO1 as the start-up maps it: statusword (u16) + position actual (i32).
pub(super) fn tpdo1(node: u8, sw: u16, position: i32) -> CanFrame {
    let s = sw.to_le_bytes();
    let p = position.to_le_bytes();
    frame(
        0x180 + u16::from(node),
        &[s[0], s[1], p[0], p[1], p[2], p[3]],
    )
}

/// TPDO2: velocity actual (i32) + current actual (i16).
pub(super) fn tpdo2(node: u8, velocity: i32, current: i16) -> CanFrame {
    let v = velocity.to_le_bytes();
    let c = current.to_le_bytes();
    frame(
        0x280 + u16::from(node),
        &[v[0], v[1], v[2], v[3], c[0], c[1]],
    )
}

/// CiA 301 §7.2.8.3.2.2 heartbeat: 1 byte, the NMT state.
pub(super) fn heartbeat(node: u8, state: u8) -> CanFrame {
    frame(0x700 + u16::from(node), &[state])
}

/// CiA 301 §7.2.7.3.1 EMCY write: error code (u16), error register, 5
/// manufacturer bytes.
pub(super) fn emcy(node: u8, code: u16) -> CanFrame {
    let c = code.to_le_bytes();
    frame(0x080 + u16::from(node), &[c[0], c[1], 0x01, 0, 0, 0, 0, 0])
}

pub(super) fn axis(node: u8, mode: Cia402Mode) -> Cia402Axis {
    Cia402Axis::new(Cia402Config::new(node, mode)).unwrap()
}

/// Starts `axis` at t = 0 and acknowledges every SDO download, polling 1 ms
/// apart; returns every frame sent and the time reached.
pub(super) fn configure(axis: &mut Cia402Axis) -> (Vec<CanFrame>, f64) {
    let node = axis.node();
    let mut all = Vec::new();
    let mut out = Vec::new();
    let mut t = 0.0;
    axis.start(t, &mut out);
    while let Some(last) = out.last().copied() {
        all.append(&mut out);
        if id_of(&last) != 0x600 + u16::from(node) {
            break;
        }
        assert_eq!(axis.on_frame(t, &download_ok(node, &last)), Handled::Taken);
        t += 0.001;
        axis.poll(t, &mut out);
    }
    (all, t)
}

/// Configures and walks `axis` to operation enabled with a position actual of
/// `position`; returns the time reached.
pub(super) fn make_ready(axis: &mut Cia402Axis, position: i32) -> f64 {
    let (_, mut t) = configure(axis);
    let node = axis.node();
    let mut out = Vec::new();
    axis.on_frame(t, &heartbeat(node, 0x05));
    for sw in [0x0250, 0x0231, 0x0233, 0x0237] {
        axis.on_frame(t, &tpdo1(node, sw, position));
        t += 0.001;
        axis.poll(t, &mut out);
    }
    assert_eq!(axis.state(), &AxisState::Ready);
    t
}

#[test]
fn startup_sequence_in_profile_velocity_matches_the_cia301_bytes() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let (frames, _) = configure(&mut axis);
    // CiA 301 §7.2.4.3.3 expedited download: 0x2F = 1 byte, 0x2B = 2 bytes,
    // 0x23 = 4 bytes; index little-endian, sub-index, data little-endian.
    // PDO parameters: §7.5.2.35 (1400h), §7.5.2.36 (1600h), §7.5.2.37
    // (1800h), §7.5.2.38 (1A00h); the remapping procedure §7.4.8.
    let expected: Vec<(u16, Vec<u8>)> = vec![
        (0x602, vec![0x2F, 0x60, 0x60, 0x00, 0x03, 0, 0, 0]), // 6060h = 3 profile velocity
        (0x602, vec![0x23, 0x00, 0x14, 0x01, 0x02, 0x02, 0x00, 0x80]), // RPDO1 invalid
        (0x602, vec![0x2F, 0x00, 0x14, 0x02, 0xFF, 0, 0, 0]), // event-driven
        (0x602, vec![0x2F, 0x00, 0x16, 0x00, 0x00, 0, 0, 0]), // mapping off
        (0x602, vec![0x23, 0x00, 0x16, 0x01, 0x10, 0x00, 0x40, 0x60]), // 6040h, 16 bits
        (0x602, vec![0x23, 0x00, 0x16, 0x02, 0x20, 0x00, 0xFF, 0x60]), // 60FFh, 32 bits
        (0x602, vec![0x23, 0x00, 0x16, 0x03, 0x10, 0x00, 0xB2, 0x60]), // 60B2h, 16 bits
        (0x602, vec![0x2F, 0x00, 0x16, 0x00, 0x03, 0, 0, 0]), // 3 entries
        (0x602, vec![0x23, 0x00, 0x14, 0x01, 0x02, 0x02, 0x00, 0x00]), // valid on 0x202
        (0x602, vec![0x23, 0x00, 0x18, 0x01, 0x82, 0x01, 0x00, 0x80]), // TPDO1 invalid
        (0x602, vec![0x2F, 0x00, 0x18, 0x02, 0xFF, 0, 0, 0]), // event-driven
        (0x602, vec![0x2B, 0x00, 0x18, 0x05, 0x0A, 0x00, 0, 0]), // event timer 10 ms
        (0x602, vec![0x2F, 0x00, 0x1A, 0x00, 0x00, 0, 0, 0]),
        (0x602, vec![0x23, 0x00, 0x1A, 0x01, 0x10, 0x00, 0x41, 0x60]), // 6041h
        (0x602, vec![0x23, 0x00, 0x1A, 0x02, 0x20, 0x00, 0x64, 0x60]), // 6064h
        (0x602, vec![0x2F, 0x00, 0x1A, 0x00, 0x02, 0, 0, 0]),
        (0x602, vec![0x23, 0x00, 0x18, 0x01, 0x82, 0x01, 0x00, 0x00]), // valid on 0x182
        (0x602, vec![0x23, 0x01, 0x18, 0x01, 0x82, 0x02, 0x00, 0x80]), // TPDO2 invalid
        (0x602, vec![0x2F, 0x01, 0x18, 0x02, 0xFF, 0, 0, 0]),
        (0x602, vec![0x2B, 0x01, 0x18, 0x05, 0x0A, 0x00, 0, 0]),
        (0x602, vec![0x2F, 0x01, 0x1A, 0x00, 0x00, 0, 0, 0]),
        (0x602, vec![0x23, 0x01, 0x1A, 0x01, 0x20, 0x00, 0x6C, 0x60]), // 606Ch
        (0x602, vec![0x23, 0x01, 0x1A, 0x02, 0x10, 0x00, 0x78, 0x60]), // 6078h
        (0x602, vec![0x2F, 0x01, 0x1A, 0x00, 0x02, 0, 0, 0]),
        (0x602, vec![0x23, 0x01, 0x18, 0x01, 0x82, 0x02, 0x00, 0x00]), // valid on 0x282
        (0x602, vec![0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0]),       // 1017h = 100 ms
        (0x000, vec![0x01, 0x02]), // §7.2.8.3.1.1 start remote node 2
    ];
    assert_eq!(sent(&frames), expected);
}

#[test]
fn startup_sequence_in_cyclic_sync_position_maps_rpdo2_and_holds_position() {
    let mut axis = axis(5, Cia402Mode::CyclicSyncPosition);
    let (frames, mut t) = configure(&mut axis);
    let expected_head: Vec<(u16, Vec<u8>)> = vec![
        (0x605, vec![0x2F, 0x60, 0x60, 0x00, 0x08, 0, 0, 0]), // 6060h = 8 CSP
        (0x605, vec![0x23, 0x00, 0x14, 0x01, 0x05, 0x02, 0x00, 0x80]),
        (0x605, vec![0x2F, 0x00, 0x14, 0x02, 0xFF, 0, 0, 0]),
        (0x605, vec![0x2F, 0x00, 0x16, 0x00, 0x00, 0, 0, 0]),
        (0x605, vec![0x23, 0x00, 0x16, 0x01, 0x10, 0x00, 0x40, 0x60]), // 6040h
        (0x605, vec![0x23, 0x00, 0x16, 0x02, 0x20, 0x00, 0x7A, 0x60]), // 607Ah
        (0x605, vec![0x2F, 0x00, 0x16, 0x00, 0x02, 0, 0, 0]),
        (0x605, vec![0x23, 0x00, 0x14, 0x01, 0x05, 0x02, 0x00, 0x00]), // 0x205
        (0x605, vec![0x23, 0x01, 0x14, 0x01, 0x05, 0x03, 0x00, 0x80]), // RPDO2 invalid
        (0x605, vec![0x2F, 0x01, 0x14, 0x02, 0xFF, 0, 0, 0]),
        (0x605, vec![0x2F, 0x01, 0x16, 0x00, 0x00, 0, 0, 0]),
        (0x605, vec![0x23, 0x01, 0x16, 0x01, 0x20, 0x00, 0xB1, 0x60]), // 60B1h
        (0x605, vec![0x2F, 0x01, 0x16, 0x00, 0x01, 0, 0, 0]),
        (0x605, vec![0x23, 0x01, 0x14, 0x01, 0x05, 0x03, 0x00, 0x00]), // 0x305
        (0x605, vec![0x23, 0x00, 0x18, 0x01, 0x85, 0x01, 0x00, 0x80]), // TPDO1 invalid
    ];
    let got = sent(&frames);
    assert_eq!(got[..expected_head.len()], expected_head[..]);
    assert_eq!(got.len(), 15 + 7 + 8 + 1 + 1);
    assert_eq!(got[got.len() - 1], (0x000, vec![0x01, 0x05]));

    // CiA 402-2 PDS state machine, driven by RPDO1; in the position modes
    // RPDO2 (velocity offset 0) goes first and the target holds the
    // position actual (1000 = 0x3E8).
    let mut out = Vec::new();
    let walk = [
        (0x0250, 0x06), // switch on disabled → shutdown (transition 2)
        (0x0231, 0x07), // ready to switch on → switch on (3)
        (0x0233, 0x0F), // switched on → enable operation (4)
    ];
    for (sw, cw) in walk {
        axis.on_frame(t, &tpdo1(5, sw, 1000));
        t += 0.001;
        axis.poll(t, &mut out);
        let expected = vec![
            (0x305, vec![0, 0, 0, 0]),
            (0x205, vec![cw, 0x00, 0xE8, 0x03, 0x00, 0x00]),
        ];
        assert_eq!(sent(&out), expected, "after statusword 0x{sw:04X}");
        out.clear();
    }
    axis.on_frame(t, &tpdo1(5, 0x0237, 1000));
    assert_eq!(axis.state(), &AxisState::Ready);
}

#[test]
fn controlword_walk_sends_shutdown_switch_on_enable_operation_once_per_state() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let (_, mut t) = configure(&mut axis);
    let mut out = Vec::new();
    // No statusword yet: nothing to answer.
    axis.poll(t, &mut out);
    assert!(out.is_empty());
    for (sw, cw) in [(0x0250u16, 0x06u8), (0x0231, 0x07), (0x0233, 0x0F)] {
        axis.on_frame(t, &tpdo1(2, sw, 0));
        t += 0.001;
        axis.poll(t, &mut out);
        assert_eq!(sent(&out), vec![(0x202, vec![cw, 0, 0, 0, 0, 0, 0, 0])]);
        out.clear();
        // The same statusword again within the retry time: no repetition.
        axis.on_frame(t, &tpdo1(2, sw, 0));
        axis.poll(t + 0.01, &mut out);
        assert!(out.is_empty());
    }
    // Still switched on after COMMAND_RETRY_S: enable operation again.
    axis.poll(t + 0.2, &mut out);
    assert_eq!(sent(&out), vec![(0x202, vec![0x0F, 0, 0, 0, 0, 0, 0, 0])]);
    axis.on_frame(t, &tpdo1(2, 0x0237, 0));
    assert_eq!(axis.state(), &AxisState::Ready);
    assert_eq!(axis.waiting_for(t), None);
}

#[test]
fn sdo_abort_faults_with_the_abort_code_and_names_the_object() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    let reply = abort(2, &out[0], 0x0609_0011);
    assert_eq!(axis.on_frame(0.001, &reply), Handled::Taken);
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::Error { code: 0x0609_0011 })
    );
    assert_eq!(
        axis.waiting_for(0.001).as_deref(),
        Some("node 2: SDO 0x6060 aborted (0x06090011)")
    );
    out.clear();
    axis.poll(0.5, &mut out);
    assert!(out.is_empty(), "a failed start-up sends nothing more");
}

#[test]
fn unanswered_sdo_is_sent_again_after_the_sdo_timeout() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    let first = out[0];
    out.clear();
    axis.poll(0.05, &mut out);
    assert!(out.is_empty());
    assert_eq!(
        axis.waiting_for(0.05).as_deref(),
        Some("node 2: configuring, SDO download 0x6060 (1 of 26)")
    );
    axis.poll(0.1, &mut out);
    assert_eq!(out, vec![first]);
    assert_eq!(
        axis.waiting_for(0.12).as_deref(),
        Some("node 2: no reply to SDO download 0x6060 in 0.1 s")
    );
}

#[test]
fn sdo_reply_for_another_object_does_not_advance() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    let other = frame(0x582, &[0x60, 0x00, 0x14, 0x01, 0, 0, 0, 0]);
    assert_eq!(axis.on_frame(0.001, &other), Handled::Taken);
    out.clear();
    axis.poll(0.002, &mut out);
    assert!(out.is_empty(), "still waiting for the 0x6060 reply");
}

#[test]
fn sdo_reply_with_an_unknown_command_is_malformed() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    let odd = frame(0x582, &[0x20, 0x60, 0x60, 0x00, 0, 0, 0, 0]);
    assert!(matches!(axis.on_frame(0.001, &odd), Handled::Malformed(_)));
    assert_eq!(axis.state(), &AxisState::Starting);
}

#[test]
fn heartbeat_watchdog_arms_when_0x1017_is_acknowledged() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let (_, t) = configure(&mut axis);
    let mut out = Vec::new();
    axis.poll(t + 0.2, &mut out);
    assert_eq!(axis.state(), &AxisState::Starting);
    assert_eq!(
        axis.waiting_for(t + 0.2).as_deref(),
        Some("node 2: no heartbeat in 0.2 s")
    );
    axis.on_frame(t + 0.25, &heartbeat(2, 0x7F));
    assert_eq!(
        axis.waiting_for(t + 0.25).as_deref(),
        Some("node 2: NMT state 0x7F (pre-operational), not yet operational")
    );
    axis.poll(t + 0.5, &mut out);
    assert_eq!(axis.state(), &AxisState::Starting, "0.25 s since the last");
    axis.poll(t + 0.6, &mut out);
    let AxisState::Fault(AxisFault::Silent { for_s }) = axis.state() else {
        panic!("expected silent, got {:?}", axis.state());
    };
    assert!((for_s - 0.35).abs() < 1e-9);
}

#[test]
fn startup_times_out_in_the_statusword_it_is_stuck_in() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let (_, t) = configure(&mut axis);
    let mut out = Vec::new();
    let mut now = t;
    while now < 5.5 {
        axis.on_frame(now, &heartbeat(2, 0x05));
        axis.on_frame(now, &tpdo1(2, 0x0250, 0));
        axis.poll(now, &mut out);
        now += 0.05;
    }
    assert_eq!(
        axis.state(),
        &AxisState::Fault(AxisFault::LeftClosedLoop { state: 0x0250 })
    );
    let why = axis.waiting_for(now).unwrap();
    assert!(why.starts_with(
        "node 2: statusword 0x0250 (switch on disabled), not operation enabled after"
    ));
}

#[test]
fn startup_without_any_reply_is_silent_after_the_startup_timeout() {
    let mut axis = axis(2, Cia402Mode::ProfileVelocity);
    let mut out = Vec::new();
    axis.start(0.0, &mut out);
    for ms in 1..=5100 {
        axis.poll(f64::from(ms) / 1000.0, &mut out);
    }
    assert!(matches!(
        axis.state(),
        AxisState::Fault(AxisFault::Silent { .. })
    ));
    assert!(
        out.iter().all(|f| f == &out[0]),
        "only the first SDO, again"
    );
}
