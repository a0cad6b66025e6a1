//! Area-weighted surface sampling of triangle meshes.

use glam::DVec3;
use rand::Rng;

use super::mesh::TriMesh;

/// `n` points uniformly distributed over the mesh surface: a triangle is picked with
/// probability proportional to its area, then a point inside it with uniform barycentric
/// coordinates (square-root warp). Returns an empty vector for a mesh without area.
pub fn sample_surface_points<R: Rng + ?Sized>(mesh: &TriMesh, n: usize, rng: &mut R) -> Vec<DVec3> {
    let areas = mesh.triangle_areas();
    let mut cumulative = Vec::with_capacity(areas.len());
    let mut total = 0.0;
    for a in &areas {
        total += a;
        cumulative.push(total);
    }
    if total.is_nan() || total <= 0.0 || mesh.triangles.is_empty() {
        return Vec::new();
    }
    (0..n)
        .map(|_| {
            let pick = rng.gen::<f64>() * total;
            let t = cumulative
                .partition_point(|&c| c <= pick)
                .min(cumulative.len() - 1);
            let [a, b, c] = mesh.corners(t);
            let (r1, r2): (f64, f64) = (rng.gen(), rng.gen());
            let s = r1.sqrt();
            a * (1.0 - s) + b * (s * (1.0 - r2)) + c * (s * r2)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mesh::tests::box_mesh;
    use rand::SeedableRng;

    #[test]
    fn samples_lie_on_the_surface_in_proportion_to_area() {
        // A 2×1×1 box: the two 2×1 pairs of faces hold 8 of the 10 area units.
        let mesh = box_mesh(DVec3::new(1.0, 0.5, 0.5));
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let pts = sample_surface_points(&mesh, 20_000, &mut rng);
        assert_eq!(pts.len(), 20_000);
        let mut on_end_caps = 0;
        for p in &pts {
            let on_face = (p.x.abs() - 1.0).abs() < 1e-12
                || (p.y.abs() - 0.5).abs() < 1e-12
                || (p.z.abs() - 0.5).abs() < 1e-12;
            assert!(on_face, "{p:?} is not on the box surface");
            if (p.x.abs() - 1.0).abs() < 1e-12 {
                on_end_caps += 1;
            }
        }
        let frac = on_end_caps as f64 / pts.len() as f64;
        assert!((frac - 0.2).abs() < 0.015, "end-cap fraction {frac}");
    }

    #[test]
    fn same_seed_same_points() {
        let mesh = box_mesh(DVec3::ONE);
        let a = sample_surface_points(&mesh, 50, &mut rand::rngs::StdRng::seed_from_u64(9));
        let b = sample_surface_points(&mesh, 50, &mut rand::rngs::StdRng::seed_from_u64(9));
        assert_eq!(a, b);
    }
}
