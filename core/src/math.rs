//! Rigid-body math in f64 on top of glam. Quaternions are `glam::DQuat` (stored x, y, z, w);
//! helpers convert to and from the `[w, x, y, z]` order used by MuJoCo and the hand figures.

use glam::{DQuat, DVec3};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A rigid transform: rotate, then translate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Translation, m.
    pub position_m: DVec3,
    /// Rotation (unit quaternion).
    pub rotation: DQuat,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// No rotation, no translation.
    pub const IDENTITY: Pose = Pose {
        position_m: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
    };

    /// A pose from a translation (m) and a rotation.
    pub fn new(position_m: DVec3, rotation: DQuat) -> Self {
        Self {
            position_m,
            rotation,
        }
    }

    /// A pure translation, m.
    pub fn from_position(position_m: DVec3) -> Self {
        Self::new(position_m, DQuat::IDENTITY)
    }

    /// `self * other`: the pose of a frame given in `self`'s frame, expressed in `self`'s parent.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            position_m: self.position_m + self.rotation * other.position_m,
            rotation: (self.rotation * other.rotation).normalize(),
        }
    }

    /// The inverse transform: `p.compose(&p.inverse())` is the identity.
    pub fn inverse(&self) -> Pose {
        let inv = self.rotation.conjugate();
        Pose {
            position_m: -(inv * self.position_m),
            rotation: inv,
        }
    }

    /// Maps a point (m) from this frame to the parent frame: rotate, then translate.
    pub fn transform_point(&self, point_m: DVec3) -> DVec3 {
        self.position_m + self.rotation * point_m
    }

    /// Rotates a direction from this frame to the parent frame (no translation).
    pub fn transform_vector(&self, vector: DVec3) -> DVec3 {
        self.rotation * vector
    }
}

/// Linear velocity of a frame origin and angular velocity, both in world coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity of the frame origin, m/s.
    pub linear_m_s: DVec3,
    /// Angular velocity, rad/s.
    pub angular_rad_s: DVec3,
}

/// Builds a quaternion from `[w, x, y, z]`, normalizing it.
pub fn quat_from_wxyz(wxyz: [f64; 4]) -> DQuat {
    DQuat::from_xyzw(wxyz[1], wxyz[2], wxyz[3], wxyz[0]).normalize()
}

/// `[w, x, y, z]` of a quaternion.
pub fn quat_to_wxyz(q: DQuat) -> [f64; 4] {
    [q.w, q.x, q.y, q.z]
}

/// Geodesic angle between two orientations, `2·asin(min(1, ‖vec(a·b⁻¹)‖))`, in [0, π].
pub fn rotation_distance_rad(a: DQuat, b: DQuat) -> f64 {
    let d = a * b.conjugate();
    2.0 * DVec3::new(d.x, d.y, d.z).length().min(1.0).asin()
}

/// A rotation drawn uniformly from SO(3) (Shoemake's method).
pub fn random_rotation<R: Rng + ?Sized>(rng: &mut R) -> DQuat {
    let (u1, u2, u3): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    DQuat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}

/// Every component finite.
pub fn is_finite_vec(v: DVec3) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn compose_and_inverse_round_trip() {
        let a = Pose::new(
            DVec3::new(0.1, -0.2, 0.3),
            DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7),
        );
        let p = DVec3::new(0.4, 0.5, -0.6);
        let back = a.inverse().transform_point(a.transform_point(p));
        assert!((back - p).length() < 1e-12);
        let id = a.compose(&a.inverse());
        assert!(id.position_m.length() < 1e-12);
        assert!(rotation_distance_rad(id.rotation, DQuat::IDENTITY) < 1e-7);
    }

    #[test]
    fn rotation_distance_matches_axis_angle() {
        let q = DQuat::from_axis_angle(DVec3::Z, 1.2);
        assert!((rotation_distance_rad(q, DQuat::IDENTITY) - 1.2).abs() < 1e-9);
        // q and -q are the same rotation.
        assert!(rotation_distance_rad(q, -q) < 1e-7);
    }

    #[test]
    fn random_rotations_are_unit_and_spread() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut mean_angle = 0.0;
        for _ in 0..2000 {
            let q = random_rotation(&mut rng);
            assert!((q.length() - 1.0).abs() < 1e-12);
            mean_angle += rotation_distance_rad(q, DQuat::IDENTITY) / 2000.0;
        }
        // Uniform SO(3): E[angle] = π/2 + 2/π ≈ 2.2074.
        assert!(
            (mean_angle - 2.2074).abs() < 0.05,
            "mean angle {mean_angle}"
        );
    }
}
