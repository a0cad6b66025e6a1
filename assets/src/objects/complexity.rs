//! EGAD's shape-complexity measure: the entropy of the histogram of per-vertex angle deficits.
//!
//! The angle deficit of a vertex is `2π − Σ corner angles`, a discrete Gaussian curvature.
//! Flat or uniformly curved shapes concentrate the histogram (low entropy); shapes with many
//! bumps, saddles and creases spread it (high entropy).

use std::f64::consts::PI;

use inhand_core::geometry::TriMesh;

/// Histogram bins, as in EGAD.
pub const HISTOGRAM_BINS: usize = 512;
/// Deficits outside ±this range fall into the end bins, rad.
pub const DEFICIT_RANGE_RAD: f64 = PI / 2.0;

/// Angle deficit at every vertex, rad.
pub fn angle_deficits(mesh: &TriMesh) -> Vec<f64> {
    let mut sum = vec![0.0; mesh.vertices_m.len()];
    for t in 0..mesh.triangles.len() {
        let c = mesh.corners(t);
        for k in 0..3 {
            let (a, b, o) = (
                c[(k + 1) % 3] - c[k],
                c[(k + 2) % 3] - c[k],
                mesh.triangles[t][k],
            );
            let denom = a.length() * b.length();
            if denom > 0.0 {
                sum[o as usize] += (a.dot(b) / denom).clamp(-1.0, 1.0).acos();
            }
        }
    }
    sum.iter().map(|s| 2.0 * PI - s).collect()
}

/// Shannon entropy (bits) of the 512-bin angle-deficit histogram; 0 for an empty mesh.
pub fn shape_complexity(mesh: &TriMesh) -> f64 {
    let deficits = angle_deficits(mesh);
    if deficits.is_empty() {
        return 0.0;
    }
    let mut hist = [0usize; HISTOGRAM_BINS];
    for d in &deficits {
        let u = (d + DEFICIT_RANGE_RAD) / (2.0 * DEFICIT_RANGE_RAD);
        let bin = ((u * HISTOGRAM_BINS as f64).floor().max(0.0) as usize).min(HISTOGRAM_BINS - 1);
        hist[bin] += 1;
    }
    let n = deficits.len() as f64;
    hist.iter()
        .filter(|&&c| c > 0)
        .map(|&c| {
            let p = c as f64 / n;
            -p * p.log2()
        })
        .sum()
}

/// Bin of a complexity value among `bins` equal bins over `[lo, hi]` (clamped).
pub fn complexity_bin(complexity: f64, lo: f64, hi: f64, bins: usize) -> usize {
    let u = ((complexity - lo) / (hi - lo)).clamp(0.0, 1.0);
    ((u * bins as f64) as usize).min(bins.saturating_sub(1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn cube() -> TriMesh {
        TriMesh::cuboid(DVec3::ONE)
    }

    #[test]
    fn deficits_sum_to_4pi_and_a_cube_is_simple() {
        // Gauss–Bonnet: a closed genus-0 surface has total deficit 4π.
        let d = angle_deficits(&cube());
        assert!((d.iter().sum::<f64>() - 4.0 * PI).abs() < 1e-9);
        // Every cube corner has deficit π/2: one bin, zero entropy.
        assert_eq!(shape_complexity(&cube()), 0.0);
        assert_eq!(complexity_bin(5.0, 0.0, 10.0, 25), 12);
        assert_eq!(complexity_bin(99.0, 0.0, 10.0, 25), 24);
    }
}
