//! The listener processes of the `stack` scenario (`frametree bench-peer stack-listener`):
//! each looks up [`PAIRS`] at 30 Hz, the way its system lets it:
//! - `frametree`: a [`Client`](frametree::ipc::Client) reading the daemon's mirror; it
//!   receives nothing;
//! - `iceoryx2` and `socket` (tf2's model): a `Buffer` of its own, into which it drains every
//!   update that arrived right before each round of lookups;
//! - `dds` (tf2's model as ROS 2 runs it): a ros2-client node subscribed to `/tf` and
//!   `/tf_static`, its callback storing each message into its own `Buffer` as it arrives.
//!
//! What it measured (from SIGUSR1 until SIGTERM) goes to a JSON file the harness reads.

use std::io::Read as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use frametree::ipc::names::monotonic_ns;
use frametree::wire::WireTransform;
use frametree::{At, Buffer, Stamp, StampedTransform, TransformSource};
use serde::{Deserialize, Serialize};

use super::System;
use super::transport::{self, CONNECT_TIMEOUT, Frames};
use super::workload::{Arrivals, LOOKUP_PERIOD, PAIRS};

/// What one listener measured while recording.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ListenerResult {
    /// Nanoseconds each lookup took.
    pub lookup_ns: Vec<u64>,
    /// Nanoseconds between each answer's stamp and the moment it was had (dynamic pairs only).
    pub age_ns: Vec<u64>,
    /// Lookups that failed.
    pub failed: u64,
    /// Transforms received (tf2's models; frametree's listeners receive none).
    pub updates: u64,
    /// Batches received.
    pub batches: u64,
    /// Batches between the first and the last received that never arrived.
    pub lost: u64,
}

/// Records one listener's rounds while `recording` is set.
struct Probe {
    recording: Arc<AtomicBool>,
    result: ListenerResult,
}

impl Probe {
    fn new(recording: Arc<AtomicBool>) -> Probe {
        Probe { recording, result: ListenerResult::default() }
    }

    fn on(&self) -> bool {
        self.recording.load(Ordering::Relaxed)
    }

    /// One round: every pair through `lookup`, timed.
    fn round<E>(&mut self, mut lookup: impl FnMut(&str, &str) -> Result<StampedTransform, E>) {
        let on = self.on();
        for (target, source) in PAIRS {
            let t0 = monotonic_ns();
            let answer = lookup(target, source);
            let took = (monotonic_ns() - t0).max(1) as u64;
            if !on {
                continue;
            }
            match answer {
                Ok(t) => {
                    std::hint::black_box(&t);
                    self.result.lookup_ns.push(took);
                    if t.stamp > Stamp::ZERO {
                        self.result.age_ns.push((Stamp::now().as_nanos() - t.stamp.as_nanos()).max(1) as u64);
                    }
                }
                Err(_) => self.result.failed += 1,
            }
        }
    }

    fn count(&self, arrivals: &mut Arrivals, stamp: Option<Stamp>, updates: usize) {
        if self.on() {
            arrivals.on_batch(stamp, updates);
        }
    }

    fn finish(mut self, arrivals: Arrivals, out: &std::path::Path) -> Result<(), String> {
        (self.result.updates, self.result.batches, self.result.lost) =
            (arrivals.updates, arrivals.batches, arrivals.lost());
        let json = serde_json::to_vec(&self.result).map_err(|e| e.to_string())?;
        std::fs::write(out, json).map_err(|e| format!("cannot write {}: {e}", out.display()))
    }
}

/// Stores a batch in a listener's own buffer: its stamp (None for a static batch).
fn store(buffer: &Buffer, batch: Vec<StampedTransform>, is_static: bool) -> Option<Stamp> {
    let stamp = batch.first().map(|t| t.stamp);
    for t in batch {
        let _ = if is_static { buffer.insert_static(t) } else { buffer.insert(t) };
    }
    if is_static { None } else { stamp }
}

/// The ready marker of a peer writing its result to `out`.
pub fn ready_marker(out: &std::path::Path) -> std::path::PathBuf {
    out.with_extension("ready")
}

/// Sleeps until `next`, then moves it one period on (skipping periods already past).
fn pace(next: &mut Instant) {
    let now = Instant::now();
    if *next > now {
        std::thread::sleep(*next - now);
    }
    *next += LOOKUP_PERIOD;
    if *next < Instant::now() {
        *next = Instant::now() + LOOKUP_PERIOD;
    }
}

