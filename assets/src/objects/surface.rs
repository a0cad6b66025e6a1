//! Surface extraction and smoothing: marching tetrahedra on a sampled scalar field, then
//! Taubin (λ|μ) smoothing.
//!
//! Marching tetrahedra on the Kuhn (Freudenthal) split of every grid cube has no ambiguous
//! cases, so the surface of a field that is "outside" on the grid border is always a closed
//! 2-manifold; edge vertices are shared through their grid-edge key. Triangle winding is
//! decided from the signed volume of the grid tetrahedron, never from float normals, so it is
//! consistent even for sliver triangles.

use std::collections::HashMap;

use glam::DVec3;
use inhand_core::geometry::TriMesh;

/// A scalar field sampled on a regular grid (x fastest) with its geometry.
pub struct ScalarGrid<'a> {
    /// Grid points along x, y, z.
    pub dims: [usize; 3],
    /// One value per grid point, x fastest.
    pub values: &'a [f64],
    /// Position of grid point (0, 0, 0).
    pub origin: DVec3,
    /// Spacing per axis.
    pub spacing: DVec3,
}

/// Cube corner offsets for corner id `c`: bit 0 → x, bit 1 → y, bit 2 → z.
fn corner(c: usize) -> [usize; 3] {
    [c & 1, (c >> 1) & 1, (c >> 2) & 1]
}

/// The six tetrahedra of the Kuhn split: paths 0 → 7 along the axes in every order.
const KUHN_TETS: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// The level set `{value = iso}` with the region `value > iso` inside; triangles face out.
pub fn marching_tetrahedra(grid: &ScalarGrid, iso: f64) -> TriMesh {
    let [nx, ny, nz] = grid.dims;
    let point_id = |p: [usize; 3]| p[0] + nx * (p[1] + ny * p[2]);
    let position = |p: [usize; 3]| {
        grid.origin + DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * grid.spacing
    };
    let mut vertices = Vec::new();
    let mut edge_vertex: HashMap<(usize, usize), u32> = HashMap::new();
    let mut triangles = Vec::new();
    let mut vertex_on = |a: [usize; 3], b: [usize; 3], vertices: &mut Vec<DVec3>| -> u32 {
        let (ia, ib) = (point_id(a), point_id(b));
        let key = (ia.min(ib), ia.max(ib));
        *edge_vertex.entry(key).or_insert_with(|| {
            let (va, vb) = (grid.values[ia], grid.values[ib]);
            // Clamped so no vertex sits exactly on a grid point (no zero-length edges).
            let t = ((iso - va) / (vb - va)).clamp(0.02, 0.98);
            vertices.push(position(a).lerp(position(b), t));
            (vertices.len() - 1) as u32
        })
    };
    if nx < 2 || ny < 2 || nz < 2 || grid.values.len() != nx * ny * nz {
        return TriMesh::default();
    }
    for k in 0..nz - 1 {
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                for tet in KUHN_TETS {
                    let pts = tet.map(|c| {
                        let o = corner(c);
                        [i + o[0], j + o[1], k + o[2]]
                    });
                    let inside = pts.map(|p| grid.values[point_id(p)] > iso);
                    let n_in = inside.iter().filter(|&&b| b).count();
                    if n_in == 0 || n_in == 4 {
                        continue;
                    }
                    // Reorder: inside vertices first (n_in == 3: the outside one first).
                    let mut order: Vec<usize> = (0..4).filter(|&v| inside[v]).collect();
                    order.extend((0..4).filter(|&v| !inside[v]));
                    if n_in == 3 {
                        order.rotate_right(1);
                    }
                    let p = [pts[order[0]], pts[order[1]], pts[order[2]], pts[order[3]]];
                    let positive = tet_volume_sign(p) > 0;
                    let mut emit = |tri: [u32; 3], away_from_first: bool| {
                        // With positive tet volume, `tri` already faces away from p[0].
                        if positive == away_from_first {
                            triangles.push(tri);
                        } else {
                            triangles.push([tri[0], tri[2], tri[1]]);
                        }
                    };
                    match n_in {
                        1 | 3 => {
                            let tri = [
                                vertex_on(p[0], p[1], &mut vertices),
                                vertex_on(p[0], p[2], &mut vertices),
                                vertex_on(p[0], p[3], &mut vertices),
                            ];
                            // One inside vertex: face away from it; one outside: towards it.
                            emit(tri, n_in == 1);
                        }
                        _ => {
                            let pr = vertex_on(p[0], p[2], &mut vertices);
                            let ps = vertex_on(p[0], p[3], &mut vertices);
                            let qs = vertex_on(p[1], p[3], &mut vertices);
                            let qr = vertex_on(p[1], p[2], &mut vertices);
                            emit([pr, ps, qs], true);
                            emit([pr, qs, qr], true);
                        }
                    }
                }
            }
        }
    }
    TriMesh::new(vertices, triangles)
}

