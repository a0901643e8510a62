//! The ROS 2 message types the bridge speaks, laid out field for field as ROS 2 puts them on
//! the wire (CDR through serde): `tf2_msgs/msg/TFMessage` and what it is made of.
//!
//! Field order is the wire format: serde serialises fields in declaration order, exactly as
//! the `.msg` files declare them, so these must not be reordered.

use ros2_client::builtin_interfaces::Time;
use ros2_client::{Message, MessageTypeName};
use serde::{Deserialize, Serialize};

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was valid.
    pub stamp: Time,
    /// The frame the data is expressed in (for a transform: the parent).
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// The child's origin in the parent.
    pub translation: Vector3,
    /// The child's orientation in the parent.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: one link of the tree at one time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

impl Message for TfMessage {}

impl TfMessage {
    /// Its ROS 2 type name, `tf2_msgs/msg/TFMessage`.
    pub fn type_name() -> MessageTypeName {
        MessageTypeName::new("tf2_msgs", "TFMessage")
    }
}
