//! Pinhole RGBD cameras that ray cast a scene's visual geometry at given body poses.
//!
//! A [`Camera`] is placed by a position, a focus point and an up vector, with a resolution and
//! a vertical field of view ([`CameraConfig`]). A [`VisualModel`] is built once per scene (the
//! triangle meshes and their BVHs included); [`VisualModel::render`] then casts one ray per
//! pixel against the geometry at the body poses of one state. Images depend on those poses
//! only, so a state gives the same image whichever engine produced it: pass the poses of
//! [`crate::kinematics::body_poses`] for bit-identical images across engines.
//!
//! Camera frame (OpenCV): x right, y down, z forward along the optical axis; pixel `(u, v)` has
//! its centre at `(u + 0.5, v + 0.5)`, row 0 at the top of the image. Depth is the distance
//! along the optical axis (what RGBD sensors report), not along the ray; `0` marks a pixel
//! without a return.

mod raycast;
mod visual;

pub use raycast::render_points;
pub use visual::{ColourScheme, Paint, PartShape, VisualModel, VisualPart, SIX_DIRECTION_RGB};

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why a camera, a visual model or a render call was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CameraError {
    /// A camera configuration is out of range (size, field of view, clipping).
    #[error("camera config: {0}")]
    InvalidConfig(String),
    /// The body poses given do not match the visual model's bodies.
    #[error("expected {expected} body poses, got {got}")]
    WrongPoseCount {
        /// Poses required (one per body).
        expected: usize,
        /// Poses given.
        got: usize,
    },
    /// A visual part names a body that does not exist.
    #[error("body {body} does not exist (the scene has {bodies})")]
    UnknownBody {
        /// The body id given.
        body: usize,
        /// Bodies in the scene.
        bodies: usize,
    },
    /// A body's visual mesh is unusable.
    #[error("visual mesh of body {body}: {reason}")]
    BadMesh {
        /// The body id.
        body: usize,
        /// What is wrong with the mesh.
        reason: String,
    },
    /// The colours given do not match the points.
    #[error("expected {expected} point colours, got {got}")]
    WrongColourCount {
        /// Colours required (one per point).
        expected: usize,
        /// Colours given.
        got: usize,
    },
}

/// Placement and intrinsics of one pinhole camera. Lengths in m, angles in rad.
///
/// The default is the first of the paper's cameras ([`paper_camera_configs`]) around
/// [`DEFAULT_PAPER_ANCHOR_M`], at 320×240 pixels and a 0.4 rad vertical field of view: pixels
/// of about 1.4 mm at the hand, finer than the 3 mm voxels (the paper does not give its
/// intrinsics).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Optical centre, world frame, m.
    pub position_m: [f64; 3],
    /// A point on the optical axis the camera looks at, world frame, m.
    pub focus_m: [f64; 3],
    /// World direction that appears upwards in the image (need not be unit or orthogonal to
    /// the optical axis, only not parallel to it).
    pub up: [f64; 3],
    /// Image width, pixels (1 to 8192).
    pub width_px: u32,
    /// Image height, pixels (1 to 8192).
    pub height_px: u32,
    /// Full vertical field of view, rad, in (0, π). Pixels are square.
    pub vertical_fov_rad: f64,
    /// Depth beyond which nothing is seen, m.
    pub max_depth_m: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        let [first, _] = paper_camera_configs(DEFAULT_PAPER_ANCHOR_M, &Self::intrinsics_only());
        first
    }
}

impl CameraConfig {
    /// The default intrinsics at a placeholder pose (used as a template).
    fn intrinsics_only() -> Self {
        Self {
            position_m: [0.0, 0.0, 1.0],
            focus_m: [0.0; 3],
            up: [0.0, 0.0, 1.0],
            width_px: 320,
            height_px: 240,
            vertical_fov_rad: 0.4,
            max_depth_m: 3.0,
        }
    }
}

/// Largest accepted image side, pixels.
pub const MAX_IMAGE_SIDE_PX: u32 = 8192;

