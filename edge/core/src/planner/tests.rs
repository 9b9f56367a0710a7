use super::*;
use crate::geom::integrate_pose;
use crate::kinematics::InverseKinematics;
use crate::model::{BodyParams, RobotModel, Wheel};
use crate::strategy::{TerrainParams, solve_mode};
use newheel_schemas::{FailureFlags, ModeRequest, RobotId, WheelId};

const GOAL: Pose2 = Pose2 {
    x: 5.0,
    y: 5.0,
    theta: 3.14,
};

fn layout(pts: &[(f64, f64)]) -> Vec<Wheel> {
    pts.iter()
        .enumerate()
        .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{}", i + 1)).unwrap(), x, y))
        .collect()
}

fn square() -> Vec<Wheel> {
    layout(&[(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)])
}

/// Regression: turning about a dragged wheel, the yaw acceleration was
/// the centre-turn limit, so the far wheel had to speed up 2.5 times
/// harder than the translation limit and hit its torque limit.
#[test]
fn turning_about_a_far_point_caps_yaw_rate_and_acceleration() {
    let cfg = PlannerConfig::default();
    let c = cfg.capped_by_reach(0.85);
    assert!((c.max_yaw_accel * 0.85 - cfg.max_accel).abs() < 1e-12);
    assert!(c.max_yaw_rate * 0.85 <= cfg.max_speed + 1e-12);
    // Near points change nothing; nonsense changes nothing.
    assert_eq!(cfg.capped_by_reach(0.1), cfg);
    assert_eq!(cfg.capped_by_reach(0.0), cfg);
    assert_eq!(cfg.capped_by_reach(f64::NAN), cfg);
}

fn triangle() -> Vec<Wheel> {
    let r = 0.35;
    layout(
        &(0..3)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 3.0;
                (r * a.cos(), r * a.sin())
            })
            .collect::<Vec<_>>(),
    )
}

/// Drives the planner in a kinematic loop; returns (final pose, time,
/// largest constraint violation).
fn run(wheels: Vec<Wheel>, req: ModeRequest) -> (Pose2, f64, f64, MotionMode) {
    let m = RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), wheels).unwrap();
    let sol = solve_mode(&m, req, None, TerrainParams::default()).unwrap();
    let mut ik = InverseKinematics::new(&m);
    let mut planner = Planner::new(PlannerConfig::default());
    let mut pose = Pose2::default();
    let dt = 0.02;
    let mut worst: f64 = 0.0;
    for k in 0..(240.0 / dt) as usize {
        let step = planner.step(pose, GOAL, &sol, dt);
        if step.reached() {
            return (pose, k as f64 * dt, worst, sol.mode);
        }
        let out = ik.solve(step.twist, None);
        planner.set_last(out.twist);
        worst = worst.max(sol.feasible.max_violation(out.twist));
        pose = integrate_pose(pose, out.twist, dt);
    }
    (pose, f64::INFINITY, worst, sol.mode)
}

fn assert_reached(wheels: Vec<Wheel>, req: ModeRequest, mode: MotionMode) {
    let (pose, t, worst, got) = run(wheels, req);
    assert_eq!(got, mode);
    assert!(t.is_finite(), "{mode:?}: not reached, ended at {pose:?}");
    assert!((pose.x - 5.0).hypot(pose.y - 5.0) <= 0.05, "{pose:?}");
    assert!(wrap_angle(pose.theta - 3.14).abs() <= 0.05, "{pose:?}");
    assert!(worst < 1e-9, "{mode:?}: constraint violated by {worst}");
}

fn fail(mut w: Vec<Wheel>, i: usize, f: FailureFlags) -> Vec<Wheel> {
    w[i].failures = f;
    w
}

const STEER: FailureFlags = FailureFlags {
    steer_failed: true,
    steer_angle: 0.0,
    drive_failed: false,
};
const DRIVE: FailureFlags = FailureFlags {
    steer_failed: false,
    steer_angle: 0.0,
    drive_failed: true,
};
const BOTH: FailureFlags = FailureFlags {
    steer_failed: true,
    steer_angle: 0.0,
    drive_failed: true,
};

#[test]
fn omni_reaches_the_paper_goal() {
    assert_reached(square(), ModeRequest::Auto, MotionMode::Omni);
    assert_reached(triangle(), ModeRequest::Auto, MotionMode::Omni);
}

#[test]
fn ackermann_reaches_the_paper_goal() {
    assert_reached(
        fail(square(), 2, STEER),
        ModeRequest::Auto,
        MotionMode::Ackermann,
    );
    assert_reached(
        fail(triangle(), 1, STEER),
        ModeRequest::Auto,
        MotionMode::Ackermann,
    );
    assert_reached(square(), ModeRequest::Ackermann, MotionMode::Ackermann);
}

#[test]
fn tricycle_and_diff_reach_the_paper_goal() {
    assert_reached(triangle(), ModeRequest::Tricycle, MotionMode::Tricycle);
    assert_reached(square(), ModeRequest::Diff, MotionMode::Diff);
}

#[test]
fn drag_modes_reach_the_paper_goal() {
    assert_reached(
        fail(square(), 0, DRIVE),
        ModeRequest::Auto,
        MotionMode::SteeredDrag,
    );
    assert_reached(
        fail(triangle(), 0, DRIVE),
        ModeRequest::Auto,
        MotionMode::SteeredDrag,
    );
    assert_reached(
        fail(square(), 3, BOTH),
        ModeRequest::Auto,
        MotionMode::DeadDrag,
    );
    assert_reached(
        fail(triangle(), 2, BOTH),
        ModeRequest::Auto,
        MotionMode::DeadDrag,
    );
}

#[test]
fn immobile_is_unreachable() {
    let mut w = square();
    for x in &mut w {
        x.failures = DRIVE;
    }
    let m = RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), w).unwrap();
    let sol = solve_mode(&m, ModeRequest::Auto, None, TerrainParams::default()).unwrap();
    let mut p = Planner::default();
    let s = p.step(Pose2::default(), GOAL, &sol, 0.02);
    assert_eq!(s.phase, Phase::Unreachable);
    assert_eq!(s.twist, Twist2::ZERO);
}

/// Regression: a steered-drag robot whose heading was done and whose
/// tracked point sat within twice the tolerance, with the origin 2.7 cm
/// from its goal, stayed in the final turn with nothing to turn and crept
/// for 30 s (field-sequence, issue 17). It now translates home.
#[test]
fn a_final_turn_with_the_heading_done_translates_the_origin_home() {
    let m = RobotModel::new(
        RobotId::new("r").unwrap(),
        BodyParams::default(),
        fail(square(), 0, DRIVE),
    )
    .unwrap();
    let sol = solve_mode(&m, ModeRequest::Auto, None, TerrainParams::default()).unwrap();
    assert_eq!(sol.mode, MotionMode::SteeredDrag);
    let mut planner = Planner::new(PlannerConfig::default());
    planner.phase = Phase::FinalTurn;
    let mut pose = Pose2 {
        x: GOAL.x - 0.027,
        ..GOAL
    };
    let dt = 0.02;
    let first = planner.step(pose, GOAL, &sol, dt);
    assert!(!first.reached());
    let mut ik = InverseKinematics::new(&m);
    for k in 0..(10.0 / dt) as usize {
        let step = planner.step(pose, GOAL, &sol, dt);
        if step.reached() {
            assert!(k > 0);
            return;
        }
        let out = ik.solve(step.twist, None);
        planner.set_last(out.twist);
        pose = integrate_pose(pose, out.twist, dt);
    }
    panic!("not reached in 10 s, at {pose:?}");
}
