//! Byte-exact ROS 2 encodings: newheel's CDR, GID and attachment against
//! independent encoders. The hex below was produced by
//! `schemas/tests/ros2/fixtures.py` (rosbags' CDR serializer and
//! `hash_rihs01`, store ROS2_JAZZY; python-xxhash; zenoh-ext's own
//! `z_serialize` from eclipse-zenoh 1.10.2) and pasted here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use newheel_schemas::bounds::Validate;
use newheel_schemas::ros2::attachment::Attachment;
use newheel_schemas::ros2::msg::*;
use newheel_schemas::ros2::{decode, encode, gid_of};

const TWIST: &str = concat!(
    "00010000000000000000e03f000000000000d0bf00000000000000000000000000000000000000000000000000000000",
    "0000c03f"
);
const TWIST_STAMPED: &str = concat!(
    "000100000c0000000065cd1d0a000000626173655f6c696e6b000000000000000000e03f000000000000d0bf00000000",
    "0000000000000000000000000000000000000000000000000000c03f"
);
const ODOMETRY: &str = concat!(
    "000100000c0000000065cd1d050000006f646f6d000000000a000000626173655f6c696e6b0000000000000000000000",
    "0000f03f0000000000000040000000000000000000000000000000000000000000000000000000000000000000000000",
    "0000f03f7b14ae47e17a843f000000000000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000007b14ae47",
    "e17a943f000000000000e03f000000000000d0bf00000000000000000000000000000000000000000000000000000000",
    "0000c03f7b14ae47e17a843f000000000000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000007b14ae47",
    "e17a943f"
);
const TF: &str = concat!(
    "00010000010000000c0000000065cd1d050000006f646f6d000000000a000000626173655f6c696e6b00000000000000",
    "0000f03f0000000000000040000000000000000000000000000000000000000000000000000000000000000000000000",
    "0000f03f"
);
const JOINT_STATE: &str = concat!(
    "000100000c0000000065cd1d0100000000000000020000000f00000077315f73746565725f6a6f696e7400000f000000",
    "77315f64726976655f6a6f696e74000002000000000000000000e03f0000000000002440020000000000000000000000",
    "00000000000000000000004000000000"
);
const STRING: &str = "00010000130000003c726f626f74206e616d653d227231222f3e00";
const DIAGNOSTICS: &str = concat!(
    "000100000c0000000065cd1d050000006f646f6d0000000001000000010000000600000072312f77330000000d000000",
    "6472697665206661696c6564000000000300000077330000010000000d00000064726976655f6661696c656400000000",
    "050000007472756500"
);
const GID: &str = "4e2f6da4caa37613bfa6544a2aa4c8b7";
const ATTACHMENT: &str = "070000000000000015cd853dfe9c9717104e2f6da4caa37613bfa6544a2aa4c8b7";

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn stamp() -> Time {
    Time {
        sec: 12,
        nanosec: 500_000_000,
    }
}

fn twist() -> Twist {
    Twist {
        linear: Vector3 {
            x: 0.5,
            y: -0.25,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.125,
        },
    }
}

fn header(frame: &str) -> Header {
    Header {
        stamp: stamp(),
        frame_id: frame.into(),
    }
}

fn covariance() -> Covariance {
    let mut c = Covariance::default();
    c.0[0] = 0.01;
    c.0[35] = 0.02;
    c
}

/// Encodes `value`, checks the bytes, and decodes them back.
fn exact<T>(value: T, want: &str)
where
    T: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let bytes = encode(&value).unwrap();
    assert_eq!(bytes, hex(want), "{value:?}");
    assert_eq!(decode::<T>(&bytes).unwrap(), value);
}

#[test]
fn twist_and_twist_stamped_match_rosbags() {
    exact(twist(), TWIST);
    exact(
        TwistStamped {
            header: header("base_link"),
            twist: twist(),
        },
        TWIST_STAMPED,
    );
}

