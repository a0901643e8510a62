//! [`PoseStream`]: the pose of one frame in another, pushed by the daemon whenever a link on
//! the path between them changes. The daemon computes each new pose once, however many clients
//! read it; a reader takes the latest pose without a round trip, or waits for the next one.
//!
//! Streams keep the latest value: a reader that falls behind skips poses (it only ever wants
//! the newest), and [`PoseStream::skipped`] counts how many it skipped. When the daemon dies
//! and another takes over, the stream registers itself again on its next read.

use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::client::Client;
use super::domain;
use super::error::ClientError;
use crate::frame::FrameName;
use crate::stamped::StampedTransform;
use crate::time::Stamp;
use crate::wire::StreamSample;

/// How often a stream whose daemon is gone tries to register again.
const REOPEN_EVERY: Duration = Duration::from_millis(200);

struct Ports {
    service: PubSubFactory<domain::Service, StreamSample, ()>,
    subscriber: Subscriber<domain::Service, StreamSample, ()>,
    _wake_service: EventFactory<domain::Service>,
    wake: Listener<domain::Service>,
}

/// A stream of the poses of `source` in `target`, from [`Client::stream`].
pub struct PoseStream {
    client: Client,
    target: String,
    source: String,
    ports: Option<Ports>,
    last_reopen: Option<Instant>,
    latest: Option<Result<StampedTransform, ClientError>>,
    seq: u64,
    skipped: u64,
    received: u64,
    latest_cause_sent_ns: i64,
}

impl std::fmt::Debug for PoseStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PoseStream")
            .field("target", &self.target)
            .field("source", &self.source)
            .field("seq", &self.seq)
            .field("skipped", &self.skipped)
            .finish()
    }
}

impl Client {
    /// Opens the pose stream of `source` in `target`: the daemon recomputes the pose whenever
    /// a link on the path changes and publishes it once for every reader.
    ///
    /// (Defined here, beside the stream, so that `client.rs` does not depend on this file.)
    ///
    /// # Errors
    /// [`ClientError::Lookup`] for invalid frame ids, or a transport error.
    pub fn stream(&self, target: &str, source: &str) -> Result<PoseStream, ClientError> {
        super::client::validate_lookup(&[target, source])?;
        PoseStream::open(self.clone(), target, source)
    }
}

impl PoseStream {
    fn open(client: Client, target: &str, source: &str) -> Result<PoseStream, ClientError> {
        let mut stream = PoseStream {
            client,
            target: target.to_owned(),
            source: source.to_owned(),
            ports: None,
            last_reopen: None,
            latest: None,
            seq: 0,
            skipped: 0,
            received: 0,
            latest_cause_sent_ns: 0,
        };
        stream.ports = Some(stream.register()?);
        Ok(stream)
    }

    /// The target frame.
    pub fn target(&self) -> &str {
        &self.target
    }

    /// The source frame.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Poses the stream skipped because newer ones arrived before it was read.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// The daemon's sequence number of the latest pose read: every pose published on the stream
    /// since this reader's first is either read or skipped, so `received() + skipped()` is
    /// this minus the number before the first.
    pub fn sequence(&self) -> u64 {
        self.seq
    }

    /// Poses read (each newer than the one before).
    pub fn received(&self) -> u64 {
        self.received
    }

    fn register(&self) -> Result<Ports, ClientError> {
        let id = self.client.open_stream(&self.target, &self.source)?;
        let (node, names, root) = (self.client.node()?, self.client.names(), self.client.root());
        let transport =
            |what: &str, e: &dyn std::fmt::Display| ClientError::protocol(root, format!("{what}: {e}"));
        let service = node
            .service_builder(&names.stream(id))
            .publish_subscribe::<StreamSample>()
            .open()
            .map_err(|e| transport("cannot open the stream", &e))?;
        let subscriber =
            service.subscriber_builder().create().map_err(|e| transport("cannot subscribe", &e))?;
        let wake_service = node
            .service_builder(&names.stream_wake(id))
            .event()
            .open()
            .map_err(|e| transport("cannot open the stream's event", &e))?;
        let wake = wake_service.listener_builder().create().map_err(|e| transport("cannot listen", &e))?;
        // Subscribed: ask again, so the daemon hands this subscriber the current pose.
        if self.client.open_stream(&self.target, &self.source)? != id {
            return Err(ClientError::protocol(root, "the daemon restarted while the stream was opened"));
        }
        Ok(Ports { service, subscriber, _wake_service: wake_service, wake })
    }

