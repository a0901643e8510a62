//! The two plain transports tf2's model runs on in the `stack` scenario, both carrying the
//! bytes frametree's own publisher sends (one [`WireTransform`] per update):
//! - iceoryx2 publish/subscribe of a `[WireTransform]` slice with frametree's
//!   [`UpdateHeader`], one publisher and a subscriber per listener (frametree's own iceoryx2
//!   flavour, so that the transport is the same and only the architecture differs);
//! - a Unix stream socket per listener, each batch framed as a count then fixed-size records
//!   (names, stamp, pose, kind), decoded by the listener as tf2 deserialises a message.

use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

use frametree::ipc::domain;
use frametree::wire::{UpdateHeader, WireTransform, kind};
use frametree::{Se2, Stamp, StampedTransform};
use iceoryx2::prelude::*;

type PubSub = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    domain::Service,
    [WireTransform],
    UpdateHeader,
>;

/// A listener's subscriber port.
pub type Subscriber = iceoryx2::port::subscriber::Subscriber<domain::Service, [WireTransform], UpdateHeader>;

/// How long a listener waits for its publisher or daemon at start.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// The most listeners the iceoryx2 service is made for.
const MAX_SUBSCRIBERS: usize = 128;

/// Batches a subscriber's queue holds (0.64 s at 100 Hz; a listener drains it at 30 Hz).
const QUEUE: usize = 64;

fn service(node: &Node<domain::Service>, root: &str) -> Result<PubSub, String> {
    let name = format!("{root}/tf");
    let name = ServiceName::new(&name).map_err(|e| format!("bad service name {name:?}: {e:?}"))?;
    node.service_builder(&name)
        .publish_subscribe::<[WireTransform]>()
        .user_header::<UpdateHeader>()
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_SUBSCRIBERS + 8)
        .subscriber_max_buffer_size(QUEUE)
        .open_or_create()
        .map_err(|e| format!("cannot open {root}/tf: {e:?}"))
}

/// A listener's subscriber on `root` (and the node and service it lives in).
///
/// # Errors
/// iceoryx2's, in words.
pub fn iceoryx2_subscriber(root: &str) -> Result<(Node<domain::Service>, PubSub, Subscriber), String> {
    let node = domain::node("frametree-bench-tf2-listener").map_err(|e| e.to_string())?;
    let service = service(&node, root)?;
    let subscriber = service
        .subscriber_builder()
        .buffer_size(QUEUE)
        .create()
        .map_err(|e| format!("cannot subscribe: {e:?}"))?;
    Ok((node, service, subscriber))
}

/// The publisher's side of the iceoryx2 transport.
pub struct Iceoryx2Publisher {
    _node: Node<domain::Service>,
    _service: PubSub,
    port: iceoryx2::port::publisher::Publisher<domain::Service, [WireTransform], UpdateHeader>,
    seq: u64,
}

impl Iceoryx2Publisher {
    /// Opens (or makes) the service on `root` and a publisher port.
    ///
    /// # Errors
    /// iceoryx2's, in words.
    pub fn new(root: &str) -> Result<Iceoryx2Publisher, String> {
        let node = domain::node("frametree-bench-tf2-publisher").map_err(|e| e.to_string())?;
        let service = service(&node, root)?;
        let port = service
            .publisher_builder()
            .initial_max_slice_len(64)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| format!("cannot publish: {e:?}"))?;
        Ok(Iceoryx2Publisher { _node: node, _service: service, port, seq: 0 })
    }

    /// Sends one batch of `kind` as one sample.
    ///
    /// # Errors
    /// iceoryx2's, in words.
    pub fn send(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), String> {
        let mut sample =
            self.port.loan_slice_uninit(batch.len()).map_err(|e| format!("cannot loan: {e:?}"))?;
        *sample.user_header_mut() = UpdateHeader {
            seq: self.seq,
            sent_ns: frametree::ipc::names::monotonic_ns(),
            ..UpdateHeader::default()
        };
        let sample = sample.write_from_fn(|i| WireTransform::new(&batch[i], kind));
        sample.send().map_err(|e| format!("cannot send: {e:?}"))?;
        self.seq += 1;
        Ok(())
    }
}

