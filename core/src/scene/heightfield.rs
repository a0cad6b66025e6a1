//! Height-field terrain: a grid of heights over a rectangle, for static geoms (MuJoCo's
//! `hfield`, parry's `HeightField`).

use serde::{Deserialize, Serialize};

use crate::geometry::TriMesh;
use glam::DVec3;

/// Most samples a height field may hold (4096 × 4096), checked before anything is built.
pub const MAX_HEIGHT_FIELD_SAMPLES: usize = 1 << 24;

/// Heights over the rectangle `[−half_x, half_x] × [−half_y, half_y]` of the geom frame's xy
/// plane, sampled on a regular `nrow × ncol` grid: `heights_m[r·ncol + c]` is the height (along
/// the geom's z) at `x = (2c/(ncol−1) − 1)·half_x`, `y = (2r/(nrow−1) − 1)·half_y`, so rows run
/// along +y (MuJoCo's `hfield` layout). Each grid cell is two triangles. Static geoms only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeightField {
    /// Rows of the grid (along y), ≥ 2.
    pub nrow: usize,
    /// Columns of the grid (along x), ≥ 2.
    pub ncol: usize,
    /// Heights, m, row-major (see the type's docs).
    pub heights_m: Vec<f64>,
    /// Half the extent along x and y, m.
    pub half_extents_m: [f64; 2],
}

impl HeightField {
    /// Why the grid is unusable, if it is.
    pub fn problem(&self) -> Option<String> {
        if self.nrow < 2 || self.ncol < 2 {
            return Some(format!(
                "height field needs at least 2 × 2 samples, got {} × {}",
                self.nrow, self.ncol
            ));
        }
        let samples = self.nrow.checked_mul(self.ncol);
        if samples.is_none_or(|n| n > MAX_HEIGHT_FIELD_SAMPLES) {
            return Some(format!(
                "height field of {} × {} samples is larger than {MAX_HEIGHT_FIELD_SAMPLES}",
                self.nrow, self.ncol
            ));
        }
        if samples != Some(self.heights_m.len()) {
            return Some(format!(
                "height field of {} × {} samples has {} heights",
                self.nrow,
                self.ncol,
                self.heights_m.len()
            ));
        }
        if !self.heights_m.iter().all(|h| h.is_finite()) {
            return Some("height field has non-finite heights".into());
        }
        if !self
            .half_extents_m
            .iter()
            .all(|&h| h.is_finite() && h > 0.0)
        {
            return Some(format!(
                "height field half extents must be positive, got {:?}",
                self.half_extents_m
            ));
        }
        None
    }

    /// The grid point of row `r`, column `c`, geom frame, m.
    pub fn point(&self, r: usize, c: usize) -> DVec3 {
        let [hx, hy] = self.half_extents_m;
        let u = 2.0 * c as f64 / (self.ncol - 1) as f64 - 1.0;
        let v = 2.0 * r as f64 / (self.nrow - 1) as f64 - 1.0;
        DVec3::new(u * hx, v * hy, self.heights_m[r * self.ncol + c])
    }

    /// The surface as triangles, counter-clockwise seen from above (+z).
    pub fn surface(&self) -> TriMesh {
        let mut vertices = Vec::with_capacity(self.nrow * self.ncol);
        for r in 0..self.nrow {
            for c in 0..self.ncol {
                vertices.push(self.point(r, c));
            }
        }
        let index = |r: usize, c: usize| (r * self.ncol + c) as u32;
        let mut triangles = Vec::with_capacity(2 * (self.nrow - 1) * (self.ncol - 1));
        for r in 0..self.nrow - 1 {
            for c in 0..self.ncol - 1 {
                let (a, b) = (index(r, c), index(r, c + 1));
                let (d, e) = (index(r + 1, c), index(r + 1, c + 1));
                triangles.push([a, b, e]);
                triangles.push([a, e, d]);
            }
        }
        TriMesh::new(vertices, triangles)
    }

    /// Lowest and highest heights, m.
    pub fn height_range_m(&self) -> [f64; 2] {
        self.heights_m
            .iter()
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], &h| {
                [lo.min(h), hi.max(h)]
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_run_along_y_and_the_surface_faces_up() {
        let field = HeightField {
            nrow: 3,
            ncol: 2,
            heights_m: vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5],
            half_extents_m: [1.0, 2.0],
        };
        assert!(field.problem().is_none());
        assert_eq!(field.point(0, 0), DVec3::new(-1.0, -2.0, 0.0));
        assert_eq!(field.point(2, 1), DVec3::new(1.0, 2.0, 0.5));
        assert_eq!(field.point(1, 0), DVec3::new(-1.0, 0.0, 0.2));
        let mesh = field.surface();
        assert_eq!(mesh.triangles.len(), 4);
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| mesh.vertices_m[i as usize]);
            assert!((b - a).cross(c - a).z > 0.0, "{t:?} faces down");
        }
        assert_eq!(field.height_range_m(), [0.0, 0.5]);
        let short = HeightField {
            heights_m: vec![0.0; 5],
            ..field.clone()
        };
        assert!(short.problem().unwrap().contains("has 5 heights"));
        let flat = HeightField {
            half_extents_m: [0.0, 1.0],
            ..field
        };
        assert!(flat.problem().is_some());
    }
}
