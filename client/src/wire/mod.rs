//! The wire format between clients, publishers and the daemon: `#[repr(C)]` plain-data
//! messages that travel through iceoryx2 shared memory without serialisation.
//!
//! Every field is an integer, a float or a byte array, so any bit pattern another process
//! writes is a valid value: decoding checks the content (terminated UTF-8 names, finite
//! numbers, known codes) and turns anything else into a [`WireError`], never a panic. Statuses
//! are compact `u8` codes ([`Status`]); [`lookup_error`] and [`insert_error`] map them back to
//! the very errors the in-process [`Buffer`](crate::Buffer) returns, and [`encode_lookup_error`]
//! / [`encode_insert_error`] are their inverses on the daemon side. What an `Ok` answer
//! carries in its header is typed per request kind ([`answers`]).
//!
//! The protocol version is checked on connect (a `Hello` request) and carried by every
//! message; the type names carry it too, so incompatible builds do not even open each other's
//! services.

use iceoryx2::prelude::ZeroCopySend;

use crate::error::{Extrapolation, InsertError, LookupError};
use crate::frame::{FrameIdError, MAX_FRAME_LEN};
use crate::se2::Se2;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};

/// The protocol version this build speaks.
pub const PROTOCOL_VERSION: u32 = 5;

/// The most records one response carries; a longer answer comes in several responses, so that
/// the daemon's answer memory is sized once for this many records and never grows.
pub const ANSWER_CHUNK: usize = 32;

pub mod answers;
mod messages;
mod primitives;
mod status;

pub use answers::*;
pub use messages::*;
pub use primitives::*;
pub use status::*;

#[cfg(test)]
mod tests {
    use super::*;

    fn lookup_errors() -> Vec<LookupError> {
        vec![
            LookupError::InvalidFrame { frame: "a b".into(), reason: FrameIdError::Whitespace { at: 1 } },
            LookupError::InvalidFrame { frame: "".into(), reason: FrameIdError::Empty },
            LookupError::UnknownFrame { frame: "gripper".into() },
            LookupError::NotConnected {
                target: "a".into(),
                source: "b".into(),
                target_root: "ra".into(),
                source_root: "rb".into(),
            },
            LookupError::Extrapolation {
                child: "base".into(),
                parent: "odom".into(),
                kind: Extrapolation::SingleSample,
                requested: Stamp::from_nanos(-5),
                oldest: Stamp::from_nanos(7),
                newest: Stamp::from_nanos(7),
            },
            LookupError::Loop { frame: "x".into(), at: Stamp::from_nanos(3) },
        ]
    }

    #[test]
    fn every_lookup_error_survives_the_wire() {
        for e in lookup_errors() {
            assert_eq!(lookup_error(&encode_lookup_error(&e)), Ok(Decoded::Failed(e)));
        }
        assert_eq!(lookup_error(&Reply::ok(0)), Ok(Decoded::Ok));
        assert_eq!(lookup_error(&Reply::status(Status::Exhausted)), Ok(Decoded::Other(Status::Exhausted)));
    }

    #[test]
    fn every_insert_error_survives_the_wire() {
        let errors = [
            InsertError::InvalidFrame { frame: "/map".into(), reason: FrameIdError::LeadingSlash },
            InsertError::InvalidFrame { frame: "x".repeat(63), reason: FrameIdError::TooLong { len: 80 } },
            InsertError::SelfTransform { frame: "a".into() },
            InsertError::NonFinite { parent: "a".into(), child: "b".into() },
            InsertError::TooOld {
                parent: "a".into(),
                child: "b".into(),
                stamp: Stamp::from_nanos(1),
                oldest_allowed: Stamp::from_nanos(2),
            },
            InsertError::Loop { parent: "c".into(), child: "a".into() },
            InsertError::TooManyFrames { frame: "f9".into(), limit: 8 },
        ];
        for e in errors {
            assert_eq!(insert_error(&encode_insert_error(&e)), Ok(Decoded::Failed(e)));
        }
    }

