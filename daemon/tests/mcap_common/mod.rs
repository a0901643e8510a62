//! Bags laid out as ROS 2's recorder lays them out, written with the raw `mcap` crate and the
//! bridge's own message types (not frametree's bag writer): profile `ros2`, zstd chunks (or lz4,
//! or none),
//! `tf2_msgs/msg/TFMessage` in `ros2msg`, CDR messages, and no QoS metadata.

#![allow(dead_code)] // each test file uses its own part

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use frametree_daemon::planar::quaternion;
use frametree_daemon::ros2::msgs::{Header, Quaternion, TfMessage, Transform, TransformStamped, Vector3};
use ros2_client::builtin_interfaces::Time;

/// The definition as a `ros2msg` schema (what the reader needs is the name; the text is
/// carried as recorders carry it).
const TF_DEFINITION: &str = "geometry_msgs/TransformStamped[] transforms\n\
================================================================================\n\
MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n";

/// A bag being written the way another recorder writes it.
pub struct ForeignBag {
    pub writer: mcap::Writer<BufWriter<File>>,
    sequence: u32,
}

impl ForeignBag {
    /// A `ros2` bag of zstd chunks of `chunk_size` bytes.
    pub fn create(path: &Path, chunk_size: u64) -> ForeignBag {
        ForeignBag::create_with(path, chunk_size, Some(mcap::Compression::Zstd))
    }

    /// A `ros2` bag of chunks of `chunk_size` bytes compressed with `compression` (or not).
    pub fn create_with(path: &Path, chunk_size: u64, compression: Option<mcap::Compression>) -> ForeignBag {
        let file = BufWriter::new(File::create(path).expect("create the bag"));
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library("libmcap 1.4 (as rosbag2_storage_mcap)")
            .compression(compression)
            .chunk_size(Some(chunk_size))
            .create(file)
            .expect("mcap writer");
        ForeignBag { writer, sequence: 0 }
    }

    /// A channel of `schema` on `topic`, with no metadata at all.
    pub fn channel(&mut self, topic: &str, schema: &str, encoding: &str) -> u16 {
        let id = self.writer.add_schema(schema, "ros2msg", TF_DEFINITION.as_bytes()).expect("schema");
        self.writer.add_channel(id, topic, encoding, &BTreeMap::new()).expect("channel")
    }

    /// A `/tf` or `/tf_static` channel.
    pub fn tf_channel(&mut self, topic: &str) -> u16 {
        self.channel(topic, "tf2_msgs/msg/TFMessage", "cdr")
    }

    /// Writes a message received at `log_ns`.
    pub fn write(&mut self, channel: u16, log_ns: i64, data: &[u8]) {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: log_ns as u64,
            publish_time: log_ns as u64,
        };
        self.sequence += 1;
        self.writer.write_to_known_channel(&header, data).expect("message");
    }

    pub fn finish(mut self) {
        self.writer.finish().expect("finish");
    }
}

/// A TFMessage as ROS 2 puts it on the wire: encapsulation (CDR, little endian), then the body.
pub fn cdr(transforms: Vec<TransformStamped>) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    out.extend(cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&TfMessage { transforms }).expect("cdr"));
    out
}

/// One transform in 3-D: translation and roll, pitch, yaw.
pub fn transform(parent: &str, child: &str, stamp_ns: i64, xyz: [f64; 3], rpy: [f64; 3]) -> TransformStamped {
    let [x, y, z, w] = quaternion(rpy);
    TransformStamped {
        header: Header { stamp: Time::from_nanos(stamp_ns), frame_id: parent.to_owned() },
        child_frame_id: child.to_owned(),
        transform: Transform {
            translation: Vector3 { x: xyz[0], y: xyz[1], z: xyz[2] },
            rotation: Quaternion { x, y, z, w },
        },
    }
}
