//! Kernel maps: for each kernel offset `k`, the pairs (input row, output row) with
//! `input = output·stride + δ_k`, so that `out[o] = Σ_k Σ_(i,o) x[i] · W_k`.
//!
//! Pairs are tiled by destination rows (fixed tiles of [`TILE_ROWS`] rows, within a tile grouped
//! by offset), by output row (forward) and by input row (input gradient). A submanifold map
//! builds the second on first use, as its output side with the offsets mirrored (acting runs
//! forward only and never needs it). A tile
//! owns its destination rows, so tiles run in parallel without atomics, and each destination
//! row is summed in offset order whatever the thread count.

use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use super::coords::Coords;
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
    /// the order of a sort by `(bucket, dst)` in O(pairs); the first is skipped when the
    /// triples come by destination already (a map's pairs come so on one side).
    fn from_pairs(pairs: &[(u32, u32, u32)], volume: usize, n_dst: usize) -> Self {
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
        let mut place = |pair: &(u32, u32, u32)| {
            let slot = &mut next[bucket(pair)];
            src[*slot] = pair.1;
            dst[*slot] = pair.2;
            *slot += 1;
        };
        if pairs.windows(2).all(|w| w[0].2 <= w[1].2) {
            pairs.iter().for_each(place);
        } else {
            let by_dst = stable_counting_order(pairs.len(), n_dst, |p| pairs[p].2 as usize);
            by_dst.iter().for_each(|&p| place(&pairs[p]));
        }
        Self {
            n_dst,
            ptr,
            src,
            dst,
        }
    }
}

impl Tiling {
    /// The input side of a submanifold map whose output side this is: pair `(i, o)` of offset
    /// `k` is pair `(o, i)` of the opposite offset `K − 1 − k`, and both sides have the same
    /// rows, so each (tile, offset) bucket is this tiling's (tile, opposite offset) bucket.
    fn mirrored(&self, volume: usize) -> Self {
        let mut ptr = Vec::with_capacity(self.ptr.len());
        ptr.push(0);
        for tile in 0..self.n_tiles() {
            for k in 0..volume {
                let opposite = tile * volume + volume - 1 - k;
                ptr.push(ptr[ptr.len() - 1] + self.ptr[opposite + 1] - self.ptr[opposite]);
            }
        }
        // A tile keeps its range of pairs; within it the buckets come in the opposite order.
        let (src, dst) = fill_by_tiles(&self.ptr, volume, |tile, src, dst| {
            let mut at = 0;
            for k in (0..volume).rev() {
                let r = self.ptr[tile * volume + k]..self.ptr[tile * volume + k + 1];
                let n = r.len();
                src[at..at + n].copy_from_slice(&self.src[r.clone()]);
                dst[at..at + n].copy_from_slice(&self.dst[r]);
                at += n;
            }
        });
        Self {
            n_dst: self.n_dst,
            ptr,
            src,
            dst,
        }
    }
}

