//! Round trips through the daemon, measured: a lookup (request → answer) and a pose-stream
//! update (publisher sends → daemon updates → stream reader sees it), as p50 / p99 / p99.9 /
//! max from an HDR histogram. The daemon runs in this process, on its own thread, on a
//! private service root; the client, publisher and stream reader run on the main thread, so
//! every hop still crosses iceoryx2 shared memory.
//!
//! Run it with `cargo run --release --example ipc_latency [-- ITERATIONS]` (default 20,000).
//! The full harness with baselines (raw iceoryx2, a Unix socket) is `frametree bench`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use frametree::ipc::names::monotonic_ns;
use frametree::ipc::{ClientBuilder, PublisherBuilder};
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};
use frametree_daemon::{ServeOptions, Server};
use hdrhistogram::Histogram;

fn report(what: &str, h: &Histogram<u64>) {
    let us = |ns: u64| ns as f64 / 1000.0;
    println!(
        "{what:<28} n={:<7} p50 {:>7.2} µs   p99 {:>7.2} µs   p99.9 {:>7.2} µs   max {:>8.2} µs",
        h.len(),
        us(h.value_at_quantile(0.5)),
        us(h.value_at_quantile(0.99)),
        us(h.value_at_quantile(0.999)),
        us(h.max())
    );
}

/// Every link of the chain `frames` at stamp `k` × 10 ms.
fn chain_at(frames: &[String], k: i64, y: f64, theta: f64) -> Vec<StampedTransform> {
    let stamp = Stamp::from_nanos(k * 10_000_000);
    frames.windows(2).map(|w| StampedTransform::new(&w[0], &w[1], stamp, Se2::new(1.0, y, theta))).collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let iterations: u64 = std::env::args().nth(1).map(|n| n.parse()).transpose()?.unwrap_or(20_000);
    let root = format!("frametree-latency-{}", std::process::id());
    let stop = Arc::new(AtomicBool::new(false));
    let daemon = {
        let (root, stop) = (root.clone(), Arc::clone(&stop));
        std::thread::spawn(move || -> Result<(), String> {
            let mut opts = ServeOptions::new(&root);
            if let Some(us) = std::env::var("SPIN_US").ok().and_then(|v| v.parse().ok()) {
                opts.spin = Duration::from_micros(us);
            }
            let mut server = Server::new(opts).map_err(|e| e.to_string())?;
            server.run(&stop).map_err(|e| e.to_string())
        })
    };

    let client = ClientBuilder::new().service(&root).timeout(Duration::from_secs(1)).build()?;
    let started = Instant::now();
    while client.hello().is_err() {
        if started.elapsed() > Duration::from_secs(5) {
            return Err("the daemon did not come up".into());
        }
        std::thread::sleep(Duration::from_millis(5));
    }

    // A depth-5 chain, every link dynamic, queried between stamps (interpolated).
    let mut publisher = PublisherBuilder::new().service(&root).build()?;
    let frames: Vec<String> = (0..=5).map(|i| format!("f{i}")).collect();
    for k in 0..100i64 {
        publisher.send_batch(&chain_at(&frames, k, 0.1 * k as f64, 0.01 * k as f64))?;
    }
    publisher.flush()?;

    let mut lookup = Histogram::<u64>::new(3)?;
    for i in 0..iterations {
        let t = Stamp::from_nanos(5_000_000 + (i as i64 % 98) * 10_000_000);
        let start = monotonic_ns();
        let answer = client.lookup("f0", "f5", At::Stamp(t))?;
        lookup.record((monotonic_ns() - start) as u64)?;
        std::hint::black_box(answer);
    }
    report("lookup round trip (depth 5)", &lookup);

    let mut stream = client.stream("f0", "f5")?;
    stream.wait_next(Duration::from_secs(1))?;
    let mut update = Histogram::<u64>::new(3)?;
    for k in 100..100 + iterations.min(20_000) as i64 {
        // The whole chain moves on: the latest common time, and so the pose, changes.
        let batch = chain_at(&frames, k, 0.1 * k as f64, 0.0);
        let start = monotonic_ns();
        publisher.send_batch(&batch)?;
        let pose = stream.wait_next(Duration::from_secs(1))?;
        update.record((monotonic_ns() - start) as u64)?;
        assert_eq!(pose.stamp, Stamp::from_nanos(k * 10_000_000), "the pose of this update");
    }
    report("stream update (end to end)", &update);
    println!("stream: {} poses read, {} skipped", stream.received(), stream.skipped());

    drop(stream);
    drop(publisher);
    drop(client);
    stop.store(true, Ordering::Relaxed);
    daemon.join().map_err(|_| "the daemon thread panicked")??;
    Ok(())
}
