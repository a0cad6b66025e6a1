//! Builds a task's scene for one object and finds the bodies and sites the task reads.

use glam::DVec3;
use inhand_assets::scenes::{hand_scene, HandSceneConfig, ObjectSpec, TABLE_BELOW_BASE_M};
use inhand_assets::shadow_hand::{
    HandMount, HandOptions, FINGERTIP_SITES, HAND_BASE_BODY, PALM_SITE,
};
use inhand_core::scene::{BodyId, Shape};
use inhand_core::{ModelLayout, Scene};

use crate::config::TaskKind;
use crate::error::TaskError;
use crate::observation::{NUM_ACTIONS, NUM_FINGERTIPS, NUM_JOINTS};

/// Body whose origin marks "the intersection of the middle finger and the palm" (the MF
/// knuckle); the palm-up spawn square is centred under it.
pub const MIDDLE_FINGER_BASE_BODY: &str = "mfknuckle";
/// Clearance kept below the palm surface when dropping objects in the palm-down tasks, m
/// (about one finger radius, so a fresh object does not start inside a straight finger).
pub const PALM_CLEARANCE_M: f64 = 0.015;

/// The scene of a task with one object.
pub fn task_scene(kind: TaskKind, object: &ObjectSpec) -> Scene {
    hand_scene(&HandSceneConfig {
        hand: HandOptions {
            mount: if kind.palm_down() {
                HandMount::PalmDown
            } else {
                HandMount::PalmUp
            },
            ..HandOptions::default()
        },
        object: Some(object.clone()),
        table: kind.has_table(),
    })
}

/// Indices and geometry facts of a task scene.
#[derive(Clone, Debug)]
pub struct SceneHandles {
    /// Body id of the object.
    pub object_body: BodyId,
    /// Body id of the hand base (the palm body).
    pub hand_base_body: BodyId,
    /// Site indices of the five fingertips, in `inhand_assets::shadow_hand::FINGERTIP_SITES` order.
    pub fingertip_sites: [usize; NUM_FINGERTIPS],
    /// Site index of the palm centre.
    pub palm_site: usize,
    /// Object centre of mass in the object body frame, m.
    pub object_com_local_m: DVec3,
    /// Radius of a sphere about the centre of mass that contains the object, m.
    pub object_radius_m: f64,
    /// World xy of the spawn-square centre, m.
    pub spawn_centre_xy_m: [f64; 2],
    /// World z range the object's centre of mass may start in for the table tasks, m.
    pub drop_z_range_m: [f64; 2],
}

impl SceneHandles {
    /// Finds everything in a scene built by [`task_scene`] (or any scene with the same names).
    pub fn find(scene: &Scene, layout: &ModelLayout) -> Result<Self, TaskError> {
        let missing = |what: &'static str, name: &str| TaskError::MissingInScene {
            what,
            name: name.to_string(),
        };
        if layout.num_joints() != NUM_JOINTS || layout.num_actuators() != NUM_ACTIONS {
            return Err(TaskError::WrongLength {
                what: "scene joints/actuators (the tasks need the 24-joint, 20-actuator hand)",
                expected: NUM_JOINTS * 100 + NUM_ACTIONS,
                got: layout.num_joints() * 100 + layout.num_actuators(),
            });
        }
        let object_body = *layout
            .free_bodies
            .first()
            .ok_or_else(|| missing("free object body", "object"))?;
        let hand_base_body = layout
            .body(HAND_BASE_BODY)
            .map_err(|_| missing("body", HAND_BASE_BODY))?;
        let mut fingertip_sites = [0; NUM_FINGERTIPS];
        for (slot, name) in fingertip_sites.iter_mut().zip(FINGERTIP_SITES) {
            *slot = layout.site(name).map_err(|_| missing("site", name))?;
        }
        let palm_site = layout
            .site(PALM_SITE)
            .map_err(|_| missing("site", PALM_SITE))?;

        let body = &scene.bodies[object_body];
        let com = body.inertial.com_m;
        let object_radius_m = body
            .geoms
            .iter()
            .map(|g| shape_extent_from(&g.shape, g.pose.position_m, g.pose.rotation, com))
            .fold(0.0, f64::max);

        let rest = scene.rest_poses();
        let palm_site_world = {
            let owner = layout.site_bodies[palm_site];
            let site = scene.bodies[owner]
                .sites
                .iter()
                .find(|s| s.name == PALM_SITE)
                .map(|s| s.pose)
                .unwrap_or_default();
            rest[owner].compose(&site).position_m
        };
        let centre = scene
            .body_id(MIDDLE_FINGER_BASE_BODY)
            .map(|b| rest[b].position_m)
            .unwrap_or(palm_site_world);
        let table_top = -TABLE_BELOW_BASE_M;
        let hand_bottom = palm_site_world.z - PALM_CLEARANCE_M;
        let (lo, hi) = (
            table_top + object_radius_m + 0.005,
            hand_bottom - object_radius_m,
        );
        let drop_z_range_m = if lo <= hi {
            [lo, hi]
        } else {
            // Too large to fit without touching: start at the middle of the gap.
            let mid = 0.5 * (table_top + hand_bottom);
            [mid, mid]
        };
        Ok(Self {
            object_body,
            hand_base_body,
            fingertip_sites,
            palm_site,
            object_com_local_m: com,
            object_radius_m,
            spawn_centre_xy_m: [centre.x, centre.y],
            drop_z_range_m,
        })
    }
}

/// Distance from `centre` to the farthest point of a shape placed at `(position, rotation)`.
fn shape_extent_from(shape: &Shape, position: DVec3, rotation: glam::DQuat, centre: DVec3) -> f64 {
    let offset = (position - centre).length();
    match shape {
        Shape::Sphere { radius_m } => offset + radius_m,
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => offset + radius_m + half_length_m,
        Shape::Box { half_extents_m } => offset + half_extents_m.length(),
        Shape::ConvexHull(mesh) => mesh
            .vertices_m
            .iter()
            .map(|v| (position + rotation * *v - centre).length())
            .fold(0.0, f64::max),
        Shape::Plane | Shape::HeightField(_) => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_core::math::Pose;

    #[test]
    fn handles_of_every_task_scene() {
        let cube = ObjectSpec::cube(0.05, 0.1, Pose::IDENTITY);
        for (kind, _) in TaskKind::ALL {
            let scene = task_scene(kind, &cube);
            scene.validate().unwrap();
            let layout = ModelLayout::new(&scene);
            let h = SceneHandles::find(&scene, &layout).unwrap();
            assert_eq!(layout.body_names[h.object_body], "object");
            assert!((h.object_radius_m - 0.025 * 3f64.sqrt()).abs() < 1e-9);
            // The spawn square is in front of the base (fingers along +x), on the hand's axis.
            assert!(h.spawn_centre_xy_m[0] > 0.05 && h.spawn_centre_xy_m[0] < 0.15);
            assert!(h.spawn_centre_xy_m[1].abs() < 0.03);
            if kind.palm_down() {
                let [lo, hi] = h.drop_z_range_m;
                assert!(lo <= hi && hi < 0.0 && lo > -TABLE_BELOW_BASE_M);
            }
        }
    }
}
