//! Initial-state sampling of the four tasks (paper §3, "Setup with the upward/downward facing
//! hand"): pure functions of a random stream, so they are tested without physics.

use glam::{DQuat, DVec3};
use inhand_core::math::{random_rotation, Pose};
use rand::Rng;

use crate::config::{TaskConfig, TaskKind};
use crate::scene_setup::SceneHandles;

/// Where the object's centre of mass starts and how it is oriented.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectStart {
    /// Centre of mass, world frame, m.
    pub com_position_m: DVec3,
    /// Object orientation, world frame.
    pub orientation: DQuat,
}

impl ObjectStart {
    /// The object body pose that puts the centre of mass at `com_position_m`.
    pub fn body_pose(&self, com_local_m: DVec3) -> Pose {
        Pose::new(
            self.com_position_m - self.orientation * com_local_m,
            self.orientation,
        )
    }
}

/// Draws the object start of the `Up`, `DownTable` and `Lift` tasks.
///
/// - `Up`: centre-of-mass xy uniform in a `spawn_square_m` square centred at the middle-finger
///   knuckle, z fixed `spawn_height_up_m` above the hand base, orientation uniform in SO(3).
/// - `DownTable` / `Lift`: xy as above (under the palm-down hand), z uniform between the table
///   top and the hand (with the object's bounding radius as clearance on both sides), so the
///   object falls onto the table; orientation uniform in SO(3).
///
/// `DownAir` starts come from the state bank, not from here; this returns the `DownTable` rule
/// for it.
pub fn sample_object_start<R: Rng + ?Sized>(
    config: &TaskConfig,
    handles: &SceneHandles,
    rng: &mut R,
) -> ObjectStart {
    let half = 0.5 * config.spawn_square_m;
    let [cx, cy] = handles.spawn_centre_xy_m;
    let x = cx + rng.gen_range(-half..=half);
    let y = cy + rng.gen_range(-half..=half);
    let z = match config.kind {
        TaskKind::Up => config.spawn_height_up_m,
        _ => {
            let [lo, hi] = handles.drop_z_range_m;
            if hi > lo {
                rng.gen_range(lo..=hi)
            } else {
                lo
            }
        }
    };
    ObjectStart {
        com_position_m: DVec3::new(x, y, z),
        orientation: random_rotation(rng),
    }
}

/// Draws the goal of an episode for an object now at `current`: the task's goal distribution
/// for the reorientation tasks (see [`crate::goals`]); identity for lifting (which has no goal;
/// the goal fields of its observation are constant).
pub fn sample_goal<R: Rng + ?Sized>(config: &TaskConfig, current: DQuat, rng: &mut R) -> DQuat {
    if config.kind.is_reorientation() {
        config
            .goals
            .sample(current, config.termination.success_threshold_rad, rng)
    } else {
        DQuat::IDENTITY
    }
}

/// The default hand pose: every joint at zero clamped into its limits (straight fingers).
pub fn default_joint_positions(joint_ranges_rad: &[[f64; 2]]) -> Vec<f64> {
    joint_ranges_rad
        .iter()
        .map(|&[lo, hi]| 0.0f64.clamp(lo, hi))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene_setup::task_scene;
    use inhand_assets::scenes::ObjectSpec;
    use inhand_core::ModelLayout;
    use rand::SeedableRng;

    fn handles(kind: TaskKind) -> SceneHandles {
        let scene = task_scene(kind, &ObjectSpec::cube(0.05, 0.1, Pose::IDENTITY));
        SceneHandles::find(&scene, &ModelLayout::new(&scene)).unwrap()
    }

    #[test]
    fn up_starts_fill_the_square_at_013() {
        let config = TaskConfig::new(TaskKind::Up);
        let h = handles(TaskKind::Up);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut min_x, mut max_x) = (f64::MAX, f64::MIN);
        for _ in 0..500 {
            let s = sample_object_start(&config, &h, &mut rng);
            assert_eq!(s.com_position_m.z, 0.13);
            assert!((s.com_position_m.y - h.spawn_centre_xy_m[1]).abs() <= 0.045);
            min_x = min_x.min(s.com_position_m.x - h.spawn_centre_xy_m[0]);
            max_x = max_x.max(s.com_position_m.x - h.spawn_centre_xy_m[0]);
            assert!((s.orientation.length() - 1.0).abs() < 1e-9);
        }
        assert!((-0.045..-0.04).contains(&min_x) && (0.04..=0.045).contains(&max_x));
    }

    #[test]
    fn table_starts_are_between_hand_and_table() {
        for kind in [TaskKind::DownTable, TaskKind::Lift] {
            let config = TaskConfig::new(kind);
            let h = handles(kind);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
            for _ in 0..200 {
                let s = sample_object_start(&config, &h, &mut rng);
                let z = s.com_position_m.z;
                assert!(z - h.object_radius_m > -0.12, "above the table: {z}");
                assert!(z + h.object_radius_m < 0.0, "below the hand base: {z}");
            }
        }
    }

    #[test]
    fn body_pose_puts_the_com_where_asked() {
        let start = ObjectStart {
            com_position_m: DVec3::new(0.1, 0.0, 0.13),
            orientation: DQuat::from_rotation_x(1.0),
        };
        let com_local = DVec3::new(0.01, 0.02, -0.01);
        let pose = start.body_pose(com_local);
        assert!((pose.transform_point(com_local) - start.com_position_m).length() < 1e-12);
    }

    #[test]
    fn lift_goal_is_identity_and_default_pose_is_in_limits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (lift, up) = (
            TaskConfig::new(TaskKind::Lift),
            TaskConfig::new(TaskKind::Up),
        );
        assert_eq!(
            sample_goal(&lift, DQuat::IDENTITY, &mut rng),
            DQuat::IDENTITY
        );
        assert_ne!(sample_goal(&up, DQuat::IDENTITY, &mut rng), DQuat::IDENTITY);
        let q = default_joint_positions(&[[-1.0, 1.0], [0.2, 1.0], [-1.0, -0.5]]);
        assert_eq!(q, vec![0.0, 0.2, -0.5]);
    }
}
