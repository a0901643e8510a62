//! One link's history: the samples of `parent_from_child` for one child frame.
//!
//! A link is either **static** (one value, valid at every stamp) or **dynamic** (a sorted ring
//! of stamped samples, bounded by age and by count). The kind is a tag inside the same record
//! rather than two types behind a pointer, so that switching kinds ("the latest call decides")
//! is one write that readers see whole.
//!
//! Each link is a seqlock: readers never write shared memory and never block each other or
//! the writer; they retry a read that a write overlapped, so they never see a torn sample.
//! Writers are serialised by the buffer's writer lock (a
//! [`WriteToken`](crate::buffer::write::WriteToken) proves it is held).
//!
//! One concept per file, each below the ones that use it:
//! - `slot.rs`: one stored sample; `cells.rs`: a link's fixed cells and the writer's half of
//!   the seqlock; `ring.rs`: the ring as one read sees it;
//! - `guess.rs`: where a stamp falls in the ring; `interpolate.rs`: the value at a stamp;
//!   `parents.rs`: where the history changes parent; `stall.rs`: what a reader does while a
//!   write is in progress;
//! - `store.rs`: every read and write of a link, written once over [`Store`]; `tail.rs`: a
//!   recorder's read of what came since its last visit;
//! - `heap.rs` ([`Link`], with reclamation through the epoch) and `fixed.rs` ([`FixedLink`],
//!   a link in a mapped region, whose writer keeps the cells in its own memory and publishes
//!   them to the region): the two stores, laid out alike, so that the same code writes the
//!   in-process buffer and the daemon's mirror.

mod cells;
mod fixed;
mod guess;
mod heap;
mod interpolate;
mod parents;
mod ring;
mod slot;
mod stall;
mod store;
mod tail;

pub use cells::LinkCells;
pub use fixed::FixedLink;
pub use heap::{HeapLink, Link};
pub use ring::Missing;
pub use slot::RawSample;
pub use slot::Slot;
pub use store::{Newest, Store};
pub use tail::{TailMark, TailRead, TailState};
