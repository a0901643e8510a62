//! The owner's side of the gateway: starts the child, reads and checks what it sends, queues
//! what goes to it (the owner never blocks on it), and when it dies, hangs, or sends what is
//! not a message, ends it, counts it, logs it, and starts another.
//!
//! A child that dies again soon after it started is restarted after a growing pause (50 ms,
//! doubling, at most 2 s), so a damage that kills every new child cannot make the daemon spin.
//!
//! Before the next child starts, the dead one's world is scrubbed by path
//! ([`frametree::ipc::domain::scrub`]): every dead node's entry, the daemon's own services and
//! the dead nodes' port files are removed, so the next child neither cleans up a node whose
//! services may be damaged nor opens a damaged service (the two places where iceoryx2 panics
//! or faults on garbage in its files); it makes the daemon's services anew. The owner only
//! lists, reads as text and unlinks these files: it never maps one.

use std::collections::VecDeque;
use std::os::unix::process::CommandExt as _;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use frametree::ipc::domain;
use frametree::ipc::names::{Limits, Names};
use tracing::{info, warn};

use super::bundle;
use super::channel::{Channel, MAX_MESSAGE, Received};
use super::message::{FailKind, ToGateway, ToOwner};
use super::process::{FD_ENV, LAZY_FD_ENV, Pace};
use crate::server::ServeError;

/// How the gateway child is started.
#[derive(Clone, Debug)]
pub struct Launch {
    /// The `frametree` binary (it runs `frametree __gateway`).
    pub exe: PathBuf,
    /// The service root.
    pub root: String,
    /// The services' limits.
    pub limits: Limits,
    /// How its loop spins and coalesces update batches.
    pub pace: Pace,
    /// `SCHED_FIFO` priority of its loop, as the owner's (`serve --realtime`).
    pub realtime: Option<u8>,
}

impl Launch {
    fn args(&self, recover: bool) -> Vec<String> {
        let l = &self.limits;
        let mut args = vec![
            "__gateway".into(),
            "--service".into(),
            self.root.clone(),
            "--limits".into(),
            format!(
                "{},{},{},{},{},{}",
                l.clients, l.publishers, l.update_queue, l.streams, l.stream_subscribers, l.answer_records
            ),
            "--spin-us".into(),
            self.pace.spin.as_micros().to_string(),
            "--coalesce-us".into(),
            self.pace.coalesce.as_micros().to_string(),
        ];
        if recover {
            args.push("--recover".into());
        }
        if let Some(priority) = self.realtime {
            args.extend(["--realtime".into(), priority.to_string()]);
        }
        args
    }
}

/// What the owner's loop hears from the gateway.
#[allow(clippy::large_enum_variant)] // as `ToOwner`
#[derive(Debug)]
pub enum Heard {
    /// A message.
    Message(ToOwner),
    /// The gateway died (or was ended): the requests it held are lost.
    Lost,
    /// A new gateway serves: it holds no stream ports yet.
    Up,
}

/// The most bytes queued for a child that does not read before it is taken for hung.
const MAX_QUEUED: usize = 64 << 20;

/// A child that says nothing for this long (it ticks every second) is taken for hung.
const SILENT: Duration = Duration::from_secs(5);

/// Gateways in a row that die before they serve, after which the next one makes the
/// daemon's services anew (their files are taken for damaged).
const FAILED_STARTS: u32 = 2;

/// How long a new child may take to open its ports.
const STARTING: Duration = Duration::from_secs(20);

/// A running child.
struct Link {
    child: Child,
    channel: Channel,
    /// The second channel, which the gateway reads on each pass but does not wait on: what
    /// nobody waits for goes there, so it costs the gateway no wake-up of its own.
    lazy: Channel,
    /// Whether the bundle being filled holds a message the gateway should hear at once.
    prompt: bool,
    ready: bool,
    started: Instant,
    heard: Instant,
    /// The messages of this pass, bundled ([`bundle`]).
    outbox: Vec<u8>,
    /// Bundles the channel did not take yet, and their bytes.
    queue: VecDeque<Vec<u8>>,
    queued: usize,
    /// The files iceoryx2 writes once, as they began when it started serving (see
    /// [`domain::written_once`]).
    written_once: Vec<(PathBuf, Vec<u8>)>,
}

