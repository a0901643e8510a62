//! Many messages in one datagram: what the owner tells the gateway in one pass of its loop
//! (acknowledgements, the change notice, how far it caught up, answers, stream samples) goes
//! out in one `sendmsg` and is read with one `recv`, not one of each per message.
//!
//! A bundle is the messages one after another, each a `u32` length (little-endian) and that
//! many bytes, at most [`MAX_MESSAGE`] in all. Pure: tested without processes.

use super::channel::MAX_MESSAGE;

/// The bytes a message of `len` bytes takes in a bundle.
pub fn framed_len(len: usize) -> usize {
    4 + len
}

/// Appends one message made of `parts` to `bundle`.
pub fn push(bundle: &mut Vec<u8>, parts: &[&[u8]]) {
    let len: usize = parts.iter().map(|p| p.len()).sum();
    bundle.extend_from_slice(&(len as u32).to_le_bytes());
    for part in parts {
        bundle.extend_from_slice(part);
    }
}

/// Whether a message of `len` bytes still fits into `bundle`.
pub fn fits(bundle: &[u8], len: usize) -> bool {
    bundle.len() + framed_len(len) <= MAX_MESSAGE
}

/// The messages of `bundle`, in order; `Err` (after the whole ones) where a length does
/// not fit what is left.
pub fn split(bundle: &[u8]) -> impl Iterator<Item = Result<&[u8], usize>> {
    let mut rest = bundle;
    std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        let len = rest.get(..4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
        match len.filter(|len| rest.len() - 4 >= *len) {
            Some(len) => {
                let (message, after) = rest[4..].split_at(len);
                rest = after;
                Some(Ok(message))
            }
            None => {
                let left = rest.len();
                rest = &[];
                Some(Err(left))
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_come_out_as_they_went_in() {
        let mut bundle = Vec::new();
        push(&mut bundle, &[b"he", b"llo"]);
        push(&mut bundle, &[]);
        push(&mut bundle, &[b"!"]);
        assert_eq!(bundle.len(), framed_len(5) + framed_len(0) + framed_len(1));
        let messages: Vec<_> = split(&bundle).collect();
        assert_eq!(messages, vec![Ok(&b"hello"[..]), Ok(&b""[..]), Ok(&b"!"[..])]);
    }

    #[test]
    fn a_cut_bundle_gives_its_whole_messages_then_an_error() {
        let mut bundle = Vec::new();
        push(&mut bundle, &[b"one"]);
        push(&mut bundle, &[b"two"]);
        bundle.truncate(bundle.len() - 1);
        let messages: Vec<_> = split(&bundle).collect();
        assert_eq!(messages, vec![Ok(&b"one"[..]), Err(6)]);
        assert_eq!(split(&[1, 0]).collect::<Vec<_>>(), vec![Err(2)]);
    }

    #[test]
    fn a_bundle_holds_at_most_one_channel_message() {
        let mut bundle = Vec::new();
        assert!(fits(&bundle, MAX_MESSAGE - 4));
        assert!(!fits(&bundle, MAX_MESSAGE - 3));
        push(&mut bundle, &[&[0; 16]]);
        assert!(fits(&bundle, MAX_MESSAGE - 24));
        assert!(!fits(&bundle, MAX_MESSAGE - 23));
    }
}
