//! Batched voxel coordinates `(sample, x, y, z)` with a row index: dense cells over each
//! sample's bounding box where that box is small, a hash of packed keys where it is not.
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

/// No voxel in a dense cell.
const EMPTY: u32 = u32::MAX;
/// A box is split while it holds more than this many cells per voxel (plus [`BOX_SLACK`]), and
/// a batch is indexed densely while all its boxes together do (plus [`DENSE_SLACK`]): a 3 mm
/// object shell fills about a sixth of its bounding box.
const DENSE_CELLS_PER_VOXEL: usize = 64;
/// Cells a box may always have, however few its voxels.
const BOX_SLACK: usize = 512;
/// Cells a dense index may always use, however few the voxels.
const DENSE_SLACK: usize = 1 << 16;
/// At most `2^MAX_SPLITS` boxes per sample.
const MAX_SPLITS: usize = 6;
/// Empty cells around each sample's bounding box, so that the 3×3×3 neighbourhood of every
/// voxel lies inside its box.
const BOX_PAD: i32 = 1;

/// A box of a dense index: the bounding box (padded) of one cluster of a sample's voxels, cells
/// `start..start + dims.product()`, z fastest.
#[derive(Clone, Debug)]
struct SampleBox {
    origin: [i32; 3],
    dims: [i32; 3],
    start: usize,
}

impl SampleBox {
    /// Cell of `v` (absolute voxel coordinates), if inside the box.
    #[inline]
    fn cell(&self, v: [i64; 3]) -> Option<usize> {
        let mut at = 0i64;
        for ((&v, &origin), &dim) in v.iter().zip(&self.origin).zip(&self.dims) {
            let d = v - i64::from(origin);
            if d < 0 || d >= i64::from(dim) {
                return None;
            }
            at = at * i64::from(dim) + d;
        }
        Some(self.start + at as usize)
    }
}

/// Row lookup of a voxel set: dense cell arrays over the bounding boxes of each sample's
/// clusters where those are small (a lookup is one bounds check and one load), a hash of the
/// packed keys otherwise.
///
/// A sample's voxels are split into clusters at empty slabs (e.g. a camera cloud and the goal
/// cloud beside it), so no voxel is within one voxel of another cluster's box: a voxel's
/// 3×3×3 neighbours are all in its own (padded) box, and a coordinate lies in at most one box
/// that can hold it.
#[derive(Clone, Debug)]
enum Index {
    Dense {
        boxes: Vec<SampleBox>,
        /// Boxes of sample `b`: `boxes[sample_boxes[b]..sample_boxes[b + 1]]`.
        sample_boxes: Vec<usize>,
        /// Box of each row.
        row_box: Vec<u32>,
        cells: Vec<u32>,
    },
    Hash(KeyMap),
}

impl Index {
    fn find(&self, c: [i64; 4]) -> Option<usize> {
        let row = match self {
            Index::Dense {
                boxes,
                sample_boxes,
                cells,
                ..
            } => {
                let b = usize::try_from(c[0]).ok()?;
                let own = *sample_boxes.get(b)?..*sample_boxes.get(b + 1)?;
                let cell = boxes[own]
                    .iter()
                    .find_map(|bx| bx.cell([c[1], c[2], c[3]]))?;
                cells[cell]
            }
            Index::Hash(map) => *map.get(&pack(c)?)?,
        };
        (row != EMPTY).then_some(row as usize)
    }
}

/// Bounds `(min, max)` per axis of the voxels at input positions `items`.
fn bounds_of(coords: &[[i32; 4]], items: &[usize]) -> ([i32; 3], [i32; 3]) {
    let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
    for &i in items {
        for a in 0..3 {
            lo[a] = lo[a].min(coords[i][a + 1]);
            hi[a] = hi[a].max(coords[i][a + 1]);
        }
    }
    (lo, hi)
}

/// Cells of the padded box over `(lo, hi)`.
fn box_cells(lo: [i32; 3], hi: [i32; 3]) -> usize {
    (0..3)
        .map(|a| (hi[a] - lo[a] + 1 + 2 * BOX_PAD) as usize)
        .product()
}

