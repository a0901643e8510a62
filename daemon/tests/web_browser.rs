//! The web view in a real browser: headless Chromium (driven over the DevTools protocol) loads
//! the page of `frametree demo --web` while the demo's robot drives, and the DOM shows every
//! frame's label, a pose that moves between two reads, the links table and the lookup box; a
//! screenshot is saved. Then, against a daemon of its own, the page shows "daemon unavailable"
//! when the daemon stops and recovers by itself when it is back. Without a Chromium these tests
//! fail, saying what to install: they never pass silently.

mod common;
mod web_common;

use std::time::Duration;

use common::{Daemon, TempDir, client, unique_root};
use frametree::{Se2, Stamp, StampedTransform};
use web_common::{Browser, Served};

/// The plan view's frames: name -> [x, y, θ], from the DOM.
const PLAN: &str = r#"JSON.stringify(Object.fromEntries([...document.querySelectorAll('#plan g.frame')].map(g =>
    [g.querySelector('text.label').textContent, [+g.dataset.x, +g.dataset.y, +g.dataset.theta]])))"#;

fn plan(browser: &mut Browser, wanted: usize) -> serde_json::Map<String, serde_json::Value> {
    let v = browser.eval_until(PLAN, Duration::from_secs(30), |v| {
        serde_json::from_str::<serde_json::Value>(v.as_str().unwrap_or("{}"))
            .is_ok_and(|m| m.as_object().is_some_and(|m| m.len() >= wanted))
    });
    serde_json::from_str::<serde_json::Value>(v.as_str().unwrap()).unwrap().as_object().unwrap().clone()
}

#[test]
fn the_page_of_demo_web_shows_the_moving_tree_in_chromium() {
    let profile = TempDir::new("web-browser-demo");
    let plot = profile.0.join("demo.svg");
    let served = Served::start(&[
        "demo",
        "--web",
        "--listen",
        "127.0.0.1:0",
        "--seconds",
        "120",
        "--svg",
        plot.to_str().unwrap(),
    ]);
    let mut browser = Browser::open(&served.url(), &profile.0.join("profile"));

    let first = plan(&mut browser, 4);
    let mut names: Vec<&str> = first.keys().map(String::as_str).collect();
    names.sort_unstable();
    assert_eq!(names, ["base_link", "laser", "map", "odom"], "{first:?}");
    // map is the root and the default fixed frame; odom sits where the demo stored it.
    let at = |m: &serde_json::Map<String, serde_json::Value>, f: &str, i: usize| m[f][i].as_f64().unwrap();
    assert_eq!((at(&first, "map", 0), at(&first, "map", 1), at(&first, "map", 2)), (0.0, 0.0, 0.0));
    assert!((at(&first, "odom", 0) - 1.0).abs() < 1e-9 && (at(&first, "odom", 2) - 0.3).abs() < 1e-9);

    // The robot drives a figure eight at 1.2 m/s: a second read a second later has moved.
    std::thread::sleep(Duration::from_secs(1));
    let second = plan(&mut browser, 4);
    let moved = (at(&second, "base_link", 0) - at(&first, "base_link", 0))
        .hypot(at(&second, "base_link", 1) - at(&first, "base_link", 1));
    assert!(moved > 0.1, "base_link moved {moved} m in a second: {first:?} then {second:?}");
    assert_eq!(at(&second, "odom", 0), at(&first, "odom", 0), "a static frame stays put");

    // The tree, the links table, the lookup box (laser in map by default) and the status.
    let page = browser.eval_until(
        r#"JSON.stringify({
            status: document.getElementById('status').textContent,
            tree: [...document.querySelectorAll('#tree svg text')].map(t => t.textContent),
            links: [...document.querySelectorAll('#links tbody tr')].map(r => r.dataset.link),
            dynamic: document.querySelector('#links tr[data-link="odom->base_link"] td:nth-child(3)')?.textContent,
            target: document.getElementById('target').value,
            source: document.getElementById('source').value,
            x: document.getElementById('lx').textContent,
            matrix: document.querySelectorAll('#matrix td').length,
            grid: document.querySelectorAll('#plan text.tick').length,
            trails: document.querySelectorAll('#plan polyline.trail').length })"#,
        Duration::from_secs(30),
        |v| {
            let v: serde_json::Value = serde_json::from_str(v.as_str().unwrap_or("{}")).unwrap_or_default();
            v["matrix"] == 9 && v["trails"].as_u64().unwrap_or(0) >= 1
        },
    );
    let page: serde_json::Value = serde_json::from_str(page.as_str().unwrap()).unwrap();
    assert_eq!(page["status"], "live", "{page}");
    for frame in ["map", "odom", "base_link", "laser"] {
        assert!(page["tree"].as_array().unwrap().iter().any(|t| t == frame), "{frame} in the tree: {page}");
    }
    assert_eq!(
        page["links"],
        serde_json::json!(["base_link->laser", "map->odom", "odom->base_link"]),
        "{page}"
    );
    assert!(page["dynamic"].as_str().unwrap().ends_with(" Hz"), "{page}");
    assert_eq!((page["target"].as_str(), page["source"].as_str()), (Some("map"), Some("laser")), "{page}");
    assert!(page["x"].as_str().unwrap().parse::<f64>().is_ok(), "{page}");
    assert!(page["grid"].as_u64().unwrap() >= 4, "metre ticks: {page}");

    // FRAMETREE_WEB_SCREENSHOT_AFTER=SECONDS lets the robot drive longer first (for the README's
    // picture: docs/web-view.png).
    if let Some(s) = std::env::var("FRAMETREE_WEB_SCREENSHOT_AFTER").ok().and_then(|s| s.parse().ok()) {
        std::thread::sleep(Duration::from_secs_f64(s));
    }
    let png = browser.screenshot();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "a screenshot of {} bytes", png.len());
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("web-view.png");
    std::fs::write(&path, &png).unwrap();
    println!("screenshot: {}", path.display());
}

#[test]
fn the_page_shows_daemon_unavailable_and_recovers_by_itself() {
    let mut daemon = Daemon::start(&unique_root("web-browser-down"), &[]);
    let root = daemon.root.clone();
    let put = |root: &str| {
        client(root)
            .insert_static(&StampedTransform::new("world", "dock", Stamp::now(), Se2::new(2.0, 1.0, 0.0)))
            .unwrap();
    };
    put(&root);
    let served = Served::start(&["web", "--service", &root, "--listen", "127.0.0.1:0"]);
    let profile = TempDir::new("web-browser-down");
    let mut browser = Browser::open(&served.url(), &profile.0.join("profile"));
    let status = "document.getElementById('status').textContent";
    let banner =
        "document.getElementById('banner').hidden ? '' : document.getElementById('banner').textContent";
    browser.eval_until(status, Duration::from_secs(30), |v| v == "live");
    assert_eq!(plan(&mut browser, 2).len(), 2);

    daemon.stop();
    browser.eval_until(status, Duration::from_secs(30), |v| v == "daemon unavailable");
    let text = browser.eval(banner);
    assert!(text.as_str().unwrap().contains("Daemon unavailable"), "{text}");
    assert!(browser.eval("document.body.classList.contains('stale')") == true);

    daemon.restart();
    put(&root);
    browser.eval_until(status, Duration::from_secs(30), |v| v == "live");
    assert_eq!(browser.eval(banner), "");
    assert_eq!(plan(&mut browser, 2).len(), 2);
}
