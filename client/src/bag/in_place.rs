//! A `tf2_msgs/msg/TFMessage` read in place, for the reader's hot path: each transform's frame
//! names borrowed from the message's bytes (no `String` per name, no `Vec` of messages), in
//! the CDR layout [`TfMessage`](super::msgs::TfMessage) encodes (and decodes through serde,
//! which allocates): a `u32` count, then per transform the stamp (`i32`, `u32`), two strings
//! (`u32` length with the NUL, the bytes) and seven `f64`, each aligned to its size from the
//! start of the body (after the 4-byte encapsulation).

use super::msgs::{CdrError, Quaternion, Time, Transform, Vector3};

/// One transform of a message, its names borrowed from the bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TransformRef<'a> {
    pub(crate) stamp: Time,
    pub(crate) frame_id: &'a str,
    pub(crate) child_frame_id: &'a str,
    pub(crate) transform: Transform,
}

/// The smallest transform on the wire (empty names): 8 + 4 + 4 + 7 × 8 bytes, aligned.
const MIN_TRANSFORM: usize = 72;

/// Reads `bytes` (encapsulation included) and hands each transform to `each`, in order; the
/// first error of either ends it.
///
/// # Errors
/// [`CdrError`] for bytes that are not a `TFMessage`; `each`'s own error.
pub(crate) fn each_transform<E: From<CdrError>>(
    bytes: &[u8],
    mut each: impl FnMut(usize, TransformRef<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let (mut cdr, count) = open(bytes)?;
    for index in 0..count {
        let stamp = Time { sec: cdr.u32()? as i32, nanosec: cdr.u32()? };
        let frame_id = cdr.str()?;
        let child_frame_id = cdr.str()?;
        let [x, y, z, qx, qy, qz, qw] = [(); 7].map(|()| cdr.f64());
        let transform = Transform {
            translation: Vector3 { x: x?, y: y?, z: z? },
            rotation: Quaternion { x: qx?, y: qy?, z: qz?, w: qw? },
        };
        each(index, TransformRef { stamp, frame_id, child_frame_id, transform })?;
    }
    Ok(())
}

/// How many transforms `bytes` says it holds (0 for bytes that are not a `TFMessage`): room
/// to reserve before [`each_transform`].
pub(crate) fn count(bytes: &[u8]) -> usize {
    open(bytes).map_or(0, |(_, count)| count)
}

/// The body's reader after the count, and the count (checked to fit in the body).
fn open(bytes: &[u8]) -> Result<(Cdr<'_>, usize), CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort { len: bytes.len() });
    }
    let (head, body) = bytes.split_at(4);
    let big = match [head[0], head[1]] {
        [0x00, 0x01] => false,
        [0x00, 0x00] => true,
        _ => return Err(CdrError::Encapsulation { kind: u16::from_be_bytes([head[0], head[1]]) }),
    };
    let mut cdr = Cdr { body, at: 0, big };
    let count = cdr.u32()? as usize;
    if count > body.len() / MIN_TRANSFORM {
        return Err(malformed(format!("{count} transforms cannot fit in {} bytes", body.len())));
    }
    Ok((cdr, count))
}

fn malformed(detail: String) -> CdrError {
    CdrError::Malformed { detail }
}

/// A read position in a CDR body.
struct Cdr<'a> {
    body: &'a [u8],
    at: usize,
    big: bool,
}

impl<'a> Cdr<'a> {
    /// The next `N` bytes, aligned to `align` from the body's start.
    #[inline]
    fn take<const N: usize>(&mut self, align: usize) -> Result<[u8; N], CdrError> {
        let start = self.at.next_multiple_of(align);
        let bytes = self.body.get(start..start + N).ok_or_else(|| self.ends(start))?;
        self.at = start + N;
        Ok(bytes.try_into().expect("N bytes"))
    }

    fn ends(&self, at: usize) -> CdrError {
        malformed(format!("the message ends at byte {} of its body, inside a field at {at}", self.body.len()))
    }

    #[inline]
    fn u32(&mut self) -> Result<u32, CdrError> {
        let b = self.take::<4>(4)?;
        Ok(if self.big { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) })
    }

    #[inline]
    fn f64(&mut self) -> Result<f64, CdrError> {
        let b = self.take::<8>(8)?;
        Ok(if self.big { f64::from_be_bytes(b) } else { f64::from_le_bytes(b) })
    }

    /// A string: its length (with the NUL), then its bytes; the NUL is dropped.
    #[inline]
    fn str(&mut self) -> Result<&'a str, CdrError> {
        let len = self.u32()? as usize;
        let start = self.at;
        let bytes = self.body.get(start..start.saturating_add(len)).ok_or_else(|| self.ends(start))?;
        self.at = start + len;
        let text = bytes.split_last().map_or(bytes, |(_, text)| text);
        std::str::from_utf8(text).map_err(|e| malformed(format!("a frame name that is not UTF-8: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::msgs::{Header, TfMessage, TransformStamped};

    fn read(bytes: &[u8]) -> Result<Vec<TransformStamped>, CdrError> {
        let mut out = Vec::new();
        each_transform::<CdrError>(bytes, |i, t| {
            assert_eq!(i, out.len());
            out.push(TransformStamped {
                header: Header { stamp: t.stamp, frame_id: t.frame_id.to_owned() },
                child_frame_id: t.child_frame_id.to_owned(),
                transform: t.transform,
            });
            Ok(())
        })?;
        Ok(out)
    }

    #[test]
    fn in_place_reads_what_serde_reads_in_both_byte_orders() {
        let transforms: Vec<TransformStamped> = (0..5)
            .map(|i| TransformStamped {
                header: Header {
                    stamp: Time { sec: -i, nanosec: 7 * i as u32 },
                    frame_id: "o".repeat(i as usize),
                },
                child_frame_id: format!("/child_{i}"),
                transform: Transform {
                    translation: Vector3 { x: i as f64, y: -0.5, z: 1e-9 },
                    rotation: Quaternion { x: 0.0, y: 0.1, z: 0.2, w: 0.97 },
                },
            })
            .collect();
        let msg = TfMessage { transforms };
        let le = msg.encode();
        assert_eq!(read(&le).unwrap(), msg.transforms);
        let mut be = vec![0, 0, 0, 0];
        be.extend(cdr_encoding::to_vec::<_, byteorder::BigEndian>(&msg).unwrap());
        assert_eq!(read(&be).unwrap(), TfMessage::decode(&be).unwrap().transforms);
        assert_eq!(read(&be).unwrap(), msg.transforms);
    }

    #[test]
    fn bytes_that_are_not_a_message_are_refused_as_serde_refuses_them() {
        let msg = TfMessage { transforms: vec![TransformStamped::default(); 2] };
        let bytes = msg.encode();
        for cut in [0, 3, 4, 7, 8, 20, bytes.len() - 1] {
            assert!(read(&bytes[..cut]).is_err(), "cut at {cut}");
            assert!(TfMessage::decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        assert!(matches!(read(&[0, 7, 0, 0, 0]), Err(CdrError::Encapsulation { kind: 7 })));
        let mut huge = bytes.clone();
        huge[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(read(&huge), Err(CdrError::Malformed { .. })));
        let mut bad_utf8 = bytes;
        // The first name is 1 byte (its NUL) at body offset 12; make it a 2-byte non-UTF-8.
        bad_utf8[4 + 12..4 + 16].copy_from_slice(&2u32.to_le_bytes());
        bad_utf8[4 + 16] = 0xff;
        assert!(read(&bad_utf8).is_err());
    }
}
