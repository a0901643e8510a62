//! The request handler, pure: `(&Buffer, counters, streams, Request) -> Answer`. No shared
//! memory here, so every status and every malformed request is unit-tested directly. The
//! requests that only read the tree are answered by [`reads`], which the gateway
//! also answers them with, from its mirror.
//!
//! Nothing a request holds can panic the daemon: names are decoded (terminated UTF-8) and
//! validated, numbers checked, codes matched, and anything else is a `BadRequest` status.

use frametree::frame;
use frametree::wire::{
    self, ClearAnswer, InsertAnswer, LinkRecord, OpenStreamAnswer, PROTOCOL_VERSION, Persisted, Record,
    RemoveLinkAnswer, Reply, Request, RequestKind, Status, TypedAnswer, WireError, WireName, WireTransform,
};
use frametree::{Buffer, LinkKind, LookupError};
use frametree::{Heap, Storage};
use smallvec::{SmallVec, smallvec};

use crate::ingest::{self, Ingest, Sender};
use crate::reads;
use crate::stats::Stats;
use crate::streams::Streams;

/// What the server does besides answering.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Effect {
    /// Nothing.
    None,
    /// A link changed through a request: streams on it are dirty; if the statics changed, the
    /// answer waits until they are saved (its [`Persisted`] goes in
    /// `reply.persisted`).
    Stored {
        /// The link's child.
        child: String,
        /// Whether the static links changed.
        statics_changed: bool,
    },
    /// Links were removed or cleared: every stream is dirty; if the statics changed, the
    /// answer waits until they are saved (its [`Persisted`] goes in
    /// `reply.persisted`).
    Removed {
        /// Whether the static links changed.
        statics_changed: bool,
    },
    /// A stream was opened for the first time: create its ports.
    NewStream(u64),
    /// A client joined an open stream (and has subscribed): hand it the current pose.
    JoinStream(u64),
}

/// The answer to one request.
#[derive(Debug)]
pub struct Answer {
    /// The status and its data.
    pub reply: Reply,
    /// The records that follow it.
    pub records: SmallVec<[Record; 1]>,
    /// What else to do.
    pub effect: Effect,
}

impl Answer {
    pub(crate) fn reply(reply: Reply) -> Answer {
        Answer { reply, records: SmallVec::new(), effect: Effect::None }
    }
}

/// What the handler may read and change.
pub struct Context<'a, S: Storage = Heap> {
    /// The frame tree.
    pub buffer: &'a Buffer<S>,
    /// The counters.
    pub stats: &'a Stats,
    /// The streams.
    pub streams: &'a mut Streams,
    /// The rules of what goes into the tree.
    pub ingest: &'a mut Ingest,
    /// The daemon's clock now (`CLOCK_REALTIME` ns).
    pub wall_ns: i64,
}

/// Answers one request.
pub fn handle<S: Storage>(ctx: &mut Context<'_, S>, req: &Request) -> Answer {
    match answer(ctx, req) {
        Ok(answer) => answer,
        Err(e) => Answer::reply(Reply::bad_request(&e)),
    }
}

