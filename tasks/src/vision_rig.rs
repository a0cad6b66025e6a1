//! Glue between hand scenes and the engine-independent cameras and clouds of
//! [`inhand_core::geometry::camera`] and [`inhand_core::geometry::cloud`]: the paper's two
//! cameras placed around a hand scene, the object drawn with its visual mesh, one call per
//! frame. Used by the `points` space ([`crate::points_env`]), `inhand render` and
//! `examples/camera_bench.rs`.

use crate::scene_setup::MIDDLE_FINGER_BASE_BODY;
use inhand_assets::shadow_hand::HAND_BASE_BODY;
use inhand_core::geometry::camera::{Camera, CameraConfig, CameraError, RgbdImage, VisualModel};
use inhand_core::geometry::TriMesh;
use inhand_core::math::Pose;
use inhand_core::scene::BodyId;
use inhand_core::Scene;

/// The anchor of the paper's cameras in a hand scene (see
/// [`inhand_core::geometry::camera::paper_frame_to_ours`]): the rest xy of the middle-finger
/// knuckle (the palm-up spawn centre) at the rest height of the hand base; the world origin
/// for scenes without those bodies.
pub fn paper_anchor(scene: &Scene) -> [f64; 3] {
    let rest = scene.rest_poses();
    let at = |name: &str| scene.body_id(name).map(|b| rest[b].position_m);
    let knuckle = at(MIDDLE_FINGER_BASE_BODY).unwrap_or_default();
    let base_z = at(HAND_BASE_BODY).map_or(0.0, |p| p.z);
    [knuckle.x, knuckle.y, base_z]
}

/// A scene's visual model and the cameras that look at it.
#[derive(Clone, Debug)]
pub struct VisionRig {
    /// The scene's coloured surfaces.
    pub model: VisualModel,
    /// The cameras, in image order.
    pub cameras: Vec<Camera>,
}

impl VisionRig {
    /// The paper's two cameras with `template`'s intrinsics around [`paper_anchor`], and the
    /// scene's visual model with `object_mesh` (object frame, m) drawn for `object_body`.
    pub fn paper(
        scene: &Scene,
        object: Option<(BodyId, &TriMesh)>,
        template: &CameraConfig,
    ) -> Result<Self, CameraError> {
        let mut model = VisualModel::new(scene)?;
        if let Some((body, mesh)) = object {
            model.set_body_mesh(body, mesh, None)?;
        }
        let cameras = Camera::paper_pair(paper_anchor(scene), template)?.to_vec();
        Ok(Self { model, cameras })
    }

    /// Every camera's image with the bodies at `body_poses`.
    pub fn render(&self, body_poses: &[Pose]) -> Result<Vec<RgbdImage>, CameraError> {
        self.cameras
            .iter()
            .map(|c| self.model.render(c, body_poses))
            .collect()
    }
}
