//! A steady publisher for measuring what a daemon costs at a robot's usual load: batches of
//! `LINKS` dynamic transforms (a chain) at `HZ`, for `SECONDS`, into `FRAMETREE_SERVICE`'s
//! daemon. Run it beside a daemon and read the daemon's CPU time (and its gateway's) from
//! `/proc/PID/stat` before and after (see BENCHMARKS.md, "The gateway hop").
//!
//! `cargo run --release -p frametree-daemon --example steady_publisher -- [HZ] [LINKS] [SECONDS]`

use std::time::{Duration, Instant};

use frametree::ipc::PublisherBuilder;
use frametree::{Se2, Stamp, StampedTransform};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arg =
        |i: usize, default: u64| std::env::args().nth(i).and_then(|v| v.parse().ok()).unwrap_or(default);
    let (hz, links, seconds) = (arg(1, 100), arg(2, 21) as usize, arg(3, 30));
    let root = std::env::var("FRAMETREE_SERVICE").unwrap_or_else(|_| "frametree".into());
    let mut publisher = PublisherBuilder::new().service(&root).build()?;
    let frames: Vec<String> = (0..=links).map(|i| format!("steady{i}")).collect();
    let period = Duration::from_nanos(1_000_000_000 / hz.max(1));
    let (start, mut next, mut sent) = (Instant::now(), Instant::now(), 0u64);
    while start.elapsed() < Duration::from_secs(seconds) {
        let stamp = Stamp::now();
        let batch: Vec<StampedTransform> = frames
            .windows(2)
            .map(|w| StampedTransform::new(&w[0], &w[1], stamp, Se2::new(1.0, 0.0, 0.1)))
            .collect();
        publisher.send_batch(&batch)?;
        sent += 1;
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    publisher.flush()?;
    println!("{sent} batches of {links} updates in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
