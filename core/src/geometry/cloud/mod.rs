//! Coloured point clouds from RGBD images, the goal cloud, augmentations and voxelization: the
//! paper's vision observation `W_t = W_t^s ∪ W^g`, engine-independent.
//!
//! The pipeline of one observation ([`observation`]):
//! 1. [`back_project`] each camera's depth image to world points with their colours (optional
//!    depth noise, [`DepthNoiseConfig`], off by default);
//! 2. merge the cameras, crop to the workspace box, sample [`CloudConfig::scene_points`]
//!    points ([`scene_cloud`]; paper: 15 000);
//! 3. add the goal cloud: [`CloudConfig::goal_points`] points (paper: 5 000) sampled once from
//!    the object mesh ([`GoalCloud`]), rotated to the goal and placed beside the hand;
//! 4. augment ([`augment`], [`AugmentConfig`]; each of the paper's four augmentations with
//!    probability 0.4 per cloud);
//! 5. voxelize ([`voxelize`]; paper: 3 mm) into sparse coordinates with per-voxel features.
//!
//! Every random choice draws from the caller's rng, so an observation is a pure function of
//! the images, the goal and the rng state.

mod augment;
mod goal;
mod voxel;

pub use augment::{augment, Applied, AugmentConfig, DepthNoiseConfig};
pub use goal::GoalCloud;
pub use voxel::{voxelize, VoxelCloud, VOXEL_FEATURES, VOXEL_FEATURE_NAMES};

use glam::DQuat;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::camera::{Camera, RgbdImage};

/// Why a cloud could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CloudError {
    /// A cloud configuration is out of range.
    #[error("cloud config: {0}")]
    InvalidConfig(String),
    /// Camera and image counts (or sizes) differ.
    #[error("{cameras} cameras but {images} images, or an image of another size than its camera")]
    ImageMismatch {
        /// Cameras given.
        cameras: usize,
        /// Images given.
        images: usize,
    },
    /// A depth image holds a non-finite depth (a renderer or sensor fault).
    #[error("depth image has a non-finite depth ({depth_m}) at pixel ({u}, {v})")]
    NonFiniteDepth {
        /// Pixel column.
        u: u32,
        /// Pixel row.
        v: u32,
        /// The value found.
        depth_m: f32,
    },
    /// A point falls outside the voxel grid's `±32767` range.
    #[error("point {index} falls in voxel {voxel:?}, outside ±32767 voxels (or is not finite)")]
    OutOfRange {
        /// Index of the point.
        index: usize,
        /// The voxel coordinates it fell in.
        voxel: [i64; 3],
    },
    /// The goal mesh has no surface to sample.
    #[error("goal mesh has no surface to sample")]
    EmptyMesh,
}

/// Largest voxel coordinate magnitude a cloud may reach (per axis, in voxels): what the sparse
/// engine's packed index holds (16 bits per axis).
pub const MAX_VOXEL_COORD: i32 = i16::MAX as i32;

/// Room for the goal cloud around its position when bounding voxel coordinates, m: no object
/// of the sets reaches farther from its frame origin.
const GOAL_EXTENT_M: f64 = 0.25;

/// Settings of the vision observation. Lengths in m.
///
/// The defaults are the paper's (15 000 scene points, 5 000 goal points, 3 mm voxels,
/// augmentations with p = 0.4) with a workspace box and goal position for the built-in
/// palm-up scene (hand base at the world origin, fingers along +x, palm facing +z).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CloudConfig {
    /// Points sampled from the cropped camera cloud (with replacement when fewer were seen).
    pub scene_points: usize,
    /// Points of the goal cloud.
    pub goal_points: usize,
    /// Workspace box, world frame, m: camera points outside it are dropped.
    pub crop_min_m: [f64; 3],
    /// Upper corner of the workspace box, world frame, m.
    pub crop_max_m: [f64; 3],
    /// Where the goal cloud's object frame origin is placed, world frame, m. The default is
    /// Isaac Gym's goal displacement `(−0.2, −0.06, 0.12)` from the object start mapped into
    /// our frame (see `camera::paper_frame_to_ours`): 0.2 m beside the palm, 0.22 m up.
    pub goal_position_m: [f64; 3],
    /// Voxel edge, m.
    pub voxel_m: f64,
    /// The paper's point-cloud augmentations.
    pub augment: AugmentConfig,
    /// Depth-sensor noise applied before back-projection.
    pub depth_noise: DepthNoiseConfig,
}

