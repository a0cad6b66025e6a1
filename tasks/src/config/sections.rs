//! The sections of a [`super::TaskConfig`] that belong to no other module: control, episode
//! ends, the in-air task's state bank and the `points` space's cameras.

use std::path::PathBuf;

use inhand_core::geometry::camera::{CameraConfig, Paint};
use inhand_core::geometry::cloud::CloudConfig;
use serde::{Deserialize, Serialize};

use crate::error::TaskError;

/// The relative joint-target control law (paper §2.1): `q_target += clamp(a·v_max·Δt, ±Δq_max)`.
///
/// Choice: the policy's action is normalized to `[−1, 1]` per actuator and scaled by
/// `action_speed_rad_s` (20 rad/s, the Isaac Gym Shadow-hand "dof speed scale") so that a full
/// action moves a target by `20/60 ≈ 0.333` rad per 60 Hz step, which the paper's 0.33 rad clamp
/// then bounds. With raw rad/s actions the action penalty `−0.1‖a‖²` would dwarf every other
/// reward term, so the normalized action is the one penalized and fed back to the policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    /// Joint-target speed commanded by a unit action, rad/s.
    pub action_speed_rad_s: f64,
    /// Largest change of any joint target in one control step, rad (paper: 0.33).
    pub max_target_change_rad: f64,
    /// Physics steps per control step; `None` keeps the scene's 4 (60 Hz control at 240 Hz
    /// physics). 8 gives 30 Hz, 12 gives 20 Hz (MuJoCo Playground's rate).
    pub physics_substeps: Option<u32>,
    /// One physics step, s; `None` keeps the built-in scenes' 1/240 s. A coarser step with
    /// fewer substeps keeps the control rate at less physics per control step (MuJoCo
    /// Playground's LEAP cube steps at 10 ms).
    pub physics_timestep_s: Option<f64>,
}

/// The coarsest physics step a task accepts, s: past it the hand's position servos (stiff, at
/// the finger links' small inertias) are no longer integrated stably.
pub const MAX_PHYSICS_TIMESTEP_S: f64 = 0.02;

impl ControlConfig {
    /// Duration of one control step, s: the physics step (`physics_timestep_s` or the built-in
    /// scenes' 1/240 s) times `physics_substeps` (or the scenes' own 4).
    pub fn control_period_s(&self) -> f64 {
        let mut physics = inhand_assets::shadow_hand::default_physics();
        self.apply(&mut physics);
        physics.control_period_s()
    }

    /// Sets the physics step and substeps of a scene's options where this config names them.
    pub fn apply(&self, physics: &mut inhand_core::scene::PhysicsOptions) {
        if let Some(substeps) = self.physics_substeps {
            physics.substeps = substeps;
        }
        if let Some(timestep_s) = self.physics_timestep_s {
            physics.timestep_s = timestep_s;
        }
    }

    pub(super) fn validate(&self) -> Result<(), TaskError> {
        if self.physics_substeps == Some(0) {
            return Err(TaskError::InvalidConfig {
                field: "control.physics_substeps",
                reason: "must be at least 1".into(),
            });
        }
        if let Some(dt) = self.physics_timestep_s {
            if !(dt > 0.0 && dt <= MAX_PHYSICS_TIMESTEP_S) {
                return Err(TaskError::InvalidConfig {
                    field: "control.physics_timestep_s",
                    reason: format!("must be in (0, {MAX_PHYSICS_TIMESTEP_S}] s, got {dt}"),
                });
            }
        }
        Ok(())
    }
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            action_speed_rad_s: 20.0,
            max_target_change_rad: 0.33,
            physics_substeps: None,
            physics_timestep_s: None,
        }
    }
}

/// Optional Chamfer-distance success check (paper §2.2.2, vision experiments).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChamferConfig {
    /// Success when `d_C ≤ threshold` (paper: 0.01, on clouds scaled into the unit sphere; see
    /// `object_points::rotated_chamfer` for the per-point mean we use).
    pub threshold: f64,
    /// Surface points sampled per object for the check.
    pub num_points: usize,
}

impl Default for ChamferConfig {
    fn default() -> Self {
        Self {
            threshold: 0.01,
            num_points: 1024,
        }
    }
}

