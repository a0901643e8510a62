//! Frame ids: the rules a name must follow ([`validate`]), [`FrameName`], the fixed-capacity
//! name that results and messages carry without allocating, and [`FrameId`], the small integer
//! a [`Buffer`](crate::Buffer) interns each name to.
//!
//! A valid frame id is 1 to [`MAX_FRAME_LEN`] bytes of UTF-8, does not start with `/` (tf2
//! dropped the leading slash; accepting both spellings only makes two frames of one) and holds
//! no whitespace or control character.

use std::borrow::Borrow;
use std::fmt;
use std::hash::{Hash, Hasher};
use std::ops::Deref;

/// The longest valid frame id, in bytes of UTF-8.
pub const MAX_FRAME_LEN: usize = 63;

/// Why a frame id is not valid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameIdError {
    /// The id is the empty string.
    Empty,
    /// The id is longer than [`MAX_FRAME_LEN`] bytes.
    TooLong {
        /// Its length in bytes.
        len: usize,
    },
    /// The id starts with `/`.
    LeadingSlash,
    /// The id holds a whitespace character.
    Whitespace {
        /// The byte offset of the first one.
        at: usize,
    },
    /// The id holds a control character.
    Control {
        /// The byte offset of the first one.
        at: usize,
    },
}

impl fmt::Display for FrameIdError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameIdError::Empty => f.write_str("it is empty"),
            FrameIdError::TooLong { len } => {
                write!(f, "it is {len} bytes long, more than the {MAX_FRAME_LEN} allowed")
            }
            FrameIdError::LeadingSlash => f.write_str("it starts with '/' (write 'map', not '/map')"),
            FrameIdError::Whitespace { at } => write!(f, "it holds whitespace at byte {at}"),
            FrameIdError::Control { at } => write!(f, "it holds a control character at byte {at}"),
        }
    }
}

impl std::error::Error for FrameIdError {}

/// Checks that `id` is a valid frame id.
///
/// ```
/// use frametree::{frame::validate, FrameIdError};
/// assert_eq!(validate("base_link"), Ok(()));
/// assert_eq!(validate(""), Err(FrameIdError::Empty));
/// assert_eq!(validate("/map"), Err(FrameIdError::LeadingSlash));
/// assert_eq!(validate("base link"), Err(FrameIdError::Whitespace { at: 4 }));
/// assert_eq!(validate(&"x".repeat(64)), Err(FrameIdError::TooLong { len: 64 }));
/// ```
#[inline]
pub fn validate(id: &str) -> Result<(), FrameIdError> {
    if id.is_empty() {
        return Err(FrameIdError::Empty);
    }
    if id.len() > MAX_FRAME_LEN {
        return Err(FrameIdError::TooLong { len: id.len() });
    }
    if id.starts_with('/') {
        return Err(FrameIdError::LeadingSlash);
    }
    // Fast path: printable ASCII other than space is always fine.
    if all_ascii_graphic(id.as_bytes()) {
        return Ok(());
    }
    validate_chars(id)
}

/// [`validate`]'s check of each character, for names with a byte outside printable ASCII
/// (out of line: the check of the usual names stays small where it is inlined).
#[inline(never)]
fn validate_chars(id: &str) -> Result<(), FrameIdError> {
    for (at, c) in id.char_indices() {
        if c.is_control() {
            return Err(FrameIdError::Control { at });
        }
        if c.is_whitespace() {
            return Err(FrameIdError::Whitespace { at });
        }
    }
    Ok(())
}

/// Whether every byte is printable ASCII other than space (`0x21..=0x7e`), eight bytes at a
/// time: a name is checked on every insert and every walked lookup (see
/// docs/performance-notes.md).
#[inline]
fn all_ascii_graphic(bytes: &[u8]) -> bool {
    const ONES: u64 = u64::from_ne_bytes([0x01; 8]);
    const HIGH: u64 = u64::from_ne_bytes([0x80; 8]);
    // Some byte is below 0x21 (subtracting 0x21 sets its high bit), or above 0x7e (adding 1
    // sets it, and bytes of 0x80 and up have it already); exact for every byte value.
    let bad = |w: u64| (w.wrapping_sub(ONES * 0x21) & !w | (w.wrapping_add(ONES) | w)) & HIGH != 0;
    let word = |i: usize| u64::from_ne_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
    let half = |i: usize| u64::from(u32::from_ne_bytes(bytes[i..i + 4].try_into().expect("4 bytes")));
    let n = bytes.len();
    // Overlapping words cover the ends (the test is per byte, so a byte seen twice is fine).
    match n {
        8.. => (0..n / 8).all(|k| !bad(word(8 * k))) && !bad(word(n - 8)),
        4.. => !bad(half(0) | half(n - 4) << 32),
        // Shifted in below bytes of a padding that passes.
        _ => !bad(bytes.iter().fold(u64::from_ne_bytes([b'a'; 8]), |w, &b| w << 8 | u64::from(b))),
    }
}

