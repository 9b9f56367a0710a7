//! The driver against the emulated drive: every frame goes to every device
//! and every driver on one bus, time advances in 1 ms steps.

use super::tests::frame;
use super::*;
use crate::emu::cia402::Cia402Device;
use crate::{AxisDriver, AxisFault, AxisState, CanFrame, Device, Handled};

/// Drivers and emulated drives on one bus.
pub(super) struct Rig {
    pub axes: Vec<Cia402Axis>,
    pub devices: Vec<Cia402Device>,
    pub ms: u32,
    pub log: Vec<(f64, CanFrame)>,
    pub malformed: Vec<(u8, &'static str, CanFrame)>,
    pub not_ours: usize,
}

impl Rig {
    pub fn new(config: Cia402Config) -> Rig {
        Rig::with(vec![config])
    }

    pub fn with(configs: Vec<Cia402Config>) -> Rig {
        Rig {
            devices: configs
                .iter()
                .map(|c| Cia402Device::new(c.node_id))
                .collect(),
            axes: configs
                .into_iter()
                .map(|c| Cia402Axis::new(c).unwrap())
                .collect(),
            ms: 0,
            log: Vec::new(),
            malformed: Vec::new(),
            not_ours: 0,
        }
    }

    pub fn now(&self) -> f64 {
        f64::from(self.ms) / 1000.0
    }

    pub fn axis(&self) -> &Cia402Axis {
        &self.axes[0]
    }

    pub fn dev(&mut self) -> &mut Cia402Device {
        &mut self.devices[0]
    }

    pub fn ready(&self) -> bool {
        self.axes.iter().all(|a| a.state() == &AxisState::Ready)
    }

    pub fn start(&mut self) {
        self.command(|axis, t, out| axis.start(t, out));
    }

    /// Runs `f` on the first driver now and puts what it sends on the bus.
    pub fn command(&mut self, f: impl FnOnce(&mut Cia402Axis, f64, &mut Vec<CanFrame>)) {
        let t = self.now();
        let mut out = Vec::new();
        f(&mut self.axes[0], t, &mut out);
        self.deliver(out);
    }

    /// Puts `frames` on the bus, and the replies they cause, until quiet.
    pub fn deliver(&mut self, frames: Vec<CanFrame>) {
        let t = self.now();
        let mut pending = frames;
        let mut rounds = 0;
        while !pending.is_empty() && rounds < 100 {
            rounds += 1;
            let mut replies = Vec::new();
            for frame in pending {
                self.log.push((t, frame));
                for device in &mut self.devices {
                    device.on_frame(t, &frame, &mut replies);
                }
                for axis in &mut self.axes {
                    match axis.on_frame(t, &frame) {
                        Handled::Taken => {}
                        Handled::NotOurs => self.not_ours += 1,
                        Handled::Malformed(why) => self.malformed.push((axis.node(), why, frame)),
                    }
                }
            }
            pending = replies;
        }
    }

    pub fn step(&mut self) {
        self.ms += 1;
        let t = self.now();
        let mut out = Vec::new();
        for device in &mut self.devices {
            device.step(t, &mut out);
        }
        for axis in &mut self.axes {
            axis.poll(t, &mut out);
        }
        self.deliver(out);
    }

    pub fn run(&mut self, seconds: f64) {
        for _ in 0..(seconds * 1000.0).round() as u32 {
            self.step();
        }
    }

    /// Steps until `done` or `max_s` seconds have passed; whether `done`.
    pub fn run_until(&mut self, max_s: f64, done: impl Fn(&Rig) -> bool) -> bool {
        for _ in 0..(max_s * 1000.0).round() as u32 {
            if done(self) {
                return true;
            }
            self.step();
        }
        done(self)
    }

    /// A rig with one drive in `mode` (node 2), started and ready.
    pub fn ready_in(mode: Cia402Mode) -> Rig {
        let mut rig = Rig::new(Cia402Config::new(2, mode));
        rig.start();
        assert!(
            rig.run_until(1.0, Rig::ready),
            "{:?}",
            rig.axis().waiting_for(rig.now())
        );
        rig
    }

