//! What the scenarios share: a daemon under test on a private root ([`Daemon`]), the Unix-socket
//! peer, histograms and the timing loop, and the publishing loop that measures ingest.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use frametree::ipc::names::monotonic_ns;
use frametree::ipc::{Client, ClientBuilder, PublisherBuilder};
use frametree::{Se2, Stamp, StampedTransform};
use hdrhistogram::Histogram;

use super::peers::{UdsClient, chain_at};
use super::report::Throughput;
use crate::child::ChildProcess;

pub(super) const SAMPLES: usize = 100;

pub(super) fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds")
}

/// The longest a measurement of events goes on past its duration while it has seen none (a
/// loaded machine may deliver the first one late; a report of no samples says nothing).
pub(super) const FIRST_SAMPLE_GRACE: Duration = Duration::from_secs(10);

/// Whether a measurement of events that began at `start` goes on: for `duration`, and then
/// until it has a sample, at most [`FIRST_SAMPLE_GRACE`] longer.
pub(super) fn still_measuring(start: Instant, duration: Duration, samples: &Histogram<u64>) -> bool {
    let elapsed = start.elapsed();
    elapsed < duration || (samples.is_empty() && elapsed < duration + FIRST_SAMPLE_GRACE)
}

/// A stamp between two stored samples, varying over the history.
pub(super) fn query_stamp(i: u64) -> Stamp {
    Stamp::from_nanos(5_000_000 + (i % (SAMPLES as u64 - 2)) as i64 * 10_000_000)
}

pub(super) fn frame(i: usize) -> String {
    format!("f{i}")
}

/// Times `op` back to back for `duration` (after 10 % of it as warm-up).
pub(super) fn measure(
    duration: Duration,
    mut op: impl FnMut(u64) -> anyhow::Result<()>,
) -> anyhow::Result<(Histogram<u64>, Duration)> {
    let warm = Instant::now() + duration / 10;
    let mut i = 0;
    while Instant::now() < warm {
        op(i)?;
        i += 1;
    }
    let mut h = histogram();
    let start = Instant::now();
    while start.elapsed() < duration {
        let t0 = monotonic_ns();
        op(i)?;
        h.record((monotonic_ns() - t0).max(1) as u64)?;
        i += 1;
    }
    Ok((h, start.elapsed()))
}

/// A daemon child on a private root.
pub(super) struct Daemon {
    pub(super) root: String,
    pub(super) process: ChildProcess,
}

impl Daemon {
    pub(super) fn start(name: &str, extra: &[&str]) -> anyhow::Result<Daemon> {
        let root = format!("frametree-bench-{}-{name}", std::process::id());
        let mut args = vec!["serve", "-q", "--no-state", "--service", root.as_str()];
        args.extend_from_slice(extra);
        let process = ChildProcess::spawn_self(&args).context("cannot start a daemon")?;
        let daemon = Daemon { root, process };
        daemon.wait_up()?;
        Ok(daemon)
    }

    fn wait_up(&self) -> anyhow::Result<()> {
        let client = ClientBuilder::new().service(&self.root).build()?;
        let deadline = Instant::now() + Duration::from_secs(10);
        while let Err(e) = client.hello() {
            anyhow::ensure!(Instant::now() < deadline, "the daemon of {} did not come up: {e}", self.root);
            std::thread::sleep(Duration::from_millis(10));
        }
        Ok(())
    }

    pub(super) fn client(&self, spin: Duration) -> anyhow::Result<Client> {
        let client = ClientBuilder::new().service(&self.root).spin(spin).build()?;
        client.hello()?;
        Ok(client)
    }

    /// Publishes the benchmark chain and waits until it is stored.
    pub(super) fn fill(&self, depth: usize) -> anyhow::Result<()> {
        let mut p = PublisherBuilder::new().service(&self.root).build()?;
        for k in 0..SAMPLES as i64 {
            p.send_batch(&chain_at(depth, k))?;
        }
        p.flush()?;
        Ok(())
    }
}

/// The Unix-socket baseline: its server as a child process, and a connected client.
pub(super) fn uds_peer(name: &str, depth: usize) -> anyhow::Result<(ChildProcess, UdsClient)> {
    let path = std::env::temp_dir().join(format!("frametree-bench-{}-{name}.sock", std::process::id()));
    let peer = ChildProcess::spawn_self(&[
        "bench-peer",
        "uds",
        "--path",
        path.to_str().unwrap_or_default(),
        "--depth",
        &depth.to_string(),
    ])?;
    let uds = UdsClient::connect(&path).map_err(anyhow::Error::msg)?;
    Ok((peer, uds))
}

/// Sends batches of 256 updates from `publishers` threads for `duration`: the daemon's
/// ingest rate (updates it counted), what was lost, and its CPU meanwhile.
pub(super) fn publish_for(
    daemon: &Daemon,
    publishers: usize,
    duration: Duration,
    tag: &str,
) -> anyhow::Result<Throughput> {
    publish_at(daemon, publishers, duration, tag, None)
}

/// [`publish_for`] with the publishing threads at SCHED_FIFO `realtime` (if given).
pub(super) fn publish_at(
    daemon: &Daemon,
    publishers: usize,
    duration: Duration,
    tag: &str,
    realtime: Option<u8>,
) -> anyhow::Result<Throughput> {
    let client = daemon.client(frametree::ipc::DEFAULT_SPIN)?;
    let (before, _) = client.stats()?;
    let cpu_before = daemon.process.cpu_time_with_children().unwrap_or_default();
    let sent = Arc::new(AtomicU64::new(0));
    let start = Instant::now();
    let threads: Vec<_> = (0..publishers)
        .map(|p| {
            let (root, sent, duration, tag) =
                (daemon.root.clone(), Arc::clone(&sent), duration, tag.to_owned());
            std::thread::spawn(move || -> anyhow::Result<()> {
                if let Some(priority) = realtime {
                    crate::realtime::make_current_thread_realtime(priority)?;
                }
                let mut publisher =
                    PublisherBuilder::new().service(&root).timeout(Duration::from_secs(5)).build()?;
                let children: Vec<String> = (0..8).map(|c| format!("ingest_{tag}_{p}_{c}")).collect();
                let mut k = 0i64;
                let started = Instant::now();
                while started.elapsed() < duration {
                    let batch: Vec<StampedTransform> = (0..256)
                        .map(|i| {
                            k += 1;
                            StampedTransform::new(
                                "world",
                                &children[i % 8],
                                Stamp::from_nanos(k * 1000),
                                Se2::new(k as f64, 0.0, 0.0),
                            )
                        })
                        .collect();
                    publisher.send_batch(&batch)?;
                    sent.fetch_add(batch.len() as u64, Ordering::Relaxed);
                }
                publisher.flush()?;
                Ok(())
            })
        })
        .collect();
    for t in threads {
        t.join().map_err(|_| anyhow::anyhow!("a publisher panicked"))??;
    }
    let elapsed = start.elapsed();
    let (after, _) = client.stats()?;
    let cpu = daemon.process.cpu_time_with_children().unwrap_or_default().saturating_sub(cpu_before);
    let sent = sent.load(Ordering::Relaxed);
    let received = after.updates - before.updates;
    let lost = sent.saturating_sub(received) + (after.gaps - before.gaps) + (after.refused - before.refused);
    Ok(Throughput {
        name: String::new(),
        per_second: received as f64 / elapsed.as_secs_f64(),
        lost,
        daemon_cores: cpu.as_secs_f64() / elapsed.as_secs_f64(),
    })
}
