//! The messages of the private channel, both ways, and their encoding: a fixed head (a tag and
//! three numbers), then at most one wire struct and a slice of wire records, copied as the
//! plain bytes iceoryx2 carries them in.
//!
//! Decoding is the check: a message whose length does not fit its tag exactly is refused, and
//! the wire structs it carries are plain data (every bit pattern is a value), which the owner
//! then checks with the wire decoders as it would check a publisher's bytes. Pure: tested
//! without processes.

use frametree::wire::{Ack, Record, Reply, Request, StreamSample, UpdateHeader, WireTransform};

/// Plain data: `repr(C)`, every field an integer, a float or an array of them, reserved bytes
/// spelled out (no padding), so every bit pattern is a value and its bytes may be sent as
/// they are.
///
/// # Safety
/// Only for types of that shape.
pub unsafe trait Plain: Copy + 'static {}

// SAFETY: frametree's wire types are `repr(C)` plain data made to cross processes through
// iceoryx2's shared memory: integers, floats and byte arrays, with explicit reserved fields.
unsafe impl Plain for UpdateHeader {}
// SAFETY: as above.
unsafe impl Plain for WireTransform {}
// SAFETY: as above.
unsafe impl Plain for Request {}
// SAFETY: as above.
unsafe impl Plain for Reply {}
// SAFETY: as above.
unsafe impl Plain for Record {}
// SAFETY: as above.
unsafe impl Plain for Ack {}
// SAFETY: as above.
unsafe impl Plain for StreamSample {}
// SAFETY: a u64 is plain.
unsafe impl Plain for u64 {}

/// The bytes of `values`.
pub fn bytes_of<T: Plain>(values: &[T]) -> &[u8] {
    // SAFETY: `T` is plain data without padding (the `Plain` contract), so its bytes are
    // initialised; the slice covers exactly `values`' memory.
    unsafe { std::slice::from_raw_parts(values.as_ptr().cast(), std::mem::size_of_val(values)) }
}

/// `bytes` read as values of `T`, if their length is a whole number of them.
fn values_of<T: Plain>(bytes: &[u8]) -> Option<Vec<T>> {
    let size = size_of::<T>();
    if size == 0 || !bytes.len().is_multiple_of(size) {
        return None;
    }
    Some(
        bytes
            .chunks_exact(size)
            // SAFETY: `chunk` holds size_of::<T>() bytes, and every bit pattern is a `T`.
            .map(|chunk| unsafe { std::ptr::read_unaligned(chunk.as_ptr().cast::<T>()) })
            .collect(),
    )
}

fn value_of<T: Plain>(bytes: &[u8]) -> Option<T> {
    (bytes.len() == size_of::<T>()).then(|| values_of::<T>(bytes).and_then(|v| v.first().copied()))?
}

/// The fixed head of every message.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub struct Head {
    /// Which message.
    pub tag: u32,
    /// A small number of the message (a flag, a kind).
    pub small: u32,
    /// Its numbers (ids, tokens, counts), by tag.
    pub a: u64,
    /// See `a`.
    pub b: u64,
    /// See `a`.
    pub c: u64,
}

// SAFETY: repr(C), two u32 then three u64: no padding.
unsafe impl Plain for Head {}

const HEAD: usize = size_of::<Head>();

/// Why the gateway could not start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum FailKind {
    /// Another daemon serves the root.
    AlreadyServed = 1,
    /// Any other reason (its text says which).
    Other = 2,
}

