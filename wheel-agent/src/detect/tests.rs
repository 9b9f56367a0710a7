use super::*;

const DT: f64 = 0.02;

fn out(steer_rate: f64, steer_error: f64, drive: f64) -> ControlOutput {
    ControlOutput {
        steer_rate,
        drive_speed: drive,
        steer_error,
        holding: false,
        ..ControlOutput::default()
    }
}

/// Runs `n` steps of a fake module; `reading(k)` gives step k's reading
/// and `applied(k)` the previous command (sent at step k − 1, followed
/// since). Returns the first detection and its step.
fn run(
    n: usize,
    mut reading: impl FnMut(usize) -> SensorReading,
    mut applied: impl FnMut(usize) -> ControlOutput,
) -> Option<(usize, Detection)> {
    let mut d = Detectors::new(DetectorConfig::default(), WheelLimits::default());
    let mut found = Vec::new();
    for k in 0..n {
        let s = reading(k);
        let a = applied(k);
        if k > 0 {
            d.commanded((k - 1) as f64 * DT, &a);
        }
        d.step(
            Inputs {
                now: k as f64 * DT,
                sensors: &s,
                applied: &a,
                failures: FailureFlags::HEALTHY,
            },
            &mut found,
        );
        if let Some(first) = found.first() {
            return Some((k, *first));
        }
    }
    None
}

fn reading(k: usize, angle: f64, speed: f64, current: f64) -> SensorReading {
    SensorReading {
        seq: k as u64 + 1,
        stamp: k as f64 * DT,
        steer_angle: angle,
        wheel_speed: speed,
        current,
        ..SensorReading::default()
    }
}

#[test]
fn stuck_steering_is_flagged_within_a_quarter_of_a_second() {
    let hit = run(
        50,
        |k| reading(k, 0.4, 0.0, 0.0),
        |_| out(std::f64::consts::TAU, 1.0, 0.0),
    );
    let (k, d) = hit.expect("detected");
    assert_eq!(d.kind, FailureKind::Steer);
    assert_eq!(d.evidence.detector, Detector::SteerTracking);
    assert!(k as f64 * DT <= 0.25, "took {} s", k as f64 * DT);
}

#[test]
fn a_healthy_motor_reversing_is_not_flagged() {
    // Regression (false steer alarms on healthy wheels after an
    // ejection): a motor turning at -2 rad/s told +2.1 rad/s takes a
    // time constant to reverse; judged against the command alone its
    // travel looked a quarter of what was asked.
    let tau = 0.03_f64;
    let mut rate = -2.0_f64;
    let mut angle = 0.0_f64;
    let mut angles = vec![0.0];
    for _ in 0..30 {
        // 1 ms integration of the first-order motor over each step.
        for _ in 0..20 {
            rate += (2.1 - rate) * (1e-3 / tau);
            angle += rate * 1e-3;
        }
        angles.push(angle);
    }
    let mut d = Detectors::new(DetectorConfig::default(), WheelLimits::default());
    d.response.steer_rate = -2.0;
    let mut found = Vec::new();
    for (k, a) in angles.iter().enumerate() {
        let s = reading(k, *a, 0.0, 0.0);
        let o = out(2.1, 0.05, 0.0);
        d.commanded(k as f64 * DT, &o);
        d.step(
            Inputs {
                now: k as f64 * DT,
                sensors: &s,
                applied: &o,
                failures: FailureFlags::HEALTHY,
            },
            &mut found,
        );
    }
    assert!(found.is_empty(), "{found:?}");
}

#[test]
fn steering_that_lags_a_step_by_its_time_constant_is_not_flagged() {
    // A healthy motor: first-order response (30 ms) to a 6 rad/s step.
    let tau = 0.03_f64;
    let u = 6.0;
    let angle = |k: usize| {
        let t = k as f64 * DT;
        u * (t - tau * (1.0 - (-t / tau).exp()))
    };
    let hit = run(
        25,
        |k| reading(k, wrap_angle(angle(k)), 0.0, 0.0),
        |_| out(u, 1.0, 0.0),
    );
    assert!(hit.is_none(), "{hit:?}");
}

#[test]
fn a_seized_drive_drawing_stall_current_is_flagged() {
    let stall = 40.0 * 0.1 / 0.1;
    let hit = run(20, |k| reading(k, 0.0, 0.0, stall), |_| out(0.0, 0.0, 0.5));
    let (k, d) = hit.expect("detected");
    assert_eq!(
        (d.kind, d.evidence.detector),
        (FailureKind::Drive, Detector::DriveStall)
    );
    assert!(k as f64 * DT <= 0.15);
}

