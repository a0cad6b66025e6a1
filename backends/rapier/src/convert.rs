//! Conversions between the core's f64 glam types and Rapier's f32 glam types.
//!
//! The core uses glam 0.30 in f64; rapier3d 0.36 uses its own glam (0.33) in f32. Values cross
//! the boundary component by component, so the two glam versions never need to agree.

use inhand_core::glam::{DQuat, DVec3};
use inhand_core::math::Pose;
use rapier3d::math::{Pose as RPose, Rotation, Vector};

/// f64 vector → Rapier vector.
pub fn vec_to_rapier(v: DVec3) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// Rapier vector → f64 vector.
pub fn vec_from_rapier(v: Vector) -> DVec3 {
    DVec3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// f64 quaternion → Rapier rotation (renormalized in f32).
pub fn quat_to_rapier(q: DQuat) -> Rotation {
    Rotation::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize()
}

/// f64 quaternion → Rapier rotation without renormalization, so that a rotation read from
/// Rapier and written back is bit-identical.
pub fn quat_to_rapier_exact(q: DQuat) -> Rotation {
    Rotation::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32)
}

/// Rapier rotation → f64 quaternion (no renormalization: exact widening).
pub fn quat_from_rapier(q: Rotation) -> DQuat {
    DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64)
}

/// Scene pose → Rapier pose.
pub fn pose_to_rapier(p: &Pose) -> RPose {
    RPose::from_parts(vec_to_rapier(p.position_m), quat_to_rapier(p.rotation))
}

/// Rapier pose → scene pose (exact widening).
pub fn pose_from_rapier(p: &RPose) -> Pose {
    Pose::new(vec_from_rapier(p.translation), quat_from_rapier(p.rotation))
}

/// A rotation taking the x axis onto the unit vector `axis` (Rapier's revolute joints turn about
/// the x axis of their joint frames).
pub fn rotation_x_to(axis: DVec3) -> DQuat {
    DQuat::from_rotation_arc(DVec3::X, axis.normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_maps_x_to_axis() {
        for axis in [
            DVec3::X,
            -DVec3::X,
            DVec3::Y,
            DVec3::new(0.3, -0.4, 0.866).normalize(),
        ] {
            let r = rotation_x_to(axis);
            assert!((r * DVec3::X - axis).length() < 1e-12, "{axis:?}");
        }
    }

    #[test]
    fn rapier_values_round_trip_exactly() {
        let v = Vector::new(0.1, -2.5e-7, 3.3);
        assert_eq!(vec_to_rapier(vec_from_rapier(v)), v);
        let q = Rotation::from_axis_angle(Vector::new(0.0, 0.6, 0.8), 0.77);
        assert_eq!(quat_to_rapier_exact(quat_from_rapier(q)), q);
    }
}
