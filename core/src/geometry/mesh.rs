//! An indexed triangle mesh in f64 with the measurements and checks object sets need.

use std::collections::HashMap;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::math::is_finite_vec;

/// Why a mesh cannot be used as a solid object.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MeshError {
    /// The mesh has no vertices or no triangles.
    #[error("mesh is empty ({vertices} vertices, {triangles} triangles)")]
    Empty {
        /// Vertex count.
        vertices: usize,
        /// Triangle count.
        triangles: usize,
    },
    /// A triangle names a vertex index past the end.
    #[error("triangle {triangle} refers to vertex {index}, but there are only {vertices}")]
    IndexOutOfBounds {
        /// The triangle's index.
        triangle: usize,
        /// The out-of-range vertex index.
        index: u32,
        /// Vertex count.
        vertices: usize,
    },
    /// A vertex (its index) has a NaN or infinite coordinate.
    #[error("vertex {0} is not finite")]
    NonFinite(usize),
    /// The mesh encloses no volume (flat, zero-area triangles …).
    #[error("mesh is degenerate: {0}")]
    Degenerate(String),
    /// Some edge is not shared by exactly two triangles.
    #[error("mesh is not a closed 2-manifold: {0}")]
    NonManifold(String),
    /// More triangles than the limit.
    #[error("mesh is too large: {triangles} triangles (limit {limit})")]
    TooLarge {
        /// Triangle count.
        triangles: usize,
        /// Largest accepted count.
        limit: usize,
    },
}