#[test]
fn a_stopped_rim_without_current_is_not_a_stall() {
    // No current: an open motor circuit, or a drive not yet pushing;
    // the stall detector needs the current to say the motor is trying.
    let hit = run(50, |k| reading(k, 0.0, 0.0, 0.5), |_| out(0.0, 0.0, 0.5));
    assert!(hit.is_none());
}

#[test]
fn a_runaway_drive_is_flagged_and_lag_is_not() {
    let hit = run(20, |k| reading(k, 0.0, 1.0, 5.0), |_| out(0.0, 0.0, 0.3));
    let (_, d) = hit.expect("detected");
    assert_eq!(d.evidence.detector, Detector::DriveRunaway);
    // Decelerating at 2 m/s² behind a 50 ms lag: 0.1 m/s behind.
    let hit = run(
        50,
        |k| reading(k, 0.0, (1.0 - 2.0 * k as f64 * DT).max(0.0) + 0.1, 5.0),
        |k| out(0.0, 0.0, (1.0 - 2.0 * k as f64 * DT).max(0.0)),
    );
    assert!(hit.is_none(), "{hit:?}");
    // Driven backwards by the motor while told forwards.
    let hit = run(20, |k| reading(k, 0.0, -0.4, 5.0), |_| out(0.0, 0.0, 0.3));
    assert_eq!(hit.map(|(_, d)| d.kind), Some(FailureKind::Drive));
}

#[test]
fn readings_that_stop_changing_are_a_dropout_of_both_until_they_resume() {
    let hit = run(
        30,
        |k| reading(k.min(3), 0.0, 0.0, 0.0),
        |_| out(0.0, 0.0, 0.0),
    );
    let (k, d) = hit.expect("detected");
    assert_eq!(
        (d.kind, d.evidence.detector),
        (FailureKind::Both, Detector::SensorDropout)
    );
    // Fresh at step 3 (t = 0.06 s); more than 0.25 s later.
    let after = k as f64 * DT - 0.06;
    assert!(after > 0.25 - 1e-9 && after < 0.3, "{after}");
    // Stale from step 3 to 30, fresh again after: recovers 0.5 s later.
    let mut d = Detectors::new(DetectorConfig::default(), WheelLimits::default());
    let mut found = Vec::new();
    let mut dropped = Vec::new();
    for k in 0..100 {
        let s = reading(if (3..30).contains(&k) { 3 } else { k }, 0.0, 0.0, 0.0);
        let now = k as f64 * DT;
        d.step(
            Inputs {
                now,
                sensors: &s,
                applied: &out(0.0, 0.0, 0.0),
                failures: FailureFlags::HEALTHY,
            },
            &mut found,
        );
        dropped.push(d.dropped_out(now));
    }
    assert_eq!(found.len(), 1, "one detection per episode");
    assert!(dropped[29] && dropped[50] && !dropped[60] && !dropped[99]);
}

/// Regression (a distributed run's wheel latched dead at start-up): the
/// simulator's first sensor reading arrived late and the reading the
/// hardware shell returns before it (sequence 0) counted as a dropout.
#[test]
fn hardware_not_yet_heard_from_is_not_a_dropout() {
    let hit = run(
        50,
        |k| SensorReading {
            stamp: k as f64 * DT,
            ..SensorReading::default()
        },
        |_| out(0.0, 0.0, 0.0),
    );
    assert!(hit.is_none());
}

#[test]
fn a_non_finite_angle_is_a_steering_sensor_failure() {
    let hit = run(
        10,
        |k| reading(k, if k >= 2 { f64::NAN } else { 0.0 }, 0.0, 0.0),
        |_| out(0.0, 0.0, 0.0),
    );
    let (_, d) = hit.expect("detected");
    assert_eq!(
        (d.kind, d.evidence.detector),
        (FailureKind::Steer, Detector::SensorDropout)
    );
}

#[test]
fn a_holding_wheel_is_not_judged() {
    let hit = run(
        50,
        |k| reading(k, 0.4, 0.0, 4.0),
        |_| ControlOutput {
            steer_rate: 6.0,
            steer_error: 1.0,
            drive_speed: 0.5,
            holding: true,
            ..ControlOutput::default()
        },
    );
    assert!(hit.is_none());
}

