//! The failure detectors, measured as `sim-agent detection` measures them:
//! every silent failure type on every ground preset is detected and
//! classified within 0.5 s with no other wheel blamed, the body alone
//! classifies every one of them, and 30 simulated minutes of healthy
//! random driving with sensor noise on each preset raise no alarm.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use newheel_schemas::{DetectedBy, FailureKind, Pose2, WheelId};
use newheel_sim_agent::detect::{DETECTION_GOAL_S, healthy_run, matrix_cell};
use newheel_sim_agent::result::load_robot;
use newheel_sim_agent::scenario::{Detectors, scenario_dir};
use newheel_sim_agent::terrain::Preset;

const KINDS: [FailureKind; 3] = [FailureKind::Steer, FailureKind::Drive, FailureKind::Both];

fn goal() -> Pose2 {
    Pose2 {
        x: 5.0,
        y: 5.0,
        theta: 3.14,
    }
}

fn robot(name: &str) -> newheel_core::model::RobotModel {
    load_robot(&scenario_dir().join(format!("../robots/{name}.toml"))).unwrap()
}

#[test]
fn every_silent_failure_on_every_ground_is_detected_and_classified_within_half_a_second() {
    let model = robot("square4");
    let w3 = WheelId::new("w3").unwrap();
    for preset in Preset::ALL {
        for kind in KINDS {
            let c = matrix_cell(&model, preset, kind, Detectors::All, &w3, 2.0, goal());
            eprintln!("{c:?}");
            assert_eq!(c.detected_as, Some(kind), "{c:?}");
            assert!(
                c.detection_s.is_some_and(|t| t <= DETECTION_GOAL_S),
                "{c:?}"
            );
            assert_eq!(c.false_alarms, 0, "{c:?}");
            assert!(c.met);
        }
    }
}

#[test]
fn the_body_alone_flags_a_silently_dead_wheel() {
    // Modules without detectors of their own: the body's forward-kinematics
    // and heading-tracking detectors find and classify every failure. A
    // dead wheel's stuck steering shows only once the body asks it to turn
    // away from where it is stuck: once the body has found the drive dead
    // it turns the steering 0.15 rad off its target to check it (it took
    // seconds while the body waited for the drag to turn it), so "both"
    // is classified within the same 0.5 s.
    let model = robot("square4");
    let w1 = WheelId::new("w1").unwrap();
    for kind in KINDS {
        let c = matrix_cell(
            &model,
            Preset::Regolith,
            kind,
            Detectors::Body,
            &w1,
            2.0,
            goal(),
        );
        eprintln!("{c:?}");
        assert_eq!(c.detected_as, Some(kind), "{c:?}");
        assert!(c.by.iter().all(|b| *b == DetectedBy::Body));
        assert_eq!(c.false_alarms, 0);
        assert!(
            c.detection_s.is_some_and(|t| t <= DETECTION_GOAL_S),
            "{c:?}"
        );
    }
}

#[test]
fn a_three_wheeled_robot_is_watched_too() {
    let model = robot("triangle3");
    let w2 = WheelId::new("w2").unwrap();
    for kind in KINDS {
        let c = matrix_cell(&model, Preset::Sand, kind, Detectors::All, &w2, 2.0, goal());
        eprintln!("{c:?}");
        assert_eq!(c.detected_as, Some(kind), "{c:?}");
        assert_eq!(c.false_alarms, 0, "{c:?}");
    }
}

#[test]
fn thirty_healthy_minutes_on_every_ground_raise_no_alarm() {
    let model = robot("square4");
    for (i, preset) in Preset::ALL.into_iter().enumerate() {
        let h = healthy_run(&model, preset, 0.0, 30.0, 100 + i as u64, &mut |_| {});
        eprintln!(
            "{}: {} commands, {:.0} m, alarms {:?}",
            preset.as_str(),
            h.commands,
            h.distance_m,
            h.false_alarms
        );
        assert!(h.distance_m > 300.0, "the robot must actually drive");
        assert!(h.false_alarms.is_empty(), "{:?}", h.false_alarms);
    }
}

/// Regression (issue 17): once a locked wheel slid against its slide (the
/// simulator's friction fix), a dead module on sand barely turned the
/// body, so the steered drag asked its steering for almost nothing and
/// the stuck steering was found only 0.52 s after the failure. The body
/// now turns a wheel whose drive it found dead 0.15 rad off its target
/// for 0.3 s to check the steering.
#[test]
fn a_dead_module_on_sand_is_classified_within_half_a_second_though_the_body_barely_turns() {
    let model = robot("square4");
    let w3 = WheelId::new("w3").unwrap();
    let c = matrix_cell(
        &model,
        Preset::Sand,
        FailureKind::Both,
        Detectors::All,
        &w3,
        2.0,
        goal(),
    );
    assert_eq!(c.detected_as, Some(FailureKind::Both), "{c:?}");
    assert!(c.detection_s.is_some_and(|t| t <= 0.35), "{c:?}");
    assert_eq!(c.false_alarms, 0, "{c:?}");
}