/// What the gateway tells the owner.
// Decoded, handled and dropped one at a time: a large variant costs a copy, a box an
// allocation per request.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum ToOwner {
    /// Every port is open: the gateway serves.
    Ready,
    /// The gateway cannot open its ports, and ends.
    Failed {
        /// Why, in kind.
        kind: FailKind,
        /// Why, in words.
        text: String,
    },
    /// A batch of updates, copied out of the publisher's memory.
    Batch {
        /// Its header.
        header: UpdateHeader,
        /// Its records.
        records: Vec<WireTransform>,
    },
    /// A request, to be answered by [`ToGateway::Respond`] with the same token.
    Request {
        /// The gateway's handle of the request.
        token: u64,
        /// The request.
        request: Request,
    },
    /// A publisher's process is gone (its acknowledgement service lost its subscriber).
    PublisherGone(u64),
    /// A stream's ports are gone (they could not be made, or nobody read it for a while).
    StreamClosed(u64),
    /// Housekeeping ran (sent every period, also as a sign of life).
    Tick {
        /// Dead processes' nodes cleaned up since the last tick.
        cleaned: u64,
        /// Answers refused for want of answer memory since the last tick.
        answers_refused: u64,
        /// Batches dropped since the last tick (too large for the channel).
        dropped: u64,
        /// Whether someone waits for a change of the tree (listens to its change notices).
        watched: bool,
    },
    /// Requests the gateway answered itself (from the mirror) since it last said so: sent
    /// before it forwards a request, and with each tick, so the owner's counters stay true.
    Answered {
        /// Requests answered.
        requests: u64,
        /// Of them, malformed ones (answered `BadRequest`).
        bad_requests: u64,
    },
}

/// What must happen before an answer is sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Before {
    /// Nothing.
    Nothing,
    /// Make the stream's ports (if they cannot be made, the client is told `Exhausted` and the
    /// owner [`ToOwner::StreamClosed`]).
    NewStream(u64),
    /// Hand the stream's current pose to its new subscriber.
    JoinStream(u64),
}

/// What the owner tells the gateway.
#[derive(Clone, Debug, PartialEq)]
pub enum ToGateway {
    /// One chunk of an answer; the answer is sent when its last chunk is in.
    Respond {
        /// The request's token.
        token: u64,
        /// The client to wake once it is sent.
        client_id: u64,
        /// What to do first (given with the last chunk).
        before: Before,
        /// Whether this is the answer's last chunk.
        last: bool,
        /// The chunk's reply.
        reply: Reply,
        /// Its records.
        records: Vec<Record>,
    },
    /// An acknowledgement to a publisher.
    Ack {
        /// The publisher.
        publisher_id: u64,
        /// What it says.
        ack: Ack,
    },
    /// A stream's new sample.
    Stream {
        /// The stream.
        id: u64,
        /// The sample.
        sample: StreamSample,
    },
    /// The tree changed: wake whoever waits for a transform.
    Changed,
    /// Look now whether this publisher's process is gone.
    CheckPublisher(u64),
    /// Make the ports of a stream the owner holds open (after a gateway restart).
    OpenStream(u64),
    /// The owner has handled this many of the batches and requests this gateway forwarded
    /// (and sent whatever they caused): the mirror holds their updates.
    Caught(u64),
    /// The owner's mirror is made: the gateway may answer read-only requests from it.
    Mirror,
}

impl ToGateway {
    /// Whether the gateway should hear it at once (`false`: on its next pass, at most
    /// [`LAZY_WAIT`](super::process::LAZY_WAIT) later): nobody waits for a publisher's
    /// acknowledgement (it reads them as it sends) nor for the count of what was handled, nor
    /// for a change notice that nobody listens to (`watched`: someone does, as the gateway
    /// last said).
    pub fn prompt(&self, watched: bool) -> bool {
        match self {
            ToGateway::Ack { .. } | ToGateway::Caught(_) => false,
            ToGateway::Changed => watched,
            _ => true,
        }
    }
}

/// A message, encoded: its head and its body parts, to be gathered by the channel.
pub struct Encoded<'a> {
    head: Head,
    parts: [&'a [u8]; 2],
}

