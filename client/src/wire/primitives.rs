//! The wire's primitives: frame names, poses, times and transforms as plain data, each with
//! the decoding that checks what another process wrote ([`WireError`]).

use super::*;

/// Why a wire message could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// A name has no NUL terminator within its 64 bytes.
    #[error("a frame name has no terminator")]
    Unterminated,
    /// A name is not valid UTF-8.
    #[error("a frame name is not valid UTF-8")]
    NotUtf8,
    /// A number is NaN or infinite, or the rotation is not a unit complex number.
    #[error("a transform holds a NaN, an infinite number or a non-unit rotation")]
    BadNumber,
    /// A code (request kind, status, time kind, link kind) is not one this build knows.
    #[error("unknown {what} code {code}")]
    UnknownCode {
        /// What the code is for.
        what: &'static str,
        /// The code received.
        code: u8,
    },
    /// The peer speaks another protocol version.
    #[error("protocol version {theirs}, this build speaks {PROTOCOL_VERSION}")]
    Version {
        /// The peer's version.
        theirs: u32,
    },
}

/// A frame name: UTF-8 bytes terminated by a NUL within 64 bytes (so at most 63 bytes long).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Name.v1")]
pub struct WireName {
    /// The bytes, then a NUL, then anything.
    pub bytes: [u8; MAX_FRAME_LEN + 1],
}

impl Default for WireName {
    fn default() -> WireName {
        WireName { bytes: [0; MAX_FRAME_LEN + 1] }
    }
}

impl WireName {
    /// Encodes `name`; a longer name is cut to 63 bytes (on a char boundary) and so arrives
    /// as another, and invalid ids are refused by the daemon. Clients validate before sending.
    pub fn new(name: &str) -> WireName {
        let mut end = name.len().min(MAX_FRAME_LEN);
        while !name.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0; MAX_FRAME_LEN + 1];
        bytes[..end].copy_from_slice(&name.as_bytes()[..end]);
        WireName { bytes }
    }

    /// The name, if it is terminated and UTF-8.
    ///
    /// ```
    /// use frametree::wire::{WireName, WireError};
    /// assert_eq!(WireName::new("base_link").decode(), Ok("base_link"));
    /// assert_eq!(WireName { bytes: [b'a'; 64] }.decode(), Err(WireError::Unterminated));
    /// ```
    pub fn decode(&self) -> Result<&str, WireError> {
        let len = self.bytes.iter().position(|&b| b == 0).ok_or(WireError::Unterminated)?;
        std::str::from_utf8(&self.bytes[..len]).map_err(|_| WireError::NotUtf8)
    }
}

/// A transform as `x, y, cos θ, sin θ, θ`: exactly the bits of an [`Se2`].
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Pose.v1")]
pub struct WirePose {
    /// Translation x.
    pub x: f64,
    /// Translation y.
    pub y: f64,
    /// cos θ.
    pub cos: f64,
    /// sin θ.
    pub sin: f64,
    /// θ in (-π, π].
    pub theta: f64,
}

impl From<&Se2> for WirePose {
    fn from(t: &Se2) -> WirePose {
        WirePose { x: t.x(), y: t.y(), cos: t.cos(), sin: t.sin(), theta: t.theta() }
    }
}

impl WirePose {
    /// The transform, if its numbers are finite, `(cos, sin)` is a unit vector (to 1e-6) and
    /// θ is its angle (to 1e-9).
    pub fn decode(&self) -> Result<Se2, WireError> {
        let finite = [self.x, self.y, self.cos, self.sin, self.theta].iter().all(|v| v.is_finite());
        // Not `hypot`: the numbers are finite, and a square that overflows to ∞ is refused as
        // not unit all the same.
        let norm = (self.cos * self.cos + self.sin * self.sin).sqrt();
        if !finite
            || (norm - 1.0).abs() > 1e-6
            || self.theta <= -std::f64::consts::PI
            || self.theta > std::f64::consts::PI
        {
            return Err(WireError::BadNumber);
        }
        let is_its_angle = |angle: f64| {
            let off = (angle - self.theta).abs();
            off <= 1e-9 || (std::f64::consts::TAU - off) <= 1e-9
        };
        if (norm - 1.0).abs() <= 1e-12 {
            // Unit to rounding (what every sender's `Se2` is): keep the exact bits the sender
            // had, without normalising first.
            if !is_its_angle(self.sin.atan2(self.cos)) {
                return Err(WireError::BadNumber);
            }
            return Ok(Se2::from_stored_parts(self.x, self.y, self.cos, self.sin, self.theta));
        }
        let t = Se2::from_cos_sin(self.x, self.y, self.cos, self.sin);
        if !is_its_angle(t.theta()) {
            return Err(WireError::BadNumber);
        }
        Ok(t)
    }
}

/// Link kinds on the wire.
pub mod kind {
    /// A dynamic sample.
    pub const DYNAMIC: u8 = 0;
    /// A static link.
    pub const STATIC: u8 = 1;
}

/// One transform: an update from a publisher, or the answer of a lookup.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Transform.v1")]
pub struct WireTransform {
    /// Parent (for an answer: the target).
    pub parent: WireName,
    /// Child (for an answer: the source).
    pub child: WireName,
    /// The stamp in nanoseconds.
    pub stamp_ns: i64,
    /// `parent_from_child`.
    pub pose: WirePose,
    /// [`kind::DYNAMIC`] or [`kind::STATIC`].
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 7],
}

impl WireTransform {
    /// Encodes a transform of the given kind.
    pub fn new(t: &StampedTransform, kind: u8) -> WireTransform {
        WireTransform {
            parent: WireName::new(&t.parent),
            child: WireName::new(&t.child),
            stamp_ns: t.stamp.as_nanos(),
            pose: (&t.transform).into(),
            kind,
            reserved: [0; 7],
        }
    }

    /// Decodes the names, stamp and pose (frame ids are validated by the buffer on insert).
    pub fn decode(&self) -> Result<StampedTransform, WireError> {
        let (parent, child) = (self.parent.decode()?, self.child.decode()?);
        Ok(StampedTransform::new(parent, child, Stamp::from_nanos(self.stamp_ns), self.pose.decode()?))
    }

    /// Whether the link is static, or a wire error for an unknown kind.
    pub fn is_static(&self) -> Result<bool, WireError> {
        match self.kind {
            kind::DYNAMIC => Ok(false),
            kind::STATIC => Ok(true),
            code => Err(WireError::UnknownCode { what: "link kind", code }),
        }
    }
}

/// A time in a request: latest, or a stamp.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::At.v1")]
pub struct WireAt {
    /// 0: latest, 1: the stamp.
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 7],
    /// The stamp when `kind` is 1.
    pub stamp_ns: i64,
}

impl From<At> for WireAt {
    fn from(at: At) -> WireAt {
        match at {
            At::Latest => WireAt { kind: 0, reserved: [0; 7], stamp_ns: 0 },
            At::Stamp(s) => WireAt { kind: 1, reserved: [0; 7], stamp_ns: s.as_nanos() },
        }
    }
}

impl WireAt {
    /// The time, or a wire error for an unknown kind.
    pub fn decode(&self) -> Result<At, WireError> {
        match self.kind {
            0 => Ok(At::Latest),
            1 => Ok(At::Stamp(Stamp::from_nanos(self.stamp_ns))),
            code => Err(WireError::UnknownCode { what: "time kind", code }),
        }
    }
}
