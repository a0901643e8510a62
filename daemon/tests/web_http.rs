//! `frametree web` over HTTP against a live daemon: the page and its assets, the JSON view with
//! its poses and lookup, the tree picture, bad requests refused, nothing but GET; the push
//! stream coalesced to at most 30 messages a second while a link updates at 1 kHz; the daemon
//! stopping and coming back; loopback unless told otherwise, and no answer to other Host names.

mod common;
mod web_common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use common::{Daemon, client, eventually, run, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::{Se2, Stamp, StampedTransform, TransformSource};
use web_common::{Events, Served, get_json, http, http_as};

/// map -> odom (static), odom -> base_link (dynamic, one update), base_link -> laser (static).
fn tree(root: &str) {
    let c = client(root);
    c.insert_static(&StampedTransform::new("map", "odom", Stamp::now(), Se2::new(1.0, 0.5, 0.3))).unwrap();
    c.insert_static(&StampedTransform::new("base_link", "laser", Stamp::now(), Se2::new(0.25, 0.0, 0.0)))
        .unwrap();
    let mut p = PublisherBuilder::new().service(root).build().unwrap();
    // A new publisher's first sends may find the daemon not yet connected to it: retry.
    let up = eventually(Duration::from_secs(10), || {
        let _ = p.send(&StampedTransform::new("odom", "base_link", Stamp::now(), Se2::new(2.0, 0.0, 0.0)));
        let _ = p.flush();
        (c.frames().ok()?.len() == 4).then_some(())
    });
    assert!(up.is_some(), "the tree was stored");
}

/// A publisher of odom -> base_link at `hz`, until dropped; counts what it sent.
struct Robot {
    stop: Arc<AtomicBool>,
    sent: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Robot {
    fn start(root: &str, hz: f64) -> Robot {
        let (stop, sent) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
        let thread = {
            let (root, stop, sent) = (root.to_owned(), stop.clone(), sent.clone());
            std::thread::spawn(move || {
                let mut p = PublisherBuilder::new().service(&root).build().unwrap();
                let period = Duration::from_secs_f64(1.0 / hz);
                let start = Instant::now();
                let mut n = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    let t = n as f64 / hz;
                    let pose = Se2::new(t.cos(), t.sin(), t);
                    n += 1;
                    if p.send(&StampedTransform::new("odom", "base_link", Stamp::now(), pose)).is_ok() {
                        sent.fetch_add(1, Ordering::Relaxed);
                    }
                    if let Some(rest) = (start + period * n as u32).checked_duration_since(Instant::now()) {
                        std::thread::sleep(rest);
                    }
                }
            })
        };
        Robot { stop, sent, thread: Some(thread) }
    }
}

impl Drop for Robot {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn web(root: &str) -> Served {
    Served::start(&["web", "--service", root, "--listen", "127.0.0.1:0"])
}

#[test]
fn the_page_its_assets_and_the_json_view() {
    let daemon = Daemon::start(&unique_root("web-http"), &[]);
    tree(&daemon.root);
    let served = web(&daemon.root);
    let addr = served.http;

    let page = http(addr, "GET", "/");
    assert_eq!(page.status, 200);
    assert!(page.header("content-type").unwrap().starts_with("text/html"));
    assert!(page.body.contains(r#"<script src="/app.js">"#) && page.body.contains("id=\"plan\""));
    let script = http(addr, "GET", "/app.js");
    assert!(script.header("content-type").unwrap().starts_with("text/javascript"));
    assert!(script.body.contains("new EventSource"), "the script reads the push stream");
    assert!(http(addr, "GET", "/style.css").header("content-type").unwrap().starts_with("text/css"));

    // On a loaded machine a poll may time out: the view says so, and the next poll recovers.
    let path = "/api/view?fixed=map&target=map&source=laser";
    let v = eventually(Duration::from_secs(10), || {
        Some(get_json(addr, path)).filter(|v| v["daemon"]["up"] == true)
    })
    .expect("the view of a live daemon");
    assert_eq!(v["service"], daemon.root.as_str());
    let frames: Vec<&str> =
        v["frames"].as_array().unwrap().iter().map(|f| f["frame"].as_str().unwrap()).collect();
    assert_eq!(frames, ["base_link", "laser", "map", "odom"]);
    let links = v["links"].as_array().unwrap();
    assert_eq!(links.len(), 3);
    let dynamic = links.iter().find(|l| l["child"] == "base_link").unwrap();
    assert_eq!(dynamic["kind"], "dynamic");
    assert!(dynamic["publisher"].is_string() && dynamic["lost"] == 0 && dynamic["refused"] == 0, "{dynamic}");
    assert!(dynamic["rate_hz"].is_number() && dynamic["delay_avg_ms"].is_number(), "{dynamic}");
    assert_eq!(links.iter().find(|l| l["child"] == "odom").unwrap()["rate_hz"], serde_json::Value::Null);

    // Poses in the fixed frame, and the lookup: laser in map = map_from_odom * odom_from_base * base_from_laser.
    assert_eq!(v["fixed"], "map");
    let expected = Se2::new(1.0, 0.5, 0.3) * Se2::new(2.0, 0.0, 0.0) * Se2::new(0.25, 0.0, 0.0);
    let laser = v["poses"].as_array().unwrap().iter().find(|p| p["frame"] == "laser").expect("laser's pose");
    let close = |a: &serde_json::Value, b: f64| (a.as_f64().unwrap() - b).abs() < 1e-9;
    assert!(close(&laser["pose"]["x"], expected.x()) && close(&laser["pose"]["y"], expected.y()), "{laser}");
    assert_eq!(v["poses"].as_array().unwrap().len(), 4);
    let lookup = &v["lookup"];
    assert!(close(&lookup["pose"]["theta"], expected.theta()), "{lookup}");
    let m = &lookup["matrix"];
    assert!(close(&m[0][0], expected.theta().cos()) && close(&m[1][0], expected.theta().sin()), "{m}");
    assert!(close(&m[0][2], expected.x()) && close(&m[2][2], 1.0), "{m}");
    assert!(v["tree_svg"].as_str().unwrap().contains(">base_link<"));

    // Another fixed frame, an unknown one, an impossible lookup.
    let v = get_json(addr, "/api/view?fixed=base_link");
    let map = v["poses"].as_array().unwrap().iter().find(|p| p["frame"] == "map").unwrap();
    let base_from_map = (Se2::new(1.0, 0.5, 0.3) * Se2::new(2.0, 0.0, 0.0)).inverse();
    assert!(close(&map["pose"]["x"], base_from_map.x()), "{map}");
    let v = get_json(addr, "/api/view?fixed=nowhere&target=map&source=nowhere");
    assert!(v["poses_error"].as_str().unwrap().contains("nowhere"), "{v}");
    assert!(v["lookup"]["error"].as_str().unwrap().contains("nowhere"), "{v}");
    assert_eq!(v["lookup"]["pose"], serde_json::Value::Null);

    let svg = http(addr, "GET", "/tree.svg");
    assert_eq!(svg.header("content-type"), Some("image/svg+xml"));
    assert!(svg.body.contains(">laser<") && svg.body.contains(">static<"), "{}", svg.body);

    // Bad requests change nothing and say why; nothing but GET exists.
    let bad = http(addr, "GET", "/api/events?target=map");
    assert_eq!((bad.status, bad.body.as_str()), (400, "give both target and source, or neither"));
    let long = "x".repeat(300);
    assert_eq!(http(addr, "GET", &format!("/api/view?fixed={long}")).status, 400);
    for method in ["POST", "PUT", "DELETE"] {
        assert_eq!(http(addr, method, "/api/view").status, 405, "{method}");
    }
    assert_eq!(http(addr, "GET", "/nothing").status, 404);
    // DNS rebinding: a page elsewhere whose name now points to 127.0.0.1 is not answered.
    let rebound = http_as(addr, "GET", "/api/view", &format!("evil.example:{}", addr.port()));
    assert_eq!(rebound.status, 403, "{}", rebound.body);
    assert!(rebound.body.contains("--allow-remote"), "{}", rebound.body);
    assert_eq!(http_as(addr, "GET", "/", &format!("localhost:{}", addr.port())).status, 200);
    assert_eq!(client(&daemon.root).frames().unwrap().len(), 4, "the tree is unchanged");
}

#[test]
fn the_push_stream_is_coalesced_to_30_messages_a_second_under_a_1_khz_link() {
    let daemon = Daemon::start(&unique_root("web-coalesce"), &[]);
    tree(&daemon.root);
    let robot = Robot::start(&daemon.root, 1000.0);
    let served = web(&daemon.root);
    let mut events = Events::open(served.http, "/api/events?target=map&source=base_link");
    assert_eq!(events.status, 200);
    let content_type = events.headers.iter().find(|(n, _)| n == "content-type").map(|(_, v)| v.as_str());
    assert_eq!(content_type, Some("text/event-stream"));

    let first = events.next().expect("a first message");
    assert_eq!(first["seq"], 0);
    assert!(first["tree_svg"].is_string(), "the first message carries the tree picture");
    let (sent_before, started) = (robot.sent.load(Ordering::Relaxed), Instant::now());
    // At least 3 s and 10 messages (a loaded machine may poll slower; never faster).
    let (mut messages, mut poses) = (0u64, Vec::new());
    let mut tree = first["tree_svg"].as_str().unwrap().to_owned();
    while started.elapsed() < Duration::from_secs(3)
        || (messages < 10 && started.elapsed() < Duration::from_secs(60))
    {
        let v = events.next().expect("the stream goes on");
        messages += 1;
        // The tree picture (rates and delays in it) comes only when it differs from the last one.
        if let Some(t) = v["tree_svg"].as_str() {
            assert_ne!(t, tree, "message {} repeats the tree picture", v["seq"]);
            t.clone_into(&mut tree);
        }
        if let Some(x) = v["lookup"]["pose"]["x"].as_f64() {
            poses.push(x);
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    let updates = robot.sent.load(Ordering::Relaxed) - sent_before;
    let rate = messages as f64 / elapsed;
    println!("{updates} updates ({:.0}/s) -> {messages} messages ({rate:.1}/s)", updates as f64 / elapsed);
    assert!(updates as f64 / elapsed > 500.0, "the link updated at {:.0} Hz only", updates as f64 / elapsed);
    // At most 30 a second (one more for the message in flight at each end of the window).
    assert!(messages as f64 <= 30.0 * elapsed + 2.0, "{messages} messages in {elapsed:.2} s");
    assert!(messages >= 10, "the stream is live: {messages} messages in {elapsed:.2} s");
    poses.dedup();
    assert!(poses.len() >= 5, "the lookup moves: {poses:?}");
}

#[test]
fn the_view_says_when_the_daemon_is_unavailable_and_recovers() {
    let mut daemon = Daemon::start(&unique_root("web-down"), &[]);
    tree(&daemon.root);
    let served = web(&daemon.root);
    let mut events = Events::open(served.http, "/api/events");
    let up = events.next().unwrap();
    assert!(up["daemon"]["up"] == true || up["frames"].as_array().unwrap().is_empty(), "{up}");

    daemon.stop();
    let down = std::iter::from_fn(|| events.next())
        .take(400)
        .find(|v| v["daemon"]["up"] == false)
        .expect("the stream says the daemon is away");
    assert!(down["daemon"]["reason"].as_str().unwrap().contains(&daemon.root), "{down}");
    let v = get_json(served.http, "/api/view");
    assert_eq!(v["daemon"]["up"], false, "{v}");

    daemon.restart();
    tree(&daemon.root);
    let back = std::iter::from_fn(|| events.next())
        .take(400)
        .find(|v| v["daemon"]["up"] == true && v["links"].as_array().unwrap().len() == 3)
        .expect("the same stream recovers by itself");
    assert_eq!(back["fixed"], "map");
}

#[test]
fn other_addresses_than_loopback_need_allow_remote() {
    let out = run(&["web", "--service", &unique_root("web-remote"), "--listen", "0.0.0.0:0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("0.0.0.0:0 is not a loopback address") && err.contains("--allow-remote"), "{err}");
    let out = run(&["web", "--service", "x", "--listen", "127.0.0.1:0", "--foxglove", "0.0.0.0:0"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--allow-remote"));
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let out = run(&["web", "--service", "x", "--listen", &addr]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains(&format!("cannot listen on {addr}")), "{err}");
}
