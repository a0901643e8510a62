//! [`MirrorTail`]: a recorder's walk of the daemon's mirror. Each [`MirrorTail::visit`] takes,
//! link by link, every dynamic sample written since the previous visit, oldest first (the
//! mirror's rings keep the last `--max-samples` of each link), and counts as missed the
//! inserts the ring dropped before the visit got to them (from the link's insert count), so
//! that a recorder that falls behind says so and never slows the daemon: it only reads.
//!
//! ```
//! use frametree::mirror::{Capacity, MirrorTail, MirrorWriter, TailFrom};
//! use frametree::{BufferConfig, Se2, Stamp, StampedTransform};
//! let path = std::env::temp_dir().join(format!("frametree-tail-doc-{}.mirror", std::process::id()));
//! let buffer = MirrorWriter::create(&path, Capacity { frames: 8, samples_per_link: 4 })?
//!     .into_buffer(BufferConfig::default());
//! let mut tail = MirrorTail::open(&path, TailFrom::Now)?;
//! let odom = |t: i64| StampedTransform::new("odom", "base", Stamp::from_nanos(t), Se2::identity());
//! for t in 1..=3 {
//!     buffer.insert(odom(t))?;
//! }
//! let mut taken = Vec::new();
//! assert_eq!(tail.visit(|_, _| true, &mut taken)?.missed, 0);
//! assert_eq!(taken.iter().map(|t| t.stamp.as_nanos()).collect::<Vec<_>>(), [1, 2, 3]);
//! // Six more before the next visit, in a ring of four: two are gone, and counted.
//! for t in 4..=9 {
//!     buffer.insert(odom(t))?;
//! }
//! taken.clear();
//! assert_eq!(tail.visit(|_, _| true, &mut taken)?.missed, 2);
//! assert_eq!(taken.len(), 4);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::path::Path;

use super::{MirrorError, MirrorReader};
use crate::buffer::{RawSample, TailMark};
use crate::frame::FrameName;
use crate::stamped::StampedTransform;

/// Where a tail's first visit starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TailFrom {
    /// From the tree as it is now: of the links that exist, only their newest sample (the
    /// state a recording starts from); of links that appear later, everything.
    Now,
    /// From the daemon's start: every insert the daemon made counts (a recording that met a
    /// restarted daemon), so what its rings dropped already is missed.
    DaemonStart,
}

/// What a visit did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Visit {
    /// Dynamic samples taken.
    pub taken: u64,
    /// Inserts into chosen dynamic links since the last visit that the visit did not find
    /// (their ring dropped them first, or a sample replaced or went in before one taken).
    pub missed: u64,
    /// A chosen static link appeared, changed, or stopped being static.
    pub statics_changed: bool,
}

/// One link as the tail left it.
#[derive(Clone, Debug, Default)]
struct Mark {
    tail: TailMark,
    /// Its static value, when it is a chosen static link.
    static_link: Option<StampedTransform>,
    /// Whether it held a chosen dynamic sample.
    dynamic: bool,
}

/// A recorder's reader of the mirror (see the module docs).
pub struct MirrorTail {
    reader: MirrorReader,
    from: TailFrom,
    /// Frames named when the tail was opened (their first visit takes only the newest
    /// sample, with [`TailFrom::Now`]).
    known_at_open: usize,
    marks: Vec<Mark>,
    scratch: Vec<RawSample>,
}

impl std::fmt::Debug for MirrorTail {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MirrorTail").field("reader", &self.reader).field("links", &self.marks.len()).finish()
    }
}

impl MirrorTail {
    /// Opens the mirror at `path`.
    ///
    /// # Errors
    /// As [`MirrorReader::open`].
    pub fn open(path: &Path, from: TailFrom) -> Result<MirrorTail, MirrorError> {
        let mut reader = MirrorReader::open(path)?;
        let known_at_open = reader.refresh()?.len();
        Ok(MirrorTail { reader, from, known_at_open, marks: Vec::new(), scratch: Vec::new() })
    }

    /// The random id of the daemon that made the mirror.
    pub fn generation(&self) -> u64 {
        self.reader.generation()
    }

    /// Dynamic links that held a chosen sample so far.
    pub fn dynamic_links(&self) -> usize {
        self.marks.iter().filter(|m| m.dynamic).count()
    }

    /// The chosen static links as last visited, by child.
    pub fn statics(&self) -> Vec<StampedTransform> {
        self.marks.iter().filter_map(|m| m.static_link.clone()).collect()
    }

    /// Appends to `out` every dynamic sample of the links `takes(parent, child)` chooses that
    /// was written since the last visit (link by link, oldest first), and reads the statics.
    ///
    /// # Errors
    /// [`MirrorError`] when the mirror cannot be read any more (its daemon stopped, died or
    /// is stuck).
    pub fn visit(
        &mut self,
        takes: impl Fn(&str, &str) -> bool,
        out: &mut Vec<StampedTransform>,
    ) -> Result<Visit, MirrorError> {
        let mut names = self.reader.refresh()?.len();
        let first_inserts = match self.from {
            TailFrom::Now => None,
            TailFrom::DaemonStart => Some(0),
        };
        while self.marks.len() < names {
            let index = self.marks.len();
            let inserts = if index < self.known_at_open { first_inserts } else { Some(0) };
            self.marks.push(Mark { tail: TailMark { after: None, inserts }, ..Mark::default() });
        }
        let mut visit = Visit::default();
        for index in 0..self.marks.len() {
            let mark = self.marks[index].tail;
            let state = self.reader.read_tail(index, mark, &mut self.scratch)?;
            // A parent named after this visit's names were read.
            if self.scratch.iter().any(|s| s.parent as usize >= names) {
                names = self.reader.refresh()?.len();
            }
            let known = self.reader.names();
            let name = |id: u32| known.get(id as usize).cloned().unwrap_or_else(|| FrameName::new("?"));
            let child = name(index as u32);
            let m = &mut self.marks[index];
            m.tail.inserts = Some(state.inserts);
            if let Some(s) = state.static_sample {
                let link =
                    StampedTransform { parent: name(s.parent), child, stamp: s.stamp, transform: s.value() };
                let chosen = takes(&link.parent, &link.child).then_some(link);
                if m.static_link != chosen {
                    visit.statics_changed = true;
                    m.static_link = chosen;
                }
                continue;
            }
            if m.static_link.take().is_some() {
                visit.statics_changed = true;
            }
            let new = mark.inserts.map_or(self.scratch.len() as u64, |seen| state.inserts.wrapping_sub(seen));
            let Some(newest) = self.scratch.last() else {
                // Inserts into a history emptied before this visit got to them.
                if m.dynamic {
                    visit.missed += new;
                }
                continue;
            };
            if !takes(&name(newest.parent), &child) {
                continue;
            }
            m.dynamic = true;
            m.tail.after = Some(newest.stamp);
            visit.taken += self.scratch.len() as u64;
            visit.missed += new.saturating_sub(self.scratch.len() as u64);
            out.extend(self.scratch.iter().map(|s| StampedTransform {
                parent: name(s.parent),
                child: child.clone(),
                stamp: s.stamp,
                transform: s.value(),
            }));
        }
        Ok(visit)
    }
}
