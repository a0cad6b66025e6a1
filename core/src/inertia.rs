//! Mass properties of the scene's shapes, so that every backend is handed the same explicit
//! inertia instead of each engine deriving its own from geometry.

use glam::{DMat3, DQuat, DVec3};

use crate::scene::{Geom, Inertial, Shape};

/// Volume, centre of mass and inertia tensor (about the centre of mass, in the geom frame)
/// of a solid of unit density.
#[derive(Clone, Copy, Debug)]
pub struct UnitMassProperties {
    /// Volume, m³.
    pub volume_m3: f64,
    /// Centre of mass in the geom frame, m.
    pub com_m: DVec3,
    /// Inertia tensor about the centre of mass divided by density, m⁵ (kg·m² per kg/m³).
    pub inertia_per_density: DMat3,
}

/// Unit-density mass properties of a shape in its own frame; `None` for planes.
pub fn shape_mass_properties(shape: &Shape) -> Option<UnitMassProperties> {
    use std::f64::consts::PI;
    let diag = |v: DVec3| DMat3::from_diagonal(v);
    match shape {
        Shape::Sphere { radius_m: r } => {
            let v = 4.0 / 3.0 * PI * r.powi(3);
            Some(UnitMassProperties {
                volume_m3: v,
                com_m: DVec3::ZERO,
                inertia_per_density: diag(DVec3::splat(0.4 * v * r * r)),
            })
        }
        Shape::Box { half_extents_m: h } => {
            let v = 8.0 * h.x * h.y * h.z;
            let (x2, y2, z2) = (4.0 * h.x * h.x, 4.0 * h.y * h.y, 4.0 * h.z * h.z);
            Some(UnitMassProperties {
                volume_m3: v,
                com_m: DVec3::ZERO,
                inertia_per_density: diag(DVec3::new(y2 + z2, x2 + z2, x2 + y2) * (v / 12.0)),
            })
        }
        Shape::Capsule {
            radius_m: r,
            half_length_m: h,
        } => {
            // Cylinder of length 2h plus two hemispheres, axis z.
            let (r, h) = (*r, *h);
            let m_cyl = PI * r * r * 2.0 * h;
            let m_hemi = 2.0 / 3.0 * PI * r.powi(3);
            let i_axial = m_cyl * r * r / 2.0 + 2.0 * m_hemi * 0.4 * r * r;
            let l = 2.0 * h;
            let i_cyl_perp = m_cyl * (3.0 * r * r + l * l) / 12.0;
            // Hemisphere about its own centroid (3r/8 from the flat face), shifted to the centre.
            let i_hemi_perp_centroid = m_hemi * (0.4 - (3.0 / 8.0f64).powi(2)) * r * r;
            let d = h + 3.0 * r / 8.0;
            let i_perp = i_cyl_perp + 2.0 * (i_hemi_perp_centroid + m_hemi * d * d);
            Some(UnitMassProperties {
                volume_m3: m_cyl + 2.0 * m_hemi,
                com_m: DVec3::ZERO,
                inertia_per_density: diag(DVec3::new(i_perp, i_perp, i_axial)),
            })
        }
        Shape::ConvexHull(mesh) => {
            // Signed tetrahedra from the origin (Tonon 2004 / Mirtich-style covariance).
            let mut volume = 0.0;
            let mut first = DVec3::ZERO;
            let mut cov = DMat3::ZERO;
            let canonical =
                DMat3::from_cols_array(&[2.0, 1.0, 1.0, 1.0, 2.0, 1.0, 1.0, 1.0, 2.0]) / 120.0;
            for t in &mesh.triangles {
                let [a, b, c] = t.map(|i| mesh.vertices_m[i as usize]);
                let jac = DMat3::from_cols(a, b, c);
                let det = jac.determinant();
                volume += det / 6.0;
                first += det * (a + b + c) / 24.0;
                cov += det * (jac * canonical * jac.transpose());
            }
            if volume.abs() < 1e-15 {
                return None;
            }
            let com = first / volume;
            // Covariance about the origin -> about the centre of mass.
            let cov_com = cov - volume * outer(com, com);
            let inertia = DMat3::from_diagonal(DVec3::splat(trace(cov_com))) - cov_com;
            Some(UnitMassProperties {
                volume_m3: volume,
                com_m: com,
                inertia_per_density: inertia,
            })
        }
        Shape::Plane | Shape::HeightField(_) => None,
    }
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

fn trace(m: DMat3) -> f64 {
    m.x_axis.x + m.y_axis.y + m.z_axis.z
}

/// Mass properties of a body whose geoms are one uniform material of total mass `mass_kg`.
///
/// Bodies without volume-bearing geoms get a small sphere-like inertia so that every engine
/// accepts them (`fallback_radius_m`).
pub fn inertial_from_geoms(geoms: &[Geom], mass_kg: f64, fallback_radius_m: f64) -> Inertial {
    let parts: Vec<(UnitMassProperties, &Geom)> = geoms
        .iter()
        .filter_map(|g| shape_mass_properties(&g.shape).map(|p| (p, g)))
        .collect();
    let total_volume: f64 = parts.iter().map(|(p, _)| p.volume_m3).sum();
    if parts.is_empty() || total_volume <= 0.0 {
        let i = 0.4 * mass_kg * fallback_radius_m * fallback_radius_m;
        return Inertial {
            mass_kg,
            com_m: DVec3::ZERO,
            principal_inertia_kg_m2: DVec3::splat(i),
            principal_axes: DQuat::IDENTITY,
        };
    }
    let density = mass_kg / total_volume;
    let com = parts
        .iter()
        .map(|(p, g)| g.pose.transform_point(p.com_m) * p.volume_m3)
        .sum::<DVec3>()
        / total_volume;
    let mut inertia = DMat3::ZERO;
    for (p, g) in &parts {
        let rot = DMat3::from_quat(g.pose.rotation);
        let local = rot * p.inertia_per_density * rot.transpose() * density;
        let m = p.volume_m3 * density;
        let d = g.pose.transform_point(p.com_m) - com;
        // Parallel-axis theorem.
        inertia += local + m * (DMat3::from_diagonal(DVec3::splat(d.dot(d))) - outer(d, d));
    }
    let (principal, axes) = symmetric_eigen(inertia);
    Inertial {
        mass_kg,
        com_m: com,
        principal_inertia_kg_m2: principal.max(DVec3::splat(1e-12)),
        principal_axes: axes,
    }
}

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations. Returns the
/// eigenvalues and a proper rotation whose columns are the matching eigenvectors.
pub fn symmetric_eigen(m: DMat3) -> (DVec3, DQuat) {
    // Row-major copies: a[row][col].
    let mut a = m.transpose().to_cols_array_2d();
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale = a
        .iter()
        .flatten()
        .map(|x| x.abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    for _sweep in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off <= 1e-15 * scale {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if a[p][q].abs() <= 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = if theta == 0.0 {
                1.0
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            let mut rot = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            rot[p][p] = c;
            rot[q][q] = c;
            rot[p][q] = s;
            rot[q][p] = -s;
            a = matmul(&transpose(&rot), &matmul(&a, &rot));
            v = matmul(&v, &rot);
        }
    }
    let mut axes = DMat3::from_cols_array_2d(&transpose(&v));
    if axes.determinant() < 0.0 {
        axes.z_axis = -axes.z_axis;
    }
    (
        DVec3::new(a[0][0], a[1][1], a[2][2]),
        DQuat::from_mat3(&axes).normalize(),
    )
}

type Mat3RowMajor = [[f64; 3]; 3];

fn matmul(x: &Mat3RowMajor, y: &Mat3RowMajor) -> Mat3RowMajor {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, cell) in row.iter_mut().enumerate() {
            *cell = (0..3).map(|k| x[r][k] * y[k][c]).sum();
        }
    }
    out
}

