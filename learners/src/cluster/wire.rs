//! The byte format of cluster messages: a JSON header for the small fields, then the large
//! `f32` arrays as raw little-endian blobs (exact, and about 10× faster to move than their JSON).
//!
//! Layout: `b"INHC"`, format version (`u32`), header length (`u32`), the header's JSON bytes,
//! blob count (`u32`), then per blob its length in floats (`u64`) and its floats. All integers
//! little-endian.

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::error::{LearnError, Result};

const MAGIC: &[u8; 4] = b"INHC";
/// Version of the byte layout (not of the messages: those carry the package version).
const FORMAT: u32 = 1;

/// Encodes `header` and `blobs` into one message.
pub fn encode<H: Serialize>(header: &H, blobs: &[&[f32]]) -> Result<Vec<u8>> {
    let json = serde_json::to_vec(header).map_err(|e| LearnError::Cluster(e.to_string()))?;
    let floats: usize = blobs.iter().map(|b| b.len()).sum();
    let mut out = Vec::with_capacity(16 + json.len() + blobs.len() * 8 + floats * 4);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(&len_u32(json.len())?.to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&len_u32(blobs.len())?.to_le_bytes());
    for blob in blobs {
        out.extend_from_slice(&(blob.len() as u64).to_le_bytes());
        for v in *blob {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// Decodes a message of [`encode`]: its header and blobs. A truncated, foreign or oversized
/// message is an error naming what is wrong.
pub fn decode<H: DeserializeOwned>(bytes: &[u8]) -> Result<(H, Vec<Vec<f32>>)> {
    let mut reader = Reader { bytes, at: 0 };
    if reader.take(4)? != MAGIC {
        return Err(bad("not an inhand cluster message (wrong magic bytes)"));
    }
    let format = reader.u32()?;
    if format != FORMAT {
        return Err(bad(&format!(
            "message format {format}, this build reads {FORMAT}: every node must run the same inhand version"
        )));
    }
    let header_len = reader.u32()? as usize;
    let header = serde_json::from_slice(reader.take(header_len)?)
        .map_err(|e| bad(&format!("header: {e}")))?;
    let count = reader.u32()? as usize;
    let mut blobs = Vec::with_capacity(count.min(64));
    for _ in 0..count {
        let floats = usize::try_from(reader.u64()?).map_err(|_| bad("blob too large"))?;
        let raw = reader.take(floats.checked_mul(4).ok_or_else(|| bad("blob too large"))?)?;
        blobs.push(
            raw.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        );
    }
    if reader.at != bytes.len() {
        return Err(bad("trailing bytes after the last blob"));
    }
    Ok((header, blobs))
}

fn len_u32(n: usize) -> Result<u32> {
    u32::try_from(n).map_err(|_| LearnError::Cluster(format!("a message part of {n} items")))
}

fn bad(what: &str) -> LearnError {
    LearnError::Cluster(format!("malformed message: {what}"))
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&end| end <= self.bytes.len())
            .ok_or_else(|| bad("truncated"))?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }

    fn u32(&mut self) -> Result<u32> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&mut self) -> Result<u64> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_exactly_and_refuses_damaged_messages() {
        let header = serde_json::json!({"update": 3, "name": "w0"});
        let a = [1.5f32, f32::MIN_POSITIVE, -0.0, 1e-45];
        let b: [f32; 0] = [];
        let bytes = encode(&header, &[&a, &b]).unwrap();
        let (h, blobs): (serde_json::Value, _) = decode(&bytes).unwrap();
        assert_eq!(h, header);
        assert_eq!(blobs.len(), 2);
        assert_eq!(
            blobs[0].iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            a.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert!(blobs[1].is_empty());
        for cut in [0, 3, 10, bytes.len() - 1] {
            assert!(
                decode::<serde_json::Value>(&bytes[..cut]).is_err(),
                "cut {cut}"
            );
        }
        let mut extra = bytes.clone();
        extra.push(0);
        assert!(decode::<serde_json::Value>(&extra).is_err());
        let mut foreign = bytes;
        foreign[0] = b'X';
        let err = decode::<serde_json::Value>(&foreign)
            .unwrap_err()
            .to_string();
        assert!(err.contains("magic"), "{err}");
    }
}