/// A frame name held inline (up to [`MAX_FRAME_LEN`] bytes) so that copying it never
/// allocates; a longer (and so invalid) name is kept on the heap so that it can still be
/// reported in an error.
///
/// Compares with `&str` and `String`, and dereferences to `str`.
///
/// ```
/// use frametree::FrameName;
/// let name = FrameName::new("base_link");
/// assert_eq!(name, "base_link");
/// assert_eq!(name.len(), 9);
/// assert_eq!(format!("{name}"), "base_link");
/// ```
#[derive(Clone)]
pub struct FrameName(Repr);

#[derive(Clone)]
enum Repr {
    Inline { len: u8, bytes: [u8; MAX_FRAME_LEN] },
    Heap(Box<str>),
}

impl FrameName {
    /// Copies `name` (inline when it fits, which every valid frame id does).
    #[inline]
    pub fn new(name: &str) -> FrameName {
        if name.len() <= MAX_FRAME_LEN {
            // Built in place and then filled, so that no filled array is copied into the enum
            // afterwards (a store-forwarding stall: docs/performance-notes.md).
            let mut out = FrameName(Repr::Inline { len: name.len() as u8, bytes: [0u8; MAX_FRAME_LEN] });
            if let Repr::Inline { bytes, .. } = &mut out.0 {
                bytes[..name.len()].copy_from_slice(name.as_bytes());
            }
            out
        } else {
            FrameName(Repr::Heap(name.into()))
        }
    }

    /// The name as a string slice.
    #[inline]
    pub fn as_str(&self) -> &str {
        match &self.0 {
            Repr::Inline { len, bytes } => {
                let bytes = &bytes[..*len as usize];
                debug_assert!(std::str::from_utf8(bytes).is_ok());
                // SAFETY: `new` is the only constructor of `Inline`; it copied these bytes from a
                // `&str`, all of it (`len` is its length), so they are valid UTF-8. Not checked
                // again: names are read on every insert and lookup, and the check's cost is
                // measured in BENCHMARKS.md ("Velocity lookups and the message filter").
                unsafe { std::str::from_utf8_unchecked(bytes) }
            }
            Repr::Heap(s) => s,
        }
    }
}

/// Whether two names are equal, compared in 8-byte words (no call into `memcmp` for a few
/// bytes; the path cache compares two names on every lookup, the frame table one per name
/// found).
#[inline]
pub(crate) fn same_name(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let n = a.len();
    if n != b.len() {
        return false;
    }
    let word = |s: &[u8], i: usize| u64::from_ne_bytes(s[i..i + 8].try_into().expect("8 bytes"));
    if n < 8 {
        let half = |s: &[u8], i: usize| u32::from_ne_bytes(s[i..i + 4].try_into().expect("4 bytes"));
        return match n {
            4.. => half(a, 0) == half(b, 0) && half(a, n - 4) == half(b, n - 4),
            _ => a.iter().zip(b).all(|(x, y)| x == y),
        };
    }
    let mut i = 0;
    while i + 8 <= n {
        if word(a, i) != word(b, i) {
            return false;
        }
        i += 8;
    }
    word(a, n - 8) == word(b, n - 8)
}

impl Deref for FrameName {
    type Target = str;
    #[inline]
    fn deref(&self) -> &str {
        self.as_str()
    }
}

impl AsRef<str> for FrameName {
    fn as_ref(&self) -> &str {
        self.as_str()
    }
}

impl Borrow<str> for FrameName {
    fn borrow(&self) -> &str {
        self.as_str()
    }
}

impl From<&str> for FrameName {
    fn from(s: &str) -> FrameName {
        FrameName::new(s)
    }
}