    fn count(&self, id: u32, since: f64) -> usize {
        self.log
            .iter()
            .filter(|(t, f)| *t > since && f.id().raw() == id)
            .count()
    }
}

#[test]
fn startup_reaches_ready_in_each_mode() {
    for mode in [
        Cia402Mode::ProfileVelocity,
        Cia402Mode::CyclicSyncPosition,
        Cia402Mode::ProfilePosition,
    ] {
        let mut rig = Rig::new(Cia402Config::new(2, mode));
        rig.start();
        let total = rig.axis().startup_plan().len();
        assert_eq!(
            rig.axis().waiting_for(0.0),
            Some(format!(
                "node 2: configuring, SDO download 0x6060 (1 of {total})"
            ))
        );
        assert!(rig.run_until(0.5, Rig::ready), "{mode:?}");
        assert!(rig.now() < 0.1, "{mode:?} took {} s", rig.now());
        assert_eq!(rig.dev().state(), DriveState::OperationEnabled);
        assert_eq!(rig.dev().nmt_state(), nmt::OPERATIONAL);
        assert_eq!(rig.dev().mode(), mode.code());
        assert_eq!(rig.axis().waiting_for(rig.now()), None);
        assert!(rig.malformed.is_empty(), "{:?}", rig.malformed);
    }
}

#[test]
fn emulator_holds_the_mappings_the_driver_wrote() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    let dev = rig.dev();
    assert_eq!(
        dev.rpdo_mapping(0),
        &[0x6040_0010, 0x60FF_0020, 0x60B2_0010]
    );
    assert_eq!(dev.tpdo_mapping(0), &[0x6041_0010, 0x6064_0020]);
    assert_eq!(dev.tpdo_mapping(1), &[0x606C_0020, 0x6078_0010]);
    assert_eq!(dev.rpdo_cob_id(0), Some(0x202));
    assert_eq!(dev.tpdo_cob_id(0), Some(0x182));
    assert_eq!(dev.tpdo_cob_id(1), Some(0x282));
    assert_eq!(dev.tpdo_timing(0), Some((0xFF, 10)));
    assert_eq!(dev.heartbeat_ms(), 100);

    let mut rig = Rig::ready_in(Cia402Mode::CyclicSyncPosition);
    let dev = rig.dev();
    assert_eq!(dev.rpdo_mapping(0), &[0x6040_0010, 0x607A_0020]);
    assert_eq!(dev.rpdo_mapping(1), &[0x60B1_0020]);
    assert_eq!(dev.rpdo_cob_id(1), Some(0x302));
}

#[test]
fn tpdos_come_every_10_ms_and_the_heartbeat_every_100_ms() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    let since = rig.now();
    rig.run(1.0);
    assert!((99..=101).contains(&rig.count(0x182, since)));
    assert!((99..=101).contains(&rig.count(0x282, since)));
    assert!((9..=11).contains(&rig.count(0x702, since)));
    let heartbeats = rig
        .log
        .iter()
        .filter(|(t, f)| *t > since && f.id().raw() == 0x702);
    assert!(heartbeats.into_iter().all(|(_, f)| f.bytes() == [0x05]));
}

#[test]
fn velocity_command_moves_the_axis_and_feedback_follows() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    rig.command(|axis, t, out| axis.set_velocity(t, 2.0, 0.0, out));
    assert_eq!(rig.dev().target_velocity_counts(), 8192);
    assert_eq!(rig.dev().controlword(), 0x0F);
    rig.run(0.02); // one time constant
    let v = rig.dev().velocity_counts_s() / 8192.0;
    assert!((v - (1.0 - (-1.0f64).exp())).abs() < 0.02, "{v}");
    rig.run(0.2);
    let fb = rig.axis().feedback();
    assert!((rig.dev().velocity_counts_s() - 8192.0).abs() < 1.0);
    assert!((fb.velocity_rev_s - 2.0).abs() < 0.001, "{fb:?}");
    assert!(fb.position_rev > 0.3, "{fb:?}");
    assert!(rig.now() - fb.at.unwrap() <= 0.0105);
    let device_rev = rig.dev().position_counts() / 4096.0;
    assert!(
        (fb.position_rev - device_rev).abs() < 0.025,
        "at most 10 ms old"
    );
}

#[test]
fn torque_offset_arrives_in_per_mille_and_current_comes_back() {
    let mut config = Cia402Config::new(2, Cia402Mode::ProfileVelocity);
    config.rated_torque_nm = 2.0;
    config.rated_current_a = 4.0;
    let mut rig = Rig::new(config);
    rig.start();
    assert!(rig.run_until(0.5, Rig::ready));
    rig.command(|axis, t, out| axis.set_velocity(t, 1.0, 0.5, out));
    assert_eq!(rig.dev().torque_offset_permille(), 250);
    rig.run(0.03);
    assert_eq!(rig.axis().feedback().current_a, 1.0);
}

