//! The one thread that reads the daemon for the web view. A [`Client`] is `!Send` (its iceoryx2
//! ports are bound to a thread), so it lives here: every period (1/30 s) this thread reads the
//! links and the publishers' counters and looks up each pair a page's lookup box watches, and
//! hands the [`Snapshot`] to the async side through a tokio `watch` channel, which keeps only
//! the newest: however fast the links update, at most one snapshot per period leaves this
//! thread, and only when something changed. Its cost on the daemon is 2 + (watched pairs)
//! requests per period, whatever the number of frames and pages.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use frametree::ipc::{Client, ClientBuilder, ClientError};
use frametree::{At, Stamp, TransformSource};
use tokio::sync::watch;

use super::view::{self, Lookup, Pair, Snapshot};
use crate::frame_rows;

/// The most pairs the pages may make this thread watch: each costs a lookup every period, and
/// a page is not trusted to bound them.
pub const MAX_WATCHED: usize = 32;

/// The pairs the pages watch, counted: an entry lives while a [`Watch`] of it does.
#[derive(Debug, Default)]
pub struct Watched {
    pairs: Mutex<BTreeMap<Pair, usize>>,
}

/// A page's registration; dropping it (the page went away) ends the watching.
#[derive(Debug)]
pub struct Watch {
    watched: Arc<Watched>,
    pair: Option<Pair>,
}

fn add(map: &Mutex<BTreeMap<Pair, usize>>, key: &Pair) -> bool {
    let mut map = map.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(n) = map.get_mut(key) {
        *n += 1;
        true
    } else if map.len() < MAX_WATCHED {
        map.insert(key.clone(), 1);
        true
    } else {
        false
    }
}

fn remove(map: &Mutex<BTreeMap<Pair, usize>>, key: &Pair) {
    let mut map = map.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(n) = map.get_mut(key) {
        *n -= 1;
        if *n == 0 {
            map.remove(key);
        }
    }
}

fn keys(map: &Mutex<BTreeMap<Pair, usize>>) -> Vec<Pair> {
    map.lock().unwrap_or_else(PoisonError::into_inner).keys().cloned().collect()
}

impl Watched {
    /// Watches `pair` (if any) until the returned [`Watch`] is dropped; it is left out (`None`
    /// in the watch) when [`MAX_WATCHED`] others are watched already.
    pub fn watch(self: &Arc<Self>, pair: Option<Pair>) -> Watch {
        let pair = pair.filter(|p| add(&self.pairs, p));
        Watch { watched: Arc::clone(self), pair }
    }
}

impl Watch {
    /// The pair watched (`None`: none asked, or no room).
    pub fn pair(&self) -> Option<&Pair> {
        self.pair.as_ref()
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        if let Some(p) = &self.pair {
            remove(&self.watched.pairs, p);
        }
    }
}

