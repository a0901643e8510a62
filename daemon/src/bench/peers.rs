//! The baselines' other ends, each run as its own process (`frametree bench-peer ...`) so that
//! every path crosses a process boundary as the daemon's does:
//! - a raw iceoryx2 request/response server: the daemon's services, payload types and wake-up
//!   strategy, but no frame tree behind them (the floor frametree adds its work to);
//! - a blocking Unix-domain-socket server doing the same lookups in its own `Buffer` (what a
//!   user would write instead of frametree), with requests and answers of the same sizes.

use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use frametree::ipc::domain;
use frametree::ipc::names::{Names, REQUESTS_IN_FLIGHT};
use frametree::wire::{self, LinkRecord, Record, Reply, Request, WireTransform};
use frametree::{At, Buffer, Stamp, TransformSource};

/// The size of a request and of an answer on the socket: as on shared memory.
pub const REQUEST_BYTES: usize = std::mem::size_of::<Request>();
/// See [`REQUEST_BYTES`].
pub const ANSWER_BYTES: usize = std::mem::size_of::<Reply>() + std::mem::size_of::<Record>();

/// Serves raw iceoryx2 requests on `root` until `stop`: one default answer each, then a wake-up
/// of the client, spinning `spin` before blocking, exactly as the daemon waits.
///
/// # Errors
/// iceoryx2 failures, in words.
pub fn raw_rpc_server(root: &str, spin: Duration, stop: &AtomicBool) -> Result<(), String> {
    let names = Names::new(root).map_err(|e| e.to_string())?;
    let node = domain::node("frametree-bench-raw").map_err(|e| e.to_string())?;
    fn e(what: &'static str) -> impl Fn(&dyn std::fmt::Debug) -> String {
        move |err| format!("{what}: {err:?}")
    }
    let rpc = node
        .service_builder(&names.rpc())
        .request_response::<Request, [Record]>()
        .response_user_header::<Reply>()
        .max_clients(64)
        .max_nodes(80)
        .max_active_requests_per_client(REQUESTS_IN_FLIGHT)
        .max_response_buffer_size(REQUESTS_IN_FLIGHT)
        .max_loaned_requests(REQUESTS_IN_FLIGHT)
        .create()
        .map_err(|x| e("rpc service")(&x))?;
    let server = rpc.server_builder().initial_max_slice_len(1).create().map_err(|x| e("server")(&x))?;
    let wake = node
        .service_builder(&names.daemon_wake())
        .event()
        .max_notifiers(80)
        .max_nodes(80)
        .create()
        .map_err(|x| e("wake event")(&x))?;
    let woken = wake.listener_builder().create().map_err(|x| e("listener")(&x))?;
    let mut clients = std::collections::HashMap::new();
    let answer = Record {
        link: LinkRecord {
            transform: WireTransform {
                pose: (&frametree::Se2::identity()).into(),
                ..WireTransform::default()
            },
            ..LinkRecord::default()
        },
        ..Record::default()
    };
    let mut idle_since: Option<Instant> = None;
    while !stop.load(Ordering::Relaxed) {
        let mut work = 0;
        while let Ok(Some(active)) = server.receive() {
            work += 1;
            let id = active.payload().client_id;
            if let Ok(mut r) = active.loan_slice_uninit(1) {
                *r.user_header_mut() = Reply::ok(1);
                let _ = r.write_from_fn(|_| answer).send();
            }
            drop(active);
            let notifier = clients.entry(id).or_insert_with(|| {
                let service = node.service_builder(&names.client_wake(id)).event().open().ok()?;
                let notifier = service.notifier_builder().create().ok()?;
                Some((service, notifier))
            });
            if let Some((_, n)) = notifier {
                let _ = n.notify();
            }
        }
        if work > 0 {
            idle_since = None;
            continue;
        }
        if Instant::now().duration_since(*idle_since.get_or_insert_with(Instant::now)) < spin {
            std::thread::yield_now();
            continue;
        }
        let _ = woken.timed_wait(|_| {}, Duration::from_millis(100));
        idle_since = None;
    }
    Ok(())
}

/// The benchmark chain at sample `k`: `depth` links `f0 <- f1 <- ...`, stamped `k` × 10 ms.
pub fn chain_at(depth: usize, k: i64) -> Vec<frametree::StampedTransform> {
    (0..depth)
        .map(|d| {
            frametree::StampedTransform::new(
                &format!("f{d}"),
                &format!("f{}", d + 1),
                Stamp::from_nanos(k * 10_000_000),
                frametree::Se2::new(1.0, 0.01 * k as f64, 0.001 * k as f64),
            )
        })
        .collect()
}