impl Default for CloudConfig {
    fn default() -> Self {
        Self {
            scene_points: 15_000,
            goal_points: 5_000,
            crop_min_m: [-0.07, -0.14, -0.06],
            crop_max_m: [0.26, 0.14, 0.3],
            goal_position_m: [0.159, -0.211, 0.22],
            voxel_m: 0.003,
            augment: AugmentConfig::default(),
            depth_noise: DepthNoiseConfig::default(),
        }
    }
}

impl CloudConfig {
    /// Checks ranges (also of the augmentation and noise settings).
    pub fn validate(&self) -> Result<(), CloudError> {
        let bad = |m: String| Err(CloudError::InvalidConfig(m));
        let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        if !(finite(&self.crop_min_m) && finite(&self.crop_max_m) && finite(&self.goal_position_m))
        {
            return bad("crop box and goal position must be finite".into());
        }
        if (0..3).any(|i| self.crop_min_m[i] >= self.crop_max_m[i]) {
            return bad(format!(
                "crop_min_m {:?} must be below crop_max_m {:?}",
                self.crop_min_m, self.crop_max_m
            ));
        }
        if !(self.voxel_m.is_finite() && self.voxel_m >= 1e-5) {
            return bad(format!("voxel_m must be >= 1e-5 m, got {}", self.voxel_m));
        }
        const MAX_POINTS: usize = 10_000_000;
        if self.scene_points > MAX_POINTS || self.goal_points > MAX_POINTS {
            return bad(format!("at most {MAX_POINTS} scene and goal points"));
        }
        for (key, n) in [
            ("scene_points", self.scene_points),
            ("goal_points", self.goal_points),
        ] {
            if n == 0 {
                return bad(format!(
                    "{key} must be at least 1 (the student sees nothing)"
                ));
            }
        }
        // Every voxel coordinate must fit the sparse index: the crop box and the goal cloud
        // around its position, in voxels.
        let reach_m = self
            .crop_min_m
            .iter()
            .chain(&self.crop_max_m)
            .map(|v| v.abs())
            .chain(self.goal_position_m.iter().map(|v| v.abs() + GOAL_EXTENT_M))
            .fold(0.0, f64::max);
        if reach_m / self.voxel_m > f64::from(MAX_VOXEL_COORD) {
            return bad(format!(
                "voxel_m = {} m puts points {reach_m:.3} m from the origin at {:.0} voxels, beyond the sparse index's ±{MAX_VOXEL_COORD}: use voxel_m ≥ {:.2e} m or a smaller crop box",
                self.voxel_m,
                reach_m / self.voxel_m,
                reach_m / f64::from(MAX_VOXEL_COORD)
            ));
        }
        self.augment.validate()?;
        self.depth_noise.validate()
    }
}

/// Points with colours (linear RGB in `[0, 1]`) and a flag for the goal's points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// World frame, m.
    pub points_m: Vec<[f32; 3]>,
    /// Colour of each point, linear RGB in `[0, 1]`.
    pub rgb: Vec<[f32; 3]>,
    /// `true` for points of the goal cloud `W^g`, `false` for the scene's `W^s`.
    pub goal: Vec<bool>,
}

impl PointCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points_m.len()
    }
    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.points_m.is_empty()
    }

    /// Appends one point.
    pub fn push(&mut self, point_m: [f32; 3], rgb: [f32; 3], goal: bool) {
        self.points_m.push(point_m);
        self.rgb.push(rgb);
        self.goal.push(goal);
    }

    /// Appends every point of `other`.
    pub fn extend(&mut self, other: &PointCloud) {
        self.points_m.extend_from_slice(&other.points_m);
        self.rgb.extend_from_slice(&other.rgb);
        self.goal.extend_from_slice(&other.goal);
    }

    /// Keeps the points for which `keep(index)` holds, in order.
    pub fn retain_indices(&mut self, mut keep: impl FnMut(usize) -> bool) {
        let mut k = 0;
        for i in 0..self.len() {
            if keep(i) {
                self.points_m[k] = self.points_m[i];
                self.rgb[k] = self.rgb[i];
                self.goal[k] = self.goal[i];
                k += 1;
            }
        }
        self.points_m.truncate(k);
        self.rgb.truncate(k);
        self.goal.truncate(k);
    }

    /// Keeps the points inside the closed box `[min, max]` (world frame, m).
    pub fn crop(&mut self, min_m: [f64; 3], max_m: [f64; 3]) {
        let inside: Vec<bool> = self
            .points_m
            .iter()
            .map(|p| (0..3).all(|a| (min_m[a]..=max_m[a]).contains(&(p[a] as f64))))
            .collect();
        self.retain_indices(|i| inside[i]);
    }

    /// Exactly `n` points: a uniformly random subset (without replacement, in random order)
    /// when there are at least `n`, otherwise every point once and the rest drawn with
    /// replacement. An empty cloud stays empty.
    pub fn sample<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> PointCloud {
        let len = self.len();
        if len == 0 {
            return PointCloud::default();
        }
        let indices: Vec<usize> = if len >= n {
            rand::seq::index::sample(rng, len, n).into_vec()
        } else {
            (0..len)
                .chain((len..n).map(|_| rng.gen_range(0..len)))
                .collect()
        };
        let mut out = PointCloud {
            points_m: Vec::with_capacity(n),
            rgb: Vec::with_capacity(n),
            goal: Vec::with_capacity(n),
        };
        for i in indices {
            out.push(self.points_m[i], self.rgb[i], self.goal[i]);
        }
        out
    }
}

