//! The iceoryx2 services of one frametree root, their names and their limits, in one place so
//! that the daemon and every client agree on them.
//!
//! Under a root `R` (default `frametree`, or `FRAMETREE_SERVICE`):
//! - `R/rpc`: request/response; lookups, inserts, introspection. One server: the daemon.
//! - `R/updates`: publish/subscribe; batches of transforms from publishers to the daemon.
//! - `R/daemon/wake`: event; clients wake the daemon after sending a request.
//! - `R/updates/wake`: event; publishers wake the daemon after sending a batch (a daemon that
//!   coalesces batches stops listening to it for a while: `serve --coalesce-ms`).
//! - `R/client/<id>`: event, one per client; the daemon wakes the client when its answer is ready.
//! - `R/stream/<id>` and `R/stream/<id>/wake`: publish/subscribe and event, one per pose stream.
//! - `R/changed`: event; the daemon notifies it whenever the tree changed (`wait_for` listens).
//! - `R/publisher/<id>/acks`: publish/subscribe, one per publisher, made by the publisher; the
//!   daemon acknowledges there what it took (stored, refused, lost) so nothing is lost unseen.
//!
//! Who may attach: every service admits exactly the ports its users need, so that no other
//! process can sit where it would slow the daemon or speak for it. The daemon is the only
//! ([`DAEMON_ONLY`]) server of `R/rpc`, subscriber of `R/updates`, listener of
//! `R/daemon/wake` and of `R/updates/wake`, notifier of `R/changed` and of each stream's wake-up, and publisher of each
//! stream and of each publisher's acknowledgements; each publisher the only subscriber of its
//! acknowledgements. Everyone else is a client, a publisher, a reader, bounded by [`Limits`].

use iceoryx2::prelude::ServiceName;

/// The root used when neither `--service` nor `FRAMETREE_SERVICE` names one.
pub const DEFAULT_ROOT: &str = "frametree";

/// The environment variable that names the service root.
pub const ROOT_ENV: &str = "FRAMETREE_SERVICE";

/// The root from the environment, or the default.
pub fn root_from_env() -> String {
    std::env::var(ROOT_ENV).ok().filter(|r| !r.is_empty()).unwrap_or_else(|| DEFAULT_ROOT.to_owned())
}

/// How many ports of the daemon's own kind a service of the daemon admits: the daemon's one.
/// A second subscriber of the updates (one that never reads would make every publisher's send
/// wait for room), a second server or listener, a second publisher of a stream: iceoryx2
/// refuses it when it is made (`ExceedsMaxSupported...`).
pub const DAEMON_ONLY: usize = 1;

/// How many of each peer the daemon's services are created for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Clients at once (each also holds a notifier on the daemon's wake-up event).
    pub clients: usize,
    /// Publishers at once.
    pub publishers: usize,
    /// Update batches the daemon's queue holds before publishers wait.
    pub update_queue: usize,
    /// Pose streams open at once.
    pub streams: usize,
    /// Subscribers of one pose stream.
    pub stream_subscribers: usize,
    /// Records in the longest answer (a links list holds one per frame); the daemon's answer
    /// memory is sized for it at start and never grows.
    pub answer_records: usize,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            clients: 128,
            publishers: 64,
            update_queue: 512,
            streams: 256,
            stream_subscribers: 64,
            answer_records: 1025,
        }
    }
}

impl Limits {
    /// Processes that may attach to one service: every client and publisher, the daemon, and
    /// some room for tools.
    pub fn nodes(&self) -> usize {
        self.clients + self.publishers + 8
    }

    /// Responses in the longest answer.
    pub fn answer_chunks(&self) -> usize {
        self.answer_records.div_ceil(crate::wire::ANSWER_CHUNK).max(1)
    }

    /// Answer chunks the daemon's answer memory holds: one for each request a client may
    /// have in flight, and two of the longest answers. Answers a client has not read yet keep
    /// theirs; when none is free the client is told `Exhausted`.
    pub fn answer_pool(&self) -> usize {
        self.clients * REQUESTS_IN_FLIGHT + 2 * self.answer_chunks()
    }
}

/// Requests one client may have in flight.
pub const REQUESTS_IN_FLIGHT: usize = 2;