/// Sign of `det(b − a, c − a, d − a)` in exact integer arithmetic.
fn tet_volume_sign(p: [[usize; 3]; 4]) -> i64 {
    let d = |q: [usize; 3]| [0, 1, 2].map(|a| q[a] as i64 - p[0][a] as i64);
    let (u, v, w) = (d(p[1]), d(p[2]), d(p[3]));
    let det = u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
        + u[2] * (v[0] * w[1] - v[1] * w[0]);
    det.signum()
}

/// Taubin smoothing with the uniform Laplacian: alternating shrink (λ) and inflate (μ)
/// steps smooth without the volume loss of plain Laplacian smoothing.
pub fn taubin_smooth(mesh: &mut TriMesh, iterations: usize, lambda: f64, mu: f64) {
    let n = mesh.vertices_m.len();
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            neighbours[a as usize].push(b);
            neighbours[b as usize].push(a);
        }
    }
    for list in &mut neighbours {
        list.sort_unstable();
        list.dedup();
    }
    let step = |mesh: &mut TriMesh, factor: f64| {
        let old = mesh.vertices_m.clone();
        for (v, list) in mesh.vertices_m.iter_mut().zip(&neighbours) {
            if list.is_empty() {
                continue;
            }
            let mean = list.iter().map(|&i| old[i as usize]).sum::<DVec3>() / list.len() as f64;
            *v += factor * (mean - *v);
        }
    };
    for _ in 0..iterations {
        step(mesh, lambda);
        step(mesh, mu);
    }
}

/// Keeps the connected piece (through shared vertices) with the most triangles.
pub fn largest_mesh_component(mesh: &TriMesh) -> TriMesh {
    let n = mesh.vertices_m.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for t in &mesh.triangles {
        let r0 = find(&mut parent, t[0] as usize);
        for &v in &t[1..] {
            let r = find(&mut parent, v as usize);
            parent[r] = r0;
        }
    }
    let mut counts: HashMap<usize, usize> = HashMap::new();
    let roots: Vec<usize> = mesh
        .triangles
        .iter()
        .map(|t| find(&mut parent, t[0] as usize))
        .collect();
    for &r in &roots {
        *counts.entry(r).or_default() += 1;
    }
    let Some(best) = counts
        .iter()
        .max_by_key(|(root, count)| (**count, std::cmp::Reverse(**root)))
        .map(|(r, _)| *r)
    else {
        return TriMesh::default();
    };
    let triangles = mesh
        .triangles
        .iter()
        .zip(&roots)
        .filter(|(_, r)| **r == best)
        .map(|(t, _)| *t)
        .collect();
    TriMesh::new(mesh.vertices_m.clone(), triangles).compact()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere_field(n: usize, radius: f64) -> (Vec<f64>, DVec3, DVec3) {
        let h = 2.0 / (n - 1) as f64;
        let mut values = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let p = DVec3::new(i as f64, j as f64, k as f64) * h - DVec3::ONE;
                    values.push(radius - p.length());
                }
            }
        }
        (values, DVec3::splat(-1.0), DVec3::splat(h))
    }

    #[test]
    fn sphere_is_closed_outward_and_has_the_right_volume() {
        let (values, origin, spacing) = sphere_field(24, 0.7);
        let grid = ScalarGrid {
            dims: [24; 3],
            values: &values,
            origin,
            spacing,
        };
        let mut mesh = marching_tetrahedra(&grid, 0.0);
        mesh.validate_closed_manifold().unwrap();
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.7f64.powi(3);
        let v = mesh.signed_volume_m3();
        assert!((v - exact).abs() < 0.03 * exact, "{v} vs {exact}");
        taubin_smooth(&mut mesh, 10, 0.5, -0.53);
        mesh.validate_closed_manifold().unwrap();
        let v = mesh.signed_volume_m3();
        assert!((v - exact).abs() < 0.05 * exact, "smoothed {v} vs {exact}");
    }

    #[test]
    fn two_blobs_keep_the_bigger() {
        let n = 20;
        let h = 2.0 / (n - 1) as f64;
        let mut values = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let p = DVec3::new(i as f64, j as f64, k as f64) * h - DVec3::ONE;
                    let big = 0.45 - (p - DVec3::new(-0.4, 0.0, 0.0)).length();
                    let small = 0.2 - (p - DVec3::new(0.6, 0.0, 0.0)).length();
                    values.push(big.max(small));
                }
            }
        }
        let grid = ScalarGrid {
            dims: [n; 3],
            values: &values,
            origin: DVec3::splat(-1.0),
            spacing: DVec3::splat(h),
        };
        let mesh = largest_mesh_component(&marching_tetrahedra(&grid, 0.0));
        mesh.validate_closed_manifold().unwrap();
        let (lo, hi) = mesh.bbox().unwrap();
        assert!(hi.x < 0.2 && lo.x < -0.7, "{lo:?} {hi:?}");
    }
}