impl<'a> Encoded<'a> {
    fn new(tag: u32, small: u32, abc: [u64; 3], parts: [&'a [u8]; 2]) -> Encoded<'a> {
        Encoded { head: Head { tag, small, a: abc[0], b: abc[1], c: abc[2] }, parts }
    }

    /// Its parts, in order.
    pub fn parts(&self) -> [&[u8]; 3] {
        [bytes_of(std::slice::from_ref(&self.head)), self.parts[0], self.parts[1]]
    }

    /// Its bytes, in one buffer.
    pub fn to_vec(&self) -> Vec<u8> {
        self.parts().concat()
    }
}

mod tag {
    pub const READY: u32 = 1;
    pub const FAILED: u32 = 2;
    pub const BATCH: u32 = 3;
    pub const REQUEST: u32 = 4;
    pub const PUBLISHER_GONE: u32 = 5;
    pub const STREAM_CLOSED: u32 = 6;
    pub const TICK: u32 = 7;
    pub const ANSWERED: u32 = 8;
    pub const RESPOND: u32 = 20;
    pub const ACK: u32 = 21;
    pub const STREAM: u32 = 22;
    pub const CHANGED: u32 = 23;
    pub const CHECK_PUBLISHER: u32 = 24;
    pub const OPEN_STREAM: u32 = 25;
    pub const CAUGHT: u32 = 26;
    pub const MIRROR: u32 = 27;
}

impl ToOwner {
    /// Its encoding.
    pub fn encode(&self) -> Encoded<'_> {
        match self {
            ToOwner::Ready => Encoded::new(tag::READY, 0, [0; 3], [&[], &[]]),
            ToOwner::Failed { kind, text } => {
                Encoded::new(tag::FAILED, *kind as u32, [0; 3], [text.as_bytes(), &[]])
            }
            ToOwner::Batch { header, records } => Encoded::new(
                tag::BATCH,
                0,
                [0; 3],
                [bytes_of(std::slice::from_ref(header)), bytes_of(records)],
            ),
            ToOwner::Request { token, request } => {
                Encoded::new(tag::REQUEST, 0, [*token, 0, 0], [bytes_of(std::slice::from_ref(request)), &[]])
            }
            ToOwner::PublisherGone(id) => Encoded::new(tag::PUBLISHER_GONE, 0, [*id, 0, 0], [&[], &[]]),
            ToOwner::StreamClosed(id) => Encoded::new(tag::STREAM_CLOSED, 0, [*id, 0, 0], [&[], &[]]),
            ToOwner::Tick { cleaned, answers_refused, dropped, watched } => Encoded::new(
                tag::TICK,
                u32::from(*watched),
                [*cleaned, *answers_refused, *dropped],
                [&[], &[]],
            ),
            ToOwner::Answered { requests, bad_requests } => {
                Encoded::new(tag::ANSWERED, 0, [*requests, *bad_requests, 0], [&[], &[]])
            }
        }
    }

    /// The message `bytes` hold, or `None` when they hold none.
    pub fn decode(bytes: &[u8]) -> Option<ToOwner> {
        let (head, body) = split(bytes)?;
        let empty = body.is_empty();
        Some(match head.tag {
            tag::READY if empty => ToOwner::Ready,
            tag::FAILED => ToOwner::Failed {
                kind: if head.small == FailKind::AlreadyServed as u32 {
                    FailKind::AlreadyServed
                } else {
                    FailKind::Other
                },
                text: String::from_utf8_lossy(body).into_owned(),
            },
            tag::BATCH => {
                let (header, records) = body.split_at_checked(size_of::<UpdateHeader>())?;
                ToOwner::Batch { header: value_of(header)?, records: values_of(records)? }
            }
            tag::REQUEST => ToOwner::Request { token: head.a, request: value_of(body)? },
            tag::PUBLISHER_GONE if empty => ToOwner::PublisherGone(head.a),
            tag::STREAM_CLOSED if empty => ToOwner::StreamClosed(head.a),
            tag::TICK if empty && head.small <= 1 => ToOwner::Tick {
                cleaned: head.a,
                answers_refused: head.b,
                dropped: head.c,
                watched: head.small == 1,
            },
            tag::ANSWERED if empty => ToOwner::Answered { requests: head.a, bad_requests: head.b },
            _ => return None,
        })
    }
}

impl ToGateway {
    /// Its encoding.
    pub fn encode(&self) -> Encoded<'_> {
        match self {
            ToGateway::Respond { token, client_id, before, last, reply, records } => {
                let (kind, id) = match before {
                    Before::Nothing => (0, 0),
                    Before::NewStream(id) => (1, *id),
                    Before::JoinStream(id) => (2, *id),
                };
                Encoded::new(
                    tag::RESPOND,
                    kind << 1 | u32::from(*last),
                    [*token, *client_id, id],
                    [bytes_of(std::slice::from_ref(reply)), bytes_of(records)],
                )
            }
            ToGateway::Ack { publisher_id, ack } => {
                Encoded::new(tag::ACK, 0, [*publisher_id, 0, 0], [bytes_of(std::slice::from_ref(ack)), &[]])
            }
            ToGateway::Stream { id, sample } => {
                Encoded::new(tag::STREAM, 0, [*id, 0, 0], [bytes_of(std::slice::from_ref(sample)), &[]])
            }
            ToGateway::Changed => Encoded::new(tag::CHANGED, 0, [0; 3], [&[], &[]]),
            ToGateway::CheckPublisher(id) => Encoded::new(tag::CHECK_PUBLISHER, 0, [*id, 0, 0], [&[], &[]]),
            ToGateway::OpenStream(id) => Encoded::new(tag::OPEN_STREAM, 0, [*id, 0, 0], [&[], &[]]),
            ToGateway::Caught(n) => Encoded::new(tag::CAUGHT, 0, [*n, 0, 0], [&[], &[]]),
            ToGateway::Mirror => Encoded::new(tag::MIRROR, 0, [0; 3], [&[], &[]]),
        }
    }

