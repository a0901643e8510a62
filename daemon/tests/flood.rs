//! No one process holds the loop: while publishers send flat out, another client's lookups are
//! answered, and SIGTERM still ends the daemon. (The latency ratio is measured by
//! `frametree bench --scenarios flood`; here only generous timeouts.)

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use common::{Daemon, client, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

#[test]
fn a_flooded_daemon_answers_lookups_and_ends_at_sigterm() {
    let mut daemon = Daemon::start(&unique_root("flood"), &[]);
    let c = client(&daemon.root);
    c.insert_static(&StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::identity())).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let sent = Arc::new(AtomicU64::new(0));
    let flooders: Vec<_> = (0..2)
        .map(|p| {
            let (root, stop, sent) = (daemon.root.clone(), Arc::clone(&stop), Arc::clone(&sent));
            std::thread::spawn(move || {
                let mut publisher = PublisherBuilder::new()
                    .service(&root)
                    .timeout(Duration::from_millis(20))
                    .build()
                    .unwrap();
                let mut k = 0i64;
                while !stop.load(Ordering::Relaxed) {
                    k += 1;
                    let batch: Vec<StampedTransform> = (0..256)
                        .map(|i| {
                            let child = format!("flood_{p}_{}", i % 16);
                            StampedTransform::new(
                                "world",
                                &child,
                                Stamp::from_nanos(k * 1000 + i),
                                Se2::identity(),
                            )
                        })
                        .collect();
                    if publisher.send_batch(&batch).is_ok() {
                        sent.fetch_add(256, Ordering::Relaxed);
                    }
                }
            })
        })
        .collect();
    while sent.load(Ordering::Relaxed) < 10_000 {
        std::thread::sleep(Duration::from_millis(5));
    }
    // Lookups keep being answered within the client's (generous) timeout.
    for _ in 0..200 {
        c.lookup("base_link", "laser", At::Latest).expect("answered while flooded");
    }
    // A polite publisher that joined after the flooders gets its turn: none of its sends is
    // refused for a full queue, and every update is stored.
    let mut polite =
        PublisherBuilder::new().service(&daemon.root).timeout(common::HANG_GUARD).build().unwrap();
    for i in 0..50 {
        let t = StampedTransform::new("odom", "base_link", Stamp::now(), Se2::new(i as f64, 0.0, 0.0));
        polite.send(&t).expect("served in turn, not starved");
        std::thread::sleep(Duration::from_millis(5));
    }
    let settled = common::eventually(common::HANG_GUARD, || polite.flush().ok());
    assert!(settled.is_some(), "acknowledged while flooded");
    let d = polite.delivery();
    assert_eq!((d.stored, d.lost, d.refused), (50, 0, 0), "{d:?}");
    let (stats, _) = c.stats().unwrap();
    assert!(stats.updates > 0);
    // `stop` sends SIGTERM and, only if the daemon is still there after its grace period,
    // SIGKILL: a clean exit status says SIGTERM ended it.
    let status = daemon.stop().expect("it was running");
    assert!(status.success(), "SIGTERM ended it with a clean exit, no SIGKILL needed: {status:?}");
    stop.store(true, Ordering::Relaxed);
    for f in flooders {
        f.join().unwrap();
    }
}
