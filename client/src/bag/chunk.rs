//! A chunk's records, decompressed whole into one buffer the reader keeps from chunk to chunk
//! (zstd, lz4 or none, the uncompressed CRC checked when the writer set one), then framed one
//! by one in place: each record is parsed by the `mcap` crate from the buffer, borrowed (the
//! crate's own `ChunkReader` decompresses as a stream and copies every record out).

use std::io::Read as _;

use mcap::records::ChunkHeader;

/// The largest chunk read (uncompressed); a larger one is skipped as broken rather than
/// allocated.
const MAX_CHUNK: u64 = 1 << 30;

/// Decompresses a chunk's `compressed` records into `out` (emptied first); why not, if not.
pub(crate) fn decompress(
    header: &ChunkHeader,
    compressed: &[u8],
    out: &mut Vec<u8>,
    zstd: &mut Option<zstd::bulk::Decompressor<'static>>,
) -> Result<(), String> {
    out.clear();
    let size = header.uncompressed_size;
    if size > MAX_CHUNK {
        return Err(format!("it claims {size} bytes uncompressed, more than the {MAX_CHUNK} read"));
    }
    out.reserve(size as usize);
    match header.compression.as_str() {
        "" => out.extend_from_slice(compressed),
        "zstd" => {
            if zstd.is_none() {
                *zstd = Some(zstd::bulk::Decompressor::new().map_err(|e| format!("zstd: {e}"))?);
            }
            let decoder = zstd.as_mut().expect("made above");
            decoder.decompress_to_buffer(compressed, out).map_err(|e| format!("zstd: {e}"))?;
        }
        "lz4" => {
            let mut decoder = lz4::Decoder::new(compressed).map_err(|e| format!("lz4: {e}"))?;
            decoder.read_to_end(out).map_err(|e| format!("lz4: {e}"))?;
        }
        other => return Err(format!("unknown compression {other:?} (zstd, lz4 and none are read)")),
    }
    if out.len() as u64 != size {
        return Err(format!("{} bytes uncompressed, its header says {size}", out.len()));
    }
    let crc = header.uncompressed_crc;
    if crc != 0 && crc32fast::hash(out) != crc {
        return Err(format!("its records do not match their CRC ({crc:#010x})"));
    }
    Ok(())
}

/// A record framed in a chunk: its opcode, its body, and where the next record begins.
pub(crate) type Framed<'a> = (u8, &'a [u8], usize);

/// The record at `at` of a chunk's records; `None` at the end.
pub(crate) fn record_at(records: &[u8], at: usize) -> Option<Result<Framed<'_>, String>> {
    if at >= records.len() {
        return None;
    }
    let Some(head) = records.get(at..at + 9) else {
        return Some(Err(format!("{} bytes left at its end, a record header needs 9", records.len() - at)));
    };
    let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
    let start = at + 9;
    match usize::try_from(len).ok().and_then(|len| records.get(start..start.checked_add(len)?)) {
        Some(body) => Some(Ok((head[0], body, start + body.len()))),
        None => Some(Err(format!("a record of {len} bytes but {} left", records.len() - start))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(compression: &str, uncompressed: &[u8]) -> ChunkHeader {
        ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: uncompressed.len() as u64,
            uncompressed_crc: crc32fast::hash(uncompressed),
            compression: compression.to_owned(),
            compressed_size: 0,
        }
    }

    #[test]
    fn each_compression_gives_back_the_records_and_a_bad_crc_is_refused() {
        // Two records: opcode 0x05 with a 3-byte body, opcode 0x06 with an empty body.
        let records = [&[5u8][..], &3u64.to_le_bytes(), b"abc", &[6], &0u64.to_le_bytes()].concat();
        let zstd_bytes = zstd::bulk::compress(&records, 3).unwrap();
        let mut lz4_bytes = Vec::new();
        let mut encoder = lz4::EncoderBuilder::new().build(&mut lz4_bytes).unwrap();
        std::io::Write::write_all(&mut encoder, &records).unwrap();
        encoder.finish().1.unwrap();
        let (mut out, mut zstd) = (Vec::new(), None);
        for (name, compressed) in [("", &records), ("zstd", &zstd_bytes), ("lz4", &lz4_bytes)] {
            decompress(&header(name, &records), compressed, &mut out, &mut zstd).unwrap();
            assert_eq!(out, records, "{name:?}");
        }
        let (a, b) = (record_at(&out, 0).unwrap().unwrap(), record_at(&out, 12).unwrap().unwrap());
        assert_eq!(((a.0, a.1, a.2), (b.0, b.1.len(), b.2)), ((5, &b"abc"[..], 12), (6, 0, 21)));
        assert!(record_at(&out, 21).is_none());
        assert!(record_at(&out[..20], 12).unwrap().is_err(), "a cut header");
        assert!(record_at(&out[..11], 0).unwrap().is_err(), "a cut body");

        let mut wrong = header("zstd", &records);
        wrong.uncompressed_crc ^= 1;
        assert!(decompress(&wrong, &zstd_bytes, &mut out, &mut zstd).unwrap_err().contains("CRC"));
        let err = decompress(&header("brotli", &records), &records, &mut out, &mut zstd).unwrap_err();
        assert!(err.contains("\"brotli\""), "{err}");
        let huge = ChunkHeader { uncompressed_size: u64::MAX, ..header("zstd", &records) };
        assert!(decompress(&huge, &zstd_bytes, &mut out, &mut zstd).is_err());
    }
}