/// When an episode ends.
///
/// Fall rule (the paper only says "the object falls"; our choice): the object has fallen when
/// its centre of mass is farther than `fall_distance_m` from the palm-centre site. The object
/// starts at most ≈0.15 m from that site in every task, a held or resting object stays well
/// inside, and a dropped one crosses the limit within a few control steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerminationConfig {
    /// Success threshold θ̄ on the rotation distance, rad (paper: 0.1; vision: 0.2).
    pub success_threshold_rad: f64,
    /// Also succeed when the Chamfer distance is small enough.
    pub chamfer: Option<ChamferConfig>,
    /// Fall distance from the palm centre, m.
    pub fall_distance_m: f64,
    /// Control steps after which an episode is truncated (paper: 300).
    pub max_episode_steps: usize,
    /// Lifting: consecutive steps with `Δh < h̄` that count as a successful lift. Success ends
    /// the episode on a held grasp (worth storing in the state bank) and pays `c_h2` for each
    /// step left to `max_episode_steps`, what holding on would have earned, so that ending
    /// early never pays less than avoiding success.
    pub lift_hold_steps: usize,
}

impl Default for TerminationConfig {
    /// The paper's, for a task without a table (the table tasks widen `fall_distance_m`).
    fn default() -> Self {
        Self {
            success_threshold_rad: 0.1,
            chamfer: None,
            fall_distance_m: 0.2,
            max_episode_steps: 300,
            lift_hold_steps: 10,
        }
    }
}

/// Where the palm-down in-air task draws its initial states from.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StateBankSource {
    /// A bank file written by [`crate::state_bank::StateBank::save`].
    pub path: Option<PathBuf>,
}

/// What the `points` observation space sees (paper §3.3 and appendix "Camera setup"): the
/// paper's two RGBD cameras around the hand with these intrinsics, and the cloud pipeline
/// (crop, 15 000 + 5 000 points, augmentations, 3 mm voxels). Only a learner that reads the
/// `points` space makes the cameras render.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointsConfig {
    /// Image width of both cameras, pixels.
    pub width_px: u32,
    /// Image height of both cameras, pixels.
    pub height_px: u32,
    /// Vertical field of view of both cameras, rad.
    pub vertical_fov_rad: f64,
    /// Cloud sampling, goal cloud, augmentations and voxel size.
    pub cloud: CloudConfig,
    /// How the object (and its goal cloud) is coloured: `"solid"`, one colour (the default),
    /// or `"six_directions"`, six colours by the side of the object frame a point lies on, so
    /// that a cube's faces are told apart (its symmetric poses otherwise give the same clouds).
    pub object_paint: Paint,
}

/// Smallest width and height of the `points` space's camera images, pixels.
pub const MIN_POINTS_IMAGE_PX: u32 = 24;

impl Default for PointsConfig {
    fn default() -> Self {
        let camera = CameraConfig::default();
        Self {
            width_px: camera.width_px,
            height_px: camera.height_px,
            vertical_fov_rad: camera.vertical_fov_rad,
            cloud: CloudConfig::default(),
            object_paint: Paint::Solid,
        }
    }
}

impl PointsConfig {
    /// The camera intrinsics as a template for `Camera::paper_pair` (its pose is replaced).
    pub fn camera_template(&self) -> CameraConfig {
        CameraConfig {
            width_px: self.width_px,
            height_px: self.height_px,
            vertical_fov_rad: self.vertical_fov_rad,
            ..CameraConfig::default()
        }
    }

    /// Checks the image size (at least [`MIN_POINTS_IMAGE_PX`] on each side), the field of
    /// view and the cloud settings.
    pub fn validate(&self) -> Result<(), TaskError> {
        let invalid =
            |field: &'static str, reason: String| TaskError::InvalidConfig { field, reason };
        if self.width_px.min(self.height_px) < MIN_POINTS_IMAGE_PX {
            return Err(invalid(
                "points",
                format!(
                    "width_px × height_px = {} × {} is too small to see the object (at least {MIN_POINTS_IMAGE_PX} pixels on each side; the paper's cameras are 320 × 240)",
                    self.width_px, self.height_px
                ),
            ));
        }
        inhand_core::geometry::camera::Camera::new(self.camera_template())
            .map_err(|e| invalid("points (camera)", e.to_string()))?;
        self.cloud
            .validate()
            .map_err(|e| invalid("points.cloud", e.to_string()))
    }
}