impl From<&String> for FrameName {
    fn from(s: &String) -> FrameName {
        FrameName::new(s)
    }
}

impl From<FrameName> for String {
    fn from(n: FrameName) -> String {
        n.as_str().to_owned()
    }
}

impl PartialEq for FrameName {
    fn eq(&self, other: &FrameName) -> bool {
        same_name(self.as_str(), other.as_str())
    }
}

impl Eq for FrameName {}

impl PartialEq<str> for FrameName {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<&str> for FrameName {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl PartialEq<String> for FrameName {
    fn eq(&self, other: &String) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<FrameName> for &str {
    fn eq(&self, other: &FrameName) -> bool {
        *self == other.as_str()
    }
}

impl PartialEq<FrameName> for str {
    fn eq(&self, other: &FrameName) -> bool {
        self == other.as_str()
    }
}

impl PartialOrd for FrameName {
    fn partial_cmp(&self, other: &FrameName) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for FrameName {
    fn cmp(&self, other: &FrameName) -> std::cmp::Ordering {
        self.as_str().cmp(other.as_str())
    }
}

impl Hash for FrameName {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.as_str().hash(state)
    }
}

impl fmt::Debug for FrameName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl fmt::Display for FrameName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

/// The interned id of a frame in one [`Buffer`](crate::Buffer): an index into its frame table.
/// Ids are only meaningful for the buffer that gave them out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct FrameId(pub(crate) u32);

impl FrameId {
    /// The index of the frame in its buffer's table.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every length a name can have inline, and a difference at every position of it.
    #[test]
    fn names_of_every_length_are_kept_and_compared_whole() {
        let base: String = (0..MAX_FRAME_LEN).map(|i| char::from(b'a' + (i % 26) as u8)).collect();
        for n in 1..=MAX_FRAME_LEN {
            let name = &base[..n];
            let built = FrameName::new(name);
            assert_eq!(built.as_str(), name, "length {n}");
            if let Repr::Inline { bytes, .. } = &built.0 {
                assert!(bytes[n..].iter().all(|&b| b == 0), "length {n}: the rest stays zeroed");
            } else {
                panic!("length {n} is stored inline");
            }
            assert!(same_name(name, name));
            assert!(!same_name(name, &base[..n - 1]), "length {n} against {}", n - 1);
            for at in 0..n {
                let mut other = name.as_bytes().to_vec();
                other[at] = b'Z';
                let other = std::str::from_utf8(&other).unwrap();
                assert!(!same_name(name, other), "length {n}, differing at {at}");
                assert!(!same_name(other, name), "length {n}, differing at {at}");
            }
        }
    }

    /// The word-at-a-time check agrees with `u8::is_ascii_graphic` for every byte value at
    /// every position of every length.
    #[test]
    fn the_fast_check_agrees_with_the_byte_by_byte_one() {
        for len in 1..=20 {
            for at in 0..len {
                for b in 0..=255u8 {
                    let mut bytes = vec![b'k'; len];
                    bytes[at] = b;
                    assert_eq!(
                        all_ascii_graphic(&bytes),
                        b.is_ascii_graphic(),
                        "byte {b:#04x} at {at} of {len}"
                    );
                }
            }
        }
    }

    #[test]
    fn control_and_unicode_whitespace_are_refused() {
        assert_eq!(validate("a\tb"), Err(FrameIdError::Control { at: 1 }));
        assert_eq!(validate("a\u{7f}"), Err(FrameIdError::Control { at: 1 }));
        assert_eq!(validate("a\u{a0}b"), Err(FrameIdError::Whitespace { at: 1 }));
        assert_eq!(validate("caméra_gauche"), Ok(()));
    }

    #[test]
    fn long_names_survive_on_the_heap() {
        let long = "y".repeat(100);
        let name = FrameName::new(&long);
        assert_eq!(name, long.as_str());
        let exact = "z".repeat(MAX_FRAME_LEN);
        assert_eq!(FrameName::new(&exact), exact.as_str());
        assert_eq!(validate(&exact), Ok(()));
    }

    #[test]
    fn multibyte_names_keep_their_bytes() {
        let name = FrameName::new("rad_ü");
        assert_eq!(name.as_str(), "rad_ü");
        assert_eq!(name.len(), 6);
    }
}
