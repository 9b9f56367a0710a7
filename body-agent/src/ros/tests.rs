use super::*;
use newheel_core::model::{BodyParams, Wheel};
use newheel_schemas::{
    FailureFlags, ModeRequest, MotionMode, Mount, Pose2, Refusals, RobotId, Twist2, WheelLimits,
    WheelStatus, ros2,
};

fn face(prefix: &str) -> RosFace {
    RosFace::new(RosNames {
        namespace: "/r1".into(),
        frame_prefix: prefix.into(),
    })
}

fn model() -> RobotModel {
    let wheels = [("w1", 0.3, 0.3, 0.0), ("w2", -0.3, 0.3, 1.0)]
        .into_iter()
        .map(|(id, x, y, yaw)| Wheel {
            id: WheelId::new(id).unwrap(),
            mount: Mount { x, y, yaw },
            limits: WheelLimits::default(),
            failures: FailureFlags::HEALTHY,
        })
        .collect();
    RobotModel::new(RobotId::new("r1").unwrap(), BodyParams::default(), wheels).unwrap()
}

fn status() -> RobotStatus {
    let wheel = |id: &str, yaw: f64, heading: f64, speed: f64| WheelStatus {
        id: WheelId::new(id).unwrap(),
        online: true,
        mount: Mount {
            x: 0.3,
            y: 0.3,
            yaw,
        },
        steer_failed: false,
        drive_failed: false,
        heading,
        speed,
        target_heading: heading,
        target_speed: speed,
        residual: 0.0,
    };
    RobotStatus {
        pose_covariance: [0.0; 6],
        front: None,
        protocol: newheel_schemas::PROTOCOL_VERSION,
        robot: RobotId::new("r1").unwrap(),
        instance: newheel_schemas::InstanceId(1),
        t: 2.0,
        requested_mode: ModeRequest::Auto,
        mode: MotionMode::Omni,
        dof: 3,
        icr: None,
        pose: Pose2 {
            x: 1.0,
            y: 2.0,
            theta: 0.5,
        },
        twist: Twist2 {
            vx: 0.2,
            vy: 0.1,
            wz: 0.3,
        },
        goal: None,
        goal_reached: false,
        wheels: vec![wheel("w1", 0.0, 0.2, 0.1), wheel("w2", 1.0, 1.5, 0.2)],
        eject_recommended: vec![],
        ejected: vec![],
        faults: vec![],
        refused: Refusals::default(),
    }
}

#[test]
fn a_base_link_twist_becomes_the_velocity_of_the_modes_centre() {
    let f = face("");
    let t = ros2::msg::Twist {
        linear: Vector3 {
            x: 0.5,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 1.0,
        },
    };
    // At the origin: unchanged.
    let d = f.cmd_vel(&t, Vector2::zeros()).unwrap();
    assert_eq!((d.vx, d.vy, d.wz), (0.5, 0.0, 1.0));
    // A centre 0.2 m ahead moves at v + ω × c: sideways by 0.2 m/s.
    let d = f.cmd_vel(&t, Vector2::new(0.2, 0.0)).unwrap();
    assert!(
        (d.vx - 0.5).abs() < 1e-12 && (d.vy - 0.2).abs() < 1e-12,
        "{d:?}"
    );
    let mut bad = t;
    bad.linear.x = f64::NAN;
    assert!(f.cmd_vel(&bad, Vector2::zeros()).is_err());
    bad.linear.x = 1e9;
    assert!(f.cmd_vel(&bad, Vector2::zeros()).is_err());
}

#[test]
fn odometry_and_tf_are_odom_to_base_link_with_the_prefix() {
    let f = face("robot_a/");
    let st = status();
    let odom = f.odometry(&st, Time::from_secs(2.0));
    assert_eq!(odom.header.frame_id, "robot_a/odom");
    assert_eq!(odom.child_frame_id, "robot_a/base_link");
    assert_eq!(odom.header.stamp, Time { sec: 2, nanosec: 0 });
    assert_eq!(odom.pose.pose.position.x, 1.0);
    assert!((odom.pose.pose.orientation.z - (0.25f64).sin()).abs() < 1e-12);
    assert_eq!(odom.twist.twist.angular.z, 0.3);
    assert_eq!(odom.pose.covariance.0[0], VARIANCE_FLOOR);
    // Residuals widen the twist's.
    let mut slipping = st.clone();
    slipping.wheels[0].residual = 0.1;
    assert!(f.odometry(&slipping, Time::default()).twist.covariance.0[0] > 0.004);
    // The pose carries the fused estimate's covariance, symmetric.
    let mut fused = st.clone();
    fused.pose_covariance = [0.01, 0.002, 0.0, 0.02, 0.001, 0.05];
    let c = f.odometry(&fused, Time::default()).pose.covariance.0;
    assert_eq!(c[0], VARIANCE_FLOOR + 0.01);
    assert_eq!(c[1], 0.002);
    assert_eq!(c[6], 0.002);
    assert_eq!(c[35], VARIANCE_FLOOR + 0.05);
    assert_eq!(c[11], 0.001);
    assert_eq!(c[31], 0.001);
    let tf = f.tf(&st, Time::default());
    assert_eq!(tf.transforms[0].child_frame_id, "robot_a/base_link");
    assert_eq!(f.topic("cmd_vel"), "/r1/cmd_vel");
    // Every message encodes.
    ros2::encode(&odom).unwrap();
    ros2::encode(&tf).unwrap();
}

#[test]
fn joint_states_name_the_urdf_joints_and_integrate_the_drive() {
    let mut f = face("");
    let st = status();
    let m = model();
    let first = f.joint_states(&st, &m, 1.0, Time::default());
    assert_eq!(
        first.name,
        [
            "w1_steer_joint",
            "w1_drive_joint",
            "w2_steer_joint",
            "w2_drive_joint"
        ]
    );
    // Steering relative to the mount; drive rate = speed / radius.
    assert!((first.position[2] - 0.5).abs() < 1e-12);
    let r = WheelLimits::default().radius;
    assert!((first.velocity[1] - 0.1 / r).abs() < 1e-12);
    let later = f.joint_states(&st, &m, 1.5, Time::default());
    assert!(
        (later.position[1] - 0.5 * 0.1 / r).abs() < 1e-12,
        "{later:?}"
    );
    // Offline wheels are not in the robot now.
    let mut gone = st.clone();
    gone.wheels[1].online = false;
    assert_eq!(
        f.joint_states(&gone, &m, 2.0, Time::default()).name.len(),
        2
    );
    let stat = f.tf_static(&m, Time::default());
    assert_eq!(stat.transforms[1].child_frame_id, "w2_mount");
    assert_eq!(stat.transforms[1].header.frame_id, "base_link");
}

#[test]
fn diagnostics_grade_each_wheel_and_the_body() {
    let f = face("");
    let mut st = status();
    st.wheels[0].drive_failed = true;
    st.wheels[1].online = false;
    let d = f.diagnostics(&st, Time::default());
    assert_eq!(d.status.len(), 3);
    assert_eq!(
        (d.status[0].name.as_str(), d.status[0].level),
        ("r1/body", level::OK)
    );
    assert_eq!(
        (d.status[1].level, d.status[1].message.as_str()),
        (level::WARN, "drive failed")
    );
    assert_eq!(d.status[2].level, level::ERROR);
    st.dof = 0;
    st.eject_recommended = vec![WheelId::new("w1").unwrap()];
    let d = f.diagnostics(&st, Time::default());
    assert_eq!(d.status[0].level, level::ERROR);
    assert!(d.status[1].message.ends_with("ejection recommended"));
    ros2::encode(&d).unwrap();
}
