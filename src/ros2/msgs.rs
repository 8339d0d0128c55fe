//! The ROS 2 messages of the export, as serde types whose field order is
//! the `.msg` order (CDR is positional), and each type's `ros2msg` schema:
//! its definition followed by those of the types it uses, in the layout
//! `ros2 bag record` writes (`MSG: pkg/Name` after a line of 80 `=`).
//!
//! The bytes are made by the `cdr` crate ([`encode`]); nothing here
//! encodes by hand.

use serde::{Deserialize, Serialize};

/// builtin_interfaces/msg/Time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds since 1970 (ROS time is the wall clock's).
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds since 1970; the seconds saturate at
    /// `i32::MAX` (January 2038, the message's own limit).
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// std_msgs/msg/Header.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When.
    pub stamp: Time,
    /// In which frame.
    pub frame_id: String,
}

/// sensor_msgs/msg/JointState.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame (empty: joint space).
    pub header: Header,
    /// The joints' names, as in the URDF.
    pub name: Vec<String>,
    /// rad.
    pub position: Vec<f64>,
    /// rad/s.
    pub velocity: Vec<f64>,
    /// N m.
    pub effort: Vec<f64>,
}

/// geometry_msgs/msg/Point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// m.
    pub x: f64,
    /// m.
    pub y: f64,
    /// m.
    pub z: f64,
}

/// geometry_msgs/msg/PointStamped.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PointStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The point.
    pub point: Point,
}

/// geometry_msgs/msg/Vector3.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// geometry_msgs/msg/Quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// i.
    pub x: f64,
    /// j.
    pub y: f64,
    /// k.
    pub z: f64,
    /// Real part.
    pub w: f64,
}

/// geometry_msgs/msg/Transform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// m.
    pub translation: Vector3,
    /// Unit quaternion.
    pub rotation: Quaternion,
}

/// geometry_msgs/msg/TransformStamped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The frame it places.
    pub child_frame_id: String,
    /// The child frame in the parent's.
    pub transform: Transform,
}

/// tf2_msgs/msg/TFMessage.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// std_msgs/msg/String.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

/// diagnostic_msgs/msg/KeyValue.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// Name.
    pub key: String,
    /// Value, as text.
    pub value: String,
}

/// diagnostic_msgs/msg/DiagnosticStatus.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`OK`], [`WARN`] or [`ERROR`] (the message also has STALE = 3, unused here).
    pub level: u8,
    /// What is described.
    pub name: String,
    /// What happened.
    pub message: String,
    /// Which hardware (here: the process).
    pub hardware_id: String,
    /// The event's fields.
    pub values: Vec<KeyValue>,
}

/// DiagnosticStatus levels.
pub const OK: u8 = 0;
/// A warning.
pub const WARN: u8 = 1;
/// An error.
pub const ERROR: u8 = 2;

/// diagnostic_msgs/msg/DiagnosticArray.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp.
    pub header: Header,
    /// The statuses.
    pub status: Vec<DiagnosticStatus>,
}

/// A message's CDR bytes, little-endian with the 4-byte encapsulation
/// header ROS 2 writes (`00 01 00 00`), by the `cdr` crate.
pub fn encode<T: Serialize>(m: &T) -> Vec<u8> {
    // Serializing plain structs into a Vec cannot fail (no maps, no
    // size limit).
    cdr::serialize::<_, _, cdr::CdrLe>(m, cdr::Infinite).unwrap_or_default()
}

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const POINT: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const TRANSFORM: &str = "Vector3 translation\nQuaternion rotation\n";
const TRANSFORM_STAMPED: &str =
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n";
const KEY_VALUE: &str = "string key\nstring value\n";
const DIAGNOSTIC_STATUS: &str = "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n\
    byte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n";

/// The ROS 2 types of the export: name, and definition with those of the
/// types it uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Type {
    /// sensor_msgs/msg/JointState.
    JointState,
    /// geometry_msgs/msg/PointStamped.
    PointStamped,
    /// tf2_msgs/msg/TFMessage.
    TfMessage,
    /// std_msgs/msg/String.
    String,
    /// diagnostic_msgs/msg/DiagnosticArray.
    DiagnosticArray,
}

