//! The emulated drive on its own: SDO server, PDO rules, NMT, state machine.

use super::*;
use crate::cia402::mapping_entry;

fn frame(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::data(CanId::standard(id).unwrap(), data).unwrap()
}

/// A booted device on node 1 (boot-up message taken).
fn device() -> Cia402Device {
    let mut device = Cia402Device::new(1);
    let mut out = Vec::new();
    device.step(0.0, &mut out);
    assert_eq!(out, vec![frame(0x701, &[0x00])], "boot-up message");
    device
}

/// Sends one SDO request, returns the 8 reply bytes.
fn sdo(device: &mut Cia402Device, request: [u8; 8]) -> [u8; 8] {
    let mut out = Vec::new();
    device.on_frame(0.0, &frame(0x601, &request), &mut out);
    let replies: Vec<_> = out.iter().filter(|f| f.id().raw() == 0x581).collect();
    assert_eq!(replies.len(), 1, "{out:?}");
    replies[0].bytes().try_into().unwrap()
}

fn download(device: &mut Cia402Device, index: u16, sub: u8, value: u32, size: u8) -> [u8; 8] {
    let command = match size {
        1 => 0x2F,
        2 => 0x2B,
        _ => 0x23,
    };
    let [i0, i1] = index.to_le_bytes();
    let [v0, v1, v2, v3] = value.to_le_bytes();
    sdo(device, [command, i0, i1, sub, v0, v1, v2, v3])
}

fn ok(index: u16, sub: u8) -> [u8; 8] {
    let [i0, i1] = index.to_le_bytes();
    [0x60, i0, i1, sub, 0, 0, 0, 0]
}

fn aborted(index: u16, sub: u8, code: u32) -> [u8; 8] {
    let [i0, i1] = index.to_le_bytes();
    let [c0, c1, c2, c3] = code.to_le_bytes();
    [0x80, i0, i1, sub, c0, c1, c2, c3]
}

fn nmt_start(device: &mut Cia402Device) {
    let mut out = Vec::new();
    device.on_frame(0.0, &frame(0x000, &[0x01, 0x01]), &mut out);
    assert_eq!(device.nmt_state(), 0x05);
}

/// RPDO1 with the power-on mapping (controlword only).
fn controlword(device: &mut Cia402Device, cw: u16) -> Vec<CanFrame> {
    let mut out = Vec::new();
    device.on_frame(0.0, &frame(0x201, &cw.to_le_bytes()), &mut out);
    out
}

#[test]
fn unknown_object_aborts_0x06020000_and_unknown_sub_0x06090011() {
    let mut d = device();
    assert_eq!(
        sdo(&mut d, [0x40, 0x00, 0x20, 0x00, 0, 0, 0, 0]),
        aborted(0x2000, 0, 0x0602_0000)
    );
    assert_eq!(
        download(&mut d, 0x6060, 1, 3, 1),
        aborted(0x6060, 1, 0x0609_0011)
    );
    assert_eq!(
        download(&mut d, 0x1800, 4, 0, 1),
        aborted(0x1800, 4, 0x0609_0011)
    );
}

#[test]
fn expedited_upload_returns_the_value_and_its_size() {
    let mut d = device();
    // CiA 301 §7.2.4.3.6: 0x43 | (4 − size) << 2.
    assert_eq!(
        sdo(&mut d, [0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]),
        [0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00]
    );
    assert_eq!(download(&mut d, 0x6060, 0, 8, 1), ok(0x6060, 0));
    assert_eq!(
        sdo(&mut d, [0x40, 0x61, 0x60, 0x00, 0, 0, 0, 0]),
        [0x4F, 0x61, 0x60, 0x00, 0x08, 0, 0, 0]
    );
    assert_eq!(
        sdo(&mut d, [0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0]),
        [0x4B, 0x41, 0x60, 0x00, 0x50, 0x02, 0, 0]
    );
}

#[test]
fn download_checks_size_access_and_value() {
    let mut d = device();
    assert_eq!(
        download(&mut d, 0x6060, 0, 3, 2),
        aborted(0x6060, 0, 0x0607_0010)
    );
    assert_eq!(
        download(&mut d, 0x6041, 0, 0, 2),
        aborted(0x6041, 0, 0x0601_0002)
    );
    assert_eq!(
        download(&mut d, 0x6060, 0, 2, 1),
        aborted(0x6060, 0, 0x0609_0030)
    );
    // Size not indicated (0x22): the object's own size is used.
    assert_eq!(
        sdo(&mut d, [0x22, 0x17, 0x10, 0x00, 0x32, 0x00, 0xAA, 0xBB]),
        ok(0x1017, 0)
    );
    assert_eq!(d.heartbeat_ms(), 50);
    // Segmented download: not supported.
    assert_eq!(
        sdo(&mut d, [0x21, 0x17, 0x10, 0x00, 4, 0, 0, 0]),
        aborted(0x1017, 0, 0x0504_0001)
    );
}

