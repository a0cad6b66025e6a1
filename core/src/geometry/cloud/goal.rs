//! The goal cloud `W^g`: points sampled once from the object's mesh, shown at the goal
//! orientation beside the hand.

use glam::{DQuat, DVec3};
use rand::Rng;

use super::{CloudError, PointCloud};
use crate::geometry::camera::Paint;
use crate::geometry::mesh::TriMesh;
use crate::geometry::sampling::sample_surface_points;

/// Surface points of one object in its own frame, coloured as the cameras see the object.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalCloud {
    /// Object frame, m.
    pub points_object_m: Vec<DVec3>,
    /// Linear RGB in `[0, 1]`.
    pub rgb: [f32; 3],
    /// How `rgb` is laid on the points (in the object frame), as on the object itself.
    pub paint: Paint,
}

impl GoalCloud {
    /// `n` points area-uniform on `mesh` (object frame, m; barycentric sampling as in the
    /// paper), drawn once: [`GoalCloud::placed`] only moves them.
    pub fn sample<R: Rng + ?Sized>(
        mesh: &TriMesh,
        n: usize,
        rgb: [f32; 3],
        rng: &mut R,
    ) -> Result<Self, CloudError> {
        if !rgb.iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err(CloudError::InvalidConfig(format!(
                "goal colour must lie in [0, 1], got {rgb:?}"
            )));
        }
        let points_object_m = sample_surface_points(mesh, n, rng);
        if n > 0 && points_object_m.is_empty() {
            return Err(CloudError::EmptyMesh);
        }
        Ok(Self {
            points_object_m,
            rgb,
            paint: Paint::Solid,
        })
    }

    /// The same points painted with `paint` (the object's paint, so that goal and object look
    /// alike).
    pub fn with_paint(mut self, paint: Paint) -> Self {
        self.paint = paint;
        self
    }

    /// The points as they look with the object frame at `position_m` (world) and rotated by
    /// `rotation` (object to world), flagged as goal points.
    pub fn placed(&self, rotation: DQuat, position_m: DVec3) -> PointCloud {
        let mut cloud = PointCloud::default();
        for p in &self.points_object_m {
            let w = position_m + rotation * *p;
            let rgb = self.paint.colour(self.rgb, *p);
            cloud.push([w.x as f32, w.y as f32, w.z as f32], rgb, true);
        }
        cloud
    }
}