fn transpose(x: &Mat3RowMajor) -> Mat3RowMajor {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in x.iter().enumerate() {
        for (c, &val) in row.iter().enumerate() {
            out[c][r] = val;
        }
    }
    out
}

/// The full inertia tensor in the body frame, from principal moments and axes.
pub fn inertia_tensor(inertial: &Inertial) -> DMat3 {
    let r = DMat3::from_quat(inertial.principal_axes);
    r * DMat3::from_diagonal(inertial.principal_inertia_kg_m2) * r.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Pose;
    use crate::scene::ConvexMesh;
    use std::sync::Arc;

    fn cube_hull(h: f64) -> ConvexMesh {
        let mesh = crate::geometry::mesh::TriMesh::cuboid(DVec3::splat(h));
        ConvexMesh {
            vertices_m: mesh.vertices_m,
            triangles: mesh.triangles,
        }
    }

    #[test]
    fn hull_of_cube_matches_box_formula() {
        let hull = shape_mass_properties(&Shape::ConvexHull(Arc::new(cube_hull(0.05)))).unwrap();
        let boxed = shape_mass_properties(&Shape::Box {
            half_extents_m: DVec3::splat(0.05),
        })
        .unwrap();
        assert!((hull.volume_m3 - boxed.volume_m3).abs() < 1e-12);
        assert!(hull.com_m.length() < 1e-12);
        let diff = hull.inertia_per_density - boxed.inertia_per_density;
        assert!(
            diff.to_cols_array().iter().all(|v| v.abs() < 1e-12),
            "{diff:?}"
        );
    }

    #[test]
    fn capsule_tends_to_sphere() {
        let cap = shape_mass_properties(&Shape::Capsule {
            radius_m: 0.1,
            half_length_m: 0.0,
        })
        .unwrap();
        let sph = shape_mass_properties(&Shape::Sphere { radius_m: 0.1 }).unwrap();
        assert!((cap.volume_m3 - sph.volume_m3).abs() < 1e-12);
        assert!(
            (cap.inertia_per_density.x_axis.x - sph.inertia_per_density.x_axis.x).abs() < 1e-12
        );
    }

    #[test]
    fn rotated_box_recovers_principal_moments() {
        let rot = DQuat::from_axis_angle(DVec3::new(1.0, 1.0, 0.0).normalize(), 0.6);
        let geom = Geom::new(
            "b",
            Shape::Box {
                half_extents_m: DVec3::new(0.01, 0.02, 0.03),
            },
            Pose::new(DVec3::new(0.1, 0.0, 0.0), rot),
            1.0,
        );
        let inertial = inertial_from_geoms(&[geom], 2.0, 0.01);
        assert!((inertial.com_m - DVec3::new(0.1, 0.0, 0.0)).length() < 1e-12);
        let mut got = inertial.principal_inertia_kg_m2.to_array();
        got.sort_by(f64::total_cmp);
        let m = 2.0;
        let (x, y, z) = (0.02f64, 0.04f64, 0.06f64);
        let (ix, iy, iz) = box_moments(m, x, y, z);
        let mut want = [ix, iy, iz];
        want.sort_by(f64::total_cmp);
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{got:?} vs {want:?}");
        }
        // The tensor rebuilt from principal axes equals the rotated box tensor.
        let rebuilt = inertia_tensor(&inertial);
        let r = DMat3::from_quat(rot);
        let (ix, iy, iz) = box_moments(m, x, y, z);
        let direct = r * DMat3::from_diagonal(DVec3::new(ix, iy, iz)) * r.transpose();
        let diff = rebuilt - direct;
        assert!(diff.to_cols_array().iter().all(|v| v.abs() < 1e-12));
    }

    fn box_moments(m: f64, x: f64, y: f64, z: f64) -> (f64, f64, f64) {
        (
            m * (y * y + z * z) / 12.0,
            m * (x * x + z * z) / 12.0,
            m * (x * x + y * y) / 12.0,
        )
    }
}
