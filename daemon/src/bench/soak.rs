//! The `soak` scenario: a robot's worth of traffic for the whole duration (8 publishers × 100
//! links × 100 Hz, 4 clients looking up meanwhile), then the books: every update sent is
//! received (stored + refused), nothing lost, the lookups' p99, and the daemon's resident
//! memory at the start and the end.

use std::time::{Duration, Instant};

use frametree::ipc::{ClientBuilder, Delivery, PublisherBuilder, PublisherError};
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};
use hdrhistogram::Histogram;

use super::harness::{Daemon, frame, histogram, measure, query_stamp};
use super::report::{Goal, Latency, Options, Report, Throughput};

const PUBLISHERS: usize = 8;
const LINKS: usize = 100;
const RATE_HZ: u64 = 100;
const CLIENTS: usize = 4;

/// The resident memory of a process, bytes.
fn rss(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Runs the scenario.
///
/// # Errors
/// A daemon that does not start, a failed lookup, or a publisher error.
pub fn run(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    step("soak: 8 publishers × 100 links × 100 Hz, 4 clients");
    // 800 links: more than the default --max-frames.
    let daemon = Daemon::start("soak", &["--max-frames", "1024"])?;
    daemon.fill(opts.depth)?;
    // Generous timeouts: a slow answer is measured in the p99, not a reason to stop the soak.
    let patient = Duration::from_secs(10);
    let client = ClientBuilder::new().service(&daemon.root).timeout(patient).build()?;
    client.hello()?;
    let (before, _) = client.stats()?;
    let rss_start = rss(daemon.process.pid()).unwrap_or(0);
    let publishers: Vec<_> = (0..PUBLISHERS)
        .map(|p| {
            let (root, duration) = (daemon.root.clone(), opts.duration);
            std::thread::spawn(move || -> anyhow::Result<Delivery> {
                let mut publisher = PublisherBuilder::new()
                    .service(&root)
                    .name(&format!("soak-{p}"))
                    .timeout(Duration::from_secs(2))
                    .build()?;
                let children: Vec<String> = (0..LINKS).map(|c| format!("soak_{p}_{c}")).collect();
                let period = Duration::from_nanos(1_000_000_000 / RATE_HZ);
                let (started, mut next) = (Instant::now(), Instant::now());
                while started.elapsed() < duration {
                    let stamp = Stamp::now();
                    let batch: Vec<StampedTransform> = children
                        .iter()
                        .map(|c| StampedTransform::new("world", c, stamp, Se2::new(1.0, 0.0, 0.0)))
                        .collect();
                    publisher.send_batch(&batch)?;
                    next += period;
                    if let Some(wait) = next.checked_duration_since(Instant::now()) {
                        std::thread::sleep(wait);
                    }
                }
                // The books are read once everything is settled: a daemon behind (a debug
                // build, a loaded machine) gets time to catch up, as long as it lives.
                let settle_by = Instant::now() + Duration::from_secs(30);
                loop {
                    match publisher.flush() {
                        Ok(()) => break,
                        Err(PublisherError::Unconfirmed { .. }) if Instant::now() < settle_by => {}
                        Err(e) => return Err(e.into()),
                    }
                }
                Ok(publisher.delivery())
            })
        })
        .collect();
    let clients: Vec<_> = (0..CLIENTS)
        .map(|_| {
            let (root, duration, leaf) = (daemon.root.clone(), opts.duration, frame(opts.depth));
            std::thread::spawn(move || -> anyhow::Result<(Histogram<u64>, Duration)> {
                let client = ClientBuilder::new().service(&root).timeout(patient).build()?;
                client.hello()?;
                measure(duration, |i| Ok(client.lookup("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?))
            })
        })
        .collect();
    // Once the 10 s cache is full the memory must stop growing: compare the end with then.
    let warm_at = (opts.duration / 2)
        .max(opts.duration.saturating_sub(Duration::from_secs(5)).min(Duration::from_secs(12)));
    std::thread::sleep(warm_at);
    let rss_warm = rss(daemon.process.pid()).unwrap_or(0);
    let mut books = Delivery::default();
    for p in publishers {
        let d = p.join().map_err(|_| anyhow::anyhow!("a publisher panicked"))??;
        books.sent += d.sent;
        books.stored += d.stored;
        books.refused += d.refused;
        books.lost += d.lost;
        books.pending += d.pending;
    }
    let mut lookups = histogram();
    let mut elapsed = Duration::ZERO;
    for c in clients {
        let (h, e) = c.join().map_err(|_| anyhow::anyhow!("a client panicked"))??;
        lookups.add(&h)?;
        elapsed = elapsed.max(e);
    }
    let (after, _) = client.stats()?;
    let rss_end = rss(daemon.process.pid()).unwrap_or(0);
    let received = after.updates - before.updates;
    let lookup = Latency::of("soak, lookup (4 clients)", &lookups, elapsed);
    report.goals.push(Goal {
        goal: "soak: sent = received by the daemon, none lost or unconfirmed".to_owned(),
        measured: format!(
            "sent {}, received {received}, stored {}, refused {}, lost {}, unconfirmed {}, lookup p99 {:.1} µs",
            books.sent, books.stored, books.refused, books.lost, books.pending, lookup.p99_us
        ),
        met: books.sent == received && books.lost == 0 && books.pending == 0,
    });
    let mib = |b: u64| b as f64 / 1048576.0;
    report.goals.push(Goal {
        goal: "soak: the daemon's RSS stops growing once the cache is full (end ≤ 1.25 × warm + 4 MiB)"
            .to_owned(),
        measured: format!(
            "{:.1} MiB at start, {:.1} MiB at {:.0} s (warm), {:.1} MiB at the end",
            mib(rss_start),
            mib(rss_warm),
            warm_at.as_secs_f64(),
            mib(rss_end)
        ),
        met: rss_end as f64 <= 1.25 * rss_warm as f64 + 4.0 * 1048576.0,
    });
    report.throughputs.push(Throughput {
        name: "soak, updates".to_owned(),
        per_second: received as f64 / opts.duration.as_secs_f64(),
        lost: books.lost,
        daemon_cores: 0.0,
    });
    report.latencies.push(lookup);
    Ok(())
}
