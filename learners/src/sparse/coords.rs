//! Batched voxel coordinates `(sample, x, y, z)` with a hash index.
//!
//! Coordinates are integers in voxel units; a voxel `(x, y, z)` covers the cube
//! `[x·s, (x+1)·s) × …` for a voxel size `s` in metres. The sample index keeps the voxel clouds
//! of one batch apart: neighbours are only ever looked up within the same sample.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use super::{Result, SparseError};

/// Smallest representable x/y/z coordinate (voxels): the clouds' bound, one rule for both.
pub const COORD_MIN: i32 = -inhand_core::geometry::cloud::MAX_VOXEL_COORD - 1;
/// Largest representable x/y/z coordinate (voxels).
pub const COORD_MAX: i32 = inhand_core::geometry::cloud::MAX_VOXEL_COORD;
/// Largest representable sample index.
pub const SAMPLE_MAX: i32 = u16::MAX as i32;

/// Multiply-xorshift hasher for the packed 64-bit voxel keys (SipHash is 3× slower here).
#[derive(Default)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b) ^ self.0.rotate_left(8));
        }
    }
    fn write_u64(&mut self, k: u64) {
        let x = (k ^ (k >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        self.0 = x ^ (x >> 32);
    }
}

pub(crate) type KeyMap = HashMap<u64, u32, BuildHasherDefault<KeyHasher>>;

/// Packs `(sample, x, y, z)` into 64 bits, or `None` when out of range.
pub(crate) fn pack(c: [i64; 4]) -> Option<u64> {
    let [b, x, y, z] = c;
    let in_xyz = |v: i64| (i64::from(COORD_MIN)..=i64::from(COORD_MAX)).contains(&v);
    if !(0..=i64::from(SAMPLE_MAX)).contains(&b) || !in_xyz(x) || !in_xyz(y) || !in_xyz(z) {
        return None;
    }
    let u = |v: i64| (v - i64::from(COORD_MIN)) as u64;
    Some(((b as u64) << 48) | (u(x) << 32) | (u(y) << 16) | u(z))
}

/// A set of active voxels, row `i` of a feature matrix belonging to voxel `coords()[i]`.
#[derive(Clone, Debug)]
pub struct Coords {
    coords: Vec<[i32; 4]>,
    index: KeyMap,
    n_samples: usize,
}

impl Coords {
    /// Indexes `(sample, x, y, z)` voxel coordinates (in voxels; sample in `0..=65535`, x/y/z in
    /// `COORD_MIN..=COORD_MAX`). Errors on out-of-range or duplicate coordinates.
    pub fn new(coords: Vec<[i32; 4]>) -> Result<Self> {
        let mut index = KeyMap::with_capacity_and_hasher(coords.len(), Default::default());
        let mut n_samples = 0;
        for (i, c) in coords.iter().enumerate() {
            let wide = c.map(i64::from);
            let key = pack(wide).ok_or(SparseError::OutOfRange {
                index: i,
                coord: wide,
            })?;
            if index.insert(key, i as u32).is_some() {
                return Err(SparseError::Duplicate {
                    index: i,
                    coord: *c,
                });
            }
            n_samples = n_samples.max(c[0] as usize + 1);
        }
        Ok(Self {
            coords,
            index,
            n_samples,
        })
    }

    /// As [`Coords::new`] for a batch of `n_samples` samples, some of which may have no voxel
    /// (trailing empty samples still count, so per-sample pooling keeps one row per sample).
    /// Errors on a sample index `≥ n_samples`.
    pub fn with_samples(coords: Vec<[i32; 4]>, n_samples: usize) -> Result<Self> {
        if let Some(i) = coords.iter().position(|c| c[0] as usize >= n_samples) {
            return Err(SparseError::Invalid(format!(
                "voxel {i}: sample {} outside a batch of {n_samples}",
                coords[i][0]
            )));
        }
        let mut indexed = Self::new(coords)?;
        indexed.n_samples = n_samples;
        Ok(indexed)
    }

    /// Voxelizes point clouds, one per sample (points in metres, `voxel_m` the voxel edge in
    /// metres): each occupied voxel appears once, in order of its first point. Errors on a
    /// non-positive or non-finite voxel size and on points outside the representable range.
    pub fn from_points(samples: &[&[[f32; 3]]], voxel_m: f32) -> Result<Self> {
        if !(voxel_m.is_finite() && voxel_m > 0.0) {
            return Err(SparseError::Invalid(format!("voxel size {voxel_m} m")));
        }
        let mut index = KeyMap::default();
        let mut coords = Vec::new();
        for (b, points) in samples.iter().enumerate() {
            for p in points.iter() {
                let v = p.map(|q| (q / voxel_m).floor());
                let wide = [b as i64, v[0] as i64, v[1] as i64, v[2] as i64];
                let key = match pack(wide) {
                    Some(k) if v.iter().all(|q| q.is_finite()) => k,
                    _ => {
                        return Err(SparseError::OutOfRange {
                            index: coords.len(),
                            coord: wide,
                        })
                    }
                };
                if let std::collections::hash_map::Entry::Vacant(e) = index.entry(key) {
                    e.insert(coords.len() as u32);
                    coords.push(wide.map(|q| q as i32));
                }
            }
        }
        Ok(Self {
            coords,
            index,
            n_samples: samples.len(),
        })
    }

    /// Number of active voxels.
    pub fn len(&self) -> usize {
        self.coords.len()
    }

    /// Whether no voxel is active.
    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }

    /// Number of samples: one more than the largest sample index (or the number of clouds
    /// given to [`Coords::from_points`], empty ones included).
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    /// The `(sample, x, y, z)` coordinates, in row order.
    pub fn coords(&self) -> &[[i32; 4]] {
        &self.coords
    }

    /// Row of the voxel with a packed key ([`pack`]), if active.
    pub(crate) fn find_key(&self, key: u64) -> Option<usize> {
        self.index.get(&key).map(|&i| i as usize)
    }

    /// Row of voxel `(sample, x, y, z)`, if active (out-of-range coordinates are never active).
    pub fn find(&self, c: [i64; 4]) -> Option<usize> {
        pack(c).and_then(|k| self.index.get(&k).map(|&i| i as usize))
    }

    /// Rows of each sample as CSR: rows of sample `b` are `rows[ptr[b]..ptr[b + 1]]`, ascending.
    pub(crate) fn sample_rows(&self) -> (Vec<usize>, Vec<u32>) {
        let mut ptr = vec![0usize; self.n_samples + 1];
        for c in &self.coords {
            ptr[c[0] as usize + 1] += 1;
        }
        for b in 0..self.n_samples {
            ptr[b + 1] += ptr[b];
        }
        let mut fill = ptr.clone();
        let mut rows = vec![0u32; self.coords.len()];
        for (i, c) in self.coords.iter().enumerate() {
            let b = c[0] as usize;
            rows[fill[b]] = i as u32;
            fill[b] += 1;
        }
        (ptr, rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_finds_rows_and_rejects_bad_input() {
        let c = Coords::new(vec![[0, 1, 2, 3], [1, 1, 2, 3], [0, -5, 0, 32767]]).unwrap();
        assert_eq!(c.find([0, 1, 2, 3]), Some(0));
        assert_eq!(c.find([1, 1, 2, 3]), Some(1));
        assert_eq!(c.find([0, -5, 0, 32767]), Some(2));
        assert_eq!(c.find([0, -5, 0, 32768]), None);
        assert_eq!(c.n_samples(), 2);
        assert!(matches!(
            Coords::new(vec![[0, 0, 0, 40000]]),
            Err(SparseError::OutOfRange { .. })
        ));
        assert!(matches!(
            Coords::new(vec![[-1, 0, 0, 0]]),
            Err(SparseError::OutOfRange { .. })
        ));
        assert!(matches!(
            Coords::new(vec![[0, 0, 0, 0], [0, 0, 0, 0]]),
            Err(SparseError::Duplicate { index: 1, .. })
        ));
        // Trailing empty samples count when the batch size is given.
        let batch = Coords::with_samples(vec![[0, 1, 2, 3], [1, 1, 2, 3]], 4).unwrap();
        assert_eq!(batch.n_samples(), 4);
        assert!(Coords::with_samples(vec![[4, 0, 0, 0]], 4).is_err());
    }

    #[test]
    fn voxelization_deduplicates_per_sample() {
        let a = [
            [0.001f32, 0.001, 0.001],
            [0.002, 0.002, 0.002],
            [-0.001, 0.0, 0.0],
        ];
        let c = Coords::from_points(&[&a, &a[..1], &[]], 0.003).unwrap();
        assert_eq!(c.coords(), &[[0, 0, 0, 0], [0, -1, 0, 0], [1, 0, 0, 0]]);
        assert_eq!(c.n_samples(), 3);
        assert!(Coords::from_points(&[&a], 0.0).is_err());
        assert!(Coords::from_points(&[&[[f32::NAN, 0.0, 0.0]]], 0.1).is_err());
    }
}
