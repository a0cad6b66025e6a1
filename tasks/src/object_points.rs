//! Surface points of an object's collision shapes (object body frame), for the Chamfer success
//! check. Boxes and convex hulls become triangle meshes sampled with
//! `inhand_core::geometry::sample_surface_points`; spheres and capsules are sampled directly.
//! Points are spread over shapes in proportion to their surface area.

use glam::{DQuat, DVec3};
use inhand_core::geometry::{sample_surface_points, TriMesh};
use inhand_core::math::Pose;
use inhand_core::scene::Shape;
use rand::Rng;

/// `n` points on the union of the shapes' surfaces (overlaps are not removed: a cloud for a
/// rotation-comparison metric only needs to be a fixed function of the object).
pub fn sample_shapes_surface<R: Rng + ?Sized>(
    shapes: &[(Shape, Pose)],
    n: usize,
    rng: &mut R,
) -> Vec<DVec3> {
    let areas: Vec<f64> = shapes.iter().map(|(s, _)| shape_area(s)).collect();
    let total: f64 = areas.iter().sum();
    if total.is_nan() || total <= 0.0 || n == 0 {
        return Vec::new();
    }
    let mut points = Vec::with_capacity(n);
    let mut assigned = 0;
    for (i, ((shape, pose), area)) in shapes.iter().zip(&areas).enumerate() {
        let count = if i + 1 == shapes.len() {
            n - assigned
        } else {
            ((area / total) * n as f64).round() as usize
        }
        .min(n - assigned);
        assigned += count;
        for p in sample_shape(shape, count, rng) {
            points.push(pose.transform_point(p));
        }
    }
    points
}

fn shape_area(shape: &Shape) -> f64 {
    use std::f64::consts::PI;
    match shape {
        Shape::Sphere { radius_m } => 4.0 * PI * radius_m * radius_m,
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => 4.0 * PI * radius_m * radius_m + 2.0 * PI * radius_m * 2.0 * half_length_m,
        Shape::Box { half_extents_m: h } => 8.0 * (h.x * h.y + h.y * h.z + h.x * h.z),
        Shape::ConvexHull(mesh) => {
            TriMesh::new(mesh.vertices_m.clone(), mesh.triangles.clone()).area_m2()
        }
        Shape::Plane | Shape::HeightField(_) => 0.0,
    }
}

fn sample_shape<R: Rng + ?Sized>(shape: &Shape, n: usize, rng: &mut R) -> Vec<DVec3> {
    match shape {
        Shape::Sphere { radius_m } => (0..n).map(|_| unit_sphere(rng) * *radius_m).collect(),
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => {
            let (r, h) = (*radius_m, *half_length_m);
            let caps = 4.0 * r * r;
            let side = 4.0 * r * h;
            (0..n)
                .map(|_| {
                    if rng.gen::<f64>() * (caps + side) < caps {
                        let p = unit_sphere(rng) * r;
                        p + DVec3::Z * h * p.z.signum()
                    } else {
                        let a = rng.gen_range(0.0..std::f64::consts::TAU);
                        DVec3::new(r * a.cos(), r * a.sin(), rng.gen_range(-h..=h))
                    }
                })
                .collect()
        }
        Shape::Box { half_extents_m } => sample_surface_points(&box_mesh(*half_extents_m), n, rng),
        Shape::ConvexHull(mesh) => sample_surface_points(
            &TriMesh::new(mesh.vertices_m.clone(), mesh.triangles.clone()),
            n,
            rng,
        ),
        Shape::Plane | Shape::HeightField(_) => Vec::new(),
    }
}

fn unit_sphere<R: Rng + ?Sized>(rng: &mut R) -> DVec3 {
    let z: f64 = rng.gen_range(-1.0..=1.0);
    let a = rng.gen_range(0.0..std::f64::consts::TAU);
    let s = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(s * a.cos(), s * a.sin(), z)
}

/// A box as 8 vertices and 12 outward triangles.
fn box_mesh(h: DVec3) -> TriMesh {
    let v = |x: f64, y: f64, z: f64| DVec3::new(x * h.x, y * h.y, z * h.z);
    let vertices = vec![
        v(-1.0, -1.0, -1.0),
        v(1.0, -1.0, -1.0),
        v(1.0, 1.0, -1.0),
        v(-1.0, 1.0, -1.0),
        v(-1.0, -1.0, 1.0),
        v(1.0, -1.0, 1.0),
        v(1.0, 1.0, 1.0),
        v(-1.0, 1.0, 1.0),
    ];
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    TriMesh::new(vertices, triangles)
}

/// Chamfer distance between an object cloud seen at two orientations, clouds scaled into the
/// unit sphere, as the *mean* squared nearest-neighbour distance per direction.
///
/// The paper writes sums; a sum of squared nearest-neighbour distances stays roughly constant
/// as the point count grows (≈5 for a cube turned by a symmetry at any count), so the paper's
/// threshold `d̄_C = 0.01` could never accept a symmetric pose. The per-direction mean (as
/// PyTorch3D computes it, which the paper's threshold fits) is `sum / N` for two clouds of `N`.
pub fn rotated_chamfer(points_local: &[DVec3], current: DQuat, goal: DQuat) -> f64 {
    if points_local.is_empty() {
        return f64::INFINITY;
    }
    let a: Vec<DVec3> = points_local.iter().map(|p| current * *p).collect();
    let b: Vec<DVec3> = points_local.iter().map(|p| goal * *p).collect();
    inhand_core::geometry::chamfer_distance(&a, &b) / points_local.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn box_points_on_surface_and_cube_symmetry_is_seen() {
        let shapes = vec![(
            Shape::Box {
                half_extents_m: DVec3::splat(0.025),
            },
            Pose::IDENTITY,
        )];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let pts = sample_shapes_surface(&shapes, 1024, &mut rng);
        assert_eq!(pts.len(), 1024);
        for p in &pts {
            assert!((p.abs().max_element() - 0.025).abs() < 1e-12);
        }
        let q = DQuat::from_rotation_x(0.7);
        // The same orientation: zero; a 90° turn of a cube looks the same (d_C under the
        // paper's 0.01 threshold); a 45° turn does not.
        assert!(rotated_chamfer(&pts, q, q) < 1e-12);
        let turn = |a: f64| rotated_chamfer(&pts, q, q * DQuat::from_rotation_z(a));
        let (quarter, eighth) = (
            turn(std::f64::consts::FRAC_PI_2),
            turn(std::f64::consts::FRAC_PI_4),
        );
        assert!(quarter < 0.01 && eighth > 0.01, "{quarter} vs {eighth}");
    }

    #[test]
    fn capsule_and_sphere_points_have_the_right_radius() {
        let shapes = vec![
            (
                Shape::Sphere { radius_m: 0.02 },
                Pose::from_position(DVec3::X),
            ),
            (
                Shape::Capsule {
                    radius_m: 0.01,
                    half_length_m: 0.03,
                },
                Pose::IDENTITY,
            ),
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let pts = sample_shapes_surface(&shapes, 400, &mut rng);
        assert_eq!(pts.len(), 400);
        for p in &pts {
            let on_sphere = ((*p - DVec3::X).length() - 0.02).abs() < 1e-9;
            let axis = DVec3::new(0.0, 0.0, p.z.clamp(-0.03, 0.03));
            let on_capsule = ((*p - axis).length() - 0.01).abs() < 1e-9;
            assert!(on_sphere || on_capsule, "{p:?}");
        }
    }
}
