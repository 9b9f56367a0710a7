//! ROS 2 on rmw_zenoh's own wire format, with no ROS installation: the few
//! message types newheel speaks, their CDR codec, the data keys and graph
//! (liveliness) tokens rmw_zenoh writes, its QoS strings, the 33-byte
//! attachment and the entity GID.
//!
//! Sources: ros2/rmw_zenoh `docs/design.md` and
//! `rmw_zenoh_cpp/src/detail/{liveliness_utils,attachment_helpers,qos}.cpp`;
//! REP-2016 for the type hashes.

pub mod attachment;
pub mod cdr;
pub mod graph;
pub mod msg;
pub mod types;

pub use attachment::{Attachment, AttachmentError, gid_of};
pub use cdr::{CdrError, decode, encode};
pub use graph::{EntityKind, Qos, data_key, entity_token, mangle, node_token};
pub use types::RosType;
