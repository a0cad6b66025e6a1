//! A content-addressed on-disk cache with atomic writes and checksummed entries, plus the small
//! binary encoding of meshes and hulls stored in it.
//!
//! Entry layout: magic `INHCACH1`, payload length (u64 LE), payload, SHA-256 of the payload.
//! A truncated, altered or foreign file fails the check and is treated as a miss (and then
//! overwritten), never trusted.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use glam::DVec3;
use inhand_core::geometry::TriMesh;
use inhand_core::scene::ConvexMesh;
use sha2::{Digest, Sha256};

const MAGIC: &[u8; 8] = b"INHCACH1";

/// A cache directory; entries live in `<dir>/<namespace>/<hex key>.bin`.
#[derive(Clone, Debug)]
pub struct DiskCache {
    dir: PathBuf,
}

/// Hex form of a 32-byte key.
pub fn hex(key: &[u8; 32]) -> String {
    key.iter().map(|b| format!("{b:02x}")).collect()
}

impl DiskCache {
    /// Uses (and creates) `dir`.
    pub fn new(dir: impl Into<PathBuf>) -> std::io::Result<Self> {
        let dir = dir.into();
        std::fs::create_dir_all(&dir)?;
        Ok(Self { dir })
    }

    /// The cache's root directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Path of the entry for `key` in `namespace`.
    pub fn entry_path(&self, namespace: &str, key: &[u8; 32]) -> PathBuf {
        self.dir.join(namespace).join(format!("{}.bin", hex(key)))
    }

    /// The payload stored under `key`, or `None` when absent or corrupt.
    pub fn get(&self, namespace: &str, key: &[u8; 32]) -> Option<Vec<u8>> {
        let path = self.entry_path(namespace, key);
        let bytes = std::fs::read(&path).ok()?;
        let payload = unwrap_entry(&bytes);
        if payload.is_none() {
            log::warn!("cache entry {} is corrupt; recomputing", path.display());
        }
        payload.map(<[u8]>::to_vec)
    }

    /// Stores `payload` atomically (unique temporary file, then rename).
    pub fn put(&self, namespace: &str, key: &[u8; 32], payload: &[u8]) -> std::io::Result<()> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let path = self.entry_path(namespace, key);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        let tmp = path.with_extension(format!(
            "tmp.{}.{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let mut bytes = Vec::with_capacity(payload.len() + 48);
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(payload);
        bytes.extend_from_slice(&Sha256::digest(payload));
        std::fs::write(&tmp, &bytes)?;
        std::fs::rename(&tmp, &path).inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
    }
}

fn unwrap_entry(bytes: &[u8]) -> Option<&[u8]> {
    if bytes.len() < 48 || &bytes[..8] != MAGIC {
        return None;
    }
    let len = u64::from_le_bytes(bytes[8..16].try_into().ok()?) as usize;
    if bytes.len() != 16usize.checked_add(len)?.checked_add(32)? {
        return None;
    }
    let payload = &bytes[16..16 + len];
    (Sha256::digest(payload).as_slice() == &bytes[16 + len..]).then_some(payload)
}

/// Little-endian writer for cache payloads.
#[derive(Default)]
pub struct Encoder(pub Vec<u8>);

impl Encoder {
    /// Appends a `u32`, 4 bytes.
    pub fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    /// Appends an `f64`, 8 bytes.
    pub fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    /// Appends a string: its byte length (`u32`), then its UTF-8 bytes.
    pub fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
    /// Appends a mesh: vertex count, the vertices (3 × `f64` each, m), triangle count, the
    /// triangles (3 × `u32` each).
    pub fn mesh(&mut self, vertices: &[DVec3], triangles: &[[u32; 3]]) {
        self.u32(vertices.len() as u32);
        for v in vertices {
            for x in v.to_array() {
                self.f64(x);
            }
        }
        self.u32(triangles.len() as u32);
        for t in triangles {
            for &i in t {
                self.u32(i);
            }
        }
    }
    /// Appends a hull count, then each hull as [`Encoder::mesh`].
    pub fn hulls(&mut self, hulls: &[ConvexMesh]) {
        self.u32(hulls.len() as u32);
        for h in hulls {
            self.mesh(&h.vertices_m, &h.triangles);
        }
    }
}

/// Reader matching [`Encoder`]; every method returns `None` past the end.
pub struct Decoder<'a> {
    bytes: &'a [u8],
}

impl<'a> Decoder<'a> {
    /// A reader at the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes }
    }
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if self.bytes.len() < n {
            return None;
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Some(head)
    }
    /// Reads a `u32`.
    pub fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    /// Reads an `f64`.
    pub fn f64(&mut self) -> Option<f64> {
        Some(f64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    /// Reads a string written by [`Encoder::str`].
    pub fn str(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        String::from_utf8(self.take(n)?.to_vec()).ok()
    }
    /// Reads a mesh written by [`Encoder::mesh`]; `None` also when a triangle names a missing
    /// vertex.
    pub fn mesh(&mut self) -> Option<TriMesh> {
        let nv = self.u32()? as usize;
        if nv.checked_mul(24)? > self.bytes.len() {
            return None;
        }
        let mut vertices_m = Vec::with_capacity(nv);
        for _ in 0..nv {
            vertices_m.push(DVec3::new(self.f64()?, self.f64()?, self.f64()?));
        }
        let nt = self.u32()? as usize;
        if nt.checked_mul(12)? > self.bytes.len() {
            return None;
        }
        let mut triangles = Vec::with_capacity(nt);
        for _ in 0..nt {
            let t = [self.u32()?, self.u32()?, self.u32()?];
            if t.iter().any(|&i| i as usize >= nv) {
                return None;
            }
            triangles.push(t);
        }
        Some(TriMesh::new(vertices_m, triangles))
    }
    /// Reads hulls written by [`Encoder::hulls`].
    pub fn hulls(&mut self) -> Option<Vec<ConvexMesh>> {
        let n = self.u32()? as usize;
        (0..n)
            .map(|_| {
                self.mesh().map(|m| ConvexMesh {
                    vertices_m: m.vertices_m,
                    triangles: m.triangles,
                })
            })
            .collect()
    }
    /// Whether every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_corruption_is_a_miss() {
        let dir = std::env::temp_dir().join(format!("inhand-cache-test-{}", std::process::id()));
        let cache = DiskCache::new(&dir).unwrap();
        let key = [7u8; 32];
        assert!(cache.get("t", &key).is_none());
        cache.put("t", &key, b"hello").unwrap();
        assert_eq!(cache.get("t", &key).as_deref(), Some(&b"hello"[..]));
        // Flip one payload byte: the checksum no longer matches.
        let path = cache.entry_path("t", &key);
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[17] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        assert!(cache.get("t", &key).is_none());
        std::fs::write(&path, b"short").unwrap();
        assert!(cache.get("t", &key).is_none());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