/// The bytes of one update on the socket: two names of 64, the stamp, x, y, cos, sin, kind.
pub const RECORD_BYTES: usize = 64 + 64 + 8 + 4 * 8 + 1;

/// Appends the frame of one batch of `kind` to `out`.
pub fn encode(batch: &[StampedTransform], kind: u8, out: &mut Vec<u8>) {
    out.extend_from_slice(&(batch.len() as u32).to_le_bytes());
    for t in batch {
        for name in [&t.parent, &t.child] {
            let mut field = [0u8; 64];
            let bytes = name.as_bytes();
            field[..bytes.len().min(63)].copy_from_slice(&bytes[..bytes.len().min(63)]);
            out.extend_from_slice(&field);
        }
        out.extend_from_slice(&t.stamp.as_nanos().to_le_bytes());
        let p = &t.transform;
        for v in [p.x(), p.y(), p.cos(), p.sin()] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.push(kind);
    }
}

/// The bytes a listener has read and not yet decoded.
#[derive(Debug, Default)]
pub struct Frames {
    pending: Vec<u8>,
}

impl Frames {
    /// Adds bytes read from the socket.
    pub fn extend(&mut self, bytes: &[u8]) {
        self.pending.extend_from_slice(bytes);
    }

    /// The next whole batch, if one has arrived: (static?, transforms).
    ///
    /// ```
    /// use frametree::{Se2, Stamp, StampedTransform};
    /// use frametree_daemon::bench::stack::transport::{Frames, encode};
    /// let t = StampedTransform::new("odom", "base_link", Stamp::from_nanos(7), Se2::new(1.0, 2.0, 0.5));
    /// let mut bytes = Vec::new();
    /// encode(&[t.clone(), t.clone()], frametree::wire::kind::DYNAMIC, &mut bytes);
    /// let mut frames = Frames::default();
    /// frames.extend(&bytes[..10]);
    /// assert!(frames.next_batch().unwrap().is_none());
    /// frames.extend(&bytes[10..]);
    /// let (is_static, batch) = frames.next_batch().unwrap().unwrap();
    /// assert!(!is_static && batch.len() == 2 && batch[1].child == t.child);
    /// assert!((batch[0].transform.theta() - 0.5).abs() < 1e-12);
    /// ```
    ///
    /// # Errors
    /// A frame that does not decode.
    pub fn next_batch(&mut self) -> Result<Option<(bool, Vec<StampedTransform>)>, String> {
        let Some(count) = self.pending.get(..4) else { return Ok(None) };
        let count = u32::from_le_bytes(count.try_into().unwrap_or_default()) as usize;
        let len = 4 + count * RECORD_BYTES;
        if self.pending.len() < len {
            return Ok(None);
        }
        let mut batch = Vec::with_capacity(count);
        let mut is_static = false;
        for r in self.pending[4..len].chunks_exact(RECORD_BYTES) {
            let name = |at: usize| {
                let field = &r[at..at + 64];
                let end = field.iter().position(|&b| b == 0).unwrap_or(64);
                std::str::from_utf8(&field[..end]).map_err(|e| e.to_string())
            };
            let f = |at: usize| f64::from_le_bytes(r[at..at + 8].try_into().unwrap_or_default());
            let stamp = i64::from_le_bytes(r[128..136].try_into().unwrap_or_default());
            let pose = Se2::from_cos_sin(f(136), f(144), f(152), f(160));
            is_static = r[168] == kind::STATIC;
            batch.push(StampedTransform::new(name(0)?, name(64)?, Stamp::from_nanos(stamp), pose));
        }
        self.pending.drain(..len);
        Ok(Some((is_static, batch)))
    }
}

/// Connects to the socket publisher at `path`, retrying while it starts.
///
/// # Errors
/// When it never accepts.
pub fn connect(path: &std::path::Path) -> Result<UnixStream, String> {
    let deadline = Instant::now() + CONNECT_TIMEOUT;
    loop {
        match UnixStream::connect(path) {
            Ok(s) => return Ok(s),
            Err(e) if Instant::now() > deadline => {
                return Err(format!("cannot connect to {}: {e}", path.display()));
            }
            Err(_) => std::thread::sleep(std::time::Duration::from_millis(10)),
        }
    }
}
