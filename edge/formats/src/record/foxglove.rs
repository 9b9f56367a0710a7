//! The few Foxglove well-known schemas newheel writes (JSON encoding, schema
//! encoding `jsonschema`): `foxglove.FrameTransform`,
//! `foxglove.PoseInFrame` and `foxglove.SceneUpdate`, as serde structs and
//! their JSON schemas.
//!
//! Foxglove recognises these messages by their schema *name*; the schema
//! text is used for field lists (plots, message paths). The schemas here
//! are written for newheel and describe exactly the fields it writes (the
//! SceneUpdate entities carry cubes, arrows and texts; the other primitive
//! lists are written empty).

use serde::Serialize;
use serde_json::{Value, json};

/// Schema name of [`FrameTransform`].
pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
/// Schema name of [`PoseInFrame`].
pub const POSE_IN_FRAME: &str = "foxglove.PoseInFrame";
/// Schema name of [`SceneUpdate`].
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";

/// A timestamp: seconds and nanoseconds since the Unix epoch (or since the
/// start of a simulation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, 0 to 999 999 999.
    pub nsec: u32,
}

impl Time {
    /// From nanoseconds.
    pub fn from_ns(ns: u64) -> Self {
        Time {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// A 3-vector, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// A unit quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// A rotation of `yaw` rad about +z.
    pub fn yaw(yaw: f64) -> Self {
        let (s, c) = (yaw / 2.0).sin_cos();
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

/// A position and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    /// Position, m.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// The planar pose (`x`, `y` m, `yaw` rad) at height `z` m.
    pub fn planar(x: f64, y: f64, z: f64, yaw: f64) -> Self {
        Pose {
            position: Vector3 { x, y, z },
            orientation: Quaternion::yaw(yaw),
        }
    }
}

/// An RGBA colour, each component 0 to 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

/// `foxglove.FrameTransform`: where `child_frame_id` is in `parent_frame_id`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    /// When.
    pub timestamp: Time,
    /// Parent frame.
    pub parent_frame_id: String,
    /// Child frame.
    pub child_frame_id: String,
    /// Translation of the child in the parent, m.
    pub translation: Vector3,
    /// Rotation of the child in the parent.
    pub rotation: Quaternion,
}

/// `foxglove.PoseInFrame`: a timestamped pose in a named frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseInFrame {
    /// When.
    pub timestamp: Time,
    /// The frame.
    pub frame_id: String,
    /// The pose.
    pub pose: Pose,
}

/// A box primitive.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Size along each axis, m.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// An arrow primitive (identity orientation points along +x).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArrowPrimitive {
    /// Tail position and orientation.
    pub pose: Pose,
    /// Shaft length, m.
    pub shaft_length: f64,
    /// Shaft diameter, m.
    pub shaft_diameter: f64,
    /// Head length, m.
    pub head_length: f64,
    /// Head diameter, m.
    pub head_diameter: f64,
    /// Colour.
    pub color: Color,
}

/// A text label.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    /// Where.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Font size (px when `scale_invariant`).
    pub font_size: f64,
    /// Keep the size on screen constant.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// A duration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i64,
    /// Nanoseconds.
    pub nsec: u32,
}

/// One drawn entity; it replaces the earlier entity of the same `id`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    /// When.
    pub timestamp: Time,
    /// The frame its primitives are in.
    pub frame_id: String,
    /// Identity on its topic.
    pub id: String,
    /// How long it stays (zero: until replaced).
    pub lifetime: Duration,
    /// Follow `frame_id` as it moves.
    pub frame_locked: bool,
    /// Metadata (none).
    pub metadata: Vec<Value>,
    /// Arrows.
    pub arrows: Vec<ArrowPrimitive>,
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Spheres (none).
    pub spheres: Vec<Value>,
    /// Cylinders (none).
    pub cylinders: Vec<Value>,
    /// Lines (none).
    pub lines: Vec<Value>,
    /// Triangle lists (none).
    pub triangles: Vec<Value>,
    /// Texts.
    pub texts: Vec<TextPrimitive>,
    /// Models (none).
    pub models: Vec<Value>,
}

