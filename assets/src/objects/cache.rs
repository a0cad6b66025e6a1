//! A content-addressed on-disk cache with atomic writes and checksummed entries, plus the small
//! binary encoding of meshes and hulls stored in it.
//!
//! Entry layout: magic `INHCACH2`, namespace length (u32 LE), namespace, the 32-byte key,
//! payload length (u64 LE), payload, then the SHA-256 of everything before it. The key and
//! namespace are inside the checksummed bytes, so an entry is bound to its key: a truncated,
//! altered or foreign file, or another key's entry swapped in (or one forged from it), fails
//! the check and is treated as a miss (logged, counted by [`DiskCache::rejected`], then
//! rebuilt and overwritten), never trusted.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use glam::DVec3;
use inhand_core::geometry::TriMesh;
use inhand_core::scene::ConvexMesh;
use sha2::{Digest, Sha256};

const MAGIC: &[u8; 8] = b"INHCACH2";

/// A cache directory; entries live in `<dir>/<namespace>/<hex key>.bin`.
#[derive(Clone, Debug)]
pub struct DiskCache {
    dir: PathBuf,
    rejected: std::sync::Arc<AtomicU64>,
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
        Ok(Self {
            dir,
            rejected: Default::default(),
        })
    }

    /// Entries this cache (and its clones) found corrupt or bound to another key and
    /// treated as misses.
    pub fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }

    /// The cache's root directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Path of the entry for `key` in `namespace`.
    pub fn entry_path(&self, namespace: &str, key: &[u8; 32]) -> PathBuf {
        self.dir.join(namespace).join(format!("{}.bin", hex(key)))
    }

    /// The payload stored under `key`, or `None` when absent, corrupt or another key's.
    pub fn get(&self, namespace: &str, key: &[u8; 32]) -> Option<Vec<u8>> {
        let path = self.entry_path(namespace, key);
        let bytes = std::fs::read(&path).ok()?;
        match unwrap_entry(&bytes, namespace, key) {
            Ok(payload) => Some(payload.to_vec()),
            Err(why) => {
                self.rejected.fetch_add(1, Ordering::Relaxed);
                log::warn!("cache entry {} {why}; rebuilding it", path.display());
                None
            }
        }
    }

    /// Stores `payload` atomically (unique temporary file, fsync, then rename).
    pub fn put(&self, namespace: &str, key: &[u8; 32], payload: &[u8]) -> std::io::Result<()> {
        let path = self.entry_path(namespace, key);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        let mut bytes = header(namespace, key, payload.len());
        bytes.extend_from_slice(payload);
        let sum = Sha256::digest(&bytes);
        bytes.extend_from_slice(&sum);
        inhand_core::atomic_file::write(&path, &bytes)
    }
}

/// Everything of an entry before its payload.
fn header(namespace: &str, key: &[u8; 32], payload_len: usize) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(payload_len + namespace.len() + 84);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(namespace.len() as u32).to_le_bytes());
    bytes.extend_from_slice(namespace.as_bytes());
    bytes.extend_from_slice(key);
    bytes.extend_from_slice(&(payload_len as u64).to_le_bytes());
    bytes
}

/// The payload of an entry written by [`DiskCache::put`] for exactly this namespace and key.
fn unwrap_entry<'a>(
    bytes: &'a [u8],
    namespace: &str,
    key: &[u8; 32],
) -> Result<&'a [u8], &'static str> {
    const CORRUPT: &str = "is corrupt (truncated, altered or of another format)";
    // Magic, namespace length and namespace, key.
    let len_at = 12 + namespace.len() + 32;
    if bytes.len() < len_at + 8 + 32 || &bytes[..8] != MAGIC {
        return Err(CORRUPT);
    }
    let len = u64::from_le_bytes(bytes[len_at..len_at + 8].try_into().map_err(|_| CORRUPT)?);
    let end = usize::try_from(len)
        .ok()
        .and_then(|l| (len_at + 8).checked_add(l))
        .ok_or(CORRUPT)?;
    if bytes.len() != end + 32 {
        return Err(CORRUPT);
    }
    if Sha256::digest(&bytes[..end]).as_slice() != &bytes[end..] {
        return Err(CORRUPT);
    }
    if bytes[..len_at + 8] != header(namespace, key, end - len_at - 8)[..] {
        return Err("holds the entry of another key (swapped or forged)");
    }
    Ok(&bytes[len_at + 8..end])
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
        assert_eq!(cache.rejected(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_entry_is_bound_to_its_key_and_namespace() {
        let dir = std::env::temp_dir().join(format!("inhand-cache-bind-{}", std::process::id()));
        let cache = DiskCache::new(&dir).unwrap();
        let (a, b) = ([1u8; 32], [2u8; 32]);
        cache.put("t", &a, b"object a").unwrap();
        cache.put("t", &b, b"object b").unwrap();
        // Swapped: b's file under a's name, checksum intact.
        std::fs::copy(cache.entry_path("t", &b), cache.entry_path("t", &a)).unwrap();
        assert!(cache.get("t", &a).is_none());
        assert_eq!(cache.rejected(), 1);
        // Forged: a's key in the name, b's key inside, a valid checksum over the new payload.
        let mut forged = header("t", &b, 6);
        forged.extend_from_slice(b"forged");
        let sum = Sha256::digest(&forged);
        forged.extend_from_slice(&sum);
        std::fs::write(cache.entry_path("t", &a), &forged).unwrap();
        assert!(cache.get("t", &a).is_none());
        // Another namespace's entry of the same key.
        cache.put("u", &b, b"u").unwrap();
        std::fs::copy(cache.entry_path("u", &b), cache.entry_path("t", &b)).unwrap();
        assert!(cache.get("t", &b).is_none());
        assert_eq!(cache.rejected(), 3);
        // Rebuilt: a fresh put is read back.
        cache.put("t", &a, b"object a").unwrap();
        assert_eq!(cache.get("t", &a).as_deref(), Some(&b"object a"[..]));
        assert_eq!(cache.get("u", &b).as_deref(), Some(&b"u"[..]));
        let left: Vec<_> = std::fs::read_dir(dir.join("t")).unwrap().collect();
        assert_eq!(left.len(), 2, "no temporary file is left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