/// The gateway, as the owner sees it.
pub struct Gateway {
    launch: Launch,
    link: Option<Link>,
    /// When the next child may be started (while there is none).
    next_start: Instant,
    pause: Duration,
    /// Children in a row that died before they served.
    failed_starts: u32,
    /// Children that died or were ended.
    pub restarts: u64,
    /// Whether someone waits for a change of the tree, as the gateway last said (change
    /// notices are prompt then).
    pub watched: bool,
    buf: Vec<u8>,
}

impl Gateway {
    /// Starts the gateway and waits until it serves.
    ///
    /// # Errors
    /// Why the gateway could not open its ports ([`ServeError::AlreadyServed`] for a served
    /// root), or could not be started.
    pub fn start(launch: Launch) -> Result<Gateway, ServeError> {
        let mut gateway = Gateway {
            link: Some(spawn(&launch, false)?),
            launch,
            next_start: Instant::now(),
            pause: Duration::ZERO,
            failed_starts: 0,
            restarts: 0,
            watched: true,
            buf: Vec::with_capacity(MAX_MESSAGE),
        };
        let deadline = Instant::now() + STARTING;
        loop {
            let Some(link) = &gateway.link else { unreachable!("the link is only taken on death") };
            link.channel.wait([None; 2], false, Duration::from_millis(100));
            match link.channel.recv(&mut gateway.buf) {
                Received::Message(len) => match ToOwner::decode(&gateway.buf[..len.min(MAX_MESSAGE)]) {
                    Some(ToOwner::Ready) => break,
                    Some(ToOwner::Failed { kind: FailKind::AlreadyServed, .. }) => {
                        return Err(ServeError::AlreadyServed { root: gateway.launch.root.clone() });
                    }
                    Some(ToOwner::Failed { text, .. }) => return Err(ServeError::Gateway(text)),
                    _ => return Err(ServeError::Gateway("the gateway sent nonsense as it started".into())),
                },
                Received::Empty if Instant::now() < deadline => {}
                Received::Empty => {
                    return Err(ServeError::Gateway("the gateway did not start in time".into()));
                }
                Received::Closed => {
                    return Err(ServeError::Gateway(
                        "the gateway ended as it started (see its log above)".into(),
                    ));
                }
            }
        }
        let written_once = gateway.written_once();
        if let Some(link) = &mut gateway.link {
            link.ready = true;
            link.written_once = written_once;
        }
        Ok(gateway)
    }

    /// The child's pid, while one runs.
    pub fn pid(&self) -> Option<u32> {
        self.link.as_ref().map(|l| l.child.id())
    }

    /// Whether a gateway serves now (messages to it are not dropped).
    pub fn serving(&self) -> bool {
        self.link.as_ref().is_some_and(|l| l.ready)
    }

    /// The next thing heard, without waiting.
    pub fn hear(&mut self) -> Option<Heard> {
        let link = self.link.as_mut()?;
        match link.channel.recv(&mut self.buf) {
            Received::Empty => None,
            Received::Closed => {
                let ready = link.ready;
                self.lose("its channel closed");
                ready.then_some(Heard::Lost)
            }
            Received::Message(len) => {
                link.heard = Instant::now();
                let message = ToOwner::decode(&self.buf[..len.min(MAX_MESSAGE)]);
                match message {
                    Some(ToOwner::Ready) if !link.ready => {
                        link.ready = true;
                        self.failed_starts = 0;
                        info!(pid = link.child.id(), "a new gateway serves");
                        let written_once = self.written_once();
                        if let Some(link) = &mut self.link {
                            link.written_once = written_once;
                        }
                        Some(Heard::Up)
                    }
                    Some(ToOwner::Failed { text, .. }) => {
                        warn!(reason = %text, "the new gateway cannot open its ports");
                        let ready = link.ready;
                        self.lose("it could not open its ports");
                        ready.then_some(Heard::Lost)
                    }
                    Some(message) if link.ready => Some(Heard::Message(message)),
                    _ => {
                        let ready = link.ready;
                        self.lose("it sent what is not a message");
                        ready.then_some(Heard::Lost)
                    }
                }
            }
        }
    }

