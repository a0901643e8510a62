//! `frametree ros2` against a real daemon and a real ROS 2 peer: a ros2-client node in this
//! process plays the ROS side (DDS on loopback only), publishing `/tf` and `/tf_static` and
//! subscribing to what the bridge sends. Statics published before the bridge starts reach it
//! (transient local), tilted transforms are refused and counted, frametree's own links reach
//! ROS (a late-joining subscriber still gets the statics), nothing echoes back, and a robot
//! on namespaced topics with a frame prefix keeps to its own part of the tree.

#![cfg(feature = "ros2")]

mod common;

use std::net::IpAddr;
use std::pin::pin;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use common::{Daemon, TempDir, client, eventually, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::{At, LookupError, Se2, Stamp, StampedTransform, TransformSource};
use frametree_daemon::ros2::dds::{self, TF_QOS, TF_STATIC_QOS, TfTopics};
use frametree_daemon::ros2::msgs::{Header, Quaternion, TfMessage, Transform, TransformStamped, Vector3};
use futures::StreamExt;
use ros2_client::builtin_interfaces::Time;

const LOOPBACK: IpAddr = IpAddr::V4(std::net::Ipv4Addr::LOCALHOST);

/// A DDS domain of its own for each test (and each run of the suite), so that parallel tests
/// never see each other's traffic.
fn domain(test: u16) -> u16 {
    100 + (std::process::id() % 30) as u16 * 4 + test
}

/// A ROS 2 transform of `child` in `parent`: translation (x, y, z), rotation (roll, pitch, yaw).
fn ros_transform(parent: &str, child: &str, stamp: Stamp, xyz: [f64; 3], rpy: [f64; 3]) -> TransformStamped {
    let [qx, qy, qz, qw] = frametree_daemon::planar::quaternion(rpy);
    TransformStamped {
        header: Header { stamp: Time::from_nanos(stamp.as_nanos()), frame_id: parent.to_owned() },
        child_frame_id: child.to_owned(),
        transform: Transform {
            translation: Vector3 { x: xyz[0], y: xyz[1], z: xyz[2] },
            rotation: Quaternion { x: qx, y: qy, z: qz, w: qw },
        },
    }
}

/// What the ROS peer received from others: (from /tf_static?, transform).
type Seen = Arc<Mutex<Vec<(bool, TransformStamped)>>>;

enum Say {
    Tf(TfMessage),
    Static(TfMessage),
}

/// A ROS 2 node on its own thread: publishes what it is told, records what others publish.
struct RosPeer {
    say: tokio::sync::mpsc::UnboundedSender<Say>,
    seen: Seen,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl RosPeer {
    fn start(domain: u16, name: &str) -> RosPeer {
        RosPeer::on(domain, name, TfTopics::default())
    }

    /// A peer on the tf topics `topics` (its node in their namespace).
    fn on(domain: u16, name: &str, topics: TfTopics) -> RosPeer {
        let (say, mut heard) = tokio::sync::mpsc::unbounded_channel();
        let seen: Seen = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let (seen2, stop2, name) = (seen.clone(), stop.clone(), name.to_owned());
        let (ready_tx, ready) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread().enable_time().build().expect("runtime");
            rt.block_on(async move {
                let context = dds::context(domain, &[LOOPBACK]).expect("ROS 2 context");
                let mut node = dds::node(&context, &topics.namespace, &name).expect("node");
                let (tf, tf_static) = dds::tf_topics(&node, &topics).expect("topics");
                let tf_pub = node.create_publisher::<TfMessage>(&tf, Some(TF_QOS)).expect("publisher");
                let static_pub =
                    node.create_publisher::<TfMessage>(&tf_static, Some(TF_STATIC_QOS)).expect("publisher");
                let tf_sub = node.create_subscription::<TfMessage>(&tf, Some(TF_QOS)).expect("subscription");
                let static_sub = node
                    .create_subscription::<TfMessage>(&tf_static, Some(TF_STATIC_QOS))
                    .expect("subscription");
                let own = [tf_pub.gid(), static_pub.gid()];
                let mut spin = pin!(node.spinner().expect("spinner").spin());
                let mut tf_in = pin!(tf_sub.async_stream());
                let mut static_in = pin!(static_sub.async_stream());
                let mut tick = tokio::time::interval(Duration::from_millis(20));
                ready_tx.send(()).expect("ready");
                loop {
                    tokio::select! {
                        _ = &mut spin => break,
                        Some(Ok((msg, info))) = tf_in.next() => if !own.contains(&info.publisher_gid()) {
                            seen2.lock().unwrap().extend(msg.transforms.into_iter().map(|t| (false, t)));
                        },
                        Some(Ok((msg, info))) = static_in.next() => if !own.contains(&info.publisher_gid()) {
                            seen2.lock().unwrap().extend(msg.transforms.into_iter().map(|t| (true, t)));
                        },
                        Some(say) = heard.recv() => match say {
                            Say::Tf(m) => tf_pub.async_publish(m).await.expect("publish /tf"),
                            Say::Static(m) => static_pub.async_publish(m).await.expect("publish /tf_static"),
                        },
                        _ = tick.tick() => if stop2.load(Ordering::Relaxed) { break },
                    }
                }
            });
        });
        ready.recv_timeout(Duration::from_secs(20)).expect("the ROS peer did not start");
        RosPeer { say, seen, stop, thread: Some(thread) }
    }

    fn tf(&self, transforms: Vec<TransformStamped>) {
        self.say.send(Say::Tf(TfMessage { transforms })).expect("peer alive");
    }

    fn tf_static(&self, transforms: Vec<TransformStamped>) {
        self.say.send(Say::Static(TfMessage { transforms })).expect("peer alive");
    }

    /// The last transform of `child` received from another node, on /tf_static or /tf.
    fn last(&self, is_static: bool, child: &str) -> Option<TransformStamped> {
        let seen = self.seen.lock().unwrap();
        seen.iter().rev().find(|(s, t)| *s == is_static && t.child_frame_id == child).map(|(_, t)| t.clone())
    }

    fn children_seen(&self) -> Vec<String> {
        self.seen.lock().unwrap().iter().map(|(_, t)| t.child_frame_id.clone()).collect()
    }
}