impl Type {
    /// `package/msg/Name`.
    pub fn name(self) -> &'static str {
        match self {
            Type::JointState => "sensor_msgs/msg/JointState",
            Type::PointStamped => "geometry_msgs/msg/PointStamped",
            Type::TfMessage => "tf2_msgs/msg/TFMessage",
            Type::String => "std_msgs/msg/String",
            Type::DiagnosticArray => "diagnostic_msgs/msg/DiagnosticArray",
        }
    }

    /// The `ros2msg` schema: the type's definition, then each type it
    /// uses after a separator line and `MSG: package/Name`.
    pub fn schema(self) -> String {
        let header = [
            ("std_msgs/Header", HEADER),
            ("builtin_interfaces/Time", TIME),
        ];
        let (main, deps): (&str, Vec<(&str, &str)>) = match self {
            Type::JointState => (
                "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
                header.to_vec(),
            ),
            Type::PointStamped => (
                "std_msgs/Header header\nPoint point\n",
                [&header[..], &[("geometry_msgs/Point", POINT)]].concat(),
            ),
            Type::TfMessage => (
                "geometry_msgs/TransformStamped[] transforms\n",
                [
                    &[("geometry_msgs/TransformStamped", TRANSFORM_STAMPED)][..],
                    &header,
                    &[
                        ("geometry_msgs/Transform", TRANSFORM),
                        ("geometry_msgs/Vector3", VECTOR3),
                        ("geometry_msgs/Quaternion", QUATERNION),
                    ],
                ]
                .concat(),
            ),
            Type::String => ("string data\n", Vec::new()),
            Type::DiagnosticArray => (
                "std_msgs/Header header\nDiagnosticStatus[] status\n",
                [
                    &header[..],
                    &[
                        ("diagnostic_msgs/DiagnosticStatus", DIAGNOSTIC_STATUS),
                        ("diagnostic_msgs/KeyValue", KEY_VALUE),
                    ],
                ]
                .concat(),
            ),
        };
        let mut s = main.to_string();
        for (name, def) in deps {
            s.push_str(&"=".repeat(80));
            s.push_str("\nMSG: ");
            s.push_str(name);
            s.push('\n');
            s.push_str(def);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bytes ROS 2 puts on the wire for a JointState, laid out by
    /// hand from the CDR rules (4-byte encapsulation header, then each
    /// field aligned to its size from the end of the header; strings
    /// with their length counting a NUL): the crate's output must be
    /// these.
    #[test]
    fn a_joint_state_is_the_cdr_ros_2_reads() {
        let m = JointState {
            header: Header {
                stamp: Time { sec: 7, nanosec: 9 },
                frame_id: "a".into(),
            },
            name: vec!["j".into()],
            position: vec![1.5],
            velocity: vec![],
            effort: vec![],
        };
        let b = encode(&m);
        let mut want = vec![0, 1, 0, 0];
        want.extend(7i32.to_le_bytes());
        want.extend(9u32.to_le_bytes());
        want.extend(2u32.to_le_bytes());
        want.extend(b"a\0");
        want.extend([0, 0]); // to 4
        want.extend(1u32.to_le_bytes());
        want.extend(2u32.to_le_bytes());
        want.extend(b"j\0");
        want.extend([0, 0]);
        want.extend(1u32.to_le_bytes());
        // At 32 from the header's end: aligned for the f64 without
        // padding (counted from the buffer's start it would need 4).
        want.extend(1.5f64.to_le_bytes());
        want.extend(0u32.to_le_bytes());
        want.extend(0u32.to_le_bytes());
        assert_eq!(b, want);
    }

    #[test]
    fn a_schema_names_each_type_it_uses_once() {
        let s = Type::TfMessage.schema();
        for dep in [
            "geometry_msgs/TransformStamped",
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Transform",
            "geometry_msgs/Vector3",
            "geometry_msgs/Quaternion",
        ] {
            assert_eq!(s.matches(&format!("\nMSG: {dep}\n")).count(), 1, "{dep}");
        }
        assert_eq!(Type::String.schema(), "string data\n");
        assert_eq!(
            Time::from_ns(1_700_000_000_123_456_789).nanosec,
            123_456_789
        );
        assert_eq!(Time::from_ns(u64::MAX).sec, i32::MAX);
    }
}