#[test]
fn csp_velocity_offset_removes_the_tracking_lag() {
    for (feed_forward, lag_rev) in [(true, 0.0), (false, 0.5 * 0.01)] {
        let mut rig = Rig::ready_in(Cia402Mode::CyclicSyncPosition);
        let t0 = rig.now();
        for _ in 0..300 {
            let target = 0.5 * (rig.now() - t0);
            let ff = if feed_forward { 0.5 } else { 0.0 };
            rig.command(|axis, t, out| axis.set_position(t, target, ff, out));
            rig.step();
        }
        let dev = rig.dev();
        assert_eq!(
            dev.velocity_offset_counts_s(),
            if feed_forward { 2048 } else { 0 }
        );
        let error_rev =
            f64::from(dev.target_position_counts()) / 4096.0 - dev.position_counts() / 4096.0;
        assert!(
            (error_rev - lag_rev).abs() < 0.0006,
            "ff {feed_forward}: {error_rev}"
        );
        // The targets are whole increments (2.048 a millisecond): the
        // instantaneous velocity jitters by about ±0.5 × (1 − e^−0.1) / 1 ms.
        let fb = rig.axis().feedback();
        assert!((fb.velocity_rev_s - 0.5).abs() < 0.015, "{fb:?}");
        assert!((fb.position_rev - 0.5 * 0.299).abs() < 0.012, "{fb:?}");
    }
}

#[test]
fn profile_position_takes_the_target_on_new_set_point_only() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfilePosition);
    rig.command(|axis, t, out| axis.set_position(t, 2.0, 0.0, out));
    assert_eq!(rig.dev().target_position_counts(), 8192);
    assert_eq!(rig.dev().controlword(), 0x3F);
    rig.run(0.1);
    assert!((rig.dev().position_counts() - 8192.0).abs() < 1.0);
    assert!((rig.axis().feedback().position_rev - 2.0).abs() < 0.001);
    // Another target without a rising edge of bit 4 is not taken.
    rig.deliver(vec![frame(0x202, &[0x2F, 0x00, 0, 0, 0, 0])]);
    assert_eq!(rig.dev().target_position_counts(), 8192);
    assert_eq!(rig.axis().state(), &AxisState::Ready);
}

#[test]
fn injected_fault_becomes_fault_error_with_the_emcy_code() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    rig.dev().inject_fault(0x2310);
    rig.run(0.02);
    assert_eq!(
        rig.axis().state(),
        &AxisState::Fault(AxisFault::Error { code: 0x2310 })
    );
    let why = rig.axis().waiting_for(rig.now()).unwrap();
    assert!(why.contains("EMCY error code 0x2310"), "{why}");
    let mut out = Vec::new();
    let now = rig.now();
    rig.axes[0].set_velocity(now, 1.0, 0.0, &mut out);
    assert!(out.is_empty(), "no commands while faulted");
}

#[test]
fn clear_faults_recovers_from_an_injected_fault() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    rig.dev().inject_fault(0x2310);
    rig.run(0.02);
    assert_eq!(rig.dev().state(), DriveState::Fault);
    let sdo_requests = rig.count(0x602, 0.0);
    rig.command(|axis, t, out| axis.clear_faults(t, out));
    assert!(
        rig.run_until(0.5, Rig::ready),
        "{:?}",
        rig.axis().waiting_for(rig.now())
    );
    assert_eq!(rig.count(0x602, 0.0), sdo_requests, "no new configuration");
    assert_eq!(rig.dev().error_code(), 0);
    rig.command(|axis, t, out| axis.set_velocity(t, 1.0, 0.0, out));
    rig.run(0.2);
    assert!((rig.axis().feedback().velocity_rev_s - 1.0).abs() < 0.01);
}

#[test]
fn silent_device_becomes_fault_silent_after_the_heartbeat_timeout() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    rig.run(0.05);
    rig.dev().set_silent(true);
    let silent_at = rig.now();
    assert!(rig.run_until(1.0, |r| r.axis().state() != &AxisState::Ready));
    let waited = rig.now() - silent_at;
    assert!((0.2..=0.401).contains(&waited), "{waited}");
    let AxisState::Fault(AxisFault::Silent { for_s }) = rig.axis().state().clone() else {
        panic!("{:?}", rig.axis().state());
    };
    assert!(for_s > 0.3 && for_s < 0.302, "{for_s}");
}

#[test]
fn clear_faults_after_silence_configures_the_drive_again() {
    let mut rig = Rig::ready_in(Cia402Mode::CyclicSyncPosition);
    rig.dev().set_silent(true);
    assert!(rig.run_until(1.0, |r| r.axis().state() != &AxisState::Ready));
    rig.dev().set_silent(false);
    let since = rig.now();
    rig.command(|axis, t, out| axis.clear_faults(t, out));
    assert!(
        rig.run_until(0.5, Rig::ready),
        "{:?}",
        rig.axis().waiting_for(rig.now())
    );
    let plan = rig.axis().startup_plan().len();
    assert_eq!(rig.count(0x602, since - 0.0005), plan, "each download once");
    rig.command(|axis, t, out| axis.set_position(t, 1.0, 0.0, out));
    rig.run(0.1);
    assert!((rig.dev().position_counts() - 4096.0).abs() < 1.0);
}