    /// Puts `message` into the bundle of this pass, which [`Gateway::flush`] sends (queued
    /// while the channel is full); dropped while no gateway serves.
    pub fn send(&mut self, message: &ToGateway) {
        let Some(link) = self.link.as_mut().filter(|l| l.ready) else { return };
        let encoded = message.encode();
        let parts = encoded.parts();
        if !bundle::fits(&link.outbox, parts.iter().map(|p| p.len()).sum()) {
            self.seal();
        }
        let prompt = message.prompt(self.watched);
        if let Some(link) = self.link.as_mut() {
            bundle::push(&mut link.outbox, &parts);
            link.prompt |= prompt;
        }
    }

    /// Queues the bundle being filled; one that holds nothing prompt goes to the lazy
    /// channel instead, while nothing waits in the queue before it and that channel has room
    /// (else it is queued, and so heard at once).
    fn seal(&mut self) {
        let Some(link) = self.link.as_mut() else { return };
        if link.outbox.is_empty() {
            return;
        }
        let bytes = std::mem::take(&mut link.outbox);
        let prompt = std::mem::take(&mut link.prompt);
        if !prompt && link.queue.is_empty() && matches!(link.lazy.send(&[&bytes], false), Ok(true)) {
            return;
        }
        link.queued += bytes.len();
        link.queue.push_back(bytes);
        if link.queued > MAX_QUEUED {
            self.lose("it stopped reading");
        }
    }

    /// Sends this pass's bundle and what is queued, as far as the channel takes it.
    pub fn flush(&mut self) {
        self.seal();
        let Some(link) = self.link.as_mut() else { return };
        while let Some(bytes) = link.queue.front() {
            match link.channel.send(&[bytes], false) {
                Ok(true) => {
                    link.queued -= bytes.len();
                    link.queue.pop_front();
                }
                Ok(false) | Err(_) => return,
            }
        }
    }

    /// Blocks until the gateway says something, the queue can move, or `timeout` passes;
    /// whether it was woken (not timed out).
    pub fn wait(&mut self, timeout: Duration) -> bool {
        match &self.link {
            Some(link) => {
                let ready = link.channel.wait([None; 2], !link.queue.is_empty(), timeout);
                ready.readable || ready.writable
            }
            None => {
                std::thread::sleep(timeout.min(self.next_start.saturating_duration_since(Instant::now())));
                false
            }
        }
    }

    /// Housekeeping: ends a child that hangs, or whose services' static configs or the node
    /// counter's header were written over (no new peer could open those services or make a
    /// node: the next child makes them anew), and starts a new one when one is due.
    pub fn tick(&mut self, now: Instant) {
        if let Some(link) = &self.link {
            let written_over = |(path, bytes): &(PathBuf, Vec<u8>)| {
                std::fs::read(path).ok().is_none_or(|now| now.get(..bytes.len()) != Some(&bytes[..]))
            };
            if link.ready && now.duration_since(link.heard) > SILENT {
                self.lose("it said nothing for 5 s");
            } else if !link.ready && now.duration_since(link.started) > STARTING {
                self.lose("it did not start in time");
            } else if link.ready && link.written_once.iter().any(written_over) {
                self.lose("a file iceoryx2 writes once was written over");
            }
        }
        if self.link.is_none() && now >= self.next_start {
            let recover = self.failed_starts >= FAILED_STARTS;
            if recover {
                warn!(
                    failed = self.failed_starts,
                    "gateways keep dying as they open the daemon's services: the next makes them anew"
                );
            }
            match spawn(&self.launch, recover) {
                Ok(link) => self.link = Some(link),
                Err(e) => {
                    warn!(error = %e, "cannot start a new gateway");
                    self.next_start = now + Duration::from_secs(1);
                }
            }
        }
    }

    /// When a new child is due, if none runs.
    pub fn restart_due(&self) -> Option<Instant> {
        self.link.is_none().then_some(self.next_start)
    }

    /// Ends the child (if it still runs), reaps it, counts and logs it, and schedules the next.
    fn lose(&mut self, why: &str) {
        let Some(mut link) = self.link.take() else { return };
        let pid = link.child.id();
        drop(link.channel);
        // SIGKILL: it may hang inside iceoryx2; its node is cleaned up by the next one.
        let _ = link.child.kill();
        let status = link.child.wait().map(|s| s.to_string()).unwrap_or_else(|e| e.to_string());
        self.restarts += 1;
        if !link.ready {
            self.failed_starts += 1;
        }
        let scrubbed = self.scrub(pid);
        let lived = link.started.elapsed();
        // A child that lived long died of something new: restart at once. One that died soon
        // after it started dies of something lasting: wait longer each time.
        self.pause = if lived > Duration::from_secs(10) {
            Duration::ZERO
        } else {
            (self.pause * 2).clamp(Duration::from_millis(50), Duration::from_secs(2))
        };
        self.next_start = Instant::now() + self.pause;
        warn!(
            pid,
            why,
            status = %status,
            restarts = self.restarts,
            queued_dropped = link.queue.len(),
            next_in_ms = self.pause.as_millis() as u64,
            scrubbed_nodes = scrubbed.nodes,
            scrubbed_services = scrubbed.services,
            scrubbed_files = scrubbed.files,
            "the gateway died or was ended: a new one is started (requests it held are lost; publishers and clients reconnect)"
        );
    }
}

