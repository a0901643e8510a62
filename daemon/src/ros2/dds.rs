//! Joining the ROS 2 graph: the DDS participant (domain, which networks), the node, and the
//! two tf topics with the QoS tf2_ros itself uses, so that rclcpp/rclpy peers match them.

use std::net::IpAddr;

use ros2_client::dds::rustdds::{DomainParticipantBuilder, Topic};
use ros2_client::dds::{Context, Node};
use ros2_client::qos::{Durability, History, QosProfile, WhenFull};
use ros2_client::{Name, NodeName, NodeOptions};

use super::msgs::TfMessage;

/// `/tf`: reliable, volatile, keep last 100 (tf2_ros' `DynamicListenerQoS` and
/// `DynamicBroadcasterQoS`).
pub const TF_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .durability(Durability::Volatile)
    .history(History::KeepLast { depth: 100 });

/// `/tf_static`: reliable, transient local, keep last 1 (tf2_ros' `StaticListenerQoS` and
/// `StaticBroadcasterQoS`): a late joiner still gets the last message, which holds every
/// static link of its publisher.
pub const TF_STATIC_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .durability(Durability::TransientLocal)
    .history(History::KeepLast { depth: 1 });

/// Why the bridge could not join the ROS 2 graph.
#[derive(Debug, thiserror::Error)]
pub enum JoinError {
    /// The DDS participant could not be created (ports taken, no usable network).
    #[error("cannot join DDS domain {domain}: {detail}")]
    Participant {
        /// The domain.
        domain: u16,
        /// What RustDDS said.
        detail: String,
    },
    /// A node, topic, publisher or subscription could not be created.
    #[error("cannot create the ROS 2 {what}: {detail}")]
    Entity {
        /// Which.
        what: &'static str,
        /// What ros2-client said.
        detail: String,
    },
}

/// Maps an error of ros2-client to [`JoinError::Entity`] for `what`.
pub(super) fn failed<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> JoinError {
    move |e| JoinError::Entity { what, detail: format!("{e:?}") }
}

/// Which networks to use: `only` if given, else loopback alone when ROS 2's own environment
/// asks for it (`ROS_LOCALHOST_ONLY=1` or `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`), else all.
pub fn networks(only: &[IpAddr]) -> Vec<IpAddr> {
    if !only.is_empty() {
        return only.to_vec();
    }
    let env = |k: &str| std::env::var(k).unwrap_or_default();
    if env("ROS_LOCALHOST_ONLY") == "1"
        || env("ROS_AUTOMATIC_DISCOVERY_RANGE").eq_ignore_ascii_case("localhost")
    {
        return vec![IpAddr::from([127, 0, 0, 1])];
    }
    Vec::new()
}

/// A ROS 2 context on `domain`, restricted to the interfaces with the addresses in `networks`
/// (all interfaces when empty).
///
/// # Errors
/// [`JoinError::Participant`].
pub fn context(domain: u16, networks: &[IpAddr]) -> Result<Context, JoinError> {
    let participant = |e: &dyn std::fmt::Debug| JoinError::Participant { domain, detail: format!("{e:?}") };
    let mut builder = DomainParticipantBuilder::new(domain);
    if !networks.is_empty() {
        builder = builder.with_only_networks(networks.iter().copied());
    }
    let dp = builder.build().map_err(|e| participant(&e))?;
    Context::from_domain_participant(dp).map_err(|e| participant(&e))
}

/// The names of the two tf topics and the namespace they resolve in, as ROS 2 resolves them:
/// an absolute name (`/robot1/tf`) is itself, a relative one (`tf`) lies in the namespace.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TfTopics {
    /// The node's namespace (`/`, `/robot1`).
    pub namespace: String,
    /// The dynamic topic (`/tf`, tf2's default).
    pub tf: String,
    /// The static topic (`/tf_static`).
    pub tf_static: String,
}

impl Default for TfTopics {
    fn default() -> TfTopics {
        TfTopics { namespace: "/".into(), tf: "/tf".into(), tf_static: "/tf_static".into() }
    }
}

impl TfTopics {
    /// `topic` resolved in the namespace: (namespace, base name) as ros2-client's `Name`
    /// takes them.
    ///
    /// ```
    /// use frametree_daemon::ros2::dds::TfTopics;
    /// let t = TfTopics { namespace: "/robot1".into(), ..TfTopics::default() };
    /// assert_eq!(t.resolve("tf"), ("/robot1".to_owned(), "tf".to_owned()));
    /// assert_eq!(t.resolve("/robot2/tf"), ("/robot2".to_owned(), "tf".to_owned()));
    /// assert_eq!(t.resolve("/tf"), ("/".to_owned(), "tf".to_owned()));
    /// ```
    pub fn resolve(&self, topic: &str) -> (String, String) {
        let full = match topic.starts_with('/') {
            true => topic.to_owned(),
            false => format!("{}/{topic}", self.namespace.trim_end_matches('/')),
        };
        match full.rsplit_once('/') {
            Some(("", base)) => ("/".to_owned(), base.to_owned()),
            Some((ns, base)) => (ns.to_owned(), base.to_owned()),
            None => ("/".to_owned(), full),
        }
    }

    /// The resolved names, for logs: (`/robot1/tf`, `/robot1/tf_static`).
    pub fn full_names(&self) -> (String, String) {
        let full = |t: &str| {
            let (ns, base) = self.resolve(t);
            format!("{}/{base}", ns.trim_end_matches('/'))
        };
        (full(&self.tf), full(&self.tf_static))
    }

    /// ros2-client's `Name` of `topic`.
    ///
    /// # Errors
    /// [`JoinError::Entity`] for a name ROS 2 does not allow.
    pub fn name(&self, topic: &str) -> Result<Name, JoinError> {
        let (ns, base) = self.resolve(topic);
        Name::new(&ns, &base).map_err(failed("topic name"))
    }
}

/// A node named `name` in `namespace` (`/` for the root).
///
/// # Errors
/// [`JoinError::Entity`].
pub fn node(context: &Context, namespace: &str, name: &str) -> Result<Node, JoinError> {
    let name = NodeName::new(namespace, name).map_err(failed("node name"))?;
    context.new_node(name, NodeOptions::new()).map_err(failed("node"))
}

/// The two tf topics of `node`: (dynamic, static).
///
/// # Errors
/// [`JoinError::Entity`].
pub fn tf_topics(node: &Node, topics: &TfTopics) -> Result<(Topic, Topic), JoinError> {
    let topic = |name: &str, qos: &QosProfile| {
        node.create_topic(&topics.name(name)?, TfMessage::type_name(), qos).map_err(failed("topic"))
    };
    Ok((topic(&topics.tf, &TF_QOS)?, topic(&topics.tf_static, &TF_STATIC_QOS)?))
}
