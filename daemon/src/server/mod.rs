//! The server: the owner of the tree. It holds the buffer (whose storage is the shared-memory
//! mirror clients read), the state file and its saver thread, the rules of what goes in, the
//! pose streams' logic and the counters; it never maps an iceoryx2 file. Every iceoryx2 port
//! is held by its [`gateway`](crate::gateway) child, which hands it update batches and
//! requests over a private channel and sends out what the server answers; when the gateway
//! dies (iceoryx2 can panic or fault on a damaged file), the server starts another and the
//! tree never stops answering.
//!
//! Its loop applies update batches to the buffer, answers requests through the pure
//! [`handler`](crate::handler), publishes the pose streams that changed, and does its housekeeping (rates,
//! the log of refusals and gaps, the gateway's health) once a period. It spins only while
//! spinning pays, and otherwise blocks on the channel with a timeout, so an idle daemon costs
//! about nothing and a busy one answers in microseconds.
//!
//! No one peer holds the loop: every pass takes at most [`UPDATES_PER_PASS`] updates
//! and [`REQUESTS_PER_PASS`] requests, so a publisher sending flat out cannot delay answers,
//! housekeeping or a SIGTERM by more than one pass. Each pass ends by acknowledging to every
//! publisher what it took (see `Publisher`'s delivery contract). Static links are saved by a
//! saver thread (`statics`); a static insert is answered once its generation is on disk.
//!
//! One daemon per root: the request service allows a single server, so a second daemon on the
//! same root is refused with [`ServeError::AlreadyServed`].

mod pass;
mod statics;

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Duration;

use frametree::BufferConfig;
use frametree::ipc::domain;
use frametree::ipc::names::{self, Limits, Names};
use frametree::mirror::MirrorBuffer;
use tracing::info;

use crate::ingest::{Ingest, Rules};
use crate::persist::{self, StateError};
use crate::stats::Stats;
use crate::streams::Streams;

use crate::gateway::{Gateway, Launch, Pace};
pub use pass::{REQUESTS_PER_PASS, UPDATES_PER_PASS};
use statics::{Saver, Waiting};

/// How the daemon runs.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// The service root.
    pub root: String,
    /// The buffer's limits.
    pub buffer: BufferConfig,
    /// Where static links are saved, if anywhere.
    pub state: Option<PathBuf>,
    /// How long the loop spins for more work before it blocks.
    pub spin: Duration,
    /// How long publishers' update batches wait after one is forwarded to the tree, at most,
    /// so that those arriving meanwhile are stored together (`serve --coalesce-ms`; zero: each
    /// is stored as it comes).
    pub coalesce: Duration,
    /// How many peers the services are made for.
    pub limits: Limits,
    /// How often housekeeping runs when the gateway is silent (it runs with each of the
    /// gateway's ticks, once a second, and on its own after twice this without one).
    pub housekeeping: Duration,
    /// The rules of what goes into the tree (ownership, clock check, bounds).
    pub rules: Rules,
    /// The most frames the tree (and its shared-memory mirror) holds.
    pub max_frames: usize,
    /// The group whose members may read the tree, and perhaps publish (`serve --group`);
    /// `None`: the daemon's user only.
    pub group: Option<Group>,
    /// The `frametree` binary that runs the gateway (`None`: this process's own if it is
    /// `frametree`, else one beside it; `frametree serve` gives its own).
    pub gateway_exe: Option<PathBuf>,
    /// `SCHED_FIFO` priority of the gateway's loop (`serve --realtime`; `None`: normal).
    pub realtime: Option<u8>,
}

/// A group given access to the daemon (`serve --group NAME [--group-write]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Group {
    /// The group's id.
    pub gid: u32,
    /// Whether its members may also publish, insert and open streams (else they only read
    /// the mirror).
    pub write: bool,
}

impl ServeOptions {
    /// The defaults for `root`: 10 s cache, no state file, 200 µs spin, default limits, 1 s
    /// housekeeping.
    pub fn new(root: &str) -> ServeOptions {
        ServeOptions {
            root: root.to_owned(),
            buffer: BufferConfig {
                max_samples_per_link: crate::mirror::DEFAULT_MAX_SAMPLES,
                ..BufferConfig::default()
            },
            state: None,
            spin: Duration::from_micros(200),
            coalesce: Duration::ZERO,
            limits: Limits::default(),
            housekeeping: Duration::from_secs(1),
            rules: Rules::default(),
            max_frames: crate::mirror::DEFAULT_MAX_FRAMES,
            group: None,
            gateway_exe: None,
            realtime: None,
        }
    }
}

