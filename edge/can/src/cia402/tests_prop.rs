//! Arbitrary frames and commands never panic the driver or the emulator.

use super::tests_emu::Rig;
use super::*;
use crate::emu::cia402::Cia402Device;
use crate::{AxisDriver, CanFrame, CanId, Device};
use proptest::prelude::*;

fn any_frame() -> impl Strategy<Value = CanFrame> {
    let standard = (0u16..=0x7FF).prop_map(|id| CanId::standard(id).unwrap());
    let extended = (0u32..=0x1FFF_FFFF).prop_map(|id| CanId::extended(id).unwrap());
    // Mostly the COB-IDs of nodes 1 to 3, where the parsing is.
    let near = (0u16..16, 0u16..4).prop_map(|(f, n)| CanId::standard(f * 0x80 + n).unwrap());
    let id = prop_oneof![4 => near, 2 => standard, 1 => extended];
    (id, any::<bool>(), prop::collection::vec(any::<u8>(), 0..=8)).prop_map(|(id, remote, data)| {
        if remote {
            CanFrame::remote(id, data.len()).unwrap()
        } else {
            CanFrame::data(id, &data).unwrap()
        }
    })
}

fn any_time() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => 0.0f64..10.0,
        1 => any::<f64>(),
        1 => Just(f64::NAN),
    ]
}

fn any_mode() -> impl Strategy<Value = Cia402Mode> {
    prop_oneof![
        Just(Cia402Mode::ProfileVelocity),
        Just(Cia402Mode::CyclicSyncPosition),
        Just(Cia402Mode::ProfilePosition),
    ]
}

proptest! {
    #[test]
    fn arbitrary_frames_never_panic_a_fresh_or_starting_driver(
        mode in any_mode(),
        started in any::<bool>(),
        frames in prop::collection::vec((any_time(), any_frame()), 0..64),
    ) {
        let mut axis = Cia402Axis::new(Cia402Config::new(2, mode)).unwrap();
        let mut out = Vec::new();
        if started {
            axis.start(0.0, &mut out);
        }
        for (t, frame) in frames {
            axis.on_frame(t, &frame);
            axis.poll(t, &mut out);
            let _ = axis.waiting_for(t);
            let _ = axis.feedback();
        }
    }

    #[test]
    fn arbitrary_frames_and_commands_never_panic_a_ready_driver_or_the_emulator(
        mode in any_mode(),
        frames in prop::collection::vec(any_frame(), 0..32),
        commands in prop::collection::vec((0u8..5, any::<f64>(), any::<f64>()), 0..8),
    ) {
        let mut rig = Rig::ready_in(mode);
        for frame in frames {
            rig.deliver(vec![frame]);
            rig.step();
        }
        for (which, a, b) in commands {
            rig.command(|axis, t, out| match which {
                0 => axis.set_velocity(t, a, b, out),
                1 => axis.set_position(t, a, b, out),
                2 => axis.idle(t, out),
                3 => axis.clear_faults(t, out),
                _ => axis.poll(t, out),
            });
            rig.step();
        }
        let _ = rig.axis().waiting_for(rig.now());
    }

    #[test]
    fn arbitrary_frames_and_times_never_panic_the_emulator(
        node in any::<u8>(),
        frames in prop::collection::vec((any_time(), any_frame()), 0..64),
        fault in prop::option::of(any::<u16>()),
        position in any::<f64>(),
    ) {
        let mut device = Cia402Device::new(node);
        device.set_position_counts(position);
        if let Some(code) = fault {
            device.inject_fault(code);
        }
        let mut out = Vec::new();
        for (t, frame) in frames {
            device.on_frame(t, &frame, &mut out);
            device.step(t, &mut out);
        }
    }

    #[test]
    fn sdo_requests_of_any_bytes_never_panic_the_emulator(
        requests in prop::collection::vec(prop::array::uniform8(any::<u8>()), 0..64),
    ) {
        let mut device = Cia402Device::new(1);
        let mut out = Vec::new();
        device.step(0.0, &mut out);
        for (i, request) in requests.iter().enumerate() {
            let t = i as f64 * 0.001;
            let frame = CanFrame::data(CanId::standard(0x601).unwrap(), request).unwrap();
            device.on_frame(t, &frame, &mut out);
            device.step(t, &mut out);
        }
        // Every request got exactly one reply, or none for a client abort.
        let replies = out.iter().filter(|f| f.id().raw() == 0x581).count();
        let aborts = requests.iter().filter(|r| r[0] >> 5 == 4).count();
        prop_assert_eq!(replies, requests.len() - aborts);
    }
}
