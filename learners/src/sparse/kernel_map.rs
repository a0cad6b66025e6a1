//! Kernel maps: for each kernel offset `k`, the pairs (input row, output row) with
//! `input = output·stride + δ_k`, so that `out[o] = Σ_k Σ_(i,o) x[i] · W_k`.
//!
//! Pairs are stored twice, tiled by destination rows (fixed tiles of [`TILE_ROWS`] rows, within
//! a tile grouped by offset): once by output row (forward), once by input row (input gradient).
//! A tile owns its destination rows, so tiles run in parallel without atomics, and each
//! destination row is summed in offset order whatever the thread count.

use std::sync::Arc;

use rayon::prelude::*;

use super::coords::{Coords, KeyMap};
use super::{Result, SparseError};

/// Destination rows per tile (fixed, so results do not depend on the thread count).
pub const TILE_ROWS: usize = 512;

/// Pairs grouped by destination tile, then by offset: tile `t`, offset `k` owns
/// `src[ptr[t·K + k]..ptr[t·K + k + 1]]` (and the same range of `dst`), destinations ascending.
#[derive(Clone, Debug)]
pub(crate) struct Tiling {
    pub n_dst: usize,
    pub ptr: Vec<usize>,
    pub src: Vec<u32>,
    pub dst: Vec<u32>,
}

impl Tiling {
    pub fn n_tiles(&self) -> usize {
        self.n_dst.div_ceil(TILE_ROWS)
    }

    /// Builds the tiling from `(k, src, dst)` triples; each `(k, dst)` appears at most once.
    /// Two stable counting sorts (by destination, then by bucket `tile(dst) · K + k`) give
    /// the order of a sort by `(bucket, dst)` in O(pairs).
    fn from_pairs(pairs: &[(u32, u32, u32)], volume: usize, n_dst: usize) -> Self {
        let by_dst = stable_counting_order(pairs.len(), n_dst, |p| pairs[p].2 as usize);
        let bucket = |&(k, _, d): &(u32, u32, u32)| (d as usize / TILE_ROWS) * volume + k as usize;
        let n_buckets = n_dst.div_ceil(TILE_ROWS) * volume;
        let mut ptr = vec![0usize; n_buckets + 1];
        for p in pairs {
            ptr[bucket(p) + 1] += 1;
        }
        for b in 0..n_buckets {
            ptr[b + 1] += ptr[b];
        }
        let mut next = ptr.clone();
        let (mut src, mut dst) = (vec![0u32; pairs.len()], vec![0u32; pairs.len()]);
        for &p in &by_dst {
            let pair = &pairs[p];
            let slot = &mut next[bucket(pair)];
            src[*slot] = pair.1;
            dst[*slot] = pair.2;
            *slot += 1;
        }
        Self {
            n_dst,
            ptr,
            src,
            dst,
        }
    }
}

/// The indices `0..n` ordered by `key(i) < n_keys`, ties in index order.
fn stable_counting_order(n: usize, n_keys: usize, key: impl Fn(usize) -> usize) -> Vec<usize> {
    let mut start = vec![0usize; n_keys + 1];
    for i in 0..n {
        start[key(i) + 1] += 1;
    }
    for k in 0..n_keys {
        start[k + 1] += start[k];
    }
    let mut order = vec![0usize; n];
    for i in 0..n {
        let slot = &mut start[key(i)];
        order[*slot] = i;
        *slot += 1;
    }
    order
}

/// What a kernel map convolves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapKind {
    /// Outputs at the input sites, odd `size³` kernel centred on them.
    Submanifold {
        /// Kernel edge, voxels (odd).
        size: usize,
    },
    /// 2×2×2 kernel, stride 2: output voxel `o` covers inputs `2·o + {0,1}³`.
    Downsample,
}