impl Drop for RosPeer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `frametree ros2` as a child process, its log in a file.
struct Bridge {
    child: Option<Child>,
    log: std::path::PathBuf,
    _dir: TempDir,
}

impl Bridge {
    fn start(root: &str, domain: u16, extra: &[&str]) -> Bridge {
        let dir = TempDir::new("ros2-bridge");
        let log = dir.0.join("bridge.log");
        let child = Command::new(common::binary())
            .args(["ros2", "--service", root, "--domain", &domain.to_string(), "--interface", "127.0.0.1"])
            .args(extra)
            .env_remove("ROS_DOMAIN_ID")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).expect("log file"))
            .spawn()
            .expect("spawn the bridge");
        Bridge { child: Some(child), log, _dir: dir }
    }

    /// Stops it with SIGTERM; its exit status and log.
    fn stop(&mut self) -> (std::process::ExitStatus, String) {
        let mut child = self.child.take().expect("running");
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let status =
            eventually(Duration::from_secs(10), || child.try_wait().expect("wait")).unwrap_or_else(|| {
                let _ = child.kill();
                panic!("the bridge did not stop within 10 s of SIGTERM");
            });
        (status, std::fs::read_to_string(&self.log).unwrap_or_default())
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

#[test]
fn ros_transforms_reach_frametree_statics_late_and_tilts_refused() {
    let root = unique_root("ros2-in");
    let _daemon = Daemon::start(&root, &[]);
    let domain = domain(0);
    let ros = RosPeer::start(domain, "robot");
    let t0 = Stamp::now();
    // Published before the bridge exists: transient local must still bring them.
    ros.tf_static(vec![
        // A laser 0.3 m above the base: z is dropped.
        ros_transform("/base_link", "laser", t0, [0.5, 0.0, 0.3], [0.0, 0.0, 0.0]),
        // A camera pitched down 0.5 rad: not planar, refused.
        ros_transform("base_link", "camera", t0, [0.2, 0.0, 0.5], [0.0, 0.5, 0.0]),
    ]);
    std::thread::sleep(Duration::from_millis(500));
    let mut bridge = Bridge::start(&root, domain, &["--direction", "in"]);

    let client = client(&root);
    // /tf at 50 Hz until the path odom -> laser answers.
    let mut i = 0;
    let found = eventually(Duration::from_secs(30), || {
        i += 1;
        let stamp = Stamp::from_nanos(t0.as_nanos() + i * 20_000_000);
        ros.tf(vec![ros_transform("/odom", "/base_link", stamp, [1.0, 2.0, 0.0], [0.0, 0.0, 0.25])]);
        std::thread::sleep(Duration::from_millis(20));
        client.lookup("odom", "laser", At::Latest).ok()
    })
    .expect("odom -> laser never reached frametree through the bridge");
    let expected = Se2::new(1.0, 2.0, 0.25) * Se2::new(0.5, 0.0, 0.0);
    assert!(found.transform.approx_eq(&expected, 1e-9), "{found:?}");
    assert!(
        matches!(
            client.lookup("base_link", "camera", At::Latest),
            Err(frametree::ipc::ClientError::Lookup(LookupError::UnknownFrame { .. }))
        ),
        "the tilted camera must be refused"
    );

    let (status, log) = bridge.stop();
    assert!(status.success(), "bridge exit {status:?}:\n{log}");
    assert!(
        log.contains("refused from ROS: tilted out of the plane") && log.contains("pitch 0.500000"),
        "{log}"
    );
    assert!(log.contains("tilted 1,"), "the summary counts the tilted camera once:\n{log}");
}

#[test]
fn frametree_links_reach_ros_and_nothing_echoes() {
    let root = unique_root("ros2-out");
    let _daemon = Daemon::start(&root, &[]);
    let domain = domain(1);
    let ros = RosPeer::start(domain, "viewer");
    let client = client(&root);
    client
        .insert_static(&StampedTransform::new("world", "map", Stamp::now(), Se2::new(1.0, 2.0, 0.5)))
        .expect("static stored");
    let mut bridge = Bridge::start(&root, domain, &[]);
    let mut publisher = PublisherBuilder::new().service(&root).build().expect("publisher");

    // frametree's own dynamic link, and a ROS-born one that must not come back from the bridge.
    let mut k = 0;
    let seen = eventually(Duration::from_secs(30), || {
        k += 1;
        let stamp = Stamp::now();
        publisher
            .send(&StampedTransform::new("map", "robot", stamp, Se2::new(0.01 * k as f64, 0.0, 0.0)))
            .expect("send");
        ros.tf(vec![ros_transform("map", "ros_only", stamp, [3.0, 0.0, 0.0], [0.0, 0.0, 0.0])]);
        std::thread::sleep(Duration::from_millis(20));
        Some(()).filter(|_| ros.last(false, "robot").is_some() && ros.last(true, "map").is_some())
    });
    assert!(seen.is_some(), "frametree's links never reached ROS; seen {:?}", ros.children_seen());
    let map = ros.last(true, "map").unwrap();
    assert_eq!(
        (map.header.frame_id.as_str(), map.transform.translation.x, map.transform.translation.y),
        ("world", 1.0, 2.0)
    );
    assert!(
        (map.transform.rotation.z - 0.25f64.sin()).abs() < 1e-12
            && (map.transform.rotation.w - 0.25f64.cos()).abs() < 1e-12
    );
    let robot = ros.last(false, "robot").unwrap();
    assert_eq!(robot.header.frame_id, "map");

    // The ROS-born link did reach frametree, and was not sent back.
    let ros_only = eventually(Duration::from_secs(10), || {
        ros.tf(vec![ros_transform("map", "ros_only", Stamp::now(), [3.0, 0.0, 0.0], [0.0, 0.0, 0.0])]);
        std::thread::sleep(Duration::from_millis(20));
        client.lookup("map", "ros_only", At::Latest).ok()
    });
    assert!(ros_only.is_some(), "ros_only never reached frametree");
    // A link of frametree's own, stored after ros_only: once it reached ROS, the bridge has read
    // the links with ros_only among them, and must not have sent it back.
    let marker = eventually(Duration::from_secs(30), || {
        let stamp = Stamp::now();
        publisher.send(&StampedTransform::new("map", "marker", stamp, Se2::identity())).expect("send");
        std::thread::sleep(Duration::from_millis(20));
        ros.last(false, "marker")
    });
    assert!(marker.is_some(), "the marker never reached ROS");
    assert!(!ros.children_seen().iter().any(|c| c == "ros_only"), "the bridge echoed a ROS link back");

    // A late joiner on the ROS side still gets frametree's statics.
    let late = RosPeer::start(domain, "late_viewer");
    let got = eventually(Duration::from_secs(20), || late.last(true, "map"));
    assert!(got.is_some(), "a late ROS subscriber did not get /tf_static");

    let (status, log) = bridge.stop();
    assert!(status.success(), "bridge exit {status:?}:\n{log}");
}

#[test]
fn namespaced_topics_and_a_frame_prefix_keep_a_robot_apart() {
    let root = unique_root("ros2-ns");
    let _daemon = Daemon::start(&root, &[]);
    let domain = domain(2);
    let robot1 = TfTopics { namespace: "/robot1".into(), tf: "tf".into(), tf_static: "tf_static".into() };
    let ros = RosPeer::on(domain, "robot1_driver", robot1);
    let outsider = RosPeer::start(domain, "outsider");
    let client = client(&root);
    // frametree's own: robot1's place in the shared map, and another robot's.
    client
        .insert_static(&StampedTransform::new("map", "robot1/odom", Stamp::now(), Se2::new(5.0, 0.0, 0.0)))
        .unwrap();
    client
        .insert_static(&StampedTransform::new("map", "robot2/odom", Stamp::now(), Se2::new(9.0, 0.0, 0.0)))
        .unwrap();
    let mut bridge = Bridge::start(
        &root,
        domain,
        &["--tf-topic", "/robot1/tf", "--tf-static-topic", "/robot1/tf_static", "--frame-prefix", "robot1/"],
    );
    let t0 = Stamp::now();
    let mut publisher = PublisherBuilder::new().service(&root).build().expect("publisher");
    // On /tf (not the robot's topic): must never reach frametree.
    outsider.tf(vec![ros_transform("odom", "intruder", t0, [1.0, 0.0, 0.0], [0.0; 3])]);
    let mut i = 0;
    let arrived = eventually(Duration::from_secs(30), || {
        i += 1;
        let stamp = Stamp::from_nanos(t0.as_nanos() + i * 20_000_000);
        ros.tf(vec![ros_transform("odom", "base_link", stamp, [1.0, 0.0, 0.0], [0.0; 3])]);
        publisher
            .send(&StampedTransform::new(
                "robot1/base_link",
                "robot1/arm",
                Stamp::now(),
                Se2::new(0.2, 0.0, 0.0),
            ))
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
        let in_tree = client.lookup("map", "robot1/base_link", At::Latest).ok();
        in_tree.filter(|_| ros.last(false, "arm").is_some() && ros.last(true, "odom").is_some())
    });
    let in_tree = arrived.unwrap_or_else(|| panic!("no round trip; ROS saw {:?}", ros.children_seen()));
    assert!(in_tree.transform.approx_eq(&Se2::new(6.0, 0.0, 0.0), 1e-9), "{in_tree:?}");
    // Out: without the prefix, on the robot's topics; the global parent stays global.
    let arm = ros.last(false, "arm").unwrap();
    assert_eq!(arm.header.frame_id, "base_link");
    let odom = ros.last(true, "odom").unwrap();
    assert_eq!((odom.header.frame_id.as_str(), odom.transform.translation.x), ("map", 5.0));
    // The other robot's static was in the same /tf_static message set and did not go out; the
    // outsider's /tf never came in (the round trip above came after it was sent).
    assert!(!ros.children_seen().iter().any(|c| c.contains("robot2")), "{:?}", ros.children_seen());
    assert!(!outsider.children_seen().iter().any(|c| c == "arm"), "frametree's links went to /tf too");
    for frame in ["intruder", "robot1/intruder"] {
        assert!(
            matches!(
                client.lookup("map", frame, At::Latest),
                Err(frametree::ipc::ClientError::Lookup(LookupError::UnknownFrame { .. }))
            ),
            "{frame} came in from the wrong topic"
        );
    }
    let (status, log) = bridge.stop();
    assert!(status.success(), "bridge exit {status:?}:\n{log}");
    assert!(log.contains("/robot1/tf"), "the log names the topics:\n{log}");
}

/// Publishes `odom -> base_link` on /tf every 20 ms until frametree answers it.
fn drive_until_seen(
    ros: &RosPeer,
    client: &frametree::ipc::Client,
    t0: Stamp,
    i: &mut i64,
) -> Option<StampedTransform> {
    eventually(Duration::from_secs(30), || {
        *i += 1;
        let stamp = Stamp::from_nanos(t0.as_nanos() + *i * 20_000_000);
        ros.tf(vec![ros_transform("odom", "base_link", stamp, [1.0, 0.0, 0.0], [0.0; 3])]);
        std::thread::sleep(Duration::from_millis(20));
        client.lookup("odom", "base_link", At::Latest).ok().filter(|t| t.stamp == stamp)
    })
}

#[test]
fn the_bridge_rides_out_a_daemon_restart() {
    let root = unique_root("ros2-restart");
    let mut daemon = Daemon::start(&root, &[]);
    let domain = domain(3);
    let ros = RosPeer::start(domain, "driver");
    let mut bridge = Bridge::start(&root, domain, &["--direction", "in"]);
    let client = client(&root);
    let (t0, mut i) = (Stamp::now(), 0);
    assert!(drive_until_seen(&ros, &client, t0, &mut i).is_some(), "nothing reached the first daemon");
    daemon.kill9();
    // While the daemon is away, /tf keeps coming; then a new daemon on the same root.
    for _ in 0..10 {
        i += 1;
        let stamp = Stamp::from_nanos(t0.as_nanos() + i * 20_000_000);
        ros.tf(vec![ros_transform("odom", "base_link", stamp, [1.0, 0.0, 0.0], [0.0; 3])]);
        std::thread::sleep(Duration::from_millis(50));
    }
    daemon.restart();
    assert!(
        drive_until_seen(&ros, &client, t0, &mut i).is_some(),
        "the bridge did not go on with the new daemon"
    );
    let (status, log) = bridge.stop();
    assert!(status.success(), "bridge exit {status:?}:\n{log}");
    assert!(
        log.contains("updates from ROS are not delivered") && log.contains("the daemon takes updates again"),
        "the outage and the recovery are reported:\n{log}"
    );
    assert!(log.contains("bridge stopped: from ROS: received"), "the last counters:\n{log}");
    assert!(!log.contains("ERROR"), "a normal stop logs no errors:\n{log}");
    assert!(!log.contains("ROS_DISTRO") && !log.contains("Broken pipe"), "no dependency chatter:\n{log}");
}