/// The service names under one root.
#[derive(Clone, Debug)]
pub struct Names {
    root: String,
}

/// A root or a name built from it is not a valid iceoryx2 service name.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "{name:?} is not a valid service root: {why}; use 1 to 200 printable ASCII characters \
     (letters, digits and symbols such as `-`, `_`, `.`, `/`; no spaces), e.g. `robot1/frametree`"
)]
pub struct BadServiceName {
    /// The name.
    pub name: String,
    /// What is wrong with it.
    pub why: String,
}

impl Names {
    /// The names under `root`.
    pub fn new(root: &str) -> Result<Names, BadServiceName> {
        let bad = |why: String| BadServiceName { name: root.to_owned(), why };
        if root.is_empty() {
            return Err(bad("it is empty".into()));
        }
        if root.len() > 200 {
            return Err(bad(format!("it is {} bytes long", root.len())));
        }
        if let Some((at, c)) = root.char_indices().find(|(_, c)| !c.is_ascii_graphic()) {
            return Err(bad(format!("{c:?} at byte {at} is not allowed")));
        }
        ServiceName::new(root).map_err(|e| bad(format!("iceoryx2 refuses it ({e})")))?;
        Ok(Names { root: root.to_owned() })
    }

    /// The root.
    pub fn root(&self) -> &str {
        &self.root
    }

    fn name(&self, suffix: &str) -> ServiceName {
        // The root was checked, and every suffix is short ASCII.
        ServiceName::new(&format!("{}/{suffix}", self.root)).expect("a checked root makes valid names")
    }

    /// `R/rpc`.
    pub fn rpc(&self) -> ServiceName {
        self.name("rpc")
    }

    /// `R/updates`.
    pub fn updates(&self) -> ServiceName {
        self.name("updates")
    }

    /// `R/daemon/wake`.
    pub fn daemon_wake(&self) -> ServiceName {
        self.name("daemon/wake")
    }

    /// `R/updates/wake`.
    pub fn updates_wake(&self) -> ServiceName {
        self.name("updates/wake")
    }

    /// `R/changed`.
    pub fn changed(&self) -> ServiceName {
        self.name("changed")
    }

    /// `R/client/<id>`.
    pub fn client_wake(&self, client_id: u64) -> ServiceName {
        self.name(&format!("client/{client_id:016x}"))
    }

    /// `R/publisher/<id>/acks`.
    pub fn publisher_acks(&self, publisher_id: u64) -> ServiceName {
        self.name(&format!("publisher/{publisher_id:016x}/acks"))
    }

    /// `R/stream/<id>`.
    pub fn stream(&self, stream_id: u64) -> ServiceName {
        self.name(&format!("stream/{stream_id}"))
    }

    /// The file of the root's shared-memory mirror: in the [runtime
    /// directory](super::domain::runtime_dir) (tmpfs, private to the daemon's user and, with
    /// `serve --group`, readable by its group), named after the root (made safe for a file
    /// name, with a hash so that two roots never share one).
    pub fn mirror_path(&self) -> std::path::PathBuf {
        let safe: String = self
            .root
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
            .collect();
        // FNV-1a: stable across builds and processes.
        let hash = self
            .root
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
        super::domain::runtime_dir().join(format!("{safe}.{hash:016x}.mirror"))
    }

    /// `R/stream/<id>/wake`.
    pub fn stream_wake(&self, stream_id: u64) -> ServiceName {
        self.name(&format!("stream/{stream_id}/wake"))
    }
}

pub use crate::host::{monotonic_ns, random_id};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_are_checked() {
        assert!(Names::new("frametree").is_ok());
        assert!(Names::new("test/run_1").is_ok());
        assert!(Names::new("").is_err());
        let e = Names::new("has space").unwrap_err().to_string();
        assert!(e.contains("' ' at byte 3 is not allowed") && e.contains("letters, digits"), "{e}");
        assert!(Names::new(&"x".repeat(201)).is_err());
        let names = Names::new("r").unwrap();
        assert_eq!(names.client_wake(255).as_str(), "r/client/00000000000000ff");
        let (a, b) = (Names::new("a/b").unwrap().mirror_path(), Names::new("a_b").unwrap().mirror_path());
        assert_ne!(a, b);
        assert!(a.to_string_lossy().contains("/a_b."));
    }
}
