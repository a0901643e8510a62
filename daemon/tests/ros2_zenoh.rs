//! `frametree ros2 --transport zenoh`, as frames cross hosts: two daemons (two "hosts" on this
//! machine), each with its bridge, the bridges zenoh peers of each other on loopback
//! (multicast scouting off, explicit endpoints, set as rmw_zenoh reads them from
//! `ZENOH_CONFIG_OVERRIDE`). Links published natively to the first daemon appear in the
//! second, statics too, and nothing comes back.

#![cfg(feature = "ros2-zenoh")]

mod common;

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::{Daemon, TempDir, client, eventually, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

/// A free TCP port on loopback (bound once, then released for the bridge to take).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

struct Bridge {
    child: Child,
    log: std::path::PathBuf,
    _dir: TempDir,
}

impl Bridge {
    fn start(root: &str, domain: u16, zenoh: String) -> Bridge {
        let dir = TempDir::new("ros2-zenoh");
        let log = dir.0.join("bridge.log");
        let child = Command::new(common::binary())
            .args(["ros2", "--transport", "zenoh", "--service", root, "--domain", &domain.to_string()])
            .env("ZENOH_CONFIG_OVERRIDE", zenoh)
            .env_remove("ZENOH_SESSION_CONFIG_URI")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .expect("spawn the bridge");
        Bridge { child, log, _dir: dir }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let _ = eventually(Duration::from_secs(5), || self.child.try_wait().ok().flatten());
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn frames_cross_between_two_daemons_over_zenoh_and_nothing_comes_back() {
    let (a, b) = (Daemon::start(&unique_root("zenoh-a"), &[]), Daemon::start(&unique_root("zenoh-b"), &[]));
    let domain = 40 + (std::process::id() % 50) as u16;
    let port = free_port();
    let peer = |more: &str| format!("mode=\"peer\";scouting/multicast/enabled=false;{more}");
    let bridge_a =
        Bridge::start(&a.root, domain, peer(&format!("listen/endpoints=[\"tcp/127.0.0.1:{port}\"]")));
    let bridge_b = Bridge::start(
        &b.root,
        domain,
        peer(&format!("listen/endpoints=[\"tcp/127.0.0.1:0\"];connect/endpoints=[\"tcp/127.0.0.1:{port}\"]")),
    );

    let (ca, cb) = (client(&a.root), client(&b.root));
    ca.insert_static(&StampedTransform::new("map", "odom", Stamp::now(), Se2::new(1.0, 2.0, 0.5))).unwrap();
    let mut odometry = PublisherBuilder::new().service(&a.root).name("odometry").build().unwrap();
    let mut k = 0;
    let crossed = eventually(Duration::from_secs(30), || {
        k += 1;
        odometry
            .send(&StampedTransform::new(
                "odom",
                "base_link",
                Stamp::now(),
                Se2::new(0.01 * k as f64, 0.0, 0.0),
            ))
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
        cb.lookup("map", "base_link", At::Latest).ok()
    });
    let seen =
        crossed.unwrap_or_else(|| panic!("nothing crossed:\nA: {}\nB: {}", bridge_a.log(), bridge_b.log()));
    let expected_odom = Se2::new(1.0, 2.0, 0.5);
    let odom = cb.lookup("map", "odom", At::Latest).expect("the static crossed");
    assert!(odom.transform.approx_eq(&expected_odom, 1e-12), "{odom:?}");
    assert!(seen.transform.y().is_finite());

    // B's links came from ROS: B's bridge does not send them back, and A has only its own.
    std::thread::sleep(Duration::from_millis(500));
    let a_links: Vec<String> = ca.links().unwrap().into_iter().map(|l| l.info.child.to_string()).collect();
    assert_eq!(a_links, ["base_link", "odom"], "nothing may come back to A");
    let from_a = ca.links().unwrap();
    assert!(from_a.iter().all(|l| l.publisher_id != 0 || l.info.child == "odom"));
}