fn answer<S: Storage>(ctx: &mut Context<'_, S>, req: &Request) -> Result<Answer, WireError> {
    if req.version != PROTOCOL_VERSION {
        return Err(WireError::Version { theirs: req.version });
    }
    let buffer = ctx.buffer;
    Ok(match RequestKind::decode(req.kind)? {
        kind @ (RequestKind::Hello
        | RequestKind::Lookup
        | RequestKind::LookupBetween
        | RequestKind::CanLookup
        | RequestKind::Chain) => match reads::answer_kind(buffer, kind, req)? {
            Ok(answer) => answer,
            // Unreachable: every error of a buffer is a lookup error, which is an answer.
            Err(e) => Answer::reply(wire::encode_lookup_error(&e)),
        },
        RequestKind::Links => links(ctx),
        RequestKind::Insert => {
            let t = req.transform.decode()?;
            let is_static = req.transform.is_static()?;
            let child = t.child.to_string();
            let from = Sender { id: 0, takeover: req.flags & wire::request_flags::TAKEOVER != 0 };
            let generation = ctx.ingest.generation();
            let stored = if is_static {
                ctx.ingest.static_link(buffer, from, t).map(|_| ())
            } else {
                ctx.ingest.dynamic(buffer, from, t, ctx.wall_ns)
            };
            match stored {
                Ok(()) => {
                    let statics_changed = ctx.ingest.generation() != generation;
                    Answer {
                        effect: Effect::Stored { child, statics_changed },
                        ..Answer::reply(InsertAnswer { persisted: Persisted::NoStateFile }.encode())
                    }
                }
                Err(e) => Answer::reply(ingest::refusal_reply(&e)),
            }
        }
        RequestKind::RemoveLink => {
            let child = req.target.decode()?;
            let generation = ctx.ingest.generation();
            let removed = ctx.ingest.remove(buffer, child);
            let statics_changed = ctx.ingest.generation() != generation;
            let answer = RemoveLinkAnswer { removed, persisted: Persisted::NoStateFile };
            Answer { effect: Effect::Removed { statics_changed }, ..Answer::reply(answer.encode()) }
        }
        RequestKind::Clear => {
            let dynamic_only = req.flags & wire::request_flags::DYNAMIC_ONLY != 0;
            let generation = ctx.ingest.generation();
            let changed = ctx.ingest.clear(buffer, dynamic_only);
            let statics_changed = ctx.ingest.generation() != generation;
            let answer = ClearAnswer { changed, persisted: Persisted::NoStateFile };
            Answer { effect: Effect::Removed { statics_changed }, ..Answer::reply(answer.encode()) }
        }
        RequestKind::OpenStream => {
            let (target, source) = (req.target.decode()?, req.source.decode()?);
            for f in [target, source] {
                if let Err(reason) = frame::validate(f) {
                    let e = LookupError::InvalidFrame { frame: f.to_owned(), reason };
                    return Ok(Answer::reply(wire::encode_lookup_error(&e)));
                }
            }
            match ctx.streams.open(target, source) {
                Ok((id, new)) => {
                    let effect = if new { Effect::NewStream(id) } else { Effect::JoinStream(id) };
                    Answer { effect, ..Answer::reply(OpenStreamAnswer { stream: id }.encode()) }
                }
                Err(_) => Answer::reply(Reply::status(Status::Exhausted)),
            }
        }
        RequestKind::Stats => {
            let mut stats = ctx.stats.totals;
            stats.streams = ctx.streams.len() as u64;
            stats.not_owner = ctx.ingest.not_owner;
            stats.untracked = ctx.ingest.untracked;
            stats.time_jumps = ctx.ingest.time_jumps;
            let mut records: SmallVec<[Record; 1]> = smallvec![Record { stats, ..Record::default() }];
            for (i, mut p) in ctx.stats.publishers().into_iter().enumerate() {
                ctx.ingest.describe(&mut p);
                if i == 0 {
                    records[0].publisher = p;
                } else {
                    records.push(Record { publisher: p, ..Record::default() });
                }
            }
            Answer { records, ..Answer::reply(Reply::ok(0)) }
        }
    })
}