/// Regression (CI, issue 17: a healthy omni-4 run over Zenoh on a loaded
/// machine flagged w1's steering, ratio −0.07 for 340 ms): the simulator
/// was starved, its readings stopped for 0.22 s (short of a dropout) while
/// the wheel kept commanding, and the wheel judged the travel it asked in
/// its own time against a motor that had not run at all.
#[test]
fn a_starved_link_to_a_healthy_motor_is_not_a_steering_failure() {
    let rate = 2.0;
    // The motor turns at the command in hardware time; the hardware's
    // clock stands still while it is starved (steps 10 to 21).
    let hw_time = |k: usize| {
        let t = k as f64 * DT;
        if k < 10 {
            t
        } else if k <= 21 {
            10.0 * DT
        } else {
            t - 11.0 * DT
        }
    };
    let hit = run(
        40,
        |k| SensorReading {
            seq: if (10..=21).contains(&k) {
                10
            } else {
                k as u64 + 1
            },
            stamp: hw_time(k),
            steer_angle: rate * hw_time(k),
            ..SensorReading::default()
        },
        |_| out(rate, 0.5, 0.0),
    );
    assert_eq!(hit, None);
}

/// A stuck motor whose readings keep coming, but late and in bursts (two
/// readings in one step, then none), is still flagged.
#[test]
fn a_stuck_motor_reported_in_bursts_is_still_flagged() {
    let hit = run(
        60,
        |k| reading(k - k % 2, 0.4, 0.0, 0.0),
        |_| out(std::f64::consts::TAU, 1.0, 0.0),
    );
    let (k, d) = hit.expect("detected");
    assert_eq!(d.evidence.detector, Detector::SteerTracking);
    assert!(k as f64 * DT <= 0.3, "took {} s", k as f64 * DT);
}

/// A healthy or stuck first-order steering motor under commands sent both
/// on each 20 ms reading (`tick`) and `late` s after it (a setpoint's),
/// integrated at 1 ms; returns the first detection and its time.
fn tick_and_setpoint_commands(
    healthy: bool,
    late: f64,
    tick: f64,
    setpoint: f64,
) -> Option<(f64, Detection)> {
    let tau = 0.03;
    let mut d = Detectors::new(DetectorConfig::default(), WheelLimits::default());
    let (mut rate, mut angle, mut u) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut found = Vec::new();
    for k in 0..100_u32 {
        let t = f64::from(k) * DT;
        let s = reading(k as usize, wrap_angle(angle), 0.0, 0.0);
        let previous = out(u, 0.1, 0.0);
        d.step(
            Inputs {
                now: t,
                sensors: &s,
                applied: &previous,
                failures: FailureFlags::HEALTHY,
            },
            &mut found,
        );
        if let Some(f) = found.first() {
            return Some((t, *f));
        }
        d.commanded(t, &out(tick, 0.1, 0.0));
        d.commanded(t + late, &out(setpoint, 0.1, 0.0));
        for ms in 0..20 {
            u = if f64::from(ms) * 1e-3 < late {
                tick
            } else {
                setpoint
            };
            if healthy {
                rate += (u - rate) * (1e-3 / tau);
                angle += rate * 1e-3;
            }
        }
    }
    None
}

/// Regression (CI, issue 19: a healthy omni-4 run over Zenoh flagged w1's
/// steering, ratio 0.19 for 400 ms, mode omni → ackermann): the wheel
/// commands on every reading and again on every setpoint, and its
/// setpoints landed 18 ms into each 20 ms interval. The detector judged
/// the whole interval by the newest command, which had acted for 2 ms of
/// it and often the other way.
#[test]
fn a_setpoints_command_just_before_a_reading_is_judged_for_the_time_it_acted() {
    for (late, tick, setpoint) in [(0.018, 0.6, -0.4), (0.018, -0.8, 0.05), (0.002, 0.5, -0.5)] {
        let hit = tick_and_setpoint_commands(true, late, tick, setpoint);
        assert_eq!(hit, None, "healthy, {late} s late, {tick} then {setpoint}");
    }
    // The same commands on a stuck motor are still a steering failure.
    let (t, d) = tick_and_setpoint_commands(false, 0.018, 0.6, -0.4).expect("stuck: detected");
    assert_eq!(
        (d.kind, d.evidence.detector),
        (FailureKind::Steer, Detector::SteerTracking)
    );
    assert!(t <= 0.3, "took {t} s");
}
