//! The answers to the requests that only read the tree (`Hello`, `Lookup`, `LookupBetween`,
//! `CanLookup`, `Chain`), written once over [`TransformSource`]: the owner answers them from
//! its [`Buffer`](frametree::Buffer), the gateway from its read-only
//! [`MirrorReader`](frametree::mirror::MirrorReader) of the same tree, so both give the same
//! bytes (status, detail, records) for the same tree and request. A source's error that is not
//! a lookup error ([`TransformSource::lookup_error`]: the mirror cannot be read) is no answer:
//! someone else must answer. Pure.

use frametree::wire::{
    self, CanLookupAnswer, HelloAnswer, LinkRecord, PROTOCOL_VERSION, Record, Reply, Request, RequestKind,
    TypedAnswer, WireError, WireName, WireTransform,
};
use frametree::{LookupError, StampedTransform, TransformSource};
use smallvec::{SmallVec, smallvec};

use crate::handler::{Answer, Effect};

/// A source's result split: `Ok` with the query's own outcome (an answer either way), or the
/// error that leaves the tree unreadable here.
fn split<R: TransformSource, T>(result: Result<T, R::Error>) -> Result<Result<T, LookupError>, R::Error> {
    match result {
        Ok(t) => Ok(Ok(t)),
        Err(e) => match R::lookup_error(&e) {
            Some(lookup) => Ok(Err(lookup.clone())),
            None => Err(e),
        },
    }
}

/// Whether `req` only reads the tree (of this protocol version, and of a read-only kind):
/// what [`answer`] answers.
pub fn is_read(req: &Request) -> bool {
    req.version == PROTOCOL_VERSION
        && matches!(
            RequestKind::decode(req.kind),
            Ok(RequestKind::Hello
                | RequestKind::Lookup
                | RequestKind::LookupBetween
                | RequestKind::CanLookup
                | RequestKind::Chain)
        )
}

/// The answer to `req`, a request that [`is_read`] (anything else: `None`); `Err` when the tree
/// cannot be read here.
///
/// # Errors
/// The source's error that is not a lookup error.
pub fn answer<R: TransformSource>(tree: &R, req: &Request) -> Option<Result<Answer, R::Error>> {
    if !is_read(req) {
        return None;
    }
    let kind = RequestKind::decode(req.kind).ok()?;
    Some(answer_kind(tree, kind, req).unwrap_or_else(|e| Ok(Answer::reply(Reply::bad_request(&e)))))
}

/// The answer to `req`, of the read-only `kind` (any other kind is answered as a `Lookup`);
/// the outer `Err` when a field of the request is malformed (a `BadRequest` answer).
///
/// # Errors
/// The malformed field's [`WireError`].
pub(crate) fn answer_kind<R: TransformSource>(
    tree: &R,
    kind: RequestKind,
    req: &Request,
) -> Result<Result<Answer, R::Error>, WireError> {
    if kind == RequestKind::Hello {
        return Ok(Ok(Answer::reply(HelloAnswer { version: PROTOCOL_VERSION }.encode())));
    }
    // Decoded in the order the fields are checked in (the first bad one is the detail).
    let (target, source) = (req.target.decode()?, req.source.decode()?);
    if kind == RequestKind::LookupBetween {
        let fixed = req.fixed.decode()?;
        let (target_at, source_at) = (req.target_at.decode()?, req.source_at.decode()?);
        let found = tree.lookup_between(target, target_at, source, source_at, fixed);
        return Ok(split::<R, _>(found).map(lookup_answer));
    }
    let at = req.target_at.decode()?;
    Ok(match kind {
        RequestKind::CanLookup => split::<R, _>(tree.lookup(target, source, at))
            .map(|found| Answer::reply(CanLookupAnswer { possible: found.is_ok() }.encode())),
        RequestKind::Chain => split::<R, _>(tree.chain(target, source, at)).map(|found| match found {
            Ok(frames) => chain_answer(&frames),
            Err(e) => Answer::reply(wire::encode_lookup_error(&e)),
        }),
        _ => split::<R, _>(tree.lookup(target, source, at)).map(lookup_answer),
    })
}

fn lookup_answer(found: Result<StampedTransform, LookupError>) -> Answer {
    match found {
        Ok(t) => {
            let link = LinkRecord {
                transform: WireTransform::new(&t, wire::kind::DYNAMIC),
                ..LinkRecord::default()
            };
            let records = smallvec![Record { link, ..Record::default() }];
            Answer { records, ..Answer::reply(Reply::ok(1)) }
        }
        Err(e) => Answer::reply(wire::encode_lookup_error(&e)),
    }
}