/// An indexed triangle mesh; triangles are counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriMesh {
    /// Vertex positions, m.
    pub vertices_m: Vec<DVec3>,
    /// Vertex indices of each triangle, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A mesh from its vertices (m) and triangles (unchecked).
    pub fn new(vertices_m: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Self {
        Self {
            vertices_m,
            triangles,
        }
    }

    /// An axis-aligned box centred at the origin with outward CCW faces (12 triangles).
    pub fn cuboid(half: DVec3) -> TriMesh {
        let vertices_m = (0..8)
            .map(|i| {
                DVec3::new(
                    if i & 1 == 0 { -half.x } else { half.x },
                    if i & 2 == 0 { -half.y } else { half.y },
                    if i & 4 == 0 { -half.z } else { half.z },
                )
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let triangles = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        TriMesh::new(vertices_m, triangles)
    }

    /// The three corners of triangle `t`.
    pub fn corners(&self, t: usize) -> [DVec3; 3] {
        self.triangles[t].map(|i| self.vertices_m[i as usize])
    }

    /// Axis-aligned bounding box `(min, max)`; `None` for a mesh without vertices.
    pub fn bbox(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.vertices_m.first()?;
        Some(
            self.vertices_m
                .iter()
                .fold((first, first), |(lo, hi), &v| (lo.min(v), hi.max(v))),
        )
    }

    /// Longest side of the bounding box, m (0 for an empty mesh).
    pub fn longest_side_m(&self) -> f64 {
        self.bbox().map_or(0.0, |(lo, hi)| (hi - lo).max_element())
    }

    /// Area of every triangle, m².
    pub fn triangle_areas(&self) -> Vec<f64> {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t);
                0.5 * (b - a).cross(c - a).length()
            })
            .collect()
    }

    /// Total surface area, m².
    pub fn area_m2(&self) -> f64 {
        self.triangle_areas().iter().sum()
    }

    /// Signed enclosed volume (positive for outward-oriented closed meshes), m³.
    pub fn signed_volume_m3(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Centre of the enclosed volume (falls back to the vertex mean for flat meshes).
    pub fn volume_centroid_m(&self) -> DVec3 {
        let mut volume = 0.0;
        let mut first = DVec3::ZERO;
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.corners(t);
            let det = a.dot(b.cross(c));
            volume += det;
            first += det * (a + b + c);
        }
        if volume.abs() > 1e-300 {
            first / (4.0 * volume)
        } else if self.vertices_m.is_empty() {
            DVec3::ZERO
        } else {
            self.vertices_m.iter().sum::<DVec3>() / self.vertices_m.len() as f64
        }
    }

    /// Applies `v ↦ (v + offset) · scale` to every vertex.
    pub fn translated_scaled(&self, offset: DVec3, scale: f64) -> TriMesh {
        TriMesh {
            vertices_m: self
                .vertices_m
                .iter()
                .map(|&v| (v + offset) * scale)
                .collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Reverses every triangle's winding.
    pub fn flip_orientation(&mut self) {
        for t in &mut self.triangles {
            t.swap(1, 2);
        }
    }

    /// Checks indices, finiteness and non-zero extent (no topology check).
    pub fn validate_basic(&self) -> Result<(), MeshError> {
        if self.vertices_m.len() < 4 || self.triangles.len() < 4 {
            return Err(MeshError::Empty {
                vertices: self.vertices_m.len(),
                triangles: self.triangles.len(),
            });
        }
        if let Some(i) = self.vertices_m.iter().position(|v| !is_finite_vec(*v)) {
            return Err(MeshError::NonFinite(i));
        }
        let n = self.vertices_m.len();
        for (t, tri) in self.triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(MeshError::IndexOutOfBounds {
                    triangle: t,
                    index,
                    vertices: n,
                });
            }
        }
        let (lo, hi) = self.bbox().unwrap_or_default();
        let ext = hi - lo;
        if ext.min_element() <= 1e-9 * ext.max_element().max(1e-300) {
            return Err(MeshError::Degenerate(format!(
                "flat or point-like bounding box {ext:?}"
            )));
        }
        Ok(())
    }

    /// Checks that the mesh is a closed, consistently oriented 2-manifold with positive volume:
    /// every directed edge appears once and its reverse exactly once.
    pub fn validate_closed_manifold(&self) -> Result<(), MeshError> {
        self.validate_basic()?;
        let mut directed: HashMap<(u32, u32), u32> =
            HashMap::with_capacity(self.triangles.len() * 3);
        for (t, tri) in self.triangles.iter().enumerate() {
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                return Err(MeshError::Degenerate(format!(
                    "triangle {t} repeats a vertex"
                )));
            }
            for k in 0..3 {
                let e = (tri[k], tri[(k + 1) % 3]);
                let count = directed.entry(e).or_insert(0);
                *count += 1;
                if *count > 1 {
                    return Err(MeshError::NonManifold(format!(
                        "directed edge {e:?} used twice (non-manifold or inconsistent winding)"
                    )));
                }
            }
        }
        if let Some((e, _)) = directed
            .iter()
            .find(|(e, _)| !directed.contains_key(&(e.1, e.0)))
        {
            return Err(MeshError::NonManifold(format!(
                "boundary edge {e:?} (mesh is open)"
            )));
        }
        let volume = self.signed_volume_m3();
        let scale = self.longest_side_m().powi(3);
        if volume.is_nan() || volume <= 1e-9 * scale {
            return Err(MeshError::Degenerate(format!(
                "enclosed volume {volume:e} m³ is not positive (inside-out or flat)"
            )));
        }
        Ok(())
    }

    /// Merges vertices closer than `tolerance_m` (grid hashing) and drops triangles that become
    /// degenerate. STL files and polygon soups need this before any topology check.
    pub fn weld(&self, tolerance_m: f64) -> TriMesh {
        let inv = 1.0 / tolerance_m.max(1e-300);
        let mut map: HashMap<[i64; 3], u32> = HashMap::with_capacity(self.vertices_m.len());
        let mut remap = Vec::with_capacity(self.vertices_m.len());
        let mut vertices_m = Vec::new();
        for &v in &self.vertices_m {
            let key = [
                (v.x * inv).round() as i64,
                (v.y * inv).round() as i64,
                (v.z * inv).round() as i64,
            ];
            let id = *map.entry(key).or_insert_with(|| {
                vertices_m.push(v);
                (vertices_m.len() - 1) as u32
            });
            remap.push(id);
        }
        let triangles = self
            .triangles
            .iter()
            .filter_map(|t| {
                let m = t.map(|i| remap.get(i as usize).copied().unwrap_or(u32::MAX));
                let distinct = m[0] != m[1] && m[1] != m[2] && m[0] != m[2];
                (distinct && m.iter().all(|&i| i != u32::MAX)).then_some(m)
            })
            .collect();
        TriMesh {
            vertices_m,
            triangles,
        }
    }

    /// Drops vertices no triangle uses, renumbering the rest.
    pub fn compact(&self) -> TriMesh {
        let mut remap = vec![u32::MAX; self.vertices_m.len()];
        let mut vertices_m = Vec::new();
        let triangles = self
            .triangles
            .iter()
            .map(|t| {
                t.map(|i| {
                    let slot = &mut remap[i as usize];
                    if *slot == u32::MAX {
                        vertices_m.push(self.vertices_m[i as usize]);
                        *slot = (vertices_m.len() - 1) as u32;
                    }
                    *slot
                })
            })
            .collect();
        TriMesh {
            vertices_m,
            triangles,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// An axis-aligned box (the tests' analytic reference shape).
    pub fn box_mesh(half: DVec3) -> TriMesh {
        TriMesh::cuboid(half)
    }

    #[test]
    fn box_measurements() {
        let m = box_mesh(DVec3::new(0.01, 0.02, 0.03));
        assert!((m.signed_volume_m3() - 0.02 * 0.04 * 0.06).abs() < 1e-15);
        let area = 2.0 * (0.02 * 0.04 + 0.02 * 0.06 + 0.04 * 0.06);
        assert!((m.area_m2() - area).abs() < 1e-15);
        assert!((m.longest_side_m() - 0.06).abs() < 1e-15);
        assert!(m.volume_centroid_m().length() < 1e-15);
        m.validate_closed_manifold().unwrap();
    }

    #[test]
    fn topology_errors_are_typed() {
        let mut open = box_mesh(DVec3::ONE);
        open.triangles.pop();
        assert!(matches!(
            open.validate_closed_manifold(),
            Err(MeshError::NonManifold(_))
        ));
        let mut inside_out = box_mesh(DVec3::ONE);
        inside_out.flip_orientation();
        assert!(matches!(
            inside_out.validate_closed_manifold(),
            Err(MeshError::Degenerate(_))
        ));
        let mut bad_index = box_mesh(DVec3::ONE);
        bad_index.triangles[0][0] = 99;
        assert!(matches!(
            bad_index.validate_basic(),
            Err(MeshError::IndexOutOfBounds { .. })
        ));
        assert!(matches!(
            TriMesh::default().validate_basic(),
            Err(MeshError::Empty { .. })
        ));
    }

    #[test]
    fn weld_merges_a_triangle_soup() {
        let m = box_mesh(DVec3::ONE);
        let mut soup = TriMesh::default();
        for t in 0..m.triangles.len() {
            let base = soup.vertices_m.len() as u32;
            soup.vertices_m.extend(m.corners(t));
            soup.triangles.push([base, base + 1, base + 2]);
        }
        assert!(soup.validate_closed_manifold().is_err());
        let welded = soup.weld(1e-9);
        assert_eq!(welded.vertices_m.len(), 8);
        welded.validate_closed_manifold().unwrap();
    }
}