#[test]
fn odometry_tf_and_joint_states_match_rosbags() {
    let pose = Pose {
        position: Vector3 {
            x: 1.0,
            y: 2.0,
            z: 0.0,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
    exact(
        Odometry {
            header: header("odom"),
            child_frame_id: "base_link".into(),
            pose: PoseWithCovariance {
                pose,
                covariance: covariance(),
            },
            twist: TwistWithCovariance {
                twist: twist(),
                covariance: covariance(),
            },
        },
        ODOMETRY,
    );
    exact(
        TfMessage {
            transforms: vec![TransformStamped {
                header: header("odom"),
                child_frame_id: "base_link".into(),
                transform: Transform {
                    translation: Vector3 {
                        x: 1.0,
                        y: 2.0,
                        z: 0.0,
                    },
                    rotation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        w: 1.0,
                    },
                },
            }],
        },
        TF,
    );
    exact(
        JointState {
            header: header(""),
            name: vec!["w1_steer_joint".into(), "w1_drive_joint".into()],
            position: vec![0.5, 10.0],
            velocity: vec![0.0, 2.0],
            effort: vec![],
        },
        JOINT_STATE,
    );
}

#[test]
fn string_and_diagnostics_match_rosbags() {
    exact(
        StringMsg {
            data: "<robot name=\"r1\"/>".into(),
        },
        STRING,
    );
    exact(
        DiagnosticArray {
            header: header("odom"),
            status: vec![DiagnosticStatus {
                level: level::WARN,
                name: "r1/w3".into(),
                message: "drive failed".into(),
                hardware_id: "w3".into(),
                values: vec![KeyValue {
                    key: "drive_failed".into(),
                    value: "true".into(),
                }],
            }],
        },
        DIAGNOSTICS,
    );
}

// rmw_zenoh liveliness_utils.cpp: the GID is XXH3-128 of the entity's
// token, low 64 bits first; attachment_helpers.cpp: zenoh-ext serializes
// (i64 sequence, i64 source time, 16-byte GID) in 33 bytes.
#[test]
fn gid_and_attachment_match_xxhash_and_zenoh_ext() {
    let token = "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085074494/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,";
    let gid = gid_of(token);
    assert_eq!(gid.to_vec(), hex(GID));
    let a = Attachment {
        sequence: 7,
        source_time_ns: 1_700_000_000_123_456_789,
        gid,
    };
    assert_eq!(a.to_bytes().to_vec(), hex(ATTACHMENT));
    assert_eq!(Attachment::from_bytes(&hex(ATTACHMENT)).unwrap(), a);
    assert!(Attachment::from_bytes(&hex(ATTACHMENT)[..32]).is_err());
    let mut bad = hex(ATTACHMENT);
    bad[16] = 8;
    assert!(Attachment::from_bytes(&bad).is_err());
}

#[test]
fn decoding_is_lenient_about_padding_and_strict_about_the_rest() {
    // Fast-CDR may leave trailing padding: accepted.
    let mut padded = hex(TWIST);
    padded.extend([0xAB, 0xCD, 0xEF]);
    assert_eq!(decode::<Twist>(&padded).unwrap(), twist());
    // Big-endian CDR, truncated bodies, empty input: refused.
    let mut be = hex(TWIST);
    be[1] = 0x00;
    assert!(decode::<Twist>(&be).is_err());
    assert!(decode::<Twist>(&hex(TWIST)[..20]).is_err());
    assert!(decode::<Twist>(&[]).is_err());
    // A string length past the end: refused, no panic.
    let mut s = hex(STRING);
    s[4] = 0xFF;
    assert!(decode::<StringMsg>(&s).is_err());
    // NaN decodes (it is CDR) but does not validate as a cmd_vel.
    let mut nan = twist();
    nan.linear.x = f64::NAN;
    let back: Twist = decode(&encode(&nan).unwrap()).unwrap();
    assert!(back.validate().is_err());
    assert!(twist().validate().is_ok());
}

proptest::proptest! {
    #[test]
    fn arbitrary_bytes_never_panic_the_decoders(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..256)) {
        let mut b = vec![0x00, 0x01, 0x00, 0x00];
        b.extend(bytes);
        let _ = decode::<Twist>(&b);
        let _ = decode::<TwistStamped>(&b);
        let _ = decode::<JointState>(&b);
        let _ = decode::<DiagnosticArray>(&b);
        let _ = decode::<StringMsg>(&b);
    }
}
