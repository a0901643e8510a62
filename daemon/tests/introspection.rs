//! The introspection tools against a live daemon with a small tree: `frames` as text, JSON,
//! DOT and SVG; `monitor` with a pair; `echo --rate`; and the messages for no daemon and an
//! empty tree.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Daemon, TempDir, binary, client, eventually, run, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::{Se2, Stamp, StampedTransform};

/// map -> odom (static) -> base_link (dynamic, from a publisher) -> laser (static).
fn small_tree(root: &str) -> u64 {
    let c = client(root);
    c.insert_static(&StampedTransform::new("map", "odom", Stamp::now(), Se2::new(1.0, 0.0, 0.0))).unwrap();
    c.insert_static(&StampedTransform::new("base_link", "laser", Stamp::now(), Se2::new(0.2, 0.0, 0.0)))
        .unwrap();
    let mut p = PublisherBuilder::new().service(root).name("odometer").build().unwrap();
    for i in 0..5 {
        p.send(&StampedTransform::new("odom", "base_link", Stamp::now(), Se2::new(i as f64, 0.0, 0.0)))
            .unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    p.flush().unwrap();
    p.id()
}

fn stdout(args: &[&str]) -> String {
    let out = run(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn frames_prints_the_tree_as_text_json_dot_and_svg() {
    let daemon = Daemon::start(&unique_root("frames"), &[]);
    let publisher = small_tree(&daemon.root);
    let root = daemon.root.as_str();

    // The daemon notices the publisher's end at its next housekeeping (once a second).
    let dead = format!("publisher odometer {publisher:016x} (dead since ");
    let text = eventually(Duration::from_secs(5), || {
        Some(stdout(&["frames", "--service", root])).filter(|t| t.contains(&dead))
    })
    .unwrap_or_else(|| stdout(&["frames", "--service", root]));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "{text}");
    assert_eq!(lines[0], "map");
    assert!(lines[1].starts_with("  odom  [static, newest "), "{text}");
    assert!(lines[2].starts_with("    base_link  [dynamic, ") && lines[2].contains("5 samples"), "{text}");
    assert!(
        lines[2].contains(&format!("publisher odometer {publisher:016x} ("))
            && (lines[2].contains("alive since ") || lines[2].contains("dead since "))
            && lines[2].contains("delay "),
        "{text}"
    );
    assert!(lines[3].starts_with("      laser  [static"), "{text}");

    let json: serde_json::Value =
        serde_json::from_str(&stdout(&["frames", "--json", "--service", root])).unwrap();
    assert!(json["now_ns"].as_i64().unwrap() > 0);
    let frames = json["frames"].as_array().unwrap();
    let names: Vec<&str> = frames.iter().map(|f| f["frame"].as_str().unwrap()).collect();
    assert_eq!(names, ["base_link", "laser", "map", "odom"]);
    let base = &frames[0];
    assert_eq!((base["parent"].as_str(), base["kind"].as_str()), (Some("odom"), Some("dynamic")));
    assert_eq!(base["publisher"].as_str(), Some(format!("{publisher:016x}").as_str()));
    assert_eq!(base["samples"].as_u64(), Some(5));
    assert!(
        base["delay_ns"].as_i64().unwrap() >= 0
            && base["newest_ns"].as_i64().is_some()
            && base["rate_hz"].is_number()
    );
    assert_eq!((frames[2]["kind"].as_str(), frames[2]["parent"].is_null()), (Some("root"), true));
    assert!(frames[1]["publisher"].is_null() && frames[1]["delay_ns"].is_null(), "a static link has neither");
    let pubs = json["publishers"].as_array().unwrap();
    let p = pubs.iter().find(|p| p["publisher"] == format!("{publisher:016x}")).unwrap();
    assert_eq!(
        (p["updates"].as_u64(), p["refused"].as_u64(), p["gaps"].as_u64()),
        (Some(5), Some(0), Some(0))
    );

    let dot = stdout(&["frames", "--dot", "--service", root]);
    assert!(dot.starts_with("digraph {"), "{dot}");
    assert_eq!(dot.matches("->").count(), 3, "{dot}");
    for name in ["map", "odom", "base_link", "laser"] {
        assert!(dot.contains(&format!("label = \"{name}\"")), "{name} in {dot}");
    }

    let dir = TempDir::new("frames-svg");
    let file = dir.0.join("tree.svg");
    stdout(&["frames", "--svg", file.to_str().unwrap(), "--service", root]);
    let svg = std::fs::read_to_string(&file).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("the SVG parses as XML");
    let texts: Vec<&str> = doc.descendants().filter_map(|n| n.text()).collect();
    for name in ["map", "odom", "base_link", "laser"] {
        assert!(texts.contains(&name), "{name} named in the picture");
    }
}

#[test]
fn monitor_shows_links_and_the_chain_of_a_pair() {
    let daemon = Daemon::start(&unique_root("monitor"), &[]);
    let publisher = small_tree(&daemon.root);
    let view = stdout(&["monitor", "map", "laser", "--count", "1", "--service", &daemon.root]);
    let base = view.lines().find(|l| l.starts_with("odom -> base_link")).expect("the dynamic link");
    assert!(base.contains("dynamic") && base.contains("odometer"), "{view}");
    let _ = publisher;
    assert!(view.lines().any(|l| l.starts_with("map -> odom") && l.contains("static")), "{view}");
    assert!(view.contains("chain laser -> map: laser -> base_link -> odom -> map; net delay "), "{view}");
}

#[test]
fn echo_prints_at_its_rate_with_the_matrix() {
    let daemon = Daemon::start(&unique_root("echo-rate"), &[]);
    small_tree(&daemon.root);
    let rate = 20.0;
    let spawned = Instant::now();
    let mut child = Command::new(binary())
        .args(["echo", "map", "laser", "--rate", "20", "--service", &daemon.root])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    // It keeps printing the pose (5 of them), then it is stopped.
    let mut text = String::new();
    let mut poses = 0;
    while poses < 5 {
        let line = rx.recv_timeout(Duration::from_secs(30)).expect("echo keeps printing");
        poses += usize::from(line.starts_with("At time"));
        text.push_str(&line);
        text.push('\n');
    }
    child.kill().unwrap();
    let lived = spawned.elapsed();
    child.wait().unwrap();
    reader.join().unwrap();
    let poses = poses + rx.try_iter().filter(|l| l.starts_with("At time")).count();
    // At its rate, not a burst: it lived less than `lived`, and cannot have printed more
    // than the rate allows in that time, however fast or slow the machine.
    let allowed = (lived.as_secs_f64() * rate).ceil() as usize + 1;
    assert!(poses <= allowed, "{poses} poses in {lived:?} at {rate} Hz\n{text}");
    assert!(text.contains("- Matrix:") && text.contains(" deg)"), "{text}");
}

#[test]
fn no_daemon_and_an_empty_tree_say_so() {
    let absent = unique_root("frames-absent");
    for args in [vec!["frames"], vec!["monitor", "--count", "1"]] {
        let mut full = args.clone();
        full.extend(["--service", absent.as_str()]);
        let out = run(&full);
        assert!(!out.status.success(), "{full:?}");
        let msg = String::from_utf8_lossy(&out.stderr);
        assert_eq!(msg.lines().count(), 1, "one line: {msg}");
        // Not a timeout: the daemon is found absent.
        assert!(msg.contains("no frametree daemon serves"), "{msg}");
    }

    let daemon = Daemon::start(&unique_root("frames-empty"), &[]);
    let out = run(&["frames", "--service", &daemon.root]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is empty"));
    let json: serde_json::Value =
        serde_json::from_str(&stdout(&["frames", "--json", "--service", &daemon.root])).unwrap();
    assert_eq!(json["frames"].as_array().map(Vec::len), Some(0), "JSON stays a document");
}