/// The paper's camera positions relative to the Shadow hand's base, Isaac Gym frame, m
/// (appendix "Camera setup").
pub const PAPER_CAMERA_POSITIONS_ISAAC_M: [[f64; 3]; 2] = [[-0.6, -0.39, 0.8], [0.45, -0.39, 0.8]];
/// The paper's camera focus points relative to the Shadow hand's base, Isaac Gym frame, m.
pub const PAPER_CAMERA_FOCI_ISAAC_M: [[f64; 3]; 2] = [[-0.08, -0.39, 0.15], [0.045, -0.39, 0.15]];
/// The Isaac Gym point (relative to the hand base) that [`paper_camera_configs`] maps onto the
/// anchor: the palm point under the object's start, `(0, −0.39, 0)`.
pub const PAPER_ANCHOR_ISAAC_M: [f64; 3] = [0.0, -0.39, 0.0];
/// The anchor of the built-in palm-up scene: the middle-finger knuckle's rest xy (the centre of
/// the palm-up task's spawn square) at the hand base's height (world z = 0), m.
pub const DEFAULT_PAPER_ANCHOR_M: [f64; 3] = [0.099, -0.011, 0.0];

/// Maps a point of the paper's Isaac Gym hand-base frame into ours, given the anchor.
///
/// Isaac Gym's hand task (and the paper's cameras) uses a frame whose z points up and whose
/// fingers point along −y, with the palm facing up and the object starting 0.39 m from the
/// base along −y. Our palm-up scenes put the palm frame at the world origin with the fingers
/// along +x and the palm normal along +z. So `ours = R_z(+90°)·(isaac − a_isaac) + anchor`:
/// Isaac −y becomes our +x, Isaac x becomes our y, heights stay heights, and
/// `a_isaac` = [`PAPER_ANCHOR_ISAAC_M`] (the palm point under the object's start) lands on
/// `anchor_m` (ours: the spawn centre under the object at the hand base's height,
/// [`DEFAULT_PAPER_ANCHOR_M`] in the built-in scene). Both frames measure heights from the hand
/// base, so the cameras stay 0.8 m above it and look at points 0.15 m above it.
pub fn paper_frame_to_ours(isaac_m: [f64; 3], anchor_m: [f64; 3]) -> [f64; 3] {
    let d = DVec3::from_array(isaac_m) - DVec3::from_array(PAPER_ANCHOR_ISAAC_M);
    let ours = DVec3::new(-d.y, d.x, d.z) + DVec3::from_array(anchor_m);
    ours.to_array()
}

/// The paper's two camera placements in our frame ([`paper_frame_to_ours`]), with the
/// intrinsics (resolution, field of view, range) of `template`. In the built-in scene they sit
/// on either side of the palm (world y ≈ −0.6 and +0.45), 0.8 m above it, looking down at it.
pub fn paper_camera_configs(anchor_m: [f64; 3], template: &CameraConfig) -> [CameraConfig; 2] {
    [0, 1].map(|i| CameraConfig {
        position_m: paper_frame_to_ours(PAPER_CAMERA_POSITIONS_ISAAC_M[i], anchor_m),
        focus_m: paper_frame_to_ours(PAPER_CAMERA_FOCI_ISAAC_M[i], anchor_m),
        up: [0.0, 0.0, 1.0],
        ..template.clone()
    })
}

/// A validated pinhole camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    config: CameraConfig,
    position: DVec3,
    /// Columns: the camera's x (right), y (down) and z (forward) axes in the world.
    axes: DMat3,
    /// Focal length in pixels (square pixels).
    focal_px: f64,
}

impl Camera {
    /// Checks the configuration and precomputes the camera frame.
    pub fn new(config: CameraConfig) -> Result<Self, CameraError> {
        let bad = |m: String| Err(CameraError::InvalidConfig(m));
        let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        if !(finite(&config.position_m) && finite(&config.focus_m) && finite(&config.up)) {
            return bad("position_m, focus_m and up must be finite".into());
        }
        for (what, side) in [
            ("width_px", config.width_px),
            ("height_px", config.height_px),
        ] {
            if side == 0 || side > MAX_IMAGE_SIDE_PX {
                return bad(format!(
                    "{what} must be 1..={MAX_IMAGE_SIDE_PX}, got {side}"
                ));
            }
        }
        let fov = config.vertical_fov_rad;
        if !(fov.is_finite() && fov > 1e-6 && fov < std::f64::consts::PI - 1e-6) {
            return bad(format!("vertical_fov_rad must be in (0, π), got {fov}"));
        }
        if !(config.max_depth_m.is_finite() && config.max_depth_m > 0.0) {
            return bad(format!(
                "max_depth_m must be finite and > 0, got {}",
                config.max_depth_m
            ));
        }
        let position = DVec3::from_array(config.position_m);
        let to_focus = DVec3::from_array(config.focus_m) - position;
        if to_focus.length() < 1e-9 {
            return bad("focus_m must differ from position_m".into());
        }
        let forward = to_focus.normalize();
        let right = forward.cross(DVec3::from_array(config.up));
        if right.length() < 1e-9 {
            return bad("up must not be parallel to the optical axis (or zero)".into());
        }
        let right = right.normalize();
        let down = forward.cross(right);
        let focal_px = 0.5 * config.height_px as f64 / (0.5 * fov).tan();
        Ok(Self {
            config,
            position,
            axes: DMat3::from_cols(right, down, forward),
            focal_px,
        })
    }

