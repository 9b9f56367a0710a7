//! The ROS types newheel speaks: their names, DDS names and REP-2016 type
//! hashes.
//!
//! The hashes are `RIHS01_` and the SHA-256 of each type's description, as
//! rosidl generates it. They were taken from the type descriptions with
//! rosbags' `hash_rihs01` (PyPI `rosbags`, store `ROS2_JAZZY`), which
//! agrees with rosidl's own generated JSON; `tests/ros2_fixtures.py`
//! recomputes them.

/// One ROS message type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `pkg/msg/Name`.
    pub name: &'static str,
    /// REP-2016 hash, `RIHS01_<64 hex>`.
    pub hash: &'static str,
}

impl RosType {
    /// The DDS type name rmw_zenoh puts in keys: `pkg::msg::dds_::Name_`.
    pub fn dds_name(&self) -> String {
        let mut parts = self.name.split('/');
        let (pkg, kind, name) = (
            parts.next().unwrap_or_default(),
            parts.next().unwrap_or_default(),
            parts.next().unwrap_or_default(),
        );
        format!("{pkg}::{kind}::dds_::{name}_")
    }
}

/// `geometry_msgs/msg/Twist`.
pub const TWIST: RosType = RosType {
    name: "geometry_msgs/msg/Twist",
    hash: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
};
/// `geometry_msgs/msg/TwistStamped`.
pub const TWIST_STAMPED: RosType = RosType {
    name: "geometry_msgs/msg/TwistStamped",
    hash: "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
};
/// `nav_msgs/msg/Odometry`.
pub const ODOMETRY: RosType = RosType {
    name: "nav_msgs/msg/Odometry",
    hash: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
};
/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: RosType = RosType {
    name: "tf2_msgs/msg/TFMessage",
    hash: "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
};
/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: RosType = RosType {
    name: "sensor_msgs/msg/JointState",
    hash: "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
};
/// `std_msgs/msg/String`.
pub const STRING: RosType = RosType {
    name: "std_msgs/msg/String",
    hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
};
/// `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY: RosType = RosType {
    name: "diagnostic_msgs/msg/DiagnosticArray",
    hash: "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
};

/// Every type above.
pub const ALL: [RosType; 7] = [
    TWIST,
    TWIST_STAMPED,
    ODOMETRY,
    TF_MESSAGE,
    JOINT_STATE,
    STRING,
    DIAGNOSTIC_ARRAY,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_follow_rmw_zenoh() {
        assert_eq!(TWIST.dds_name(), "geometry_msgs::msg::dds_::Twist_");
        assert_eq!(
            DIAGNOSTIC_ARRAY.dds_name(),
            "diagnostic_msgs::msg::dds_::DiagnosticArray_"
        );
        for t in ALL {
            assert!(
                t.hash.starts_with("RIHS01_") && t.hash.len() == 7 + 64,
                "{t:?}"
            );
        }
    }
}