    #[test]
    fn garbage_decodes_to_errors_not_panics() {
        let mut reply = Reply::status(Status::Extrapolation);
        reply.detail = 9;
        assert!(matches!(lookup_error(&reply), Err(WireError::Unterminated | WireError::UnknownCode { .. })));
        reply.names = [WireName { bytes: [0xff; 64] }; 4];
        assert_eq!(lookup_error(&reply), Err(WireError::Unterminated));
        reply.names[0].bytes[1] = 0;
        assert_eq!(lookup_error(&reply), Err(WireError::NotUtf8));
        reply.status = 200;
        assert!(matches!(lookup_error(&reply), Err(WireError::UnknownCode { what: "status", code: 200 })));
        let pose = WirePose { x: f64::NAN, y: 0.0, cos: 1.0, sin: 0.0, theta: 0.0 };
        assert_eq!(pose.decode(), Err(WireError::BadNumber));
        let pose = WirePose { x: 0.0, y: 0.0, cos: 3.0, sin: 0.0, theta: 0.0 };
        assert_eq!(pose.decode(), Err(WireError::BadNumber));
        let pose = WirePose { x: 0.0, y: 0.0, cos: 1.0, sin: 0.0, theta: 0.5 };
        assert_eq!(pose.decode(), Err(WireError::BadNumber), "an angle that is not the rotation's");
        assert!(RequestKind::decode(0).is_err() && RequestKind::decode(99).is_err());
        assert!(WireAt { kind: 2, reserved: [0; 7], stamp_ns: 0 }.decode().is_err());
    }

    #[test]
    fn the_layout_is_pinned() {
        // Every process maps these bytes: a change here must come with a new PROTOCOL_VERSION
        // (and new `.vN` type names).
        use std::mem::size_of;
        assert_eq!(
            [size_of::<WireName>(), size_of::<WirePose>(), size_of::<WireTransform>(), size_of::<Request>()],
            [64, 40, 184, 424]
        );
        assert_eq!(
            [size_of::<Reply>(), size_of::<LinkRecord>(), size_of::<Record>(), size_of::<StreamSample>()],
            [296, 256, 680, 496]
        );
        assert_eq!([size_of::<UpdateHeader>(), size_of::<Ack>()], [104, 352]);
        assert_eq!(PROTOCOL_VERSION, 5);
    }

    #[test]
    fn every_refusal_survives_the_wire() {
        let refusals = [
            Refusal::Insert(InsertError::SelfTransform { frame: "a".into() }),
            Refusal::NotOwner { child: "base".into(), owner: "wheels".into(), owner_id: 7 },
            Refusal::StaticLink { child: "laser".into(), parent: "base".into() },
            Refusal::DynamicLink { child: "base".into(), parent: "odom".into() },
            Refusal::Reparent { child: "laser".into(), parent: "base".into(), requested: "mast".into() },
            Refusal::FutureStamp { parent: "odom".into(), child: "base".into(), ahead_ns: 5, limit_ns: 3 },
            Refusal::Exhausted { what: "links".into() },
            Refusal::Malformed(WireError::NotUtf8),
        ];
        for r in refusals {
            assert_eq!(refusal(&encode_refusal(&r)), Ok(Decoded::Failed(r)));
        }
        assert_eq!(refusal(&Reply::ok(0)), Ok(Decoded::Ok));
    }

    #[test]
    fn transforms_keep_their_bits() {
        let t = StampedTransform::new("odom", "base_link", Stamp::from_nanos(42), Se2::new(1.5, -2.0, 3.0));
        let back = WireTransform::new(&t, kind::DYNAMIC).decode().unwrap();
        assert_eq!(back, t);
        let long = WireName::new(&"é".repeat(40)); // 80 bytes: cut on a char boundary
        assert_eq!(long.decode().unwrap().len(), 62);
    }
}
