//! Valid values of every wire type, the seeds that the decoder property
//! tests (and `schemas/fuzz/`) mutate. Each value exercises the optional
//! fields both absent and present and the vectors both empty and full.

#![allow(dead_code)]

use newheel_schemas::{
    ActuatorCommand, Adaptation, Command, CommandReply, Coupling, DetectedBy, Detection, Detector,
    DriveCommand, ErrorCode, Evidence, FailCommand, FailureFlags, FailureKind, Fault, FaultBits,
    FaultDetection, GotoCommand, InstanceId, ModeCommand, ModeRequest, MotionMode, Mount,
    PROTOCOL_VERSION, Pose2, Refusals, RobotId, RobotStatus, SensorReading, SimReply, SimRequest,
    Twist2, Vec2, WheelCommand, WheelId, WheelInfo, WheelLimits, WheelSetpoint, WheelState,
    WheelStatus,
};

pub fn robot() -> RobotId {
    RobotId::new("rover_1").unwrap()
}

pub fn wheel(i: usize) -> WheelId {
    WheelId::new(format!("w{i}")).unwrap()
}

pub fn mount(i: usize) -> Mount {
    Mount {
        x: 0.3 * i as f64,
        y: -0.25,
        yaw: 1.5,
    }
}

pub fn drive(duration: Option<f64>) -> DriveCommand {
    DriveCommand {
        vx: 0.2,
        vy: -0.1,
        wz: 0.05,
        duration,
    }
}

pub fn commands() -> Vec<Command> {
    vec![
        Command::Drive(drive(None)),
        Command::Drive(drive(Some(2.5))),
        Command::Goto(GotoCommand {
            x: 5.0,
            y: -5.0,
            theta: 3.14,
        }),
        Command::Stop,
        Command::Mode(ModeCommand {
            mode: ModeRequest::Ackermann,
            icr: Some(Vec2 { x: 0.0, y: 2.0 }),
        }),
        Command::Mode(ModeCommand {
            mode: ModeRequest::Auto,
            icr: None,
        }),
        Command::Fail(FailCommand {
            wheel: wheel(3),
            kind: FailureKind::Both,
        }),
        Command::Repair(WheelCommand { wheel: wheel(1) }),
        Command::Eject(WheelCommand { wheel: wheel(2) }),
        Command::SetPose(Pose2 {
            x: 1.0,
            y: 2.0,
            theta: -0.5,
        }),
    ]
}

pub fn replies() -> Vec<CommandReply> {
    vec![
        CommandReply::ack(""),
        CommandReply::ack("goal accepted"),
        CommandReply::error(ErrorCode::OutOfRange, "vx 9 m/s > 1 m/s"),
        CommandReply::error(ErrorCode::Busy, "queue full"),
    ]
}

pub fn drives() -> Vec<DriveCommand> {
    vec![drive(None), drive(Some(0.5))]
}

pub fn limits(steer: Option<[f64; 2]>) -> WheelLimits {
    WheelLimits {
        steer_limits: steer,
        ..WheelLimits::default()
    }
}

pub fn infos() -> Vec<WheelInfo> {
    [None, Some([-1.5, 1.5])]
        .into_iter()
        .enumerate()
        .map(|(i, steer)| WheelInfo {
            protocol: PROTOCOL_VERSION,
            id: wheel(i),
            instance: InstanceId(0xdead_beef_0000 + i as u64),
            robot: robot(),
            mount: mount(i),
            limits: limits(steer),
            failures: FailureFlags {
                steer_failed: i == 1,
                steer_angle: 0.3,
                drive_failed: false,
            },
            state_period: 0.01,
            rev: 7,
            detections: if i == 1 {
                vec![Detection {
                    kind: FailureKind::Steer,
                    t_s: 4.25,
                    evidence: evidence(Detector::SteerTracking),
                }]
            } else {
                vec![]
            },
        })
        .collect()
}

pub fn evidence(detector: Detector) -> Evidence {
    Evidence {
        detector,
        value: 0.05,
        threshold: 0.3,
        persisted_s: 0.12,
    }
}

pub fn setpoints() -> Vec<WheelSetpoint> {
    vec![WheelSetpoint {
        instance: InstanceId(u64::MAX),
        body: InstanceId(7),
        seq: 123_456,
        stamp: 1.25,
        heading: 0.7,
        speed: -0.4,
        heading_rate: 0.1,
        accel: 0.5,
        force: 12.0,
        lifetime: 0.25,
    }]
}

pub fn states() -> Vec<WheelState> {
    vec![WheelState {
        yaw_rate: Some(0.1),
        hw_ignored: 0,
        instance: InstanceId(42),
        seq: 9,
        stamp: 3.5,
        heading: -0.2,
        speed: 0.3,
        heading_rate: 0.0,
        current: 1.5,
        setpoint_seq: 8,
        holding: true,
        failures: FailureFlags::HEALTHY,
        info_rev: 2,
        refused: 3,
    }]
}