impl SceneEntity {
    /// An entity with no primitives yet, frame-locked, that stays until
    /// replaced.
    pub fn new(timestamp: Time, frame_id: &str, id: &str) -> Self {
        SceneEntity {
            timestamp,
            frame_id: frame_id.to_owned(),
            id: id.to_owned(),
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked: true,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// `foxglove.SceneUpdate`: entities to add or replace (no deletions).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    /// Deletions (none).
    pub deletions: Vec<Value>,
    /// Entities.
    pub entities: Vec<SceneEntity>,
}

fn time() -> Value {
    json!({"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}

fn numbers(title: &str, names: &[&str]) -> Value {
    let props: serde_json::Map<String, Value> = names
        .iter()
        .map(|n| ((*n).to_owned(), json!({"type": "number"})))
        .collect();
    json!({"type": "object", "title": title, "properties": props})
}

fn vector3() -> Value {
    numbers("foxglove.Vector3", &["x", "y", "z"])
}

fn quaternion() -> Value {
    numbers("foxglove.Quaternion", &["x", "y", "z", "w"])
}

fn color() -> Value {
    numbers("foxglove.Color", &["r", "g", "b", "a"])
}

fn pose() -> Value {
    json!({"type": "object", "title": "foxglove.Pose", "properties": {
        "position": vector3(), "orientation": quaternion()}})
}

fn array_of(item: Value) -> Value {
    json!({"type": "array", "items": item})
}

/// The JSON schema of `name` (one of [`FRAME_TRANSFORM`],
/// [`POSE_IN_FRAME`], [`SCENE_UPDATE`]); `None` for any other name.
pub fn schema(name: &str) -> Option<Value> {
    let s = match name {
        FRAME_TRANSFORM => json!({
            "title": FRAME_TRANSFORM,
            "description": "A transform between two named coordinate frames in 3D space",
            "type": "object",
            "properties": {
                "timestamp": time(),
                "parent_frame_id": {"type": "string"},
                "child_frame_id": {"type": "string"},
                "translation": vector3(),
                "rotation": quaternion()}}),
        POSE_IN_FRAME => json!({
            "title": POSE_IN_FRAME,
            "description": "A timestamped pose in a named coordinate frame",
            "type": "object",
            "properties": {"timestamp": time(), "frame_id": {"type": "string"}, "pose": pose()}}),
        SCENE_UPDATE => {
            let cube = json!({"type": "object", "title": "foxglove.CubePrimitive", "properties": {
                "pose": pose(), "size": vector3(), "color": color()}});
            let arrow = json!({"type": "object", "title": "foxglove.ArrowPrimitive", "properties": {
                "pose": pose(), "shaft_length": {"type": "number"},
                "shaft_diameter": {"type": "number"}, "head_length": {"type": "number"},
                "head_diameter": {"type": "number"}, "color": color()}});
            let text = json!({"type": "object", "title": "foxglove.TextPrimitive", "properties": {
                "pose": pose(), "billboard": {"type": "boolean"}, "font_size": {"type": "number"},
                "scale_invariant": {"type": "boolean"}, "color": color(),
                "text": {"type": "string"}}});
            let other = json!({"type": "object"});
            let entity = json!({"type": "object", "title": "foxglove.SceneEntity", "properties": {
                "timestamp": time(),
                "frame_id": {"type": "string"},
                "id": {"type": "string"},
                "lifetime": {"type": "object", "title": "duration", "properties": {
                    "sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0}}},
                "frame_locked": {"type": "boolean"},
                "metadata": array_of(other.clone()),
                "arrows": array_of(arrow),
                "cubes": array_of(cube),
                "spheres": array_of(other.clone()),
                "cylinders": array_of(other.clone()),
                "lines": array_of(other.clone()),
                "triangles": array_of(other.clone()),
                "texts": array_of(text),
                "models": array_of(other.clone())}});
            json!({
                "title": SCENE_UPDATE,
                "description": "An update to the entities displayed in a 3D scene",
                "type": "object",
                "properties": {"deletions": array_of(other), "entities": array_of(entity)}})
        }
        _ => return None,
    };
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_titled_objects() {
        for name in [FRAME_TRANSFORM, POSE_IN_FRAME, SCENE_UPDATE] {
            let s = schema(name).unwrap();
            assert_eq!(s["title"], name);
            assert_eq!(s["type"], "object");
        }
        assert!(schema("foxglove.Nothing").is_none());
    }

    #[test]
    fn messages_have_the_schema_fields() {
        let tf = FrameTransform {
            timestamp: Time::from_ns(1_500_000_000),
            parent_frame_id: "world".into(),
            child_frame_id: "r1/base_link".into(),
            translation: Vector3 {
                x: 1.0,
                y: 2.0,
                z: 0.0,
            },
            rotation: Quaternion::yaw(std::f64::consts::PI),
        };
        let v = serde_json::to_value(&tf).unwrap();
        assert_eq!(v["timestamp"]["sec"], 1);
        assert_eq!(v["timestamp"]["nsec"], 500_000_000);
        assert!((v["rotation"]["z"].as_f64().unwrap() - 1.0).abs() < 1e-12);
        let tf_schema = schema(FRAME_TRANSFORM).unwrap();
        for k in v.as_object().unwrap().keys() {
            assert!(
                tf_schema["properties"].get(k).is_some(),
                "{k} not in the schema"
            );
        }
        let e = serde_json::to_value(SceneEntity::new(Time::from_ns(0), "f", "id")).unwrap();
        let s = schema(SCENE_UPDATE).unwrap();
        let props = &s["properties"]["entities"]["items"]["properties"];
        for k in e.as_object().unwrap().keys() {
            assert!(props.get(k).is_some(), "{k} not in the entity schema");
        }
    }
}