fn chain_answer(frames: &[String]) -> Answer {
    let records: SmallVec<[Record; 1]> = frames
        .iter()
        .map(|f| {
            let transform = WireTransform { child: WireName::new(f), ..WireTransform::default() };
            Record { link: LinkRecord { transform, ..LinkRecord::default() }, ..Record::default() }
        })
        .collect();
    Answer { reply: Reply::ok(records.len() as u64), records, effect: Effect::None }
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::mirror::{Capacity, MirrorError, MirrorReader, MirrorWriter, ReadError};
    use frametree::wire::{Status, WireAt};
    use frametree::{At, Buffer, BufferConfig, Se2, Stamp};

    fn request(kind: RequestKind, target: &str, source: &str, at: At) -> Request {
        let mut r = Request::new(kind, 1);
        (r.target, r.source, r.target_at) = (WireName::new(target), WireName::new(source), WireAt::from(at));
        (r.fixed, r.source_at) = (WireName::new("odom"), WireAt::from(At::Latest));
        r
    }

    /// The bytes a client reads of an answer.
    fn bytes(a: &Answer) -> Vec<u8> {
        let mut out = crate::gateway::message::bytes_of(std::slice::from_ref(&a.reply)).to_vec();
        out.extend_from_slice(crate::gateway::message::bytes_of(&a.records));
        out
    }

    #[test]
    fn the_buffer_and_a_mirror_of_it_answer_every_read_alike() {
        let path = std::env::temp_dir().join(format!("frametree-reads-{}.mirror", std::process::id()));
        let buffer = MirrorWriter::create(&path, Capacity { frames: 16, samples_per_link: 8 })
            .unwrap()
            .into_buffer(BufferConfig::default());
        for (t, x) in [(10, 0.0), (30, 2.0)] {
            let t = StampedTransform::new("odom", "base", Stamp::from_nanos(t), Se2::new(x, 0.0, 0.3));
            buffer.insert(t).unwrap();
        }
        buffer
            .insert_static(StampedTransform::new("base", "laser", Stamp::ZERO, Se2::new(0.2, 0.1, 0.0)))
            .unwrap();
        buffer.insert(StampedTransform::new("world", "gps", Stamp::from_nanos(5), Se2::identity())).unwrap();
        let mirror = MirrorReader::open(&path).unwrap();

        let stamps = [
            At::Latest,
            At::Stamp(Stamp::from_nanos(20)),
            At::Stamp(Stamp::from_nanos(99)),
            At::Stamp(Stamp::ZERO),
        ];
        let pairs = [
            ("odom", "laser"),
            ("laser", "odom"),
            ("odom", "gps"),
            ("odom", "nowhere"),
            ("odom", "bad frame"),
            ("base", "base"),
        ];
        let kinds = [
            RequestKind::Hello,
            RequestKind::Lookup,
            RequestKind::LookupBetween,
            RequestKind::CanLookup,
            RequestKind::Chain,
        ];
        let mut statuses = std::collections::HashSet::new();
        for kind in kinds {
            for (target, source) in pairs {
                for at in stamps {
                    let req = request(kind, target, source, at);
                    let from_buffer = answer(&buffer, &req).expect("a read").unwrap();
                    let from_mirror = answer(&mirror, &req).expect("a read").unwrap();
                    assert_eq!(bytes(&from_buffer), bytes(&from_mirror), "{kind:?} {target} {source} {at:?}");
                    statuses.insert(from_buffer.reply.status);
                }
            }
        }
        for status in [
            Status::Ok,
            Status::UnknownFrame,
            Status::NotConnected,
            Status::Extrapolation,
            Status::InvalidFrame,
        ] {
            assert!(statuses.contains(&(status as u8)), "{status:?} not tried");
        }
        // Malformed requests: the same refusal from both.
        let mut bad = request(RequestKind::Lookup, "odom", "base", At::Latest);
        bad.target_at.kind = 7;
        let (a, b) = (answer(&buffer, &bad).unwrap().unwrap(), answer(&mirror, &bad).unwrap().unwrap());
        assert_eq!((a.reply.status, bytes(&a)), (Status::BadRequest as u8, bytes(&b)));
        drop(buffer);
        // A mirror whose daemon stopped cannot answer: someone else must.
        let req = request(RequestKind::Lookup, "odom", "base", At::Latest);
        assert!(matches!(
            answer(&mirror, &req),
            Some(Err(ReadError::Unavailable(MirrorError::Stopped { .. })))
        ));
    }

    #[test]
    fn only_reads_of_this_version_are_reads() {
        let buffer = Buffer::new();
        for kind in [
            RequestKind::Insert,
            RequestKind::Links,
            RequestKind::Stats,
            RequestKind::OpenStream,
            RequestKind::Clear,
        ] {
            assert!(answer(&buffer, &Request::new(kind, 1)).is_none(), "{kind:?}");
        }
        let mut old = Request::new(RequestKind::Lookup, 1);
        old.version = 0;
        assert!(!is_read(&old));
        let mut unknown = Request::new(RequestKind::Lookup, 1);
        unknown.kind = 200;
        assert!(!is_read(&unknown));
    }
}