pub fn wheel_status(i: usize) -> WheelStatus {
    WheelStatus {
        id: wheel(i),
        online: i.is_multiple_of(2),
        mount: mount(i),
        steer_failed: false,
        drive_failed: i == 1,
        heading: 0.1,
        speed: 0.2,
        target_heading: 0.15,
        target_speed: 0.25,
        residual: 0.01,
    }
}

pub fn statuses() -> Vec<RobotStatus> {
    let empty = RobotStatus {
        protocol: PROTOCOL_VERSION,
        robot: robot(),
        t: 0.0,
        requested_mode: ModeRequest::Auto,
        mode: MotionMode::Immobile,
        dof: 0,
        icr: None,
        pose: Pose2::default(),
        twist: Twist2::ZERO,
        goal: None,
        goal_reached: false,
        wheels: vec![],
        eject_recommended: vec![],
        ejected: vec![],
        faults: vec![],
        instance: InstanceId(11),
        refused: Refusals::default(),
        front: None,
        pose_covariance: [0.0; 6],
    };
    let full = RobotStatus {
        t: 12.5,
        requested_mode: ModeRequest::Diff,
        mode: MotionMode::SteeredDrag,
        dof: 3,
        icr: Some(Vec2 { x: 0.0, y: 1.0 }),
        pose: Pose2 {
            x: 1.0,
            y: 2.0,
            theta: 0.3,
        },
        twist: Twist2 {
            vx: 0.1,
            vy: 0.0,
            wz: 0.2,
        },
        goal: Some(Pose2 {
            x: 5.0,
            y: 5.0,
            theta: 3.14,
        }),
        goal_reached: true,
        wheels: (0..4).map(wheel_status).collect(),
        eject_recommended: vec![wheel(1)],
        ejected: vec![wheel(3)],
        faults: vec![
            Fault {
                t: 1.0,
                wheel: Some(wheel(1)),
                kind: Some(FailureKind::Drive),
                message: "drive stalled".into(),
                detection: Some(FaultDetection {
                    by: DetectedBy::Body,
                    evidence: evidence(Detector::FkResidual),
                    action: Adaptation {
                        mode_before: MotionMode::Omni,
                        mode_after: MotionMode::SteeredDrag,
                        drag_strategy: true,
                        eject_recommended: false,
                        ejected: false,
                    },
                }),
            },
            Fault {
                t: 2.0,
                wheel: None,
                kind: None,
                message: String::new(),
                detection: None,
            },
        ],
        refused: Refusals {
            states: 1,
            cmd_vel: 18_734,
            commands: 2,
            announcements: 0,
        },
        ..empty.clone()
    };
    vec![empty, full]
}

pub fn actuator_commands() -> Vec<ActuatorCommand> {
    vec![ActuatorCommand {
        steer_ff_rate: 0.0,
        steer_target: None,
        seq: 77,
        stamp: 0.5,
        steer_rate: -0.3,
        drive_speed: 0.8,
        drive_force: 20.0,
    }]
}

pub fn sensor_readings() -> Vec<SensorReading> {
    vec![SensorReading {
        gyro_z: Some(0.05),
        ignored: 0,
        seq: 78,
        stamp: 0.51,
        steer_angle: 0.2,
        steer_rate: -0.3,
        wheel_speed: 8.0,
        current: 2.0,
        faults: FaultBits {
            steer: true,
            drive: false,
        },
    }]
}

pub fn couplings() -> Vec<Coupling> {
    vec![
        Coupling {
            robot: None,
            mount: Mount::default(),
        },
        Coupling {
            robot: Some(robot()),
            mount: mount(2),
        },
    ]
}

pub fn sim_requests() -> Vec<SimRequest> {
    vec![
        SimRequest::Spawn {
            description: "config/robots/square4.toml".into(),
            pose: Pose2::default(),
        },
        SimRequest::Remove { robot: robot() },
        SimRequest::Attach {
            wheel: wheel(5),
            robot: robot(),
            mount: mount(5),
        },
        SimRequest::Eject { wheel: wheel(0) },
        SimRequest::Fail {
            wheel: wheel(1),
            kind: FailureKind::Steer,
            silent: true,
        },
        SimRequest::Repair { wheel: wheel(1) },
        SimRequest::SetTerrain {
            preset: "grass".into(),
            slope: 0.1,
            downhill: 1.0,
        },
        SimRequest::Reset {
            robot: robot(),
            pose: Pose2 {
                x: 1.0,
                y: 0.0,
                theta: 0.0,
            },
        },
    ]
}

pub fn sim_replies() -> Vec<SimReply> {
    vec![
        SimReply::Ok {
            detail: "spawned".into(),
        },
        SimReply::Error {
            reason: "no such robot".into(),
        },
    ]
}

pub fn poses() -> Vec<Pose2> {
    vec![Pose2 {
        x: -3.0,
        y: 4.0,
        theta: 1.0,
    }]
}

pub fn robot_ids() -> Vec<RobotId> {
    vec![robot(), RobotId::new("a").unwrap()]
}
