//! `tf2_msgs/msg/TFMessage` as a ROS 2 bag holds it: the message laid out field for field
//! (CDR through serde, the `cdr-encoding` crate RustDDS uses), its `ros2msg` definition with
//! every dependency (what a bag's schema record carries), and the mapping to and from
//! frametree's [`StampedTransform`] under the [`crate::planar`] rule.
//!
//! Field order is the wire format: serde serialises fields in declaration order, exactly as
//! the `.msg` files declare them, so these must not be reordered.

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};

use crate::planar::{self, Planar, PlanarError};
use crate::{FrameIdError, Stamp, StampedTransform};

/// The schema name of `/tf` and `/tf_static`.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";

/// The schema encoding of ROS 2 message definitions.
pub const ROS2MSG: &str = "ros2msg";

/// The message encoding of ROS 2 messages.
pub const CDR: &str = "cdr";

/// The full `ros2msg` definition of `tf2_msgs/msg/TFMessage`, with its dependencies as ROS 2's
/// recorder writes them (each after a line of `=` and `MSG: package/Type`).
pub const TF_MESSAGE_DEFINITION: &str = "\
geometry_msgs/TransformStamped[] transforms

================================================================================
MSG: geometry_msgs/TransformStamped
# This expresses a transform from coordinate frame header.frame_id
# to the coordinate frame child_frame_id at the time of header.stamp
std_msgs/Header header
string child_frame_id
Transform transform

================================================================================
MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp
string frame_id

================================================================================
MSG: builtin_interfaces/Time
# This message communicates ROS Time, which is the time in seconds and nanoseconds.
int32 sec
uint32 nanosec

================================================================================
MSG: geometry_msgs/Transform
# This represents the transform between two coordinate frames in free space.
Vector3 translation
Quaternion rotation

================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z

================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
";

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds (may be negative).
    pub sec: i32,
    /// Nanoseconds in the second, 0..1e9.
    pub nanosec: u32,
}

impl Time {
    /// The time of a stamp; seconds beyond `i32` saturate.
    pub fn from_stamp(stamp: Stamp) -> Time {
        let ns = stamp.as_nanos();
        let sec = ns.div_euclid(1_000_000_000).clamp(i32::MIN as i64, i32::MAX as i64);
        Time { sec: sec as i32, nanosec: ns.rem_euclid(1_000_000_000) as u32 }
    }

    /// The stamp of a time.
    pub fn stamp(self) -> Stamp {
        Stamp::from_nanos(self.sec as i64 * 1_000_000_000 + self.nanosec as i64)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was valid.
    pub stamp: Time,
    /// The frame the data is expressed in (for a transform: the parent).
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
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

/// `geometry_msgs/msg/Transform`: `parent_from_child` in 3-D.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// The child's origin in the parent.
    pub translation: Vector3,
    /// The child's orientation in the parent.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: one link of the tree at one time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// `parent_from_child`.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`: what `/tf` and `/tf_static` carry.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// The links.
    pub transforms: Vec<TransformStamped>,
}

/// Why a serialised message is not a `TFMessage`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CdrError {
    /// Shorter than the 4-byte encapsulation header.
    #[error("{len} bytes: too short for a CDR message")]
    TooShort {
        /// Its length.
        len: usize,
    },
    /// An encapsulation other than plain CDR (little or big endian).
    #[error("encapsulation {kind:#06x} is not plain CDR")]
    Encapsulation {
        /// The representation identifier.
        kind: u16,
    },
    /// The bytes do not decode as a `TFMessage`.
    #[error("not a tf2_msgs/msg/TFMessage: {detail}")]
    Malformed {
        /// What the decoder said.
        detail: String,
    },
}

/// Plain CDR, little endian: ROS 2's encapsulation header.
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Plain CDR, big endian.
const CDR_BE: [u8; 2] = [0x00, 0x00];

impl TfMessage {
    /// The message serialised as ROS 2 sends it: the encapsulation header (CDR, little
    /// endian), then the body.
    ///
    /// ```
    /// use frametree::bag::msgs::TfMessage;
    /// let msg = TfMessage { transforms: vec![Default::default()] };
    /// assert_eq!(TfMessage::decode(&msg.encode()).unwrap(), msg);
    /// ```
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(4 + 96 * self.transforms.len());
        out.extend_from_slice(&CDR_LE);
        // Writing plain data into a Vec cannot fail.
        cdr_encoding::to_writer::<_, LittleEndian, _>(&mut out, self).expect("a Vec takes every byte");
        out
    }

    /// A serialised message read back (either byte order).
    ///
    /// # Errors
    /// [`CdrError`] when the bytes are not a plain-CDR `TFMessage`.
    pub fn decode(bytes: &[u8]) -> Result<TfMessage, CdrError> {
        if bytes.len() < 4 {
            return Err(CdrError::TooShort { len: bytes.len() });
        }
        let (head, body) = bytes.split_at(4);
        let decoded = match [head[0], head[1]] {
            [0x00, 0x01] => cdr_encoding::from_bytes::<TfMessage, LittleEndian>(body),
            kind if kind == CDR_BE => cdr_encoding::from_bytes::<TfMessage, BigEndian>(body),
            _ => return Err(CdrError::Encapsulation { kind: u16::from_be_bytes([head[0], head[1]]) }),
        };
        decoded.map(|(msg, _)| msg).map_err(|e| CdrError::Malformed { detail: e.to_string() })
    }
}