/// The polling thread; dropping it stops and joins it.
pub struct Poller {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// Why the poller could not start.
#[derive(Debug, thiserror::Error)]
pub enum PollerError {
    /// The client could not be made (a bad service root, or no iceoryx2 node).
    #[error("cannot read the daemon: {0}")]
    Client(#[source] ClientError),
    /// The thread could not be spawned.
    #[error("cannot start the polling thread: {0}")]
    Thread(#[source] std::io::Error),
}

impl Poller {
    /// Starts polling the daemon of `root` every `period`, publishing into `snapshots`.
    ///
    /// # Errors
    /// [`PollerError`].
    pub fn start(
        root: &str,
        period: Duration,
        watched: Arc<Watched>,
        snapshots: watch::Sender<Arc<Snapshot>>,
    ) -> Result<Poller, PollerError> {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = {
            let (root, stop) = (root.to_owned(), Arc::clone(&stop));
            std::thread::Builder::new()
                .name("frametree-web-poll".into())
                .spawn(move || {
                    let client = ClientBuilder::new().service(&root).timeout(Duration::from_secs(1)).build();
                    match client {
                        Ok(client) => {
                            let _ = ready_tx.send(Ok(()));
                            run(&client, period, &watched, &snapshots, &stop);
                        }
                        Err(e) => {
                            let _ = ready_tx.send(Err(e));
                        }
                    }
                })
                .map_err(PollerError::Thread)?
        };
        let poller = Poller { stop, thread: Some(thread) };
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(poller),
            Ok(Err(e)) => Err(PollerError::Client(e)),
            Err(_) => Err(PollerError::Thread(std::io::Error::other("the polling thread died"))),
        }
    }
}

impl Drop for Poller {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// How long to wait between polls while the daemon is away (each poll then fails at once).
const RETRY: Duration = Duration::from_millis(250);

fn run(
    client: &Client,
    period: Duration,
    watched: &Watched,
    snapshots: &watch::Sender<Arc<Snapshot>>,
    stop: &AtomicBool,
) {
    let mut was_up: Option<bool> = None;
    while !stop.load(Ordering::Relaxed) {
        let started = Instant::now();
        let snapshot = read(client, &keys(&watched.pairs), snapshots);
        if was_up != Some(snapshot.daemon.up) {
            match &snapshot.daemon.reason {
                None => tracing::info!(root = client.root(), "web view: the daemon answers"),
                Some(why) => tracing::warn!(root = client.root(), "web view: {why}"),
            }
            was_up = Some(snapshot.daemon.up);
        }
        let pause = if snapshot.daemon.up { period } else { RETRY };
        snapshots.send_if_modified(|current| {
            let changed = **current != snapshot;
            if changed {
                *current = Arc::new(snapshot);
            }
            changed
        });
        if let Some(rest) = pause.checked_sub(started.elapsed()) {
            std::thread::sleep(rest);
        }
    }
}

/// One poll: the tree, the links table, the watched lookups.
fn read(client: &Client, pairs: &[Pair], previous: &watch::Sender<Arc<Snapshot>>) -> Snapshot {
    let (links, publishers) = match client.links().and_then(|l| Ok((l, client.stats()?.1))) {
        Ok(answer) => answer,
        Err(e) => return Snapshot::unavailable(client.root(), e.to_string()),
    };
    let now = Stamp::now();
    let rows = frame_rows::rows(&links, now);
    let tree_svg = view::tree_svg(&format!("frames of {}", client.root()), &rows);
    // Reuse the previous picture's allocation when it did not change, so pages can tell cheaply.
    let tree_svg = {
        let previous = previous.borrow();
        if *previous.tree_svg == *tree_svg { Arc::clone(&previous.tree_svg) } else { Arc::from(tree_svg) }
    };
    let default_fixed = view::default_fixed(&rows);
    let lookups = pairs
        .iter()
        .map(|(target, source)| {
            let answer = client
                .lookup(target, source, At::Latest)
                .map(|t| (t.transform, t.stamp))
                .map_err(|e| e.to_string());
            ((target.clone(), source.clone()), Lookup::new(target, source, answer))
        })
        .collect();
    Snapshot {
        polled: true,
        service: Arc::clone(&previous.borrow().service),
        daemon: view::DaemonState { up: true, reason: None },
        frames: rows,
        links: view::link_rows(&links, &publishers),
        tree_svg,
        default_fixed,
        lookups,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watches_are_counted_and_bounded() {
        let watched = Arc::new(Watched::default());
        let pair = ("map".to_owned(), "base".to_owned());
        let a = watched.watch(Some(pair.clone()));
        let b = watched.watch(Some(pair.clone()));
        assert_eq!(keys(&watched.pairs), vec![pair]);
        drop(a);
        assert_eq!(keys(&watched.pairs).len(), 1);
        drop(b);
        assert!(keys(&watched.pairs).is_empty());
        let many: Vec<Watch> =
            (0..MAX_WATCHED + 3).map(|i| watched.watch(Some(("map".into(), format!("f{i}"))))).collect();
        assert_eq!(keys(&watched.pairs).len(), MAX_WATCHED);
        assert!(many.last().unwrap().pair().is_none() && many[0].pair().is_some());
    }
}
