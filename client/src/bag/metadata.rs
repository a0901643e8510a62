//! The `metadata.yaml` of a ROS 2 bag directory (rosbag2's bagfile information, version 5,
//! which ROS 2 Humble and later read), so that `ros2 bag info DIR` and `ros2 bag play DIR`
//! accept a directory with frametree's `.mcap` in it.

use super::msgs::{CDR, TF_MESSAGE};
use super::writer::{TF, TF_STATIC, WriteSummary, tf_qos};

/// The `metadata.yaml` of a bag directory holding the one file `file_name` (relative to the
/// directory) that `summary` describes.
///
/// ```
/// use frametree::bag::{WriteSummary, metadata_yaml};
/// let yaml = metadata_yaml("run_0.mcap", &WriteSummary { messages: 3, tf_messages: 2, tf_static_messages: 1, ..Default::default() });
/// assert!(yaml.starts_with("rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"));
/// assert!(yaml.contains("\n  message_count: 3\n") && yaml.contains("\n    - run_0.mcap\n"));
/// ```
pub fn metadata_yaml(file_name: &str, summary: &WriteSummary) -> String {
    let (start, end) = summary.span.map_or((0, 0), |(a, b)| (a.as_nanos(), b.as_nanos()));
    let duration = end - start;
    let mut topics = String::new();
    for (topic, count) in [(TF, summary.tf_messages), (TF_STATIC, summary.tf_static_messages)] {
        // The QoS profiles are one YAML string in the document, as rosbag2 writes them.
        let qos = tf_qos(topic).replace('\n', "\\n");
        topics.push_str(&format!(
            "    - topic_metadata:\n        name: {topic}\n        type: {TF_MESSAGE}\n        \
             serialization_format: {CDR}\n        offered_qos_profiles: \"{qos}\"\n      message_count: {count}\n"
        ));
    }
    format!(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  duration:\n    \
         nanoseconds: {duration}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n  \
         message_count: {messages}\n  topics_with_message_count:\n{topics}  compression_format: \"\"\n  \
         compression_mode: \"\"\n  relative_file_paths:\n    - {file_name}\n  files:\n    - path: {file_name}\n      \
         starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      \
         message_count: {messages}\n",
        messages = summary.messages
    )
}