/// Why the daemon could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The root is not a valid service name.
    #[error(transparent)]
    BadRoot(#[from] names::BadServiceName),
    /// Another daemon serves the root.
    #[error("another frametree daemon already serves {root:?}")]
    AlreadyServed {
        /// The root.
        root: String,
    },
    /// A service of the root admits more ports of the daemon's kind than the daemon's one: it
    /// was made by another process, or by an older daemon, with other limits.
    #[error(
        "the service {service:?} admits {found} {ports} where frametree's daemon is the only one: \
         another process (or an older frametree) made it; stop the processes using the root and start again"
    )]
    Admits {
        /// The service.
        service: String,
        /// The kind of port.
        ports: &'static str,
        /// How many it admits.
        found: usize,
    },
    /// The port only the daemon may hold in a service of the root is held by another process.
    #[error(
        "another process holds the {port} port of {service:?}, which only frametree's daemon may hold \
         (processes attached: {holders}); stop it and start again"
    )]
    Taken {
        /// The service.
        service: String,
        /// The kind of port.
        port: &'static str,
        /// The live processes attached to the service.
        holders: String,
    },
    /// The daemon's iceoryx2 node cannot be made (the runtime directory's problem, or
    /// iceoryx2's).
    #[error(transparent)]
    Node(#[from] domain::NodeError),
    /// The gateway (the child that holds the iceoryx2 ports) cannot be started, or said why
    /// it cannot serve.
    #[error("{0}")]
    Gateway(String),
    /// iceoryx2 failed.
    #[error("iceoryx2: {what}: {detail}")]
    Ipc {
        /// What the daemon was doing.
        what: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
    /// The state file cannot be used.
    #[error(transparent)]
    State(#[from] StateError),
    /// The shared-memory mirror cannot be made.
    #[error(transparent)]
    Mirror(#[from] frametree::mirror::MirrorError),
    /// The memory of the daemon's segments cannot be reserved.
    #[error(transparent)]
    Reserve(#[from] domain::ReserveError),
    /// The group of `serve --group` cannot be given read access.
    #[error("cannot let group {gid} read {}: {source} (is the daemon's user a member of it?)", path.display())]
    Share {
        /// The file or directory.
        path: PathBuf,
        /// The group.
        gid: u32,
        /// Why.
        source: std::io::Error,
    },
}

pub(crate) fn ipc(what: &'static str) -> impl Fn(&dyn std::fmt::Display) -> ServeError {
    move |e| ServeError::Ipc { what, detail: e.to_string() }
}

/// The `frametree` binary that runs the gateway: this process's own, or (for a program that
/// serves in process, an example or a benchmark built beside it) the one in its directory or
/// the directory above.
fn frametree_binary() -> Result<PathBuf, ServeError> {
    let exe = std::env::current_exe()
        .map_err(|e| ServeError::Gateway(format!("cannot find the frametree binary: {e}")))?;
    if exe.file_stem().is_some_and(|stem| stem == "frametree") {
        return Ok(exe);
    }
    exe.ancestors()
        .skip(1)
        .take(2)
        .map(|dir| dir.join("frametree"))
        .find(|candidate| candidate.is_file())
        .ok_or_else(|| {
            ServeError::Gateway(format!(
                "{} serves in process, but no frametree binary is beside it to run the gateway \
                 (build it, or set ServeOptions::gateway_exe)",
                exe.display()
            ))
        })
}

/// Everything the loop changes.
struct Core {
    names: Names,
    buffer: MirrorBuffer,
    stats: Stats,
    streams: Streams,
    ingest: Ingest,
    saver: Option<Saver>,
    /// The generation of the statics last handed to the saver.
    asked: u64,
    waiting: Vec<Waiting>,
    /// The newest generation of the statics whose save finished, and its persistence code
    /// (the state file as loaded at the start is generation 0, saved).
    last_save: Option<(u64, frametree::wire::Persisted)>,
    /// Publishers whose liveness the gateway was asked about, and when (at most every 100 ms
    /// each).
    checked: HashMap<u64, std::time::Instant>,
    /// Publishers to ask the gateway about at the end of the pass.
    to_check: Vec<u64>,
    /// The tree changed in this pass (the gateway wakes who waits for a transform).
    changed: bool,
    /// Batches and requests heard from the current gateway.
    heard: u64,
    /// Of them, how many the gateway was told were handled.
    told: u64,
    /// The gateway's housekeeping tick came: the owner's housekeeping runs with it.
    ticked: bool,
}

/// A running daemon: [`Server::new`] claims the root, [`Server::run`] serves it.
pub struct Server {
    gateway: Gateway,
    core: Core,
    spin: Duration,
    housekeeping: Duration,
}

impl Server {
    /// Claims the root (refused if another daemon serves it), creates the services, and loads
    /// the state file.
    ///
    /// # Errors
    /// [`ServeError`].
    pub fn new(opts: ServeOptions) -> Result<Server, ServeError> {
        let names = Names::new(&opts.root)?;
        let limits = opts.limits;
        // What dead processes (another root's daemon killed with SIGKILL, say) left behind,
        // freed before the daemon's own node is made (which would free their nodes' files
        // unsaid). Only in a directory fit for use; if it is not, making the node says why.
        let dir = domain::runtime_dir();
        if domain::ensure_runtime_dir(&dir).is_ok() {
            let freed = domain::collect(&dir);
            if !freed.is_empty() {
                let mirrors: Vec<String> =
                    freed.mirrors.iter().map(|(p, _)| p.display().to_string()).collect();
                info!(dir = %dir.display(), mirrors = mirrors.join(", "), "{freed}");
            }
        }
        // What is in the runtime directory before the daemon makes its own files: the memory
        // reserved and reported below is only the daemon's.
        let older = domain::files_in(&dir);
        // Claim the root first: the mirror path is then ours to replace, and a daemon refused
        // (the root is served) changes nothing of the runtime directory's sharing.
        let exe = match &opts.gateway_exe {
            Some(exe) => exe.clone(),
            None => frametree_binary()?,
        };
        let pace = Pace { spin: opts.spin, coalesce: opts.coalesce };
        let launch = Launch { exe, root: opts.root.clone(), limits, pace, realtime: opts.realtime };
        // A daemon killed just now may hold the root a moment longer: its gateway ends when
        // the kernel tells it its owner died (PR_SET_PDEATHSIG), not at once.
        let since = std::time::Instant::now();
        let mut gateway = loop {
            match Gateway::start(launch.clone()) {
                Err(ServeError::AlreadyServed { .. }) if since.elapsed() < Duration::from_secs(1) => {
                    std::thread::sleep(Duration::from_millis(100));
                }
                started => break started?,
            }
        };
        let buffer = crate::mirror::mirrored_buffer(&names, opts.buffer, opts.max_frames)?;
        if let Some(group) = opts.group {
            let share_error =
                |path: PathBuf| move |source| ServeError::Share { path, gid: group.gid, source };
            domain::share_tree(&dir, group.gid, group.write).map_err(share_error(dir.clone()))?;
            let mirror = names.mirror_path();
            domain::share_with_group(&mirror, group.gid, 0o640).map_err(share_error(mirror.clone()))?;
            let also = if group.write { ", and publish" } else { "" };
            info!(gid = group.gid, write = group.write, dir = %dir.display(), "the group may read the tree{also}");
        }
        domain::tighten(&dir);
        // Every segment made so far (the services, the answer memory, the mirror) gets its
        // memory now: a full file system stops the start, it cannot kill the daemon later.
        let reserved = domain::reserve(&dir, &older)?;
        info!(dir = %dir.display(), reserved = %domain::mib(reserved), "memory of the daemon's segments reserved");
        let daemon_id = names::random_id();
        let mut ingest = Ingest::new(opts.rules, opts.buffer.cache_duration, daemon_id);
        if let Some(path) = &opts.state {
            let statics = persist::load(path)?;
            for (index, t) in statics.iter().enumerate() {
                buffer.insert_static(t.clone()).map_err(|error| StateError::Refused {
                    path: path.clone(),
                    index,
                    error,
                })?;
            }
            ingest.load_statics(&statics);
            // Refuse to start with a state file that cannot be written: every static stored
            // later would be lost at the next restart.
            persist::save(path, &statics, opts.group.map(|g| g.gid))?;
            info!(count = statics.len(), path = %path.display(), "static links loaded");
        }
        let core = Core {
            streams: Streams::new(limits.streams, daemon_id << 16),
            names,
            buffer,
            stats: Stats::default(),
            ingest,
            last_save: opts.state.is_some().then_some((0, frametree::wire::Persisted::Saved)),
            saver: opts.state.map(|path| Saver::spawn(path, opts.group.map(|g| g.gid))),
            asked: 0,
            waiting: Vec::new(),
            checked: HashMap::new(),
            to_check: Vec::new(),
            changed: false,
            heard: 0,
            told: 0,
            ticked: false,
        };
        // The mirror is made: the gateway answers read-only requests from it.
        gateway.send(&crate::gateway::message::ToGateway::Mirror);
        Ok(Server { gateway, core, spin: opts.spin, housekeeping: opts.housekeeping })
    }

    /// The buffer the daemon serves.
    pub fn buffer(&self) -> &MirrorBuffer {
        &self.core.buffer
    }

    /// The pid of the gateway child, while one runs.
    pub fn gateway_pid(&self) -> Option<u32> {
        self.gateway.pid()
    }
}