/// Splits the voxels at input positions `items` (one sample's, reordered in place) into
/// clusters whose boxes are dense enough: while a box is too sparse, at the widest empty slab
/// across it (on any axis), at most [`MAX_SPLITS`] deep. Pushes each cluster's range of `items`
/// (offset by `at`) with its bounds.
fn split_clusters(
    coords: &[[i32; 4]],
    items: &mut [usize],
    at: usize,
    depth: usize,
    clusters: &mut Vec<(std::ops::Range<usize>, [i32; 3], [i32; 3])>,
) {
    let (lo, hi) = bounds_of(coords, items);
    let leaf = (at..at + items.len(), lo, hi);
    if depth == MAX_SPLITS || box_cells(lo, hi) <= DENSE_CELLS_PER_VOXEL * items.len() + BOX_SLACK {
        clusters.push(leaf);
        return;
    }
    // (empty slab width, axis, first coordinate past it)
    let mut widest: Option<(usize, usize, i32)> = None;
    for axis in 0..3 {
        let mut occupied = vec![false; (hi[axis] - lo[axis] + 1) as usize];
        for &i in items.iter() {
            occupied[(coords[i][axis + 1] - lo[axis]) as usize] = true;
        }
        let mut empty_from = None;
        for (x, &occ) in occupied.iter().enumerate() {
            match (occ, empty_from) {
                (false, None) => empty_from = Some(x),
                (true, Some(from)) => {
                    if widest.is_none_or(|(width, _, _)| x - from > width) {
                        widest = Some((x - from, axis, lo[axis] + x as i32));
                    }
                    empty_from = None;
                }
                _ => {}
            }
        }
    }
    let Some((_, axis, cut)) = widest else {
        clusters.push(leaf);
        return;
    };
    let mut mid = 0;
    for j in 0..items.len() {
        if coords[items[j]][axis + 1] < cut {
            items.swap(mid, j);
            mid += 1;
        }
    }
    let (below, above) = items.split_at_mut(mid);
    split_clusters(coords, below, at, depth + 1, clusters);
    split_clusters(coords, above, at + mid, depth + 1, clusters);
}

/// The distinct voxels of `coords` (in range, sample `< n_samples`), in order of first
/// appearance, indexed.
struct Unique {
    index: Index,
    /// Row among the distinct voxels of each input voxel.
    rows: Vec<u32>,
    /// Input position of each distinct voxel's first appearance.
    firsts: Vec<usize>,
}

impl Unique {
    fn of(coords: &[[i32; 4]], n_samples: usize) -> Result<Self> {
        for (i, c) in coords.iter().enumerate() {
            let wide = c.map(i64::from);
            if pack(wide).is_none() {
                return Err(SparseError::OutOfRange {
                    index: i,
                    coord: wide,
                });
            }
        }
        // Input positions by sample, then each sample's clusters.
        let mut by_sample: Vec<Vec<usize>> = vec![Vec::new(); n_samples];
        for (i, c) in coords.iter().enumerate() {
            by_sample[c[0] as usize].push(i);
        }
        let (mut boxes, mut sample_boxes) = (Vec::new(), vec![0usize]);
        let mut box_of_input = vec![0u32; coords.len()];
        let mut cells = 0usize;
        let mut clusters = Vec::new();
        for items in &mut by_sample {
            clusters.clear();
            split_clusters(coords, items, 0, 0, &mut clusters);
            for (range, lo, hi) in clusters.drain(..) {
                for &i in &items[range] {
                    box_of_input[i] = boxes.len() as u32;
                }
                boxes.push(SampleBox {
                    origin: lo.map(|v| v - BOX_PAD),
                    dims: std::array::from_fn(|a| hi[a] - lo[a] + 1 + 2 * BOX_PAD),
                    start: cells,
                });
                cells = cells.saturating_add(box_cells(lo, hi));
            }
            sample_boxes.push(boxes.len());
        }
        let (mut rows, mut firsts) = (Vec::with_capacity(coords.len()), Vec::new());
        let mut row_box = Vec::new();
        let index = if cells <= DENSE_CELLS_PER_VOXEL * coords.len() + DENSE_SLACK {
            let mut cells = vec![EMPTY; cells];
            for (i, c) in coords.iter().enumerate() {
                let at = boxes[box_of_input[i] as usize]
                    .cell([c[1], c[2], c[3]].map(i64::from))
                    .expect("a voxel lies in its cluster's box");
                if cells[at] == EMPTY {
                    cells[at] = firsts.len() as u32;
                    firsts.push(i);
                    row_box.push(box_of_input[i]);
                }
                rows.push(cells[at]);
            }
            Index::Dense {
                boxes,
                sample_boxes,
                row_box,
                cells,
            }
        } else {
            let mut map = KeyMap::with_capacity_and_hasher(coords.len(), Default::default());
            for (i, c) in coords.iter().enumerate() {
                let key = pack(c.map(i64::from)).expect("checked above");
                let slot = map.entry(key).or_insert(EMPTY);
                if *slot == EMPTY {
                    *slot = firsts.len() as u32;
                    firsts.push(i);
                }
                rows.push(*slot);
            }
            Index::Hash(map)
        };
        Ok(Self {
            index,
            rows,
            firsts,
        })
    }
}