impl Gateway {
    /// Removes what the dead gateway `pid` (and any other dead process) left that could take the
    /// next one down: see the module's header.
    fn scrub(&self, pid: u32) -> domain::Scrubbed {
        let (fixed, streams) = self.services();
        let root = format!("{}/", self.launch.root);
        domain::scrub(
            &domain::runtime_dir(),
            pid,
            |name| fixed.iter().any(|f| f == name) || streams.as_ref().is_some_and(|s| name.starts_with(s)),
            |name| name.starts_with(&root),
        )
    }

    /// What iceoryx2 wrote once of the services every gateway makes at start, and the node
    /// counter's header.
    fn written_once(&self) -> Vec<(PathBuf, Vec<u8>)> {
        let (fixed, _) = self.services();
        domain::written_once(&domain::runtime_dir(), |name| fixed.iter().any(|f| f == name))
    }

    /// The names of the services every gateway makes at start, and the prefix of its streams'.
    fn services(&self) -> (Vec<String>, Option<String>) {
        let Ok(names) = Names::new(&self.launch.root) else { return (Vec::new(), None) };
        let fixed =
            [names.rpc(), names.updates(), names.daemon_wake(), names.updates_wake(), names.changed()];
        (fixed.iter().map(|n| n.to_string()).collect(), Some(format!("{}/stream/", names.root())))
    }
}

impl Drop for Gateway {
    fn drop(&mut self) {
        let Some(mut link) = self.link.take() else { return };
        // The queue first (final answers), then the end of the channel tells it to stop.
        let deadline = Instant::now() + Duration::from_secs(3);
        while !link.queue.is_empty() && Instant::now() < deadline {
            if let Some(bytes) = link.queue.front() {
                match link.channel.send(&[bytes], false) {
                    Ok(true) => {
                        link.queue.pop_front();
                    }
                    Ok(false) => {
                        link.channel.wait([None; 2], true, Duration::from_millis(10));
                    }
                    Err(_) => break,
                }
            }
        }
        drop(link.channel);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = link.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = link.child.kill();
        let _ = link.child.wait();
    }
}

/// Starts a child on a new channel.
fn spawn(launch: &Launch, recover: bool) -> Result<Link, ServeError> {
    let gateway = |what: &str, e: std::io::Error| ServeError::Gateway(format!("{what}: {e}"));
    let (ours, theirs) = Channel::pair().map_err(|e| gateway("cannot make the gateway's channel", e))?;
    let (lazy, theirs_lazy) = Channel::pair().map_err(|e| gateway("cannot make the gateway's channel", e))?;
    let (fd, lazy_fd) = (theirs.inheritable(), theirs_lazy.inheritable());
    let mut command = Command::new(&launch.exe);
    command
        .args(launch.args(recover))
        .env(FD_ENV, fd.to_string())
        .env(LAZY_FD_ENV, lazy_fd.to_string())
        .stdin(Stdio::null());
    // SAFETY: only async-signal-safe calls (fcntl, prctl, getppid) between fork and exec.
    unsafe {
        command.pre_exec(move || {
            Channel::inherit_in_child(fd)?;
            Channel::inherit_in_child(lazy_fd)?;
            // The child never outlives the owner (a SIGKILLed daemon takes it along).
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    let child = command.spawn().map_err(|e| gateway("cannot start the gateway", e))?;
    drop((theirs, theirs_lazy));
    let now = Instant::now();
    Ok(Link {
        child,
        channel: ours,
        lazy,
        prompt: false,
        ready: false,
        started: now,
        heard: now,
        outbox: Vec::new(),
        queue: VecDeque::new(),
        queued: 0,
        written_once: Vec::new(),
    })
}
