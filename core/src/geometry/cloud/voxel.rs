//! Voxelization into a sparse coordinate list with per-voxel features.

use std::collections::HashMap;

use super::{CloudError, PointCloud};

/// Features per voxel.
pub const VOXEL_FEATURES: usize = 5;
/// What each feature column holds: the mean colour (linear RGB in `[0, 1]`) of the voxel's
/// points, `1` (occupancy: the voxel is active), and the fraction of its points that belong to
/// the goal cloud (1 for goal voxels, 0 for scene voxels).
pub const VOXEL_FEATURE_NAMES: [&str; VOXEL_FEATURES] = ["r", "g", "b", "occupancy", "goal"];

/// Largest voxel coordinate magnitude (the sparse engine packs coordinates in 16 bits).
const COORD_LIMIT: i64 = super::MAX_VOXEL_COORD as i64;

/// Active voxels of one cloud.
///
/// Voxel `(x, y, z)` covers `[x·s, (x+1)·s) × [y·s, (y+1)·s) × [z·s, (z+1)·s)` (world frame,
/// `s` = `voxel_m`), computed in f32 as `floor(p / s)` — the same rule and order (first point
/// first) as `inhand_nn::sparse::Coords::from_points`, so [`VoxelCloud::batch`] feeds
/// `Coords::new` directly.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VoxelCloud {
    /// Voxel edge, m.
    pub voxel_m: f64,
    /// Integer voxel coordinates, one row per active voxel.
    pub coords: Vec<[i32; 3]>,
    /// `coords.len() × VOXEL_FEATURES` features, row-major ([`VOXEL_FEATURE_NAMES`]).
    pub features: Vec<f32>,
    /// Points that fell into each voxel.
    pub counts: Vec<u32>,
}

impl VoxelCloud {
    /// Number of active voxels.
    pub fn len(&self) -> usize {
        self.coords.len()
    }
    /// Whether no voxel is active.
    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }

    /// Features of voxel `i`.
    pub fn feature_row(&self, i: usize) -> &[f32] {
        &self.features[i * VOXEL_FEATURES..(i + 1) * VOXEL_FEATURES]
    }

    /// Centre of voxel `i`, world frame, m.
    pub fn centre_m(&self, i: usize) -> [f32; 3] {
        let s = self.voxel_m as f32;
        self.coords[i].map(|c| (c as f32 + 0.5) * s)
    }

    /// A batch: `(sample, x, y, z)` rows (what `inhand_nn::sparse::Coords::new` takes)
    /// and the stacked features, sample `b` being `clouds[b]`.
    pub fn batch(clouds: &[&VoxelCloud]) -> (Vec<[i32; 4]>, Vec<f32>) {
        let n = clouds.iter().map(|c| c.len()).sum();
        let mut coords = Vec::with_capacity(n);
        let mut features = Vec::with_capacity(n * VOXEL_FEATURES);
        for (b, cloud) in clouds.iter().enumerate() {
            coords.extend(cloud.coords.iter().map(|c| [b as i32, c[0], c[1], c[2]]));
            features.extend_from_slice(&cloud.features);
        }
        (coords, features)
    }
}

/// Voxelizes a cloud at `voxel_m` (m): one row per occupied voxel, in order of the voxel's
/// first point, with the mean colour, occupancy and goal fraction of its points.
pub fn voxelize(cloud: &PointCloud, voxel_m: f64) -> Result<VoxelCloud, CloudError> {
    let s = voxel_m as f32;
    if !(s.is_finite() && s > 0.0) {
        return Err(CloudError::InvalidConfig(format!(
            "voxel_m must be finite and > 0, got {voxel_m}"
        )));
    }
    let mut index: HashMap<[i32; 3], usize> = HashMap::with_capacity(cloud.len());
    let mut out = VoxelCloud {
        voxel_m,
        ..Default::default()
    };
    let mut sums: Vec<[f32; 4]> = Vec::new();
    for (i, p) in cloud.points_m.iter().enumerate() {
        let v = p.map(|x| (x / s).floor());
        let wide = v.map(|x| if x.is_finite() { x as i64 } else { i64::MAX });
        if wide.iter().any(|x| x.abs() > COORD_LIMIT) {
            return Err(CloudError::OutOfRange {
                index: i,
                voxel: wide,
            });
        }
        let key = wide.map(|x| x as i32);
        let row = *index.entry(key).or_insert_with(|| {
            out.coords.push(key);
            out.counts.push(0);
            sums.push([0.0; 4]);
            out.coords.len() - 1
        });
        out.counts[row] += 1;
        let [r, g, b] = cloud.rgb[i];
        let sum = &mut sums[row];
        sum[0] += r;
        sum[1] += g;
        sum[2] += b;
        sum[3] += if cloud.goal[i] { 1.0 } else { 0.0 };
    }
    out.features.reserve(out.coords.len() * VOXEL_FEATURES);
    for (sum, &count) in sums.iter().zip(&out.counts) {
        let n = count as f32;
        out.features
            .extend_from_slice(&[sum[0] / n, sum[1] / n, sum[2] / n, 1.0, sum[3] / n]);
    }
    Ok(out)
}
