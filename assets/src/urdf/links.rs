//! Per-link import: collision geometry (primitives, cylinders as hulls, meshes through the
//! caller's [`MeshLoader`]) and mass properties (checked, repaired where established loaders
//! repair them).

use super::*;

/// The collision geoms of a link; geoms without a name are called `{body_name}_collision{i}`
/// (`body_name` differs from the link's name when a reserved name was replaced).
pub(super) fn import_collisions(
    link: &urdf_rs::Link,
    body_name: &str,
    options: &UrdfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<Vec<Geom>, UrdfError> {
    let mut geoms = Vec::new();
    for (ci, collision) in link.collision.iter().enumerate() {
        let base_name = collision
            .name
            .clone()
            .unwrap_or_else(|| format!("{body_name}_collision{ci}"));
        let origin = pose_of(&collision.origin);
        let invalid = |what: &'static str, value: String| UrdfError::InvalidValue {
            link: link.name.clone(),
            what,
            value,
        };
        let shapes: Vec<(Shape, Pose)> = match &collision.geometry {
            urdf_rs::Geometry::Box { size } => vec![(
                Shape::Box {
                    half_extents_m: DVec3::from_array(size.0) / 2.0,
                },
                origin,
            )],
            urdf_rs::Geometry::Sphere { radius } => {
                vec![(Shape::Sphere { radius_m: *radius }, origin)]
            }
            urdf_rs::Geometry::Capsule { radius, length } => vec![(
                Shape::Capsule {
                    radius_m: *radius,
                    half_length_m: length / 2.0,
                },
                origin,
            )],
            urdf_rs::Geometry::Cylinder { radius, length } => {
                if !(*radius > 0.0 && *length > 0.0) {
                    return Err(invalid("cylinder size", format!("r={radius}, l={length}")));
                }
                vec![(
                    Shape::ConvexHull(Arc::new(cylinder_hull(*radius, *length, 32))),
                    origin,
                )]
            }
            urdf_rs::Geometry::Mesh { filename, scale } => {
                let loader = mesh_loader.ok_or_else(|| UrdfError::Mesh {
                    link: link.name.clone(),
                    filename: filename.clone(),
                    reason: "no mesh loader was given for mesh geometry".into(),
                })?;
                let scale = scale.map_or(DVec3::ONE, |s| DVec3::from_array(s.0));
                // The loader multiplies the mesh by it and decomposes the result: a NaN,
                // infinite or zero factor would hand it a degenerate mesh.
                if !scale
                    .to_array()
                    .iter()
                    .all(|s| s.is_finite() && s.abs() > 0.0 && s.abs() <= 1e6)
                {
                    return Err(invalid(
                        "mesh scale",
                        format!("{filename}: {} {} {}", scale.x, scale.y, scale.z),
                    ));
                }
                let path = resolve_mesh(
                    filename,
                    options.mesh_root.as_deref(),
                    &options.package_paths,
                )
                .map_err(|searched| UrdfError::MeshNotFound {
                    link: link.name.clone(),
                    uri: filename.clone(),
                    searched,
                })?;
                loader(&path, scale)
                    .map_err(|reason| UrdfError::Mesh {
                        link: link.name.clone(),
                        filename: filename.clone(),
                        reason,
                    })?
                    .into_iter()
                    .map(|hull| (Shape::ConvexHull(Arc::new(hull)), origin))
                    .collect()
            }
        };
        let count = shapes.len();
        for (si, (shape, pose)) in shapes.into_iter().enumerate() {
            let name = if count == 1 {
                base_name.clone()
            } else {
                format!("{base_name}_{si}")
            };
            geoms.push(Geom::new(name, shape, pose, options.friction));
        }
    }
    Ok(geoms)
}

/// Balances principal moments that violate the triangle inequality (`a + b ≥ c` for every
/// permutation, which every physical body satisfies), the way MuJoCo's compiler does with
/// `balanceinertia="true"`: all three moments become their mean (the trace is kept, and equal
/// moments satisfy the inequality). Returns `None` when the moments already satisfy it within
/// [`INERTIA_TRIANGLE_TOLERANCE`].
pub fn balance_inertia(principal: DVec3) -> Option<DVec3> {
    let [a, b, c] = principal.to_array();
    let holds = |x: f64, y: f64, z: f64| x + y >= z * (1.0 - INERTIA_TRIANGLE_TOLERANCE);
    if holds(a, b, c) && holds(b, c, a) && holds(c, a, b) {
        None
    } else {
        Some(DVec3::splat((a + b + c) / 3.0))
    }
}