/// A set of active voxels, row `i` of a feature matrix belonging to voxel `coords()[i]`.
#[derive(Clone, Debug)]
pub struct Coords {
    coords: Vec<[i32; 4]>,
    index: Index,
    n_samples: usize,
}

impl Coords {
    /// Indexes `(sample, x, y, z)` voxel coordinates (in voxels; sample in `0..=65535`, x/y/z in
    /// `COORD_MIN..=COORD_MAX`). Errors on out-of-range or duplicate coordinates.
    pub fn new(coords: Vec<[i32; 4]>) -> Result<Self> {
        let n_samples = coords
            .iter()
            .map(|c| c[0].max(0) as usize + 1)
            .max()
            .unwrap_or(0);
        Self::indexed(coords, n_samples)
    }

    /// As [`Coords::new`] for a batch of `n_samples` samples, some of which may have no voxel
    /// (trailing empty samples still count, so per-sample pooling keeps one row per sample).
    /// Errors on a sample index `≥ n_samples`.
    pub fn with_samples(coords: Vec<[i32; 4]>, n_samples: usize) -> Result<Self> {
        if let Some(i) = coords
            .iter()
            .position(|c| c[0] >= 0 && c[0] as usize >= n_samples)
        {
            return Err(SparseError::Invalid(format!(
                "voxel {i}: sample {} outside a batch of {n_samples}",
                coords[i][0]
            )));
        }
        Self::indexed(coords, n_samples)
    }

    fn indexed(coords: Vec<[i32; 4]>, n_samples: usize) -> Result<Self> {
        let unique = Unique::of(&coords, n_samples)?;
        if unique.firsts.len() < coords.len() {
            let index = (0..coords.len())
                .find(|&i| unique.firsts.get(i) != Some(&i))
                .expect("a repeated voxel");
            return Err(SparseError::Duplicate {
                index,
                coord: coords[index],
            });
        }
        Ok(Self {
            coords,
            index: unique.index,
            n_samples,
        })
    }

    /// The distinct voxels of `coords` in order of first appearance, and the row among them of
    /// each input voxel (e.g. the output voxels of a downsampling and each input's output).
    pub(crate) fn distinct(coords: &[[i32; 4]], n_samples: usize) -> Result<(Self, Vec<u32>)> {
        let unique = Unique::of(coords, n_samples)?;
        let distinct = unique.firsts.iter().map(|&i| coords[i]).collect();
        Ok((
            Self {
                coords: distinct,
                index: unique.index,
                n_samples,
            },
            unique.rows,
        ))
    }