/// The `src` and `dst` arrays of a tiling with bucket bounds `ptr` (`volume` buckets a tile),
/// each tile's part filled by `fill(tile, src, dst)` in parallel.
fn fill_by_tiles(
    ptr: &[usize],
    volume: usize,
    fill: impl Fn(usize, &mut [u32], &mut [u32]) + Sync,
) -> (Vec<u32>, Vec<u32>) {
    let total = ptr[ptr.len() - 1];
    let (mut src, mut dst) = (vec![0u32; total], vec![0u32; total]);
    let mut parts = Vec::with_capacity(ptr.len() / volume.max(1));
    let (mut src_rest, mut dst_rest) = (src.as_mut_slice(), dst.as_mut_slice());
    for tile in 0..(ptr.len() - 1) / volume.max(1) {
        let n = ptr[(tile + 1) * volume] - ptr[tile * volume];
        let (s, s_rest) = std::mem::take(&mut src_rest).split_at_mut(n);
        let (d, d_rest) = std::mem::take(&mut dst_rest).split_at_mut(n);
        (src_rest, dst_rest) = (s_rest, d_rest);
        parts.push((tile, s, d));
    }
    parts
        .into_par_iter()
        .for_each(|(tile, s, d)| fill(tile, s, d));
    (src, dst)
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
    by_out: Tiling,
    /// Built on first use for a submanifold map (its output side mirrored): acting, which only
    /// runs forward, never needs it.
    by_in: OnceLock<Tiling>,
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
        let n = coords.len();
        let volume = offsets.len();
        // Each tile's pairs come out of the lookups in its (offset, output row) order, so the
        // output-side tiling is built tile by tile in parallel, then laid end to end.
        let tiles: Vec<(Vec<usize>, Vec<u32>, Vec<u32>)> = (0..n.div_ceil(TILE_ROWS))
            .into_par_iter()
            .map(|tile| {
                let rows = tile * TILE_ROWS..((tile + 1) * TILE_ROWS).min(n);
                let mut ends = Vec::with_capacity(volume);
                let (mut src, mut dst) = (Vec::new(), Vec::new());
                coords.for_each_pair_by_offset(rows, &offsets, |k, i, o| {
                    while ends.len() < k {
                        ends.push(src.len());
                    }
                    src.push(i as u32);
                    dst.push(o as u32);
                });
                ends.resize(volume, src.len());
                (ends, src, dst)
            })
            .collect();
        let mut ptr = Vec::with_capacity(tiles.len() * volume + 1);
        ptr.push(0);
        for (ends, src, _) in &tiles {
            let base = ptr[ptr.len() - 1];
            ptr.extend(ends.iter().map(|e| base + e));
            debug_assert_eq!(ptr[ptr.len() - 1], base + src.len());
        }
        let (src, dst) = fill_by_tiles(&ptr, volume, |tile, src, dst| {
            src.copy_from_slice(&tiles[tile].1);
            dst.copy_from_slice(&tiles[tile].2);
        });
        let by_out = Tiling {
            n_dst: n,
            ptr,
            src,
            dst,
        };
        Ok(Self {
            kind: MapKind::Submanifold { size },
            offsets,
            n_in: n,
            n_out: n,
            by_out,
            by_in: OnceLock::new(),
        })
    }

    /// 2×2×2 stride-2 map and its output coordinates `⌊c/2⌋` (per sample, in order of first
    /// appearance). Offsets `δ ∈ {0,1}³`, x slowest: input `2·o + δ_k`.
    pub fn downsample(coords: &Coords) -> Result<(Self, Coords)> {
        let c = coords.coords();
        let half: Vec<[i32; 4]> = c
            .iter()
            .map(|v| {
                [
                    v[0],
                    v[1].div_euclid(2),
                    v[2].div_euclid(2),
                    v[3].div_euclid(2),
                ]
            })
            .collect();
        let (out_coords, out_rows) = Coords::distinct(&half, coords.n_samples())?;
        let pairs: Vec<(u32, u32, u32)> = c
            .iter()
            .zip(&out_rows)
            .enumerate()
            .map(|(i, (v, &o))| {
                let k =
                    (v[1].rem_euclid(2) * 4 + v[2].rem_euclid(2) * 2 + v[3].rem_euclid(2)) as u32;
                (k, i as u32, o)
            })
            .collect();
        let offsets = (0..8).map(|k| [k >> 2 & 1, k >> 1 & 1, k & 1]).collect();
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
            by_in: OnceLock::from(by_in),
            offsets,
        }
    }

    /// The pairs by output row (forward): `src` input rows, `dst` output rows.
    pub(crate) fn output_side(&self) -> &Tiling {
        &self.by_out
    }

    /// The pairs by input row (input gradient): `src` output rows, `dst` input rows.
    pub(crate) fn input_side(&self) -> &Tiling {
        self.by_in
            .get_or_init(|| self.by_out.mirrored(self.offsets.len()))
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

    /// Pairs of every offset, by brute force over all voxel pairs.
    fn brute_force_pairs(c: &[[i32; 4]], offsets: &[[i32; 3]]) -> Vec<Vec<(usize, usize)>> {
        offsets
            .iter()
            .map(|d| {
                let mut pairs = Vec::new();
                for (o, v) in c.iter().enumerate() {
                    let want = [v[0], v[1] + d[0], v[2] + d[1], v[3] + d[2]];
                    if let Some(i) = c.iter().position(|u| *u == want) {
                        pairs.push((i, o));
                    }
                }
                pairs
            })
            .collect()
    }

    #[test]
    fn dense_and_hashed_batches_give_the_brute_force_maps() {
        // A compact blob (indexed densely) and the same blob beside two voxels 60 000 voxels
        // apart on two axes, whose bounding box forces the hash index.
        let mut blob = Vec::new();
        for i in 0..300i32 {
            let v = [(i * 7) % 9 - 4, (i * 5) % 7 - 3, (i * 3) % 11 - 5];
            let c = [i % 2, v[0], v[1], v[2]];
            if !blob.contains(&c) {
                blob.push(c);
            }
        }
        let mut spread = blob.clone();
        spread.extend([
            [2, -30000, -30000, 0],
            [2, 30000, 30000, 0],
            [2, 29999, 30000, 0],
        ]);
        for (c, far) in [(blob, false), (spread, true)] {
            let coords = Coords::new(c.clone()).unwrap();
            let map = KernelMap::submanifold(&coords, 3).unwrap();
            let expected = brute_force_pairs(&c, map.offsets());
            for (k, want) in expected.iter().enumerate() {
                let mut got = map.pairs(k);
                got.sort_by_key(|&(i, o)| (o, i));
                assert_eq!(&got, want, "offset {k}");
            }
            // The input side, mirrored from the output side, is the one sorted afresh.
            let swapped: Vec<(u32, u32, u32)> = (0..map.volume())
                .flat_map(|k| {
                    map.pairs(k)
                        .into_iter()
                        .map(move |(i, o)| (k as u32, o as u32, i as u32))
                })
                .collect();
            let direct = Tiling::from_pairs(&swapped, map.volume(), map.n_in());
            let mirrored = map.input_side();
            assert_eq!(direct.ptr, mirrored.ptr);
            assert_eq!(direct.src, mirrored.src);
            assert_eq!(direct.dst, mirrored.dst);
            // Downsampling: each input goes to ⌊c/2⌋ at its parity offset.
            let (down, out) = KernelMap::downsample(&coords).unwrap();
            for (k, d) in down.offsets().iter().enumerate() {
                for (i, o) in down.pairs(k) {
                    let (v, w) = (c[i], out.coords()[o]);
                    assert_eq!(v[0], w[0]);
                    for a in 0..3 {
                        assert_eq!(v[a + 1], 2 * w[a + 1] + d[a]);
                    }
                }
            }
            assert_eq!(down.n_pairs(), c.len());
            assert_eq!(out.find([2, 15000, 15000, 0]).is_some(), far);
        }
    }
}