    /// The message `bytes` hold, or `None` when they hold none.
    pub fn decode(bytes: &[u8]) -> Option<ToGateway> {
        let (head, body) = split(bytes)?;
        let empty = body.is_empty();
        Some(match head.tag {
            tag::RESPOND => {
                let before = match head.small >> 1 {
                    0 => Before::Nothing,
                    1 => Before::NewStream(head.c),
                    2 => Before::JoinStream(head.c),
                    _ => return None,
                };
                let (reply, records) = body.split_at_checked(size_of::<Reply>())?;
                ToGateway::Respond {
                    token: head.a,
                    client_id: head.b,
                    before,
                    last: head.small & 1 != 0,
                    reply: value_of(reply)?,
                    records: values_of(records)?,
                }
            }
            tag::ACK => ToGateway::Ack { publisher_id: head.a, ack: value_of(body)? },
            tag::STREAM => ToGateway::Stream { id: head.a, sample: value_of(body)? },
            tag::CHANGED if empty => ToGateway::Changed,
            tag::CHECK_PUBLISHER if empty => ToGateway::CheckPublisher(head.a),
            tag::OPEN_STREAM if empty => ToGateway::OpenStream(head.a),
            tag::CAUGHT if empty => ToGateway::Caught(head.a),
            tag::MIRROR if empty => ToGateway::Mirror,
            _ => return None,
        })
    }
}