fn links<S: Storage>(ctx: &Context<'_, S>) -> Answer {
    let records: SmallVec<[Record; 1]> = ctx
        .buffer
        .links()
        .into_iter()
        .map(|l| {
            let kind = match l.kind {
                LinkKind::Static => wire::kind::STATIC,
                LinkKind::Dynamic => wire::kind::DYNAMIC,
            };
            let transform = WireTransform {
                parent: WireName::new(&l.parent),
                child: WireName::new(&l.child),
                stamp_ns: l.newest.as_nanos(),
                pose: (&l.value).into(),
                kind,
                reserved: [0; 7],
            };
            let feed = ctx.stats.feed(&l.child);
            let link = LinkRecord {
                transform,
                samples: l.samples as u64,
                oldest_ns: l.oldest.map_or(i64::MIN, |s| s.as_nanos()),
                inserts: l.inserts,
                pruned: l.pruned,
                publisher_id: feed.map_or(0, |f| f.publisher_id),
                rate_hz: feed.map_or(0.0, |f| f.rate_hz),
                received_ns: feed.map_or(0, |f| f.received_ns),
                delay_avg_ns: feed.map_or(0, |f| f.delay_avg_ns),
                delay_max_ns: feed.map_or(0, |f| f.delay_max_ns),
            };
            Record { link, owner: ctx.ingest.owner_record(&l.child), ..Record::default() }
        })
        .collect();
    Answer { reply: Reply::ok(records.len() as u64), records, effect: Effect::None }
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::wire::{Decoded, WireAt, kind};
    use frametree::{At, Extrapolation, InsertError, Se2, Stamp, StampedTransform, TransformSource};

    struct Fixture {
        buffer: Buffer,
        stats: Stats,
        streams: Streams,
        ingest: Ingest,
    }

    impl Fixture {
        fn new() -> Fixture {
            let buffer = Buffer::new();
            for (t, x) in [(1, 0.0), (3, 2.0)] {
                buffer
                    .insert(StampedTransform::new(
                        "odom",
                        "base",
                        Stamp::from_nanos(t),
                        Se2::new(x, 0.0, 0.0),
                    ))
                    .unwrap();
            }
            let rules = crate::ingest::Rules { max_ahead: None, ..crate::ingest::Rules::default() };
            let ingest = Ingest::new(rules, std::time::Duration::from_secs(10), 1);
            Fixture { buffer, stats: Stats::default(), streams: Streams::new(2, 0), ingest }
        }

        fn handle(&mut self, req: &Request) -> Answer {
            let mut ctx = Context {
                buffer: &self.buffer,
                stats: &self.stats,
                streams: &mut self.streams,
                ingest: &mut self.ingest,
                wall_ns: 0,
            };
            handle(&mut ctx, req)
        }
    }

    fn lookup(target: &str, source: &str, at: At) -> Request {
        let mut r = Request::new(RequestKind::Lookup, 1);
        (r.target, r.source, r.target_at) = (WireName::new(target), WireName::new(source), WireAt::from(at));
        r
    }

    fn status(a: &Answer) -> Status {
        Status::decode(a.reply.status).unwrap()
    }

    #[test]
    fn lookup_answers_match_the_buffer() {
        let mut f = Fixture::new();
        let a = f.handle(&lookup("odom", "base", At::Stamp(Stamp::from_nanos(2))));
        assert_eq!(status(&a), Status::Ok);
        assert_eq!(a.records[0].link.transform.decode().unwrap().transform, Se2::new(1.0, 0.0, 0.0));
        let latest = f.handle(&lookup("base", "odom", At::Latest));
        assert_eq!(latest.records[0].link.transform.stamp_ns, 3);
    }

    #[test]
    fn every_lookup_status_carries_the_buffers_error() {
        let mut f = Fixture::new();
        let cases = [
            (lookup("odom", "bad frame", At::Latest), Status::InvalidFrame),
            (lookup("odom", "nowhere", At::Latest), Status::UnknownFrame),
            (lookup("odom", "base", At::Stamp(Stamp::from_nanos(9))), Status::Extrapolation),
        ];
        for (req, expected) in cases {
            let a = f.handle(&req);
            assert_eq!(status(&a), expected);
            let direct = f.buffer.lookup(
                req.target.decode().unwrap(),
                req.source.decode().unwrap(),
                req.target_at.decode().unwrap(),
            );
            assert_eq!(wire::lookup_error(&a.reply).unwrap(), Decoded::Failed(direct.unwrap_err()));
        }
        f.buffer
            .insert(StampedTransform::new("world", "gps", Stamp::from_nanos(1), Se2::identity()))
            .unwrap();
        assert_eq!(status(&f.handle(&lookup("odom", "gps", At::Latest))), Status::NotConnected);
        match wire::lookup_error(&f.handle(&lookup("base", "odom", At::Stamp(Stamp::ZERO))).reply).unwrap() {
            Decoded::Failed(LookupError::Extrapolation { kind: Extrapolation::Past, .. }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn inserts_store_or_carry_the_buffers_refusal() {
        let mut f = Fixture::new();
        let mut req = Request::new(RequestKind::Insert, 1);
        let t = StampedTransform::new("base", "laser", Stamp::ZERO, Se2::new(0.2, 0.0, 0.0));
        req.transform = WireTransform::new(&t, kind::STATIC);
        let a = f.handle(&req);
        assert_eq!(
            (status(&a), &a.effect),
            (Status::Ok, &Effect::Stored { child: "laser".into(), statics_changed: true })
        );
        assert!(f.buffer.can_lookup("odom", "laser", At::Latest).unwrap());

        let refusals = [
            (StampedTransform::new("laser", "odom", Stamp::ZERO, Se2::identity()), Status::InsertLoop),
            (StampedTransform::new("a", "a", Stamp::ZERO, Se2::identity()), Status::SelfTransform),
            (StampedTransform::new("/a", "b", Stamp::ZERO, Se2::identity()), Status::InvalidFrame),
            (
                StampedTransform::new("odom", "base", Stamp::from_nanos(-20_000_000_000), Se2::identity()),
                Status::TooOld,
            ),
        ];
        for (t, expected) in refusals {
            req.transform = WireTransform::new(&t, kind::DYNAMIC);
            let a = f.handle(&req);
            assert_eq!(status(&a), expected, "{t:?}");
            assert!(matches!(wire::insert_error(&a.reply).unwrap(), Decoded::Failed(_)));
        }
        // NaN never reaches the buffer: the wire refuses it
        req.transform.pose.x = f64::NAN;
        assert_eq!(status(&f.handle(&req)), Status::BadRequest);
        let direct =
            f.buffer.insert(StampedTransform::new("a", "b", Stamp::ZERO, Se2::new(f64::NAN, 0.0, 0.0)));
        assert!(matches!(direct, Err(InsertError::NonFinite { .. })));
    }

    #[test]
    fn malformed_requests_get_bad_request_and_change_nothing() {
        let mut f = Fixture::new();
        let before = f.buffer.links();
        let good = lookup("odom", "base", At::Latest);

        let mut unterminated = good;
        unterminated.target = WireName { bytes: [b'a'; 64] };
        let mut not_utf8 = good;
        not_utf8.source.bytes[..3].copy_from_slice(&[0xc3, 0x28, 0]);
        let mut bad_at = good;
        bad_at.target_at.kind = 7;
        let mut unknown_kind = good;
        unknown_kind.kind = 200;
        let mut bad_link_kind = Request::new(RequestKind::Insert, 1);
        bad_link_kind.transform =
            WireTransform::new(&StampedTransform::new("x", "y", Stamp::ZERO, Se2::identity()), 9);
        let mut bad_rotation = Request::new(RequestKind::Insert, 1);
        bad_rotation.transform =
            WireTransform::new(&StampedTransform::new("x", "y", Stamp::ZERO, Se2::identity()), 0);
        bad_rotation.transform.pose.cos = 5.0;

        for (req, detail) in [
            (unterminated, 1),
            (not_utf8, 2),
            (bad_rotation, 3),
            (bad_at, 4),
            (unknown_kind, 4),
            (bad_link_kind, 4),
        ] {
            let a = f.handle(&req);
            assert_eq!((status(&a), a.reply.detail), (Status::BadRequest, detail), "{req:?}");
            assert!(a.records.is_empty());
        }
        let mut old = good;
        old.version = 0;
        assert_eq!(status(&f.handle(&old)), Status::VersionMismatch);
        assert_eq!(f.handle(&old).reply.version, PROTOCOL_VERSION);
        assert_eq!(f.buffer.links(), before, "nothing changed");
    }

    #[test]
    fn streams_open_once_per_pair_until_full() {
        let mut f = Fixture::new();
        let mut req = Request::new(RequestKind::OpenStream, 1);
        (req.target, req.source) = (WireName::new("odom"), WireName::new("base"));
        let a = f.handle(&req);
        let id = OpenStreamAnswer::decode(&a.reply).unwrap().stream;
        assert_eq!(a.effect, Effect::NewStream(id));
        let again = f.handle(&req);
        assert_eq!(
            (OpenStreamAnswer::decode(&again.reply).unwrap().stream, again.effect),
            (id, Effect::JoinStream(id))
        );
        (req.target, req.source) = (WireName::new("base"), WireName::new("odom"));
        assert_eq!(status(&f.handle(&req)), Status::Ok);
        (req.target, req.source) = (WireName::new("a"), WireName::new("b"));
        assert_eq!(status(&f.handle(&req)), Status::Exhausted);
        req.source = WireName::new("");
        assert_eq!(status(&f.handle(&req)), Status::InvalidFrame);
    }

    #[test]
    fn a_loop_in_old_history_is_a_lookup_loop_status() {
        let mut f = Fixture::new();
        let put = |p: &str, c: &str, t: i64| {
            f.buffer.insert(StampedTransform::new(p, c, Stamp::from_nanos(t), Se2::identity())).unwrap()
        };
        // b under a, re-parented under c; a under b; then an old sample of b under a.
        put("a", "b", 10);
        put("c", "b", 30);
        put("b", "a", 10);
        put("b", "a", 30);
        put("a", "b", 20);
        let a = f.handle(&lookup("c", "a", At::Stamp(Stamp::from_nanos(25))));
        assert_eq!(status(&a), Status::LookupLoop);
        assert!(matches!(wire::lookup_error(&a.reply).unwrap(), Decoded::Failed(LookupError::Loop { .. })));
    }

    #[test]
    fn introspection_lists_links_and_counters() {
        let mut f = Fixture::new();
        let a = f.handle(&Request::new(RequestKind::Links, 1));
        assert_eq!(a.records.len(), 1);
        let link = &a.records[0].link;
        assert_eq!((link.samples, link.oldest_ns, link.transform.stamp_ns), (2, 1, 3));
        assert_eq!(link.transform.decode().unwrap().transform, Se2::new(2.0, 0.0, 0.0));
        let s = f.handle(&Request::new(RequestKind::Stats, 1));
        assert_eq!(s.records.len(), 1);
        let hello = f.handle(&Request::new(RequestKind::Hello, 1));
        assert_eq!(
            (status(&hello), wire::HelloAnswer::decode(&hello.reply).unwrap().version),
            (Status::Ok, PROTOCOL_VERSION)
        );
        let mut chain = lookup("odom", "base", At::Latest);
        chain.kind = RequestKind::Chain as u8;
        let c = f.handle(&chain);
        let names: Vec<&str> = c.records.iter().map(|r| r.link.transform.child.decode().unwrap()).collect();
        assert_eq!(names, ["base", "odom"]);
        let mut can = lookup("odom", "base", At::Latest);
        can.kind = RequestKind::CanLookup as u8;
        assert!(wire::CanLookupAnswer::decode(&f.handle(&can).reply).unwrap().possible);
        can.target = WireName::new("nowhere");
        assert!(!wire::CanLookupAnswer::decode(&f.handle(&can).reply).unwrap().possible);
    }
}