/// Input→output index pairs of one sparse convolution, per kernel offset.
#[derive(Clone, Debug)]
pub struct KernelMap {
    kind: MapKind,
    offsets: Vec<[i32; 3]>,
    n_in: usize,
    n_out: usize,
    pub(crate) by_out: Tiling,
    pub(crate) by_in: Tiling,
}

impl KernelMap {
    /// Submanifold map of an odd `size³` kernel (offsets `δ ∈ {−size/2..=size/2}³`, x slowest):
    /// outputs are the input voxels themselves, and only active neighbours in the same sample
    /// contribute. Errors on an even or zero size, or a size above 7.
    pub fn submanifold(coords: &Coords, size: usize) -> Result<Self> {
        if size & 1 == 0 || size > 7 {
            return Err(SparseError::Invalid(format!(
                "submanifold kernel size {size} (odd, 1..=7)"
            )));
        }
        let h = (size / 2) as i32;
        let r = -h..=h;
        let offsets: Vec<[i32; 3]> = r
            .clone()
            .flat_map(|x| {
                r.clone()
                    .flat_map(move |y| (-h..=h).map(move |z| [x, y, z]))
            })
            .collect();
        let c = coords.coords();
        // Away from the coordinate limits a neighbour's packed key is the voxel's key plus the
        // packed offset, so the 27 lookups skip the range checks of `pack`.
        let packed: Vec<i64> = offsets
            .iter()
            .map(|d| (i64::from(d[0]) << 32) + (i64::from(d[1]) << 16) + i64::from(d[2]))
            .collect();
        let interior =
            |v: i32| v - h >= super::coords::COORD_MIN && v + h <= super::coords::COORD_MAX;
        let pairs: Vec<(u32, u32, u32)> = (0..c.len())
            .into_par_iter()
            .flat_map_iter(|o| {
                let v = c[o];
                let fast = interior(v[1]) && interior(v[2]) && interior(v[3]);
                let key = super::coords::pack(v.map(i64::from)).unwrap_or(0) as i64;
                let [b, x, y, z] = v.map(i64::from);
                let (offsets, packed) = (&offsets, &packed);
                (0..offsets.len()).filter_map(move |k| {
                    let found = if fast {
                        coords.find_key((key + packed[k]) as u64)
                    } else {
                        let d = offsets[k];
                        coords.find([
                            b,
                            x + i64::from(d[0]),
                            y + i64::from(d[1]),
                            z + i64::from(d[2]),
                        ])
                    };
                    found.map(|i| (k as u32, i as u32, o as u32))
                })
            })
            .collect();
        Ok(Self::from_pairs(
            MapKind::Submanifold { size },
            offsets,
            pairs,
            c.len(),
            c.len(),
        ))
    }

    /// 2×2×2 stride-2 map and its output coordinates `⌊c/2⌋` (per sample, in order of first
    /// appearance). Offsets `δ ∈ {0,1}³`, x slowest: input `2·o + δ_k`.
    pub fn downsample(coords: &Coords) -> Result<(Self, Coords)> {
        let c = coords.coords();
        let mut index = KeyMap::default();
        let mut out = Vec::new();
        let mut pairs = Vec::with_capacity(c.len());
        for (i, v) in c.iter().enumerate() {
            let half = [
                v[0],
                v[1].div_euclid(2),
                v[2].div_euclid(2),
                v[3].div_euclid(2),
            ];
            let key = super::coords::pack(half.map(i64::from))
                .ok_or(SparseError::Invalid("downsampled coordinate".into()))?;
            let o = *index.entry(key).or_insert_with(|| {
                out.push(half);
                out.len() as u32 - 1
            });
            let k = (v[1].rem_euclid(2) * 4 + v[2].rem_euclid(2) * 2 + v[3].rem_euclid(2)) as u32;
            pairs.push((k, i as u32, o));
        }
        let offsets = (0..8).map(|k| [k >> 2 & 1, k >> 1 & 1, k & 1]).collect();
        let out_coords = Coords::with_samples(out, coords.n_samples())?;
        let n_out = out_coords.len();
        let map = Self::from_pairs(MapKind::Downsample, offsets, pairs, c.len(), n_out);
        Ok((map, out_coords))
    }