/// Fills `buffer` with the benchmark chain: `samples` stamps of [`chain_at`].
pub fn fill_chain(buffer: &Buffer, depth: usize, samples: usize) {
    for k in 0..samples as i64 {
        for t in chain_at(depth, k) {
            let _ = buffer.insert(t);
        }
    }
}

/// Serves blocking Unix-socket lookups on `path` until `stop`: one thread per connection, each
/// request a fixed-size frame (target, source names and a stamp), each answer a fixed-size
/// frame starting with the pose.
///
/// # Errors
/// Socket failures, in words.
pub fn uds_server(path: &std::path::Path, depth: usize, stop: &'static AtomicBool) -> Result<(), String> {
    let buffer: &'static Buffer = Box::leak(Box::new(Buffer::new()));
    fill_chain(buffer, depth, 100);
    let _ = std::fs::remove_file(path);
    let listener = UnixListener::bind(path).map_err(|e| format!("cannot bind {}: {e}", path.display()))?;
    listener.set_nonblocking(true).map_err(|e| e.to_string())?;
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                stream.set_nonblocking(false).map_err(|e| e.to_string())?;
                std::thread::spawn(move || serve_connection(stream, buffer));
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(5))
            }
            Err(e) => return Err(e.to_string()),
        }
    }
    let _ = std::fs::remove_file(path);
    Ok(())
}

fn serve_connection(mut stream: UnixStream, buffer: &Buffer) {
    let mut request = [0u8; REQUEST_BYTES];
    let mut answer = [0u8; ANSWER_BYTES];
    while stream.read_exact(&mut request).is_ok() {
        let name = |at: usize| {
            let bytes = &request[at..at + 64];
            let len = bytes.iter().position(|&b| b == 0).unwrap_or(64);
            std::str::from_utf8(&bytes[..len]).unwrap_or("").to_owned()
        };
        let (target, source) = (name(0), name(64));
        let stamp = i64::from_le_bytes(request[128..136].try_into().unwrap_or_default());
        answer.fill(0);
        if let Ok(t) = buffer.lookup(&target, &source, At::Stamp(Stamp::from_nanos(stamp))) {
            let p = &t.transform;
            for (i, v) in [p.x(), p.y(), p.cos(), p.sin(), p.theta()].into_iter().enumerate() {
                answer[i * 8..i * 8 + 8].copy_from_slice(&v.to_le_bytes());
            }
            answer[40] = wire::Status::Ok as u8;
        } else {
            answer[40] = wire::Status::Extrapolation as u8;
        }
        if stream.write_all(&answer).is_err() {
            break;
        }
    }
}

/// A client of [`uds_server`].
pub struct UdsClient {
    stream: UnixStream,
    request: [u8; REQUEST_BYTES],
    answer: [u8; ANSWER_BYTES],
}

impl UdsClient {
    /// Connects, retrying for up to 5 s while the server starts.
    ///
    /// # Errors
    /// When it never answers.
    pub fn connect(path: &std::path::Path) -> Result<UdsClient, String> {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            match UnixStream::connect(path) {
                Ok(stream) => {
                    return Ok(UdsClient { stream, request: [0; REQUEST_BYTES], answer: [0; ANSWER_BYTES] });
                }
                Err(e) if Instant::now() > deadline => {
                    return Err(format!("cannot connect to {}: {e}", path.display()));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(10)),
            }
        }
    }

    /// One lookup round trip; the x of the answer.
    ///
    /// # Errors
    /// Socket failures, or a lookup the server could not answer.
    pub fn lookup(&mut self, target: &str, source: &str, stamp: Stamp) -> Result<f64, String> {
        self.request.fill(0);
        self.request[..target.len().min(63)].copy_from_slice(&target.as_bytes()[..target.len().min(63)]);
        self.request[64..64 + source.len().min(63)]
            .copy_from_slice(&source.as_bytes()[..source.len().min(63)]);
        self.request[128..136].copy_from_slice(&stamp.as_nanos().to_le_bytes());
        self.stream.write_all(&self.request).map_err(|e| e.to_string())?;
        self.stream.read_exact(&mut self.answer).map_err(|e| e.to_string())?;
        if self.answer[40] != wire::Status::Ok as u8 {
            return Err("the socket server could not answer".into());
        }
        Ok(f64::from_le_bytes(self.answer[..8].try_into().unwrap_or_default()))
    }
}