pub(super) fn import_inertial(
    link: &urdf_rs::Link,
    geoms: &[Geom],
    options: &UrdfImportOptions,
    moving: bool,
) -> Result<Inertial, UrdfError> {
    let inertial = &link.inertial;
    let mass = inertial.mass.value;
    if !(mass.is_finite() && (0.0..=MAX_LINK_MASS_KG).contains(&mass)) {
        return Err(UrdfError::InvalidValue {
            link: link.name.clone(),
            what: "mass (must be finite, >= 0 and <= 1e5 kg)",
            value: format!("{mass:?} kg"),
        });
    }
    let i = &inertial.inertia;
    let tensor_in_origin = DMat3::from_cols_array(&[
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    ]);
    let all_finite = tensor_in_origin
        .to_cols_array()
        .iter()
        .all(|v| v.is_finite());
    if !all_finite {
        return Err(UrdfError::InvalidValue {
            link: link.name.clone(),
            what: "inertia",
            value: format!("{i:?}"),
        });
    }
    if mass < options.min_link_mass_kg || tensor_in_origin.to_cols_array().iter().all(|v| *v == 0.0)
    {
        // Massless helper links: give them a small, engine-friendly inertia.
        let repaired = inertial_from_geoms(geoms, mass.max(options.min_link_mass_kg), 0.01);
        if moving {
            log::warn!(
                "link `{}` moves on a joint but has mass {mass} kg and inertia {:?}: using {} kg \
                 and the inertia of its collision geometry, {:?} kg m^2",
                link.name,
                [i.ixx, i.iyy, i.izz, i.ixy, i.ixz, i.iyz],
                repaired.mass_kg,
                repaired.principal_inertia_kg_m2.to_array()
            );
        }
        return Ok(repaired);
    }
    let origin = pose_of(&inertial.origin);
    let rot = DMat3::from_quat(origin.rotation);
    let (mut principal, axes) = symmetric_eigen(rot * tensor_in_origin * rot.transpose());
    if principal.min_element() <= 0.0 {
        return Err(UrdfError::InvalidValue {
            link: link.name.clone(),
            what: "inertia (not positive definite)",
            value: format!("{i:?}"),
        });
    }
    if let Some(balanced) = balance_inertia(principal) {
        log::warn!(
            "link `{}`: principal moments of inertia {:?} kg m^2 violate the triangle inequality \
             (no rigid body has them); balanced to {:?} as MuJoCo's balanceinertia does",
            link.name,
            principal.to_array(),
            balanced.to_array()
        );
        principal = balanced;
    }
    Ok(Inertial {
        mass_kg: mass,
        com_m: origin.position_m,
        principal_inertia_kg_m2: principal,
        principal_axes: axes,
    })
}

/// A closed prism approximating a cylinder along z, with outward triangles.
pub fn cylinder_hull(radius_m: f64, length_m: f64, segments: u32) -> ConvexMesh {
    let h = length_m / 2.0;
    let mut vertices_m = Vec::with_capacity(2 * segments as usize);
    for k in 0..segments {
        let a = std::f64::consts::TAU * k as f64 / segments as f64;
        let (s, c) = a.sin_cos();
        vertices_m.push(DVec3::new(radius_m * c, radius_m * s, -h));
        vertices_m.push(DVec3::new(radius_m * c, radius_m * s, h));
    }
    let mut triangles = Vec::new();
    for k in 0..segments {
        let (b0, t0) = (2 * k, 2 * k + 1);
        let (b1, t1) = (2 * ((k + 1) % segments), 2 * ((k + 1) % segments) + 1);
        triangles.push([b0, b1, t1]);
        triangles.push([b0, t1, t0]);
        if k > 0 && k + 1 < segments {
            triangles.push([0, b1, b0]); // bottom fan, normal −z
            triangles.push([1, t0, t1]); // top fan, normal +z
        }
    }
    ConvexMesh {
        vertices_m,
        triangles,
    }
}