/// Why a ROS transform is not a frametree link.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Not a planar rigid transform.
    #[error("{child}: {error}")]
    Planar {
        /// The child frame, as written.
        child: String,
        /// Why.
        error: PlanarError,
    },
    /// A frame name frametree cannot hold (after the leading `/` is stripped).
    #[error("frame {frame:?}: {reason}")]
    BadFrame {
        /// The name as written.
        frame: String,
        /// Why it is invalid.
        reason: FrameIdError,
    },
}

impl Refusal {
    /// Whether it is only a tilt (a planar link could be had with `project`), not broken data.
    pub fn is_tilt(&self) -> bool {
        matches!(self, Refusal::Planar { error: PlanarError::Tilted { .. }, .. })
    }
}

/// A frame name as tf2 reads it: without a leading `/`.
fn frame_name(ros: &str) -> &str {
    ros.strip_prefix('/').unwrap_or(ros)
}

/// The frametree link of a `TransformStamped`'s parts: names as tf2 reads them, the planar
/// rule.
///
/// # Errors
/// [`Refusal`]: tilted, not rigid (non-finite numbers), or a bad frame name.
pub(crate) fn to_stamped(
    frame_id: &str,
    child_frame_id: &str,
    stamp: Time,
    transform: &Transform,
    planar: Planar,
) -> Result<StampedTransform, Refusal> {
    let (parent, child) = (frame_name(frame_id), frame_name(child_frame_id));
    for (given, frame) in [(frame_id, parent), (child_frame_id, child)] {
        crate::frame::validate(frame)
            .map_err(|reason| Refusal::BadFrame { frame: given.to_owned(), reason })?;
    }
    let Transform { translation: Vector3 { x, y, z }, rotation: q } = *transform;
    let value = planar::to_se2([x, y, z], [q.x, q.y, q.z, q.w], planar)
        .map_err(|error| Refusal::Planar { child: child_frame_id.to_owned(), error })?;
    Ok(StampedTransform::new(parent, child, stamp.stamp(), value))
}

impl TransformStamped {
    /// The frametree link it stands for: names as tf2 reads them, the planar rule.
    ///
    /// # Errors
    /// [`Refusal`]: tilted, not rigid (non-finite numbers), or a bad frame name.
    pub fn to_stamped(&self, planar: Planar) -> Result<StampedTransform, Refusal> {
        to_stamped(&self.header.frame_id, &self.child_frame_id, self.header.stamp, &self.transform, planar)
    }

    /// The ROS transform of a frametree link (z = 0, a rotation about z).
    pub fn from_stamped(t: &StampedTransform) -> TransformStamped {
        let half = t.transform.theta() / 2.0;
        TransformStamped {
            header: Header { stamp: Time::from_stamp(t.stamp), frame_id: t.parent.to_string() },
            child_frame_id: t.child.to_string(),
            transform: Transform {
                translation: Vector3 { x: t.transform.x(), y: t.transform.y(), z: 0.0 },
                rotation: Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() },
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Se2;

    #[test]
    fn the_wire_bytes_are_ros2s() {
        // One transform, hand-laid as ROS 2 serialises it: header, u32 counts, NUL-terminated
        // strings, doubles aligned to 8 from the start of the body.
        let msg = TfMessage {
            transforms: vec![TransformStamped {
                header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "a".into() },
                child_frame_id: "bc".into(),
                transform: Transform {
                    translation: Vector3 { x: 1.0, ..Default::default() },
                    ..Default::default()
                },
            }],
        };
        let bytes = msg.encode();
        let mut want = vec![0, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 2, 0, 0, 0, b'a', 0, 0, 0];
        // "bc\0", then padding to the 8-byte boundary of the doubles (body offset 32).
        want.extend_from_slice(&[3, 0, 0, 0, b'b', b'c', 0, 0, 0, 0, 0, 0]);
        want.extend_from_slice(&1.0f64.to_le_bytes());
        assert_eq!(&bytes[..want.len()], &want[..]);
        assert_eq!(bytes.len(), want.len() + 6 * 8);
        assert_eq!(TfMessage::decode(&bytes).unwrap(), msg);
    }

    #[test]
    fn out_and_back_is_the_same_link_and_bad_input_is_refused() {
        let t =
            StampedTransform::new("map", "odom", Stamp::from_nanos(-1_500_000_000), Se2::new(1.0, 2.0, -2.5));
        let ros = TransformStamped::from_stamped(&t);
        assert_eq!(ros.header.stamp, Time { sec: -2, nanosec: 500_000_000 });
        let back = ros.to_stamped(Planar::default()).unwrap();
        assert_eq!((&back.parent, &back.child, back.stamp), (&t.parent, &t.child, t.stamp));
        assert!(back.transform.approx_eq(&t.transform, 1e-12));
        let mut nan = ros.clone();
        nan.transform.translation.x = f64::NAN;
        assert!(!nan.to_stamped(Planar::default()).unwrap_err().is_tilt());
        let mut tilted = ros;
        let [x, y, z, w] = planar::quaternion([0.0, 0.4, 0.0]);
        tilted.transform.rotation = Quaternion { x, y, z, w };
        assert!(tilted.to_stamped(Planar::default()).unwrap_err().is_tilt());
        assert!(tilted.to_stamped(Planar { project: true, ..Planar::default() }).is_ok());
        assert!(matches!(TfMessage::decode(&[0, 1, 0]), Err(CdrError::TooShort { .. })));
        assert!(matches!(TfMessage::decode(&[0, 7, 0, 0, 0]), Err(CdrError::Encapsulation { kind: 7 })));
        assert!(matches!(TfMessage::decode(&[0, 1, 0, 0, 9, 0, 0, 0]), Err(CdrError::Malformed { .. })));
    }
}