#[test]
fn mapping_a_valid_pdo_aborts_until_the_dance_is_done() {
    let mut d = device();
    let entry = mapping_entry(0x60FF, 0, 32);
    // RPDO1 is valid at power-on.
    assert_eq!(
        download(&mut d, 0x1600, 0, 0, 1),
        aborted(0x1600, 0, 0x0601_0000)
    );
    assert_eq!(download(&mut d, 0x1400, 1, 0x8000_0201, 4), ok(0x1400, 1));
    // Sub 0 still 1: entries locked.
    assert_eq!(
        download(&mut d, 0x1600, 2, entry, 4),
        aborted(0x1600, 2, 0x0601_0000)
    );
    assert_eq!(download(&mut d, 0x1600, 0, 0, 1), ok(0x1600, 0));
    assert_eq!(download(&mut d, 0x1600, 2, entry, 4), ok(0x1600, 2));
    assert_eq!(download(&mut d, 0x1600, 0, 2, 1), ok(0x1600, 0));
    assert_eq!(download(&mut d, 0x1400, 1, 0x201, 4), ok(0x1400, 1));
    assert_eq!(d.rpdo_mapping(0), &[mapping_entry(0x6040, 0, 16), entry]);
    // A valid PDO's COB-ID cannot move.
    assert_eq!(
        download(&mut d, 0x1400, 1, 0x301, 4),
        aborted(0x1400, 1, 0x0609_0030)
    );
}

#[test]
fn mapping_checks_the_objects_and_the_length() {
    let mut d = device();
    assert_eq!(download(&mut d, 0x1A01, 0, 0, 1), ok(0x1A01, 0));
    // Not mappable in a TPDO, wrong length, unknown object.
    for bad in [
        mapping_entry(0x60FF, 0, 32),
        mapping_entry(0x6064, 0, 16),
        mapping_entry(0x2000, 0, 8),
    ] {
        assert_eq!(
            download(&mut d, 0x1A01, 1, bad, 4),
            aborted(0x1A01, 1, 0x0604_0041)
        );
    }
    for sub in 1..=3 {
        let entry = mapping_entry(0x6064, 0, 32);
        assert_eq!(download(&mut d, 0x1A01, sub, entry, 4), ok(0x1A01, sub));
    }
    assert_eq!(
        download(&mut d, 0x1A01, 0, 3, 1),
        aborted(0x1A01, 0, 0x0604_0042)
    );
    assert_eq!(download(&mut d, 0x1A01, 0, 2, 1), ok(0x1A01, 0));
    assert_eq!(
        download(&mut d, 0x1A01, 0, 9, 1),
        aborted(0x1A01, 0, 0x0609_0030)
    );
}

#[test]
fn rpdos_are_ignored_before_nmt_start() {
    let mut d = device();
    controlword(&mut d, 0x06);
    assert_eq!(d.state(), DriveState::SwitchOnDisabled);
    nmt_start(&mut d);
    let out = controlword(&mut d, 0x06);
    assert_eq!(d.state(), DriveState::ReadyToSwitchOn);
    // The change of state goes out on TPDO1 (statusword only at power-on).
    assert_eq!(out, vec![frame(0x181, &[0x31, 0x02])]);
}

#[test]
fn state_machine_follows_the_cia402_transitions() {
    let mut d = device();
    nmt_start(&mut d);
    use DriveState::*;
    let steps = [
        (0x06, ReadyToSwitchOn),  // 2
        (0x07, SwitchedOn),       // 3
        (0x0F, OperationEnabled), // 4
        (0x07, SwitchedOn),       // 5
        (0x06, ReadyToSwitchOn),  // 6
        (0x00, SwitchOnDisabled), // 7
        (0x06, ReadyToSwitchOn),  // 2
        (0x0F, OperationEnabled), // 3 + 4
        (0x06, ReadyToSwitchOn),  // 8
        (0x0F, OperationEnabled), // 3 + 4
        (0x00, SwitchOnDisabled), // 9
        (0x06, ReadyToSwitchOn),  // 2
        (0x07, SwitchedOn),       // 3
        (0x02, SwitchOnDisabled), // 10
        (0x06, ReadyToSwitchOn),  // 2
        (0x0F, OperationEnabled), // 3 + 4
        (0x02, QuickStopActive),  // 11
        (0x0F, QuickStopActive),  // no 16 (quick stop option code 2)
        (0x00, SwitchOnDisabled), // 12
        (0x80, SwitchOnDisabled), // fault reset outside fault: nothing
    ];
    for (cw, state) in steps {
        controlword(&mut d, cw);
        assert_eq!(d.state(), state, "after 0x{cw:02X}");
        assert_eq!(DriveState::from_statusword(d.statusword()), state);
    }
}