fn split(bytes: &[u8]) -> Option<(Head, &[u8])> {
    let (head, body) = bytes.split_at_checked(HEAD)?;
    Some((value_of(head)?, body))
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::wire::Status;
    use frametree::{Se2, Stamp, StampedTransform};

    fn round_trip_to_owner(m: ToOwner) {
        assert_eq!(ToOwner::decode(&m.encode().to_vec()), Some(m));
    }

    #[test]
    fn every_message_to_the_owner_decodes_as_sent() {
        let t = StampedTransform::new("odom", "base", Stamp::from_nanos(5), Se2::new(1.0, 2.0, 0.5));
        let header = UpdateHeader { publisher_id: 7, seq: 3, ..UpdateHeader::default() };
        round_trip_to_owner(ToOwner::Ready);
        round_trip_to_owner(ToOwner::Failed { kind: FailKind::AlreadyServed, text: "taken".into() });
        round_trip_to_owner(ToOwner::Batch { header, records: vec![WireTransform::new(&t, 0); 3] });
        round_trip_to_owner(ToOwner::Batch { header, records: Vec::new() });
        round_trip_to_owner(ToOwner::Request { token: 9, request: Request::default() });
        round_trip_to_owner(ToOwner::PublisherGone(4));
        round_trip_to_owner(ToOwner::StreamClosed(5));
        round_trip_to_owner(ToOwner::Tick { cleaned: 1, answers_refused: 2, dropped: 3, watched: false });
        round_trip_to_owner(ToOwner::Tick { cleaned: 0, answers_refused: 0, dropped: 0, watched: true });
        round_trip_to_owner(ToOwner::Answered { requests: 4, bad_requests: 1 });
    }

    #[test]
    fn only_what_nobody_waits_for_is_not_prompt() {
        let ack = ToGateway::Ack { publisher_id: 1, ack: Ack::default() };
        assert!(!ack.prompt(true) && !ToGateway::Caught(3).prompt(true));
        assert!(ToGateway::Changed.prompt(true) && !ToGateway::Changed.prompt(false));
        for prompt in [ToGateway::Mirror, ToGateway::CheckPublisher(1), ToGateway::OpenStream(2)] {
            assert!(prompt.prompt(false), "{prompt:?}");
        }
    }

    #[test]
    fn every_message_to_the_gateway_decodes_as_sent() {
        let reply = Reply::status(Status::Exhausted);
        for before in [Before::Nothing, Before::NewStream(3), Before::JoinStream(u64::MAX)] {
            for last in [false, true] {
                let m = ToGateway::Respond {
                    token: 1,
                    client_id: 2,
                    before,
                    last,
                    reply,
                    records: vec![Record::default(); 2],
                };
                assert_eq!(ToGateway::decode(&m.encode().to_vec()), Some(m));
            }
        }
        for m in [
            ToGateway::Ack { publisher_id: 1, ack: Ack::default() },
            ToGateway::Stream { id: 2, sample: StreamSample::default() },
            ToGateway::Changed,
            ToGateway::CheckPublisher(3),
            ToGateway::OpenStream(4),
            ToGateway::Caught(5),
            ToGateway::Mirror,
        ] {
            assert_eq!(ToGateway::decode(&m.encode().to_vec()), Some(m));
        }
    }

    #[test]
    fn bytes_that_do_not_fit_their_tag_are_refused() {
        let batch =
            ToOwner::Batch { header: UpdateHeader::default(), records: vec![WireTransform::default()] }
                .encode()
                .to_vec();
        // Cut anywhere: no message, never a panic.
        for len in 0..batch.len() {
            let decoded = ToOwner::decode(&batch[..len]);
            assert!(decoded.is_none() || len == HEAD + size_of::<UpdateHeader>(), "len {len}");
        }
        let mut unknown = ToOwner::Ready.encode().to_vec();
        unknown[0] = 99;
        assert_eq!(ToOwner::decode(&unknown), None);
        let mut padded = ToGateway::Changed.encode().to_vec();
        padded.push(0);
        assert_eq!(ToGateway::decode(&padded), None);
        // Garbage of every length decodes to something or nothing, never panics.
        let noise: Vec<u8> = (0..4096u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
        for len in 0..600 {
            let _ = ToOwner::decode(&noise[..len]);
            let _ = ToGateway::decode(&noise[..len]);
        }
    }
}
