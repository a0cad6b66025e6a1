//! The paper's Chamfer distance between point clouds, with a k-d tree for nearest neighbours.
//!
//! `d_C = Σ_{a∈A} min_{b∈B} ‖a−b‖² + Σ_{b∈B} min_{a∈A} ‖a−b‖²` (a sum, not a mean, as in the
//! paper), computed after both clouds are scaled into the unit sphere.

use glam::DVec3;

/// Centres a cloud at its centroid and scales it so the farthest point lies on the unit sphere.
/// A cloud of identical points is only centred.
pub fn normalize_to_unit_sphere(points: &[DVec3]) -> Vec<DVec3> {
    if points.is_empty() {
        return Vec::new();
    }
    let centroid = points.iter().sum::<DVec3>() / points.len() as f64;
    let radius = points
        .iter()
        .map(|p| (*p - centroid).length())
        .fold(0.0, f64::max);
    let scale = if radius > 0.0 { 1.0 / radius } else { 1.0 };
    points.iter().map(|p| (*p - centroid) * scale).collect()
}

/// The paper's Chamfer distance: both clouds are normalized with
/// [`normalize_to_unit_sphere`] (so it compares shape and orientation, not position or size),
/// then [`chamfer_distance_raw`]. Returns `f64::INFINITY` if either cloud is empty.
pub fn chamfer_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    chamfer_distance_raw(&normalize_to_unit_sphere(a), &normalize_to_unit_sphere(b))
}

/// Sum of squared nearest-neighbour distances in both directions, without normalization.
/// Returns `f64::INFINITY` if either cloud is empty.
pub fn chamfer_distance_raw(a: &[DVec3], b: &[DVec3]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::INFINITY;
    }
    let tree_a = KdTree::new(a);
    let tree_b = KdTree::new(b);
    let a_to_b: f64 = a.iter().map(|p| tree_b.nearest_sq(*p)).sum();
    let b_to_a: f64 = b.iter().map(|p| tree_a.nearest_sq(*p)).sum();
    a_to_b + b_to_a
}

/// A static 3-d tree over a point set (implicit layout: median splits, cycling axes).
pub struct KdTree {
    points: Vec<DVec3>,
}

impl KdTree {
    /// Builds the tree over a copy of `points` (m).
    pub fn new(points: &[DVec3]) -> Self {
        let mut points = points.to_vec();
        build(&mut points, 0);
        Self { points }
    }

    /// Squared distance from `q` to the nearest point (infinite for an empty tree).
    pub fn nearest_sq(&self, q: DVec3) -> f64 {
        let mut best = f64::INFINITY;
        search(&self.points, 0, q, &mut best);
        best
    }
}

fn build(points: &mut [DVec3], depth: usize) {
    if points.len() <= 1 {
        return;
    }
    let axis = depth % 3;
    let mid = points.len() / 2;
    points.select_nth_unstable_by(mid, |a, b| a[axis].total_cmp(&b[axis]));
    let (left, rest) = points.split_at_mut(mid);
    build(left, depth + 1);
    build(&mut rest[1..], depth + 1);
}

fn search(points: &[DVec3], depth: usize, q: DVec3, best: &mut f64) {
    if points.is_empty() {
        return;
    }
    let mid = points.len() / 2;
    let p = points[mid];
    let d2 = (p - q).length_squared();
    if d2 < *best {
        *best = d2;
    }
    let axis = depth % 3;
    let diff = q[axis] - p[axis];
    let (near, far) = if diff < 0.0 {
        (&points[..mid], &points[mid + 1..])
    } else {
        (&points[mid + 1..], &points[..mid])
    };
    search(near, depth + 1, q, best);
    if diff * diff < *best {
        search(far, depth + 1, q, best);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mesh::tests::box_mesh;
    use crate::geometry::sampling::sample_surface_points;
    use glam::DQuat;
    use rand::{Rng, SeedableRng};

    fn sphere_points(n: usize, seed: u64) -> Vec<DVec3> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n)
            .map(|_| loop {
                let v = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0 - DVec3::ONE;
                if v.length_squared() > 1e-6 && v.length_squared() <= 1.0 {
                    break v.normalize() * 0.03;
                }
            })
            .collect()
    }

    #[test]
    fn kd_tree_matches_brute_force() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let pts: Vec<DVec3> = (0..500)
            .map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()))
            .collect();
        let tree = KdTree::new(&pts);
        for _ in 0..200 {
            let q = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 1.4 - DVec3::splat(0.2);
            let brute = pts
                .iter()
                .map(|p| (*p - q).length_squared())
                .fold(f64::INFINITY, f64::min);
            assert_eq!(tree.nearest_sq(q), brute);
        }
    }

    #[test]
    fn sphere_vs_itself_rotated_is_near_zero() {
        // A sphere is rotation invariant: a rotated sample of it is another sample of the
        // same surface, so d_C is only the sampling gap, far below a rotated box's.
        let n = 2000;
        let a = sphere_points(n, 1);
        let rot = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 1.1);
        let b: Vec<DVec3> = a.iter().map(|p| rot * *p).collect();
        let sphere = chamfer_distance(&a, &b);
        // Identical clouds give exactly zero.
        assert!(chamfer_distance(&a, &a).abs() < 1e-20);
        // For two independent uniform samples of n points on the unit sphere (area 4π), the
        // expected squared nearest-neighbour gap is (4π/n)/π = 4/n: the sum over both
        // directions is about 8, whatever n.
        assert!(sphere > 4.0 && sphere < 12.0, "sphere {sphere}");

        let boxm = box_mesh(DVec3::new(0.05, 0.02, 0.01));
        let mut rng = rand::rngs::StdRng::seed_from_u64(2);
        let pa = sample_surface_points(&boxm, n, &mut rng);
        let pb: Vec<DVec3> = pa.iter().map(|p| rot * *p).collect();
        let boxed = chamfer_distance(&pa, &pb);
        assert!(boxed > 10.0 * sphere, "box {boxed} vs sphere {sphere}");
    }

    #[test]
    fn box_vs_shifted_box_is_analytic() {
        // Corners of a box 2 units wide, shifted by δ (|δ| < half the corner spacing): every
        // nearest neighbour is the shifted twin, so d_C = 2·8·|δ|².
        let corners = box_mesh(DVec3::ONE).vertices_m;
        let delta = DVec3::new(0.1, -0.05, 0.2);
        let shifted: Vec<DVec3> = corners.iter().map(|p| *p + delta).collect();
        let raw = chamfer_distance_raw(&corners, &shifted);
        assert!((raw - 16.0 * delta.length_squared()).abs() < 1e-12, "{raw}");
        // The paper's normalized distance ignores the position and size of the clouds.
        let moved_scaled: Vec<DVec3> = shifted.iter().map(|p| *p * 3.0).collect();
        assert!(chamfer_distance(&corners, &moved_scaled) < 1e-20);
        assert_eq!(chamfer_distance(&corners, &[]), f64::INFINITY);
    }
}
