//! Bad bytes at the daemon: arbitrary requests of every kind through the request handler, and
//! arbitrary update batches through the ingest rules. No panic, no hang, and an error status
//! for every malformed request (`VersionMismatch`, or `BadRequest` when a field its kind reads
//! does not decode). `PROPTEST_CASES` sets the number of cases (CI: the default;
//! the long run reported in BENCHMARKS.md: 1,000,000).

use std::mem::size_of;
use std::time::Duration;

use frametree::wire::{
    PROTOCOL_VERSION, Request, RequestKind, Status, UpdateHeader, WireName, WireTransform,
};
use frametree::{Buffer, Se2, Stamp, StampedTransform};
use frametree_daemon::handler::{self, Context};
use frametree_daemon::ingest::{Ingest, Rules, Sender};
use frametree_daemon::stats::Stats;
use frametree_daemon::streams::Streams;
use proptest::prelude::*;

const KINDS: u8 = 11;

fn from_bytes<T: Copy>(bytes: &[u8]) -> T {
    assert_eq!(bytes.len(), size_of::<T>());
    // SAFETY: wire types are `#[repr(C)]` plain data: any bit pattern is a valid value.
    unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) }
}

/// Makes a name of mostly letters, terminated at `len` (so some requests get past decoding).
fn tame(name: &mut WireName, len: usize, wild: bool) {
    if wild {
        return;
    }
    for b in name.bytes.iter_mut() {
        *b = b'a' + (*b % 4);
    }
    name.bytes[len.min(63)] = 0;
}

struct World {
    buffer: Buffer,
    stats: Stats,
    streams: Streams,
    ingest: Ingest,
}

impl World {
    fn new() -> World {
        let buffer = Buffer::new();
        for (p, c) in [("a", "b"), ("b", "c"), ("a", "d")] {
            buffer.insert(StampedTransform::new(p, c, Stamp::from_nanos(1), Se2::identity())).unwrap();
        }
        let rules = Rules { max_publishers: 8, max_links: 64, ..Rules::default() };
        World {
            buffer,
            stats: Stats::default(),
            streams: Streams::new(4, 0),
            ingest: Ingest::new(rules, Duration::from_secs(10), 1),
        }
    }
}

/// Whether a field the request's kind reads does not decode.
fn malformed(req: &Request) -> bool {
    let names = |n: &[&WireName]| n.iter().any(|n| n.decode().is_err());
    let lookup = names(&[&req.target, &req.source]) || req.target_at.decode().is_err();
    match RequestKind::decode(req.kind) {
        Err(_) => true,
        Ok(RequestKind::Lookup | RequestKind::CanLookup | RequestKind::Chain) => lookup,
        Ok(RequestKind::LookupBetween) => lookup || names(&[&req.fixed]) || req.source_at.decode().is_err(),
        Ok(RequestKind::Insert) => req.transform.decode().is_err() || req.transform.is_static().is_err(),
        Ok(RequestKind::OpenStream) => names(&[&req.target, &req.source]),
        Ok(RequestKind::RemoveLink) => names(&[&req.target]),
        Ok(RequestKind::Hello | RequestKind::Links | RequestKind::Stats | RequestKind::Clear) => false,
    }
}

fn request() -> impl Strategy<Value = (Vec<u8>, bool, u8, [usize; 3], bool)> {
    (
        prop::collection::vec(any::<u8>(), size_of::<Request>()),
        any::<bool>(),
        0u8..=KINDS + 1,
        [0usize..8, 0usize..8, 0usize..8],
        any::<bool>(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn every_request_gets_a_status_and_malformed_ones_an_error((bytes, right_version, kind, lens, wild) in request()) {
        let mut w = World::new();
        let mut req: Request = from_bytes(&bytes);
        if right_version {
            req.version = PROTOCOL_VERSION;
        }
        if kind <= KINDS {
            req.kind = kind;
        }
        tame(&mut req.target, lens[0], wild);
        tame(&mut req.source, lens[1], wild);
        tame(&mut req.fixed, lens[2], wild);
        tame(&mut req.transform.parent, lens[1], wild);
        tame(&mut req.transform.child, lens[0], wild);
        let mut ctx = Context {
            buffer: &w.buffer,
            stats: &w.stats,
            streams: &mut w.streams,
            ingest: &mut w.ingest,
            wall_ns: 0,
        };
        let answer = handler::handle(&mut ctx, &req);
        let status = Status::decode(answer.reply.status);
        prop_assert!(status.is_ok(), "a known status: {}", answer.reply.status);
        let status = status.unwrap();
        if req.version != PROTOCOL_VERSION {
            prop_assert_eq!(status, Status::VersionMismatch);
        } else if RequestKind::decode(req.kind).is_err() {
            prop_assert_eq!(status, Status::BadRequest);
        }
        if req.version == PROTOCOL_VERSION && malformed(&req) {
            prop_assert_eq!(status, Status::BadRequest, "{:?}", req);
        }
        if status != Status::Ok {
            prop_assert!(answer.records.is_empty(), "an error carries no records");
        }
        prop_assert_eq!(answer.reply.version, PROTOCOL_VERSION);
    }

    #[test]
    fn arbitrary_update_batches_change_the_tree_only_by_the_rules(
        headers in prop::collection::vec(prop::collection::vec(any::<u8>(), size_of::<UpdateHeader>()), 1..4),
        records in prop::collection::vec((prop::collection::vec(any::<u8>(), size_of::<WireTransform>()), 0usize..8, any::<bool>()), 1..16),
    ) {
        let mut w = World::new();
        for (i, h) in headers.iter().enumerate() {
            let mut header: UpdateHeader = from_bytes(h);
            header.publisher_id = (header.publisher_id % 16) + 1;
            if !w.ingest.admit(&header, records.len(), 0) {
                continue;
            }
            for (j, (bytes, len, wild)) in records.iter().enumerate() {
                let mut record: WireTransform = from_bytes(bytes);
                tame(&mut record.parent, *len, *wild);
                tame(&mut record.child, (len + i + j) % 8, *wild);
                let from = Sender { id: header.publisher_id, takeover: header.flags & 1 != 0 };
                let outcome = match (record.decode(), record.is_static()) {
                    (Ok(t), Ok(true)) => w.ingest.static_link(&w.buffer, from, t).map(|_| ()),
                    (Ok(t), Ok(false)) => w.ingest.dynamic(&w.buffer, from, t, 0),
                    (Err(e), _) | (_, Err(e)) => Err(frametree::wire::Refusal::Malformed(e)),
                };
                w.ingest.settle(header.publisher_id, &outcome);
            }
        }
        let acks = w.ingest.take_acks();
        prop_assert!(acks.len() <= 8, "the publisher table is bounded");
        for (_, ack) in acks {
            prop_assert!(ack.stored + ack.refused <= ack.received);
        }
        prop_assert!(w.buffer.links().len() <= 64 + 3, "the link table is bounded");
    }
}
