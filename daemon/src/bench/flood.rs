//! The `flood` scenario: does one publisher sending flat out hold the daemon's loop? One
//! client's lookup latency alone and then during the flood (same daemon, same run), and the
//! time a SIGTERM takes to end the flooded daemon.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use frametree::ipc::PublisherBuilder;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

use super::harness::{Daemon, frame, measure, query_stamp};
use super::report::{Goal, Latency, Options, Report, Throughput};

/// Updates per flood batch.
const BATCH: usize = 64;

/// Whether the process has exited (a zombie not reaped yet counts as exited).
fn exited(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => stat.rfind(')').and_then(|i| stat.get(i + 2..i + 3)).is_none_or(|state| state == "Z"),
        Err(_) => true,
    }
}

/// Runs the scenario.
///
/// # Errors
/// A daemon that does not start, or a failed lookup.
pub fn run(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    let daemon = Daemon::start("flood", &[])?;
    daemon.fill(opts.depth)?;
    let client = daemon.client(frametree::ipc::DEFAULT_SPIN)?;
    let leaf = frame(opts.depth);
    step("flood: lookups alone");
    let lookup = |i: u64| Ok(client.lookup("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?);
    let (alone, t) = measure(opts.duration, lookup)?;
    let alone = Latency::of("lookup, no flood", &alone, t);

    step("flood: lookups while a publisher floods");
    let stop = Arc::new(AtomicBool::new(false));
    let sent = Arc::new(AtomicU64::new(0));
    let flooder = {
        let (root, stop, sent) = (daemon.root.clone(), Arc::clone(&stop), Arc::clone(&sent));
        std::thread::spawn(move || -> anyhow::Result<()> {
            let mut publisher = PublisherBuilder::new()
                .service(&root)
                .name("flood")
                .timeout(Duration::from_millis(50))
                .build()?;
            let children: Vec<String> = (0..BATCH).map(|c| format!("flood_{c}")).collect();
            let mut k = 0i64;
            while !stop.load(Ordering::Relaxed) {
                k += 1;
                let batch: Vec<StampedTransform> = children
                    .iter()
                    .map(|c| {
                        StampedTransform::new(
                            "world",
                            c,
                            Stamp::from_nanos(k * 1000),
                            Se2::new(k as f64, 0.0, 0.0),
                        )
                    })
                    .collect();
                // A full queue (`Backpressure`) is the daemon keeping its own pace: flood on.
                if publisher.send_batch(&batch).is_ok() {
                    sent.fetch_add(BATCH as u64, Ordering::Relaxed);
                }
            }
            Ok(())
        })
    };
    std::thread::sleep(Duration::from_millis(100));
    let started = Instant::now();
    let sent_before = sent.load(Ordering::Relaxed);
    let (flooded, t) = measure(opts.duration, lookup)?;
    let flood_rate = (sent.load(Ordering::Relaxed) - sent_before) as f64 / started.elapsed().as_secs_f64();
    let flooded = Latency::of("lookup, under flood", &flooded, t);

    step("flood: SIGTERM under flood");
    let pid = daemon.process.pid();
    let asked = Instant::now();
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(pid as i32, libc::SIGTERM) };
    while !exited(pid) && asked.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(1));
    }
    let ended = asked.elapsed();
    stop.store(true, Ordering::Relaxed);
    flooder.join().map_err(|_| anyhow::anyhow!("the flooder panicked"))??;

    let ratio = flooded.p99_us / alone.p99_us.max(1e-9);
    report.goals.push(Goal {
        goal: "a flooding publisher raises another client's lookup p99 ≤ 2×".to_owned(),
        measured: format!("{ratio:.2}× ({:.2} µs / {:.2} µs)", flooded.p99_us, alone.p99_us),
        met: ratio <= 2.0,
    });
    report.goals.push(Goal {
        goal: "SIGTERM ends the flooded daemon ≤ 1 s".to_owned(),
        measured: format!("{:.1} ms", ended.as_secs_f64() * 1e3),
        met: ended <= Duration::from_secs(1),
    });
    report.throughputs.push(Throughput {
        name: "flood, updates taken".to_owned(),
        per_second: flood_rate,
        lost: 0,
        daemon_cores: 0.0,
    });
    report.latencies.push(alone);
    report.latencies.push(flooded);
    Ok(())
}