/// Runs one listener of `system` on `root` (a service root, a socket path, or a DDS domain)
/// until `stop`, recording from SIGUSR1 on; writes its result to `out`.
///
/// # Errors
/// When it cannot connect, or cannot write `out`.
pub fn run(system: System, root: &str, out: &std::path::Path, stop: &AtomicBool) -> Result<(), String> {
    let recording = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGUSR1, Arc::clone(&recording))
        .map_err(|e| e.to_string())?;
    let probe = Probe::new(recording);
    let ready = || std::fs::write(ready_marker(out), b"").map_err(|e| e.to_string());
    match system {
        System::Frametree | System::Coalesced => {
            // Many listeners start at once: the daemon may take longer than a lookup's timeout
            // to greet them all.
            let client = frametree::ipc::ClientBuilder::new()
                .service(root)
                .timeout(CONNECT_TIMEOUT)
                .build()
                .map_err(|e| e.to_string())?;
            client.hello().map_err(|e| e.to_string())?;
            ready()?;
            frametree_loop(probe, &client, out, stop)
        }
        System::Iceoryx2 => {
            let (_node, _service, subscriber) = transport::iceoryx2_subscriber(root)?;
            ready()?;
            let buffer = Buffer::new();
            let mut arrivals = Arrivals::default();
            let mut probe = probe;
            let mut next = Instant::now();
            while !stop.load(Ordering::Relaxed) {
                pace(&mut next);
                while let Ok(Some(sample)) = subscriber.receive() {
                    let wire: Vec<WireTransform> = sample.payload().to_vec();
                    drop(sample);
                    let is_static = wire.first().is_some_and(|w| w.is_static().unwrap_or(false));
                    let batch: Vec<StampedTransform> = wire.iter().filter_map(|w| w.decode().ok()).collect();
                    let n = batch.len();
                    let stamp = store(&buffer, batch, is_static);
                    probe.count(&mut arrivals, stamp, n);
                }
                probe.round(|t, s| buffer.lookup(t, s, At::Latest));
            }
            probe.finish(arrivals, out)
        }
        System::Socket => {
            let mut stream = transport::connect(std::path::Path::new(root))?;
            stream.set_nonblocking(true).map_err(|e| e.to_string())?;
            ready()?;
            let buffer = Buffer::new();
            let (mut arrivals, mut frames, mut probe) = (Arrivals::default(), Frames::default(), probe);
            let mut chunk = vec![0u8; 1 << 16];
            let mut next = Instant::now();
            // Until told to stop, or until the publisher hangs up (it stopped first).
            let mut open = true;
            while open && !stop.load(Ordering::Relaxed) {
                pace(&mut next);
                loop {
                    match stream.read(&mut chunk) {
                        Ok(0) => {
                            open = false;
                            break;
                        }
                        Ok(n) => frames.extend(&chunk[..n]),
                        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                        Err(e) => return Err(e.to_string()),
                    }
                }
                while let Some((is_static, batch)) = frames.next_batch()? {
                    let n = batch.len();
                    let stamp = store(&buffer, batch, is_static);
                    probe.count(&mut arrivals, stamp, n);
                }
                probe.round(|t, s| buffer.lookup(t, s, At::Latest));
            }
            probe.finish(arrivals, out)
        }
        #[cfg(feature = "ros2")]
        System::Dds => {
            let domain: u16 = root.parse().map_err(|_| format!("not a DDS domain: {root:?}"))?;
            super::dds::listener(domain, probe_parts(probe), out, stop, ready)
        }
        #[cfg(not(feature = "ros2"))]
        System::Dds => Err("this build has no ROS 2 support (feature `ros2`)".into()),
    }
}

fn frametree_loop(
    mut probe: Probe,
    client: &frametree::ipc::Client,
    out: &std::path::Path,
    stop: &AtomicBool,
) -> Result<(), String> {
    let mut next = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        pace(&mut next);
        probe.round(|t, s| client.lookup(t, s, At::Latest));
    }
    probe.finish(Arrivals::default(), out)
}

/// What the DDS listener needs of a probe, for [`super::dds`].
#[cfg(feature = "ros2")]
pub(super) struct DdsProbe(Probe);

#[cfg(feature = "ros2")]
fn probe_parts(probe: Probe) -> DdsProbe {
    DdsProbe(probe)
}

#[cfg(feature = "ros2")]
impl DdsProbe {
    /// Stores a message's transforms in `buffer` and counts them.
    pub(super) fn store(
        &self,
        buffer: &Buffer,
        arrivals: &mut Arrivals,
        batch: Vec<StampedTransform>,
        is_static: bool,
    ) {
        let n = batch.len();
        let stamp = store(buffer, batch, is_static);
        self.0.count(arrivals, stamp, n);
    }

    /// One round of lookups on `buffer`.
    pub(super) fn round(&mut self, buffer: &Buffer) {
        self.0.round(|t, s| buffer.lookup(t, s, At::Latest));
    }

    /// Writes the result.
    pub(super) fn finish(self, arrivals: Arrivals, out: &std::path::Path) -> Result<(), String> {
        self.0.finish(arrivals, out)
    }
}