#[test]
fn silent_from_power_on_says_what_is_missing_then_fails_silent() {
    let mut rig = Rig::new(Cia402Config::new(2, Cia402Mode::ProfileVelocity));
    rig.dev().set_silent(true);
    rig.start();
    rig.run(1.0);
    assert_eq!(
        rig.axis().waiting_for(rig.now()).as_deref(),
        Some("node 2: no reply to SDO download 0x6060 in 1.0 s")
    );
    assert!(rig.run_until(5.0, |r| r.axis().state() != &AxisState::Starting));
    assert!(matches!(
        rig.axis().state(),
        AxisState::Fault(AxisFault::Silent { .. })
    ));
}

#[test]
fn idle_disables_the_emulated_drive_and_it_coasts() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    rig.command(|axis, t, out| axis.set_velocity(t, 2.0, 0.0, out));
    rig.run(0.1);
    rig.command(|axis, t, out| axis.idle(t, out));
    assert_eq!(rig.axis().state(), &AxisState::Idle);
    assert_eq!(rig.dev().state(), DriveState::SwitchOnDisabled);
    rig.run(0.3);
    assert_eq!(rig.axis().state(), &AxisState::Idle);
    assert!(rig.dev().velocity_counts_s().abs() < 0.01 * 8192.0);
    rig.command(|axis, t, out| axis.clear_faults(t, out));
    assert!(rig.run_until(0.5, Rig::ready));
}

#[test]
fn quick_stop_from_another_master_is_left_closed_loop() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    rig.deliver(vec![frame(0x202, &[0x02, 0, 0, 0, 0, 0, 0, 0])]);
    assert_eq!(rig.dev().state(), DriveState::QuickStopActive);
    assert_eq!(
        rig.axis().state(),
        &AxisState::Fault(AxisFault::LeftClosedLoop { state: 0x0217 })
    );
}

#[test]
fn drive_reset_is_left_closed_loop_and_clear_faults_configures_again() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    rig.deliver(vec![frame(0x000, &[0x81, 0x02])]); // NMT reset node 2
    rig.run(0.002);
    assert_eq!(
        rig.axis().state(),
        &AxisState::Fault(AxisFault::LeftClosedLoop { state: 0x00 })
    );
    assert_eq!(
        rig.dev().rpdo_mapping(0),
        &[0x6040_0010],
        "power-on mapping"
    );
    rig.command(|axis, t, out| axis.clear_faults(t, out));
    assert!(rig.run_until(0.5, Rig::ready));
    assert_eq!(rig.dev().rpdo_mapping(0).len(), 3);
}

#[test]
fn position_feedback_is_continuous_across_the_i32_wrap_end_to_end() {
    let mut rig = Rig::new(Cia402Config::new(2, Cia402Mode::ProfileVelocity));
    let start = f64::from(i32::MAX) - 2048.0;
    rig.dev().set_position_counts(start);
    rig.start();
    assert!(rig.run_until(0.5, Rig::ready));
    rig.command(|axis, t, out| axis.set_velocity(t, 2.0, 0.0, out));
    rig.run(1.0);
    let fb = rig.axis().feedback();
    assert!(rig.dev().position_counts() > f64::from(i32::MAX) + 4096.0);
    assert!(fb.position_rev > (start + 4096.0) / 4096.0, "{fb:?}");
    assert!((fb.position_rev - rig.dev().position_counts() / 4096.0).abs() < 0.05);
}

#[test]
fn two_nodes_share_a_bus_and_ignore_each_other() {
    let mut rig = Rig::with(vec![
        Cia402Config::new(2, Cia402Mode::ProfileVelocity),
        Cia402Config::new(3, Cia402Mode::CyclicSyncPosition),
    ]);
    let t = rig.now();
    let mut out = Vec::new();
    for axis in &mut rig.axes {
        axis.start(t, &mut out);
    }
    rig.deliver(out);
    assert!(rig.run_until(0.5, Rig::ready));
    assert!(rig.not_ours > 0);
    assert!(rig.malformed.is_empty(), "{:?}", rig.malformed);
    rig.command(|axis, t, out| axis.set_velocity(t, 1.0, 0.0, out));
    assert_eq!(rig.devices[0].target_velocity_counts(), 4096);
    assert_eq!(rig.devices[1].target_velocity_counts(), 0);
    assert_eq!(rig.devices[1].mode(), 8);
}

#[test]
fn malformed_frame_on_the_bus_is_reported_and_harmless() {
    let mut rig = Rig::ready_in(Cia402Mode::ProfileVelocity);
    rig.deliver(vec![frame(0x182, &[0x37, 0x02])]);
    assert_eq!(rig.malformed.len(), 1);
    assert_eq!(rig.malformed[0].0, 2);
    assert!(rig.malformed[0].1.contains("TPDO1"));
    rig.run(0.05);
    assert_eq!(rig.axis().state(), &AxisState::Ready);
}