    fn from_pairs(
        kind: MapKind,
        offsets: Vec<[i32; 3]>,
        pairs: Vec<(u32, u32, u32)>,
        n_in: usize,
        n_out: usize,
    ) -> Self {
        let volume = offsets.len();
        let swapped: Vec<_> = pairs.iter().map(|&(k, i, o)| (k, o, i)).collect();
        let (by_out, by_in) = rayon::join(
            || Tiling::from_pairs(&pairs, volume, n_out),
            || Tiling::from_pairs(&swapped, volume, n_in),
        );
        Self {
            kind,
            n_in,
            n_out,
            by_out,
            by_in,
            offsets,
        }
    }

    /// Shares the map between several layers and ops.
    pub fn into_shared(self) -> Arc<Self> {
        Arc::new(self)
    }

    /// What the map convolves.
    pub fn kind(&self) -> MapKind {
        self.kind
    }

    /// Kernel offsets `δ_k` in voxels (input = output·stride + δ_k).
    pub fn offsets(&self) -> &[[i32; 3]] {
        &self.offsets
    }

    /// Number of kernel offsets `K` (the weight is `[K, C_in, C_out]`).
    pub fn volume(&self) -> usize {
        self.offsets.len()
    }

    /// Number of input rows.
    pub fn n_in(&self) -> usize {
        self.n_in
    }

    /// Number of output rows.
    pub fn n_out(&self) -> usize {
        self.n_out
    }

    /// Total (input, output) pairs over all offsets: one pass costs `2·pairs·C_in·C_out` FLOP.
    pub fn n_pairs(&self) -> usize {
        self.by_out.src.len()
    }

    /// The (input row, output row) pairs of offset `k`, in a fixed order.
    pub fn pairs(&self, k: usize) -> Vec<(usize, usize)> {
        let t = &self.by_out;
        let vol = self.volume();
        (0..t.n_tiles())
            .flat_map(|tile| t.ptr[tile * vol + k]..t.ptr[tile * vol + k + 1])
            .map(|p| (t.src[p] as usize, t.dst[p] as usize))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn submanifold_pairs_are_neighbours_within_a_sample() {
        let coords =
            Coords::new(vec![[0, 0, 0, 0], [0, 1, 0, 0], [1, 1, 0, 0], [0, 3, 0, 0]]).unwrap();
        let map = KernelMap::submanifold(&coords, 3).unwrap();
        assert_eq!(map.volume(), 27);
        // Centre offset: every voxel with itself; +x: (1 → 0); −x: (0 → 1). Sample 1 is alone.
        assert_eq!(map.pairs(13), vec![(0, 0), (1, 1), (2, 2), (3, 3)]);
        assert_eq!(map.pairs(22), vec![(1, 0)]);
        assert_eq!(map.pairs(4), vec![(0, 1)]);
        assert_eq!(map.n_pairs(), 6);
        assert!(KernelMap::submanifold(&coords, 2).is_err());
    }

    #[test]
    fn downsample_groups_blocks_with_floor_division() {
        let coords = Coords::new(vec![
            [0, -1, 0, 0],
            [0, -2, 1, 1],
            [0, 0, 0, 0],
            [1, 0, 0, 0],
        ])
        .unwrap();
        let (map, out) = KernelMap::downsample(&coords).unwrap();
        assert_eq!(out.coords(), &[[0, -1, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0]]);
        assert_eq!(map.pairs(4), vec![(0, 0)]); // δ = (1, 0, 0)
        assert_eq!(map.pairs(3), vec![(1, 0)]); // δ = (0, 1, 1)
        assert_eq!(map.pairs(0), vec![(2, 1), (3, 2)]);
    }
}
