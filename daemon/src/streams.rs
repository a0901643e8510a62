//! Pose streams, the pure part: which pairs are streamed, which links each one's path uses,
//! which are dirty, and the next sample of each. The server owns the ports; this decides what
//! goes through them.
//!
//! A stream is recomputed only when a link on its path changes (a stream whose pose cannot be
//! computed yet is recomputed on any change), once however many clients read it, and published
//! only when the answer differs from the last one: no repeated-stamp spam.

use std::collections::{BTreeMap, HashMap};

use frametree::Storage;
use frametree::wire::{self, Reply, StreamSample, WireTransform};
use frametree::{At, Buffer, TransformSource};

/// The daemon has no room for another stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Exhausted;

#[derive(Debug)]
struct Entry {
    target: String,
    source: String,
    /// The frames of the path when last computed; empty while the pose cannot be computed.
    path: Vec<String>,
    dirty: bool,
    seq: u64,
    cause_sent_ns: i64,
    last: Option<(Reply, WireTransform)>,
}

/// The streamed pairs.
#[derive(Debug)]
pub struct Streams {
    max: usize,
    base: u64,
    next: u64,
    by_pair: HashMap<(String, String), u64>,
    entries: BTreeMap<u64, Entry>,
}

impl Streams {
    /// Room for `max` streams; ids start from `base` (random per daemon, so that a stream id
    /// of a dead daemon never names another pair under its successor).
    pub fn new(max: usize, base: u64) -> Streams {
        Streams { max, base, next: 0, by_pair: HashMap::new(), entries: BTreeMap::new() }
    }

    /// The id of the stream of `target` ← `source`, and whether it is new.
    ///
    /// # Errors
    /// [`Exhausted`] when `max` streams are open.
    pub fn open(&mut self, target: &str, source: &str) -> Result<(u64, bool), Exhausted> {
        if let Some(&id) = self.by_pair.get(&(target.to_owned(), source.to_owned())) {
            return Ok((id, false));
        }
        if self.entries.len() >= self.max {
            return Err(Exhausted);
        }
        self.next += 1;
        let id = self.base.wrapping_add(self.next);
        self.by_pair.insert((target.to_owned(), source.to_owned()), id);
        let entry = Entry {
            target: target.to_owned(),
            source: source.to_owned(),
            path: Vec::new(),
            dirty: true,
            seq: 0,
            cause_sent_ns: 0,
            last: None,
        };
        self.entries.insert(id, entry);
        Ok((id, true))
    }

    /// Closes a stream.
    pub fn close(&mut self, id: u64) {
        if let Some(e) = self.entries.remove(&id) {
            self.by_pair.remove(&(e.target, e.source));
        }
    }

    /// How many are open.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether none is open.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The ids of the open streams.
    pub fn ids(&self) -> Vec<u64> {
        self.entries.keys().copied().collect()
    }

    /// The link of `child` changed (because of an update sent at `sent_ns`): marks the streams
    /// whose path uses it, and those whose pose could not be computed.
    pub fn changed(&mut self, child: &str, sent_ns: i64) {
        for e in self.entries.values_mut() {
            if e.path.is_empty() || e.path.iter().any(|f| f == child) {
                if !e.dirty {
                    e.cause_sent_ns = sent_ns;
                }
                e.dirty = true;
            }
        }
    }

    /// Marks every stream (after a `clear`, or a change not tied to one link).
    pub fn all_changed(&mut self) {
        for e in self.entries.values_mut() {
            e.dirty = true;
        }
    }

    /// Recomputes the dirty streams; for each whose answer changed, the sample to publish.
    pub fn refresh<S: Storage>(&mut self, buffer: &Buffer<S>) -> Vec<(u64, StreamSample)> {
        let mut out = Vec::new();
        for (&id, e) in self.entries.iter_mut().filter(|(_, e)| e.dirty) {
            e.dirty = false;
            let (reply, transform) = match buffer.lookup(&e.target, &e.source, At::Latest) {
                Ok(t) => (Reply::ok(0), WireTransform::new(&t, wire::kind::DYNAMIC)),
                Err(err) => (wire::encode_lookup_error(&err), WireTransform::default()),
            };
            e.path = if reply.status == 0 {
                buffer.chain(&e.target, &e.source, At::Latest).unwrap_or_default()
            } else {
                Vec::new()
            };
            if e.last == Some((reply, transform)) {
                continue;
            }
            e.last = Some((reply, transform));
            e.seq += 1;
            out.push((id, StreamSample { reply, transform, seq: e.seq, cause_sent_ns: e.cause_sent_ns }));
            e.cause_sent_ns = 0;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::{Se2, Stamp, StampedTransform};

    fn put(b: &Buffer, parent: &str, child: &str, t: i64, x: f64) {
        b.insert(StampedTransform::new(parent, child, Stamp::from_nanos(t), Se2::new(x, 0.0, 0.0))).unwrap();
    }

    #[test]
    fn a_stream_is_shared_by_its_pair_and_bounded_in_number() {
        let mut s = Streams::new(2, 1000);
        let (a, new_a) = s.open("map", "base").unwrap();
        assert_eq!((s.open("map", "base").unwrap(), new_a), ((a, false), true));
        let (b, _) = s.open("base", "map").unwrap();
        assert_ne!(a, b);
        assert_eq!(s.open("x", "y"), Err(Exhausted));
        s.close(a);
        assert!(s.open("x", "y").is_ok());
        assert!(a > 1000 && b > 1000);
    }

    #[test]
    fn only_changes_on_the_path_recompute_and_only_new_answers_publish() {
        let b = Buffer::new();
        put(&b, "map", "base", 1, 1.0);
        put(&b, "map", "dock", 1, 5.0);
        let mut s = Streams::new(8, 0);
        let (id, _) = s.open("map", "base").unwrap();
        let first = s.refresh(&b);
        assert_eq!(first.len(), 1);
        assert_eq!((first[0].0, first[0].1.seq, first[0].1.transform.pose.x), (id, 1, 1.0));

        put(&b, "map", "dock", 2, 6.0);
        s.changed("dock", 0);
        assert!(s.refresh(&b).is_empty(), "dock is not on the path");

        s.changed("base", 77);
        assert!(s.refresh(&b).is_empty(), "nothing new: no repeated sample");

        put(&b, "map", "base", 2, 2.0);
        s.changed("base", 99);
        let next = s.refresh(&b);
        assert_eq!((next[0].1.seq, next[0].1.transform.pose.x, next[0].1.cause_sent_ns), (2, 2.0, 99));
    }

    #[test]
    fn errors_are_news_and_any_change_retries_them() {
        let b = Buffer::new();
        let mut s = Streams::new(8, 0);
        s.open("map", "laser").unwrap();
        let first = s.refresh(&b);
        assert_eq!(first[0].1.reply.status, wire::Status::UnknownFrame as u8);
        put(&b, "map", "laser", 1, 3.0);
        s.changed("laser", 0);
        let next = s.refresh(&b);
        assert_eq!((next[0].1.reply.status, next[0].1.transform.pose.x), (0, 3.0));
    }
}