/// World points of every pixel with a return, with its colour, in row-major pixel order.
///
/// With `noise.enabled`, each depth first gets Gaussian noise of standard deviation
/// `std_m + std_quadratic_per_m · depth²` and is dropped with probability `dropout`.
pub fn back_project<R: Rng + ?Sized>(
    camera: &Camera,
    image: &RgbdImage,
    noise: &DepthNoiseConfig,
    rng: &mut R,
) -> Result<PointCloud, CloudError> {
    if image.width_px != camera.width_px() || image.height_px != camera.height_px() {
        return Err(CloudError::ImageMismatch {
            cameras: 1,
            images: 1,
        });
    }
    noise.validate()?;
    let standard = Normal::new(0.0, 1.0).expect("unit normal");
    let mut cloud = PointCloud::default();
    for v in 0..image.height_px {
        for u in 0..image.width_px {
            let k = image.index(u, v);
            let raw = image.depth_m[k];
            if !raw.is_finite() {
                return Err(CloudError::NonFiniteDepth { u, v, depth_m: raw });
            }
            let mut depth = raw as f64;
            if depth <= 0.0 {
                continue;
            }
            if noise.enabled {
                if noise.dropout > 0.0 && rng.gen::<f64>() < noise.dropout {
                    continue;
                }
                let std = noise.std_m + noise.std_quadratic_per_m * depth * depth;
                depth += std * standard.sample(rng);
                if depth <= 0.0 {
                    continue;
                }
            }
            let p = camera.back_project(u as f64 + 0.5, v as f64 + 0.5, depth);
            let c = image.rgb[k].map(|x| x as f32 / 255.0);
            cloud.push([p.x as f32, p.y as f32, p.z as f32], c, false);
        }
    }
    Ok(cloud)
}

/// The scene cloud `W^s`: every camera back-projected, merged, cropped to the workspace box
/// and sampled to `config.scene_points` points.
pub fn scene_cloud<R: Rng + ?Sized>(
    cameras: &[Camera],
    images: &[RgbdImage],
    config: &CloudConfig,
    rng: &mut R,
) -> Result<PointCloud, CloudError> {
    config.validate()?;
    if cameras.len() != images.len() {
        return Err(CloudError::ImageMismatch {
            cameras: cameras.len(),
            images: images.len(),
        });
    }
    let mut merged = PointCloud::default();
    for (camera, image) in cameras.iter().zip(images) {
        merged.extend(&back_project(camera, image, &config.depth_noise, rng)?);
    }
    merged.crop(config.crop_min_m, config.crop_max_m);
    Ok(merged.sample(config.scene_points, rng))
}

/// One vision observation: the augmented cloud `W^s ∪ W^g` and its voxels.
#[derive(Clone, Debug)]
pub struct Observation {
    /// The augmented point cloud (scene and goal points).
    pub cloud: PointCloud,
    /// The cloud voxelized at `CloudConfig::voxel_m`.
    pub voxels: VoxelCloud,
    /// Which augmentations were drawn.
    pub applied: Applied,
}

/// Steps 3–5 of the pipeline: adds the goal cloud at `goal_rotation` (placed at
/// `config.goal_position_m`), augments and voxelizes.
pub fn observation<R: Rng + ?Sized>(
    scene: PointCloud,
    goal: &GoalCloud,
    goal_rotation: DQuat,
    config: &CloudConfig,
    rng: &mut R,
) -> Result<Observation, CloudError> {
    config.validate()?;
    let mut cloud = scene;
    let position = glam::DVec3::from_array(config.goal_position_m);
    cloud.extend(&goal.placed(goal_rotation, position));
    let applied = augment(&mut cloud, &config.augment, rng)?;
    let voxels = voxelize(&cloud, config.voxel_m)?;
    Ok(Observation {
        cloud,
        voxels,
        applied,
    })
}

#[cfg(test)]
mod tests;
