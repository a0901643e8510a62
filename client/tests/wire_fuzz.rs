//! Bad bytes: every wire message built from arbitrary bytes decodes to a value or a
//! `WireError`, never a panic. `PROPTEST_CASES` sets the number of cases (CI: the default;
//! the long run in BENCHMARKS.md: 1,000,000).

use std::mem::size_of;

use frametree::wire::{
    self, Ack, LinkRecord, Record, Reply, Request, RequestKind, Status, StreamSample, UpdateHeader, WireAt,
    WireTransform,
};
use proptest::prelude::*;

/// A message of type `T` holding `bytes` (exactly its size).
fn from_bytes<T: Copy>(bytes: &[u8]) -> T {
    assert_eq!(bytes.len(), size_of::<T>());
    // SAFETY: every wire type is `#[repr(C)]` plain data (integers, floats, byte arrays), so
    // any bit pattern is a valid value; the read is unaligned-safe.
    unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) }
}

fn bytes_of<T>() -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(any::<u8>(), size_of::<T>())
}

fn decode_transform(t: &WireTransform) {
    let _ = t.decode();
    let _ = t.is_static();
    let _ = t.parent.decode();
    let _ = t.pose.decode();
}

fn decode_reply(r: &Reply) {
    let _ = Status::decode(r.status);
    let _ = wire::lookup_error(r);
    let _ = wire::insert_error(r);
    let _ = wire::refusal(r);
}

proptest! {
    #[test]
    fn requests_decode_or_fail(bytes in bytes_of::<Request>()) {
        let r: Request = from_bytes(&bytes);
        let _ = RequestKind::decode(r.kind);
        for name in [&r.target, &r.source, &r.fixed] {
            let _ = name.decode();
        }
        for at in [&r.target_at, &r.source_at] {
            let _ = at.decode();
        }
        decode_transform(&r.transform);
    }

    #[test]
    fn answers_decode_or_fail(reply in bytes_of::<Reply>(), record in bytes_of::<Record>(), sample in bytes_of::<StreamSample>()) {
        decode_reply(&from_bytes::<Reply>(&reply));
        let record: Record = from_bytes(&record);
        let link: LinkRecord = record.link;
        decode_transform(&link.transform);
        let _ = record.owner.owner_name.decode();
        let _ = record.publisher.name.decode();
        let sample: StreamSample = from_bytes(&sample);
        decode_reply(&sample.reply);
        decode_transform(&sample.transform);
    }

    #[test]
    fn updates_and_acks_decode_or_fail(header in bytes_of::<UpdateHeader>(), record in bytes_of::<WireTransform>(), ack in bytes_of::<Ack>(), at in bytes_of::<WireAt>()) {
        let header: UpdateHeader = from_bytes(&header);
        let _ = header.name.decode();
        decode_transform(&from_bytes::<WireTransform>(&record));
        decode_reply(&from_bytes::<Ack>(&ack).refusal);
        let _ = from_bytes::<WireAt>(&at).decode();
    }
}
