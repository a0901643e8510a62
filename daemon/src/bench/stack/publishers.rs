//! The publisher process of the `stack` scenario (`frametree bench-peer stack-publisher`):
//! sends the statics once, then one batch of [`BATCH`] every [`TICK`] on an absolute
//! schedule (a late tick is sent at once, not skipped), through its system's transport, until
//! SIGTERM. What it sent while recording (SIGUSR1 on) goes to a JSON file.

use std::io::Write as _;
use std::os::unix::net::{UnixListener, UnixStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use frametree::ipc::names::monotonic_ns;
use frametree::wire::kind;
use frametree::{Stamp, StampedTransform};
use serde::{Deserialize, Serialize};

use super::System;
use super::transport::{self, Iceoryx2Publisher};
use super::workload::{BATCH, TICK, batch, stamp_of, statics};

/// What the publisher sent while recording.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PublisherResult {
    /// Batches sent.
    pub batches: u64,
    /// Updates sent.
    pub updates: u64,
    /// Sends that failed.
    pub failed: u64,
    /// Nanoseconds each send took (wall clock, in the publisher's thread).
    pub send_ns: Vec<u64>,
    /// The process's CPU time (`CLOCK_PROCESS_CPUTIME_ID`, ns) from the first recorded send
    /// to the end of the last: the cost of `batches` ticks, the sleeps and wake-ups between
    /// them included, to the nanosecond (`/proc`'s utime and stime count 10 ms ticks, a
    /// tenth of a 1,000-batch window's figure).
    #[serde(default)]
    pub cpu_ns: u64,
    /// frametree only: updates the daemon reported stored, refused and lost for this
    /// publisher over its whole life (from its acknowledgements, after a flush).
    pub stored: u64,
    /// See `stored`.
    pub refused: u64,
    /// See `stored`.
    pub lost: u64,
}

/// One system's way of sending a batch.
pub(super) trait Sender {
    fn send(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), String>;
    /// Called once a tick before sending (the socket publisher accepts new listeners here).
    fn tick(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn finish(&mut self, _result: &mut PublisherResult) {}
}

struct Frametree(frametree::ipc::Publisher);

impl Sender for Frametree {
    fn send(&mut self, batch: &[StampedTransform], k: u8) -> Result<(), String> {
        match k {
            kind::STATIC => self.0.send_static_batch(batch),
            _ => self.0.send_batch(batch),
        }
        .map_err(|e| e.to_string())
    }

    fn finish(&mut self, result: &mut PublisherResult) {
        let _ = self.0.flush();
        let d = self.0.delivery();
        (result.stored, result.refused, result.lost) = (d.stored, d.refused, d.lost);
    }
}

impl Sender for Iceoryx2Publisher {
    fn send(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), String> {
        Iceoryx2Publisher::send(self, batch, kind)
    }
}

/// A socket per listener: each batch encoded once, written to every connection.
struct Sockets {
    listener: UnixListener,
    streams: Vec<UnixStream>,
    bytes: Vec<u8>,
}

impl Sender for Sockets {
    fn tick(&mut self) -> Result<(), String> {
        loop {
            match self.listener.accept() {
                Ok((mut stream, _)) => {
                    // A late joiner gets the statics first, as tf2's transient-local topic does.
                    let mut bytes = Vec::new();
                    transport::encode(&statics(), kind::STATIC, &mut bytes);
                    stream.write_all(&bytes).map_err(|e| e.to_string())?;
                    self.streams.push(stream);
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) => return Err(e.to_string()),
            }
        }
    }

    fn send(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), String> {
        if kind == frametree::wire::kind::STATIC {
            return Ok(()); // sent on accept
        }
        self.bytes.clear();
        transport::encode(batch, kind, &mut self.bytes);
        // A listener that went away is dropped; the others still get the batch.
        let bytes = &self.bytes;
        self.streams.retain_mut(|s| s.write_all(bytes).is_ok());
        Ok(())
    }
}

/// Runs the publisher of `system` on `root` until `stop`; writes what it sent to `out`.
///
/// # Errors
/// When it cannot start, or cannot write `out`.
pub fn run(system: System, root: &str, out: &std::path::Path, stop: &AtomicBool) -> Result<(), String> {
    let recording = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGUSR1, Arc::clone(&recording))
        .map_err(|e| e.to_string())?;
    let mut sender: Box<dyn Sender> = match system {
        System::Frametree | System::Coalesced => Box::new(Frametree(
            frametree::ipc::PublisherBuilder::new().service(root).build().map_err(|e| e.to_string())?,
        )),
        System::Iceoryx2 => Box::new(Iceoryx2Publisher::new(root)?),
        System::Socket => {
            let path = std::path::Path::new(root);
            let _ = std::fs::remove_file(path);
            let listener = UnixListener::bind(path).map_err(|e| format!("cannot bind {root}: {e}"))?;
            listener.set_nonblocking(true).map_err(|e| e.to_string())?;
            Box::new(Sockets { listener, streams: Vec::new(), bytes: Vec::new() })
        }
        #[cfg(feature = "ros2")]
        System::Dds => {
            let domain: u16 = root.parse().map_err(|_| format!("not a DDS domain: {root:?}"))?;
            Box::new(super::dds::DdsPublisher::new(domain)?)
        }
        #[cfg(not(feature = "ros2"))]
        System::Dds => return Err("this build has no ROS 2 support (feature `ros2`)".into()),
    };
    std::fs::write(super::listeners::ready_marker(out), b"").map_err(|e| e.to_string())?;
    let mut result = PublisherResult::default();
    sender.tick()?;
    sender.send(&statics(), kind::STATIC)?;
    let (start, started) = (Stamp::now(), Instant::now());
    let mut tick = 0u64;
    let mut cpu_from = None;
    while !stop.load(Ordering::Relaxed) {
        let due = started + TICK * tick as u32;
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let cpu_before = process_cpu_ns();
        sender.tick()?;
        let b = batch(tick, stamp_of(start, tick));
        let t0 = monotonic_ns();
        let sent = sender.send(&b, kind::DYNAMIC);
        let took = (monotonic_ns() - t0).max(1) as u64;
        if recording.load(Ordering::Relaxed) {
            let from = *cpu_from.get_or_insert(cpu_before);
            result.cpu_ns = process_cpu_ns().saturating_sub(from);
            match sent {
                Ok(()) => {
                    result.batches += 1;
                    result.updates += BATCH as u64;
                    result.send_ns.push(took);
                }
                Err(_) => result.failed += 1,
            }
        }
        tick += 1;
    }
    sender.finish(&mut result);
    let json = serde_json::to_vec(&result).map_err(|e| e.to_string())?;
    std::fs::write(out, json).map_err(|e| format!("cannot write {}: {e}", out.display()))
}

/// The CPU time of this process so far, ns.
fn process_cpu_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid timespec for the call to write.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64).saturating_mul(1_000_000_000).saturating_add(ts.tv_nsec as u64)
}
