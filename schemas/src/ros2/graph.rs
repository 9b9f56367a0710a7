//! rmw_zenoh's key space: the data key of a topic and the liveliness
//! tokens that make nodes and their publishers and subscriptions visible in
//! the ROS graph (`ros2 node list`, `ros2 topic list`, QoS matching).
//!
//! From rmw_zenoh `docs/design.md` and `liveliness_utils.cpp`:
//! - data key: `<domain>/<fully qualified topic without the leading
//!   slash>/<DDS type>/<type hash>`;
//! - node token: `@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<ns>/<node>`;
//! - entity token: `@ros2_lv/<domain>/<zid>/<nid>/<eid>/<MP|MS>/<enclave>/<ns>/<node>/<topic>/<type>/<hash>/<qos>`;
//! - every `/` inside a name part becomes `%`, and an empty part is `%`.

use super::types::RosType;

/// The liveliness prefix of the ROS graph.
pub const LIVELINESS_PREFIX: &str = "@ros2_lv";

/// Mangles one name part: `/` → `%`, empty → `%`.
pub fn mangle(part: &str) -> String {
    if part.is_empty() {
        "%".to_owned()
    } else {
        part.replace('/', "%")
    }
}

/// The data key of `topic` (fully qualified, e.g. `/r1/cmd_vel`).
pub fn data_key(domain: u32, topic: &str, ty: &RosType) -> String {
    let topic = topic.trim_matches('/');
    format!("{domain}/{topic}/{}/{}", ty.dds_name(), ty.hash)
}

/// What an entity is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

impl EntityKind {
    fn code(self) -> &'static str {
        match self {
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
        }
    }
}

/// The QoS of an entity, as far as newheel sets it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Best effort (else reliable).
    pub best_effort: bool,
    /// Transient local (else volatile).
    pub transient_local: bool,
    /// History depth (keep last).
    pub depth: u32,
}

/// rmw_zenoh's default depth: a field equal to it is left empty.
pub const DEFAULT_DEPTH: u32 = 42;

impl Qos {
    /// Reliable, volatile, keep last `depth`.
    pub fn reliable(depth: u32) -> Qos {
        Qos {
            best_effort: false,
            transient_local: false,
            depth,
        }
    }

    /// Best effort, volatile, keep last `depth` (sensor data).
    pub fn best_effort(depth: u32) -> Qos {
        Qos {
            best_effort: true,
            transient_local: false,
            depth,
        }
    }

    /// Reliable, transient local, keep last `depth` (latched).
    pub fn latched(depth: u32) -> Qos {
        Qos {
            best_effort: false,
            transient_local: true,
            depth,
        }
    }

    /// `qos_to_keyexpr`'s compact form,
    /// `R:D:H,depth:DLs,DLns:LSs,LSns:LV,LVs,LVns`, each field empty where
    /// it is rmw_zenoh's default (reliable, volatile, keep last, depth 42,
    /// infinite deadline and lifespan, automatic liveliness).
    pub fn to_keyexpr(&self) -> String {
        let r = if self.best_effort { "2" } else { "" };
        let d = if self.transient_local { "1" } else { "" };
        let depth = if self.depth == DEFAULT_DEPTH {
            String::new()
        } else {
            self.depth.to_string()
        };
        format!("{r}:{d}:,{depth}:,:,:,,")
    }
}

/// The liveliness token of a node.
pub fn node_token(domain: u32, zid: &str, node_id: u64, namespace: &str, node: &str) -> String {
    format!(
        "{LIVELINESS_PREFIX}/{domain}/{zid}/{node_id}/{node_id}/NN/%/{}/{}",
        mangle(namespace),
        mangle(node)
    )
}

/// The liveliness token of a publisher or subscription of `node`.
#[allow(clippy::too_many_arguments)]
pub fn entity_token(
    domain: u32,
    zid: &str,
    node_id: u64,
    entity_id: u64,
    kind: EntityKind,
    namespace: &str,
    node: &str,
    topic: &str,
    ty: &RosType,
    qos: &Qos,
) -> String {
    format!(
        "{LIVELINESS_PREFIX}/{domain}/{zid}/{node_id}/{entity_id}/{}/%/{}/{}/{}/{}/{}/{}",
        kind.code(),
        mangle(namespace),
        mangle(node),
        mangle(topic),
        ty.dds_name(),
        ty.hash,
        qos.to_keyexpr()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::types::{STRING, TWIST};

    // rmw_zenoh docs/design.md, "Data key": `0/robot1/chatter/
    // std_msgs::msg::dds_::String_/RIHS01_df668c74…1a18`.
    #[test]
    fn data_keys_follow_the_design_doc() {
        assert_eq!(
            data_key(0, "/robot1/chatter", &STRING),
            "0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            data_key(0, "/r1/cmd_vel", &TWIST),
            "0/r1/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
        );
    }

    // docs/design.md, "Graph cache": the node token of `/talker` in the
    // root namespace, and its publisher on `/chatter` with default QoS
    // except depth 7 (`::,7:,:,:,,`).
    #[test]
    fn graph_tokens_follow_the_design_doc() {
        let zid = "aac3178e146ba6f1fc6e6a4085074494";
        assert_eq!(
            node_token(0, zid, 0, "/", "talker"),
            format!("@ros2_lv/0/{zid}/0/0/NN/%/%/talker")
        );
        assert_eq!(
            entity_token(
                0,
                zid,
                0,
                10,
                EntityKind::Publisher,
                "/",
                "talker",
                "/chatter",
                &STRING,
                &Qos::reliable(7)
            ),
            format!(
                "@ros2_lv/0/{zid}/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
            )
        );
        assert_eq!(
            node_token(3, zid, 1, "/r1", "newheel_body"),
            format!("@ros2_lv/3/{zid}/1/1/NN/%/%r1/newheel_body")
        );
    }

    #[test]
    fn qos_strings_leave_defaults_empty() {
        assert_eq!(Qos::reliable(7).to_keyexpr(), "::,7:,:,:,,");
        assert_eq!(Qos::latched(1).to_keyexpr(), ":1:,1:,:,:,,");
        assert_eq!(Qos::reliable(DEFAULT_DEPTH).to_keyexpr(), "::,:,:,:,,");
        assert_eq!(Qos::best_effort(5).to_keyexpr(), "2::,5:,:,:,,");
    }
}