    /// Voxelizes point clouds, one per sample (points in metres, `voxel_m` the voxel edge in
    /// metres): each occupied voxel appears once, in order of its first point. Errors on a
    /// non-positive or non-finite voxel size and on points outside the representable range.
    pub fn from_points(samples: &[&[[f32; 3]]], voxel_m: f32) -> Result<Self> {
        if !(voxel_m.is_finite() && voxel_m > 0.0) {
            return Err(SparseError::Invalid(format!("voxel size {voxel_m} m")));
        }
        let mut voxels = Vec::new();
        for (b, points) in samples.iter().enumerate() {
            for p in points.iter() {
                let v = p.map(|q| (q / voxel_m).floor());
                let wide = [b as i64, v[0] as i64, v[1] as i64, v[2] as i64];
                if pack(wide).is_none() || !v.iter().all(|q| q.is_finite()) {
                    return Err(SparseError::OutOfRange {
                        index: voxels.len(),
                        coord: wide,
                    });
                }
                voxels.push(wide.map(|q| q as i32));
            }
        }
        Ok(Self::distinct(&voxels, samples.len())?.0)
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

    /// Row of voxel `(sample, x, y, z)`, if active (out-of-range coordinates are never active).
    pub fn find(&self, c: [i64; 4]) -> Option<usize> {
        self.index.find(c)
    }

    /// Calls `found(k, i, o)` for every output row `o` in `rows` and offset `k` whose voxel
    /// `coords()[o] + offsets[k]` (same sample) is active at row `i`: by offset, then by output
    /// row, both ascending (the order of a kernel map's tile).
    pub(crate) fn for_each_pair_by_offset(
        &self,
        rows: std::ops::Range<usize>,
        offsets: &[[i32; 3]],
        mut found: impl FnMut(usize, usize, usize),
    ) {
        let reach = offsets
            .iter()
            .flatten()
            .map(|d| i64::from(d.unsigned_abs()))
            .max()
            .unwrap_or(0);
        let neighbour = |o: usize, d: &[i32; 3]| {
            let [b, x, y, z] = self.coords[o].map(i64::from);
            self.find([
                b,
                x + i64::from(d[0]),
                y + i64::from(d[1]),
                z + i64::from(d[2]),
            ])
        };
        let Index::Dense {
            boxes,
            row_box,
            cells,
            ..
        } = &self.index
        else {
            for (k, d) in offsets.iter().enumerate() {
                for o in rows.clone() {
                    if let Some(i) = neighbour(o, d) {
                        found(k, i, o);
                    }
                }
            }
            return;
        };
        // Per row: its cell and its box's strides, when the whole neighbourhood is inside the
        // box (always, for a 3×3×3 kernel, in the padded boxes): then a neighbour's cell is the
        // row's cell plus the offset's stride sum.
        let inside: Vec<Option<(i64, i64, i64)>> = rows
            .clone()
            .map(|o| {
                let c = self.coords[o];
                let sample_box = &boxes[row_box[o] as usize];
                let rel: [i64; 3] =
                    std::array::from_fn(|a| i64::from(c[a + 1] - sample_box.origin[a]));
                let fits = (0..3)
                    .all(|a| rel[a] >= reach && rel[a] + reach < i64::from(sample_box.dims[a]));
                let [_, d1, d2] = sample_box.dims.map(i64::from);
                let cell = sample_box.start as i64 + (rel[0] * d1 + rel[1]) * d2 + rel[2];
                fits.then_some((cell, d1 * d2, d2))
            })
            .collect();
        for (k, d) in offsets.iter().enumerate() {
            let d = d.map(i64::from);
            for (o, at) in rows.clone().zip(&inside) {
                let i = match at {
                    Some((cell, s0, s1)) => {
                        let row = cells[(cell + d[0] * s0 + d[1] * s1 + d[2]) as usize];
                        (row != EMPTY).then_some(row as usize)
                    }
                    None => neighbour(o, &[d[0] as i32, d[1] as i32, d[2] as i32]),
                };
                if let Some(i) = i {
                    found(k, i, o);
                }
            }
        }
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
    fn clusters_apart_get_boxes_of_their_own() {
        // Two 10 × 10 sheets 3 000 voxels apart in one sample (a camera cloud and a goal cloud
        // beside it): one box over both would be ~300 k cells for 200 voxels.
        let mut c = Vec::new();
        for x in 0..10 {
            for y in 0..10 {
                c.push([0, x, y, 0]);
                c.push([0, x, y + 3000, 5]);
            }
        }
        let coords = Coords::new(c.clone()).unwrap();
        match &coords.index {
            Index::Dense { boxes, .. } => assert_eq!(boxes.len(), 2),
            Index::Hash(_) => panic!("the two sheets were hashed"),
        }
        for (i, v) in c.iter().enumerate() {
            assert_eq!(coords.find(v.map(i64::from)), Some(i));
        }
        assert_eq!(coords.find([0, 0, 1500, 0]), None, "between the sheets");
        assert_eq!(coords.find([0, 0, 10, 0]), None, "in a box's padding");
        assert_eq!(coords.find([1, 0, 0, 0]), None, "another sample");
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