    /// Registers again when the daemon that served the stream is gone (rate-limited): no live
    /// node publishes on it (a daemon that ended, or a gateway that died and whose services the
    /// next one made anew).
    fn ensure_ports(&mut self) -> Result<(), ClientError> {
        let gone = match &self.ports {
            Some(p) => !domain::publisher_alive(&p.service),
            None => true,
        };
        if !gone {
            return Ok(());
        }
        if self.last_reopen.is_some_and(|t| t.elapsed() < REOPEN_EVERY) {
            return Err(ClientError::DaemonUnavailable { root: self.client.root().to_owned() });
        }
        self.last_reopen = Some(Instant::now());
        self.ports = None;
        self.ports = Some(self.register()?);
        Ok(())
    }

    /// Takes every pose that arrived; whether one did.
    fn drain(&mut self) -> Result<bool, ClientError> {
        self.ensure_ports()?;
        let root = self.client.root().to_owned();
        let ports = self.ports.as_ref().expect("ensured above");
        let mut newest: Option<StreamSample> = None;
        while let Some(sample) = ports
            .subscriber
            .receive()
            .map_err(|e| ClientError::protocol(&root, format!("cannot receive: {e}")))?
        {
            newest = Some(*sample.payload());
        }
        let Some(s) = newest else { return Ok(false) };
        if s.seq == self.seq {
            return Ok(false);
        }
        // Everything published between the last pose read and this one was skipped. A lower
        // number means a new daemon, which numbers from 1 again.
        if self.seq != 0 && s.seq > self.seq {
            self.skipped += s.seq - self.seq - 1;
        }
        self.seq = s.seq;
        self.received += 1;
        self.latest_cause_sent_ns = s.cause_sent_ns;
        self.latest = Some(self.decode(&s));
        Ok(true)
    }

    fn decode(&self, s: &StreamSample) -> Result<StampedTransform, ClientError> {
        self.client.check_reply(&s.reply, "stream")?;
        let pose = s.transform.pose.decode().map_err(|e| ClientError::wire(self.client.root(), e))?;
        Ok(StampedTransform {
            parent: FrameName::new(&self.target),
            child: FrameName::new(&self.source),
            stamp: Stamp::from_nanos(s.transform.stamp_ns),
            transform: pose,
        })
    }

    /// The latest pose, without a round trip: `Ok(None)` until the daemon published one. When
    /// the latest news is that the pose cannot be computed (a link went stale, a frame left
    /// the tree), that error.
    ///
    /// # Errors
    /// The lookup error of the latest news, or a transport error.
    pub fn latest(&mut self) -> Result<Option<StampedTransform>, ClientError> {
        self.drain()?;
        self.latest.clone().transpose()
    }

    /// Waits for the next pose (one newer than any read so far), for at most `timeout`.
    ///
    /// # Errors
    /// [`ClientError::Timeout`] when none came; the lookup error if the news is an error;
    /// transport errors.
    pub fn wait_next(&mut self, timeout: Duration) -> Result<StampedTransform, ClientError> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.drain()? {
                return self.latest.clone().expect("drained a pose");
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(ClientError::Timeout { root: self.client.root().to_owned(), after: timeout });
            }
            let wait = (deadline - now).min(Duration::from_millis(50));
            let root = self.client.root().to_owned();
            if let Some(ports) = &self.ports {
                ports
                    .wake
                    .timed_wait(|_| {}, wait)
                    .map_err(|e| ClientError::protocol(&root, format!("cannot wait: {e}")))?;
            }
        }
    }

    /// The `CLOCK_MONOTONIC` time at which the publisher sent the update that caused the
    /// latest pose (0 when no update caused it, e.g. the first pose of a stream): for
    /// end-to-end latency measurements.
    pub fn latest_cause_sent_ns(&self) -> i64 {
        self.latest_cause_sent_ns
    }
}