#[test]
fn fault_reset_needs_a_rising_edge_of_bit_7() {
    let mut d = device();
    nmt_start(&mut d);
    d.inject_fault(0x5530);
    let mut out = Vec::new();
    d.step(0.001, &mut out);
    assert_eq!(
        out[0],
        frame(0x081, &[0x30, 0x55, 0x01, 0, 0, 0, 0, 0]),
        "EMCY first"
    );
    assert_eq!(out[1], frame(0x181, &[0x1F, 0x02]), "fault reaction active");
    out.clear();
    d.step(0.007, &mut out);
    assert_eq!(d.state(), DriveState::Fault);
    assert_eq!(out, vec![frame(0x181, &[0x18, 0x02])]);
    controlword(&mut d, 0x0F);
    assert_eq!(d.state(), DriveState::Fault);
    controlword(&mut d, 0x80);
    assert_eq!(d.state(), DriveState::SwitchOnDisabled);
    assert_eq!(d.error_code(), 0);
    // And the EMCY error reset went out.
    d.inject_fault(0x5530);
    d.step(0.01, &mut out);
    d.step(0.02, &mut out);
    assert_eq!(d.state(), DriveState::Fault);
    controlword(&mut d, 0x80);
    assert_eq!(d.state(), DriveState::Fault, "bit 7 was already set");
    let out = controlword(&mut d, 0x00);
    assert!(out.is_empty() || d.state() == DriveState::Fault);
    let out = controlword(&mut d, 0x80);
    assert_eq!(d.state(), DriveState::SwitchOnDisabled);
    assert!(out.contains(&frame(0x081, &[0; 8])), "{out:?}");
}

#[test]
fn heartbeat_follows_0x1017_in_every_nmt_state() {
    let mut d = device();
    let mut out = Vec::new();
    d.on_frame(
        0.0,
        &frame(0x601, &[0x2B, 0x17, 0x10, 0x00, 0x64, 0, 0, 0]),
        &mut out,
    );
    out.clear();
    for ms in 1..=300 {
        d.step(f64::from(ms) / 1000.0, &mut out);
    }
    assert_eq!(out, vec![frame(0x701, &[0x7F]); 3]);
    out.clear();
    d.on_frame(0.3, &frame(0x000, &[0x02, 0x00]), &mut out); // stop all
    d.step(0.4, &mut out);
    assert_eq!(out, vec![frame(0x701, &[0x04])]);
}

#[test]
fn silent_device_sends_nothing_but_still_listens() {
    let mut d = device();
    d.set_silent(true);
    let mut out = Vec::new();
    d.on_frame(
        0.0,
        &frame(0x601, &[0x2B, 0x17, 0x10, 0x00, 0x0A, 0, 0, 0]),
        &mut out,
    );
    nmt_start(&mut d);
    d.inject_fault(0x1000);
    for ms in 1..=100 {
        d.step(f64::from(ms) / 1000.0, &mut out);
    }
    assert!(out.is_empty());
    assert_eq!(d.heartbeat_ms(), 10);
    d.set_silent(false);
    d.step(0.2, &mut out);
    assert!(out.contains(&frame(0x701, &[0x05])), "{out:?}");
}

#[test]
fn rpdo_shorter_than_its_mapping_is_not_processed_and_raises_emcy_8210() {
    let mut d = device();
    nmt_start(&mut d);
    let mut out = Vec::new();
    d.on_frame(0.0, &frame(0x201, &[0x06]), &mut out);
    assert_eq!(d.state(), DriveState::SwitchOnDisabled);
    assert_eq!(out, vec![frame(0x081, &[0x10, 0x82, 0, 0, 0, 0, 0, 0])]);
}

#[test]
fn synchronous_tpdo_goes_out_on_every_nth_sync() {
    let mut d = device();
    assert_eq!(download(&mut d, 0x1800, 2, 2, 1), ok(0x1800, 2));
    nmt_start(&mut d);
    let mut out = Vec::new();
    d.step(0.001, &mut out);
    out.clear();
    for _ in 0..4 {
        d.on_frame(0.002, &frame(0x080, &[]), &mut out);
    }
    assert_eq!(out, vec![frame(0x181, &[0x50, 0x02]); 2]);
}

#[test]
fn nmt_reset_node_restores_the_power_on_dictionary() {
    let mut d = device();
    assert_eq!(download(&mut d, 0x6060, 0, 3, 1), ok(0x6060, 0));
    assert_eq!(download(&mut d, 0x1400, 1, 0x8000_0201, 4), ok(0x1400, 1));
    let mut out = Vec::new();
    d.on_frame(0.0, &frame(0x000, &[0x81, 0x01]), &mut out);
    assert_eq!(d.mode(), 0);
    assert_eq!(d.rpdo_cob_id(0), Some(0x201));
    d.step(0.001, &mut out);
    assert_eq!(out, vec![frame(0x701, &[0x00])]);
    // NMT for another node changes nothing.
    d.on_frame(0.0, &frame(0x000, &[0x01, 0x02]), &mut out);
    assert_eq!(d.nmt_state(), 0x7F);
}