    /// The paper's two cameras ([`paper_camera_configs`]) with `template`'s intrinsics.
    pub fn paper_pair(
        anchor_m: [f64; 3],
        template: &CameraConfig,
    ) -> Result<[Camera; 2], CameraError> {
        let [a, b] = paper_camera_configs(anchor_m, template);
        Ok([Camera::new(a)?, Camera::new(b)?])
    }

    /// The configuration the camera was built from.
    pub fn config(&self) -> &CameraConfig {
        &self.config
    }
    /// Image width, pixels.
    pub fn width_px(&self) -> u32 {
        self.config.width_px
    }
    /// Image height, pixels.
    pub fn height_px(&self) -> u32 {
        self.config.height_px
    }
    /// Optical centre, world frame, m.
    pub fn position_m(&self) -> DVec3 {
        self.position
    }
    /// Unit optical axis, world frame.
    pub fn forward(&self) -> DVec3 {
        self.axes.z_axis
    }
    /// Focal length, pixels.
    pub fn focal_px(&self) -> f64 {
        self.focal_px
    }
    /// Principal point `(cx, cy)`, pixels: the image centre.
    pub fn principal_point_px(&self) -> (f64, f64) {
        (
            0.5 * self.config.width_px as f64,
            0.5 * self.config.height_px as f64,
        )
    }

    /// World direction through image point `(u, v)` (pixels, continuous), scaled so that its
    /// component along the optical axis is 1: `position + depth · ray` is the point at `depth`.
    pub fn ray_m_per_m(&self, u: f64, v: f64) -> DVec3 {
        let (cx, cy) = self.principal_point_px();
        self.axes * DVec3::new((u - cx) / self.focal_px, (v - cy) / self.focal_px, 1.0)
    }

    /// World point at `depth_m` along the optical axis behind image point `(u, v)`.
    pub fn back_project(&self, u: f64, v: f64, depth_m: f64) -> DVec3 {
        self.position + self.ray_m_per_m(u, v) * depth_m
    }

    /// Image point `(u, v)` (pixels, continuous) and depth (m) of a world point; `None` when
    /// the point is not in front of the camera.
    pub fn project(&self, point_m: DVec3) -> Option<(f64, f64, f64)> {
        let c = self.axes.transpose() * (point_m - self.position);
        if c.z <= 1e-9 {
            return None;
        }
        let (cx, cy) = self.principal_point_px();
        Some((
            cx + self.focal_px * c.x / c.z,
            cy + self.focal_px * c.y / c.z,
            c.z,
        ))
    }
}

/// What one camera saw: depth, colour and which visual part each pixel hit, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbdImage {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Depth along the optical axis, m; `0` where nothing was hit.
    pub depth_m: Vec<f32>,
    /// Shaded colour, 8-bit RGB (black where nothing was hit).
    pub rgb: Vec<[u8; 3]>,
    /// Index into [`VisualModel::parts`] of the surface seen, [`RgbdImage::NO_HIT`] where
    /// nothing was hit (for [`render_points`]: the point index).
    pub part: Vec<u32>,
}

impl RgbdImage {
    /// `part` value of a pixel without a return.
    pub const NO_HIT: u32 = u32::MAX;

    /// An image with no returns.
    pub fn empty(width_px: u32, height_px: u32) -> Self {
        let n = width_px as usize * height_px as usize;
        Self {
            width_px,
            height_px,
            depth_m: vec![0.0; n],
            rgb: vec![[0; 3]; n],
            part: vec![Self::NO_HIT; n],
        }
    }

    /// Row-major index of pixel `(u, v)`.
    pub fn index(&self, u: u32, v: u32) -> usize {
        v as usize * self.width_px as usize + u as usize
    }

    /// Number of pixels with a return.
    pub fn hits(&self) -> usize {
        self.depth_m.iter().filter(|&&d| d > 0.0).count()
    }
}

#[cfg(test)]
mod tests;
