//! `<geom>` elements and `<asset><mesh>`: collision shapes and each geom's mass properties.
//!
//! Sizes follow MJCF: sphere `r`; capsule and cylinder `r h` (half-length) or `r` with
//! `fromto`; box half-extents; ellipsoid semi-axes; plane (world only). Cylinders become
//! 32-sided prisms ([`cylinder_hull`]) and ellipsoids 16×8 faceted hulls (their volume is
//! within 3 % of the ellipsoid's), as the scene has neither shape. Mesh geoms are the convex
//! pieces the [`MeshLoader`] returns for a mesh file, or the convex hull of an inline
//! `vertex` list (what `inhand export` writes, and what MuJoCo collides with).

use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat3, DQuat, DVec3};
use inhand_core::inertia::shape_mass_properties;
use inhand_core::math::Pose;
use inhand_core::scene::{ConvexMesh, Geom, HeightField, Shape};

use super::xml::{Attrs, Element, IGNORED_EVERYWHERE};
use super::{frames::Compiler, Ctx, MjcfError};
use crate::urdf::{cylinder_hull, resolve_mesh};

/// Where a mesh asset's vertices come from.
#[derive(Debug)]
enum MeshSource {
    File(String),
    Inline(Vec<DVec3>),
}

#[derive(Debug)]
struct MeshAsset {
    source: MeshSource,
    scale: DVec3,
    line: usize,
}

/// The `<asset><mesh>` library, loaded lazily (only meshes geoms use are read).
#[derive(Debug, Default)]
pub(super) struct MeshAssets {
    meshes: HashMap<String, MeshAsset>,
    /// `meshdir` against the model's directory.
    mesh_root: Option<PathBuf>,
    loaded: RefCell<HashMap<String, Arc<Vec<ConvexMesh>>>>,
    /// `<hfield>` assets by name.
    hfields: HashMap<String, Arc<HeightField>>,
}

impl MeshAssets {
    /// Reads every `<asset>`: meshes and height fields are kept; textures, materials and skins
    /// skipped.
    pub fn read(
        sections: &[&Element],
        compiler: &Compiler,
        model_dir: Option<&Path>,
    ) -> Result<Self, MjcfError> {
        let mesh_root = match (&compiler.mesh_dir, model_dir) {
            (Some(d), Some(m)) => Some(m.join(d)),
            (Some(d), None) => Some(d.clone()),
            (None, m) => m.map(Path::to_path_buf),
        };
        let mut out = MeshAssets {
            mesh_root,
            ..Default::default()
        };
        for section in sections {
            for el in &section.children {
                match el.name.as_str() {
                    "mesh" => {
                        let a = Attrs::new(el, None);
                        let (name, asset) = read_mesh_asset(&a)?;
                        if out.meshes.insert(name.clone(), asset).is_some() {
                            return Err(a.invalid("name", format!("mesh `{name}` defined twice")));
                        }
                    }
                    "hfield" => {
                        let a = Attrs::new(el, None);
                        let (name, field) =
                            super::hfield::read_hfield_asset(&a, out.mesh_root.as_deref())?;
                        if out.hfields.insert(name.clone(), field).is_some() {
                            return Err(a.invalid("name", format!("hfield `{name}` defined twice")));
                        }
                    }
                    "texture" | "material" | "skin" => {}
                    other => {
                        return Err(MjcfError::UnsupportedElement {
                            element: other.to_string(),
                            line: el.line,
                            hint: String::new(),
                        })
                    }
                }
            }
        }
        Ok(out)
    }

    /// The convex pieces of mesh `name` (the geom's `element`/`line` for errors).
    fn hulls(&self, name: &str, ctx: &Ctx, a: &Attrs) -> Result<Arc<Vec<ConvexMesh>>, MjcfError> {
        if let Some(h) = self.loaded.borrow().get(name) {
            return Ok(h.clone());
        }
        let asset = self
            .meshes
            .get(name)
            .ok_or_else(|| MjcfError::UnknownReference {
                element: a.element.clone(),
                kind: "mesh",
                name: name.to_string(),
                line: a.line,
            })?;
        let mesh_error = |reason: String| MjcfError::Mesh {
            mesh: name.to_string(),
            line: asset.line,
            reason,
        };
        let hulls = match &asset.source {
            MeshSource::Inline(v) => {
                let scaled: Vec<DVec3> = v.iter().map(|p| *p * asset.scale).collect();
                vec![hull_of_points(&scaled).map_err(mesh_error)?]
            }
            MeshSource::File(file) => {
                let path =
                    resolve_mesh(file, self.mesh_root.as_deref(), &ctx.options.package_paths)
                        .map_err(|searched| MjcfError::MeshNotFound {
                            mesh: name.to_string(),
                            file: file.clone(),
                            line: asset.line,
                            searched,
                        })?;
                let loader = ctx.mesh_loader.ok_or_else(|| {
                    mesh_error("no mesh loader was given for mesh geometry".into())
                })?;
                let hulls = loader(&path, asset.scale).map_err(mesh_error)?;
                if hulls.is_empty() {
                    return Err(mesh_error("the mesh has no volume".into()));
                }
                hulls
            }
        };
        let hulls = Arc::new(hulls);
        self.loaded
            .borrow_mut()
            .insert(name.to_string(), hulls.clone());
        Ok(hulls)
    }
}

fn read_mesh_asset(a: &Attrs) -> Result<(String, MeshAsset), MjcfError> {
    let file = a.str("file").map(str::to_string);
    let vertex = a.floats("vertex")?;
    let name = match (a.str("name"), &file) {
        (Some(n), _) => n.to_string(),
        (None, Some(f)) => Path::new(f)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| f.clone()),
        (None, None) => return Err(a.invalid("name", "a mesh needs a name or a file")),
    };
    let scale = a.array::<3>("scale")?.map_or(DVec3::ONE, DVec3::from_array);
    if scale.to_array().contains(&0.0) {
        return Err(a.invalid("scale", "a zero scale makes the mesh flat"));
    }
    for key in ["refpos", "refquat"] {
        if a.str(key).is_some() {
            return Err(a.invalid(key, "mesh reference frames are not supported"));
        }
    }
    let source = match (file, vertex) {
        (Some(f), None) => MeshSource::File(f),
        (None, Some(v)) if v.len() >= 12 && v.len() % 3 == 0 => MeshSource::Inline(
            v.chunks_exact(3)
                .map(|c| DVec3::new(c[0], c[1], c[2]))
                .collect(),
        ),
        (None, Some(_)) => {
            return Err(a.invalid("vertex", "needs at least 4 points of 3 numbers each"))
        }
        _ => return Err(a.invalid("file", "a mesh needs exactly one of file and vertex")),
    };
    a.finish(&[
        "content_type",
        "maxhullvert",
        "inertia",
        "smoothnormal",
        "normal",
        "texcoord",
        "face",
    ])?;
    Ok((
        name,
        MeshAsset {
            source,
            scale,
            line: a.line,
        },
    ))
}

/// The convex hull of points, keeping the given (f64) coordinates of the hull's vertices.
pub(super) fn hull_of_points(points: &[DVec3]) -> Result<ConvexMesh, String> {
    let p32: Vec<parry3d::math::Vector3> = points
        .iter()
        .map(|p| parry3d::math::Vector3::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let (hull_points, triangles) = parry3d::transformation::try_convex_hull(&p32)
        .map_err(|e| format!("no convex hull of its vertices: {e:?}"))?;
    // Map each hull vertex back to the nearest input point, so no precision is lost.
    let mut vertices_m = Vec::with_capacity(hull_points.len());
    for h in &hull_points {
        let nearest = p32
            .iter()
            .enumerate()
            .min_by(|(_, a), (_, b)| a.distance_squared(*h).total_cmp(&b.distance_squared(*h)))
            .map_or(0, |(i, _)| i);
        vertices_m.push(points[nearest]);
    }
    if triangles.len() < 4 {
        return Err("its vertices span no volume".into());
    }
    Ok(ConvexMesh {
        vertices_m,
        triangles,
    })
}

/// A faceted ellipsoid with semi-axes `r`, as a convex hull (latitude-longitude grid).
pub(super) fn ellipsoid_hull(r: DVec3) -> ConvexMesh {
    const AROUND: u32 = 16;
    const RINGS: u32 = 8;
    let mut vertices_m = vec![DVec3::new(0.0, 0.0, r.z)];
    for ring in 1..RINGS {
        let polar = std::f64::consts::PI * ring as f64 / RINGS as f64;
        for k in 0..AROUND {
            let az = std::f64::consts::TAU * k as f64 / AROUND as f64;
            let d = DVec3::new(polar.sin() * az.cos(), polar.sin() * az.sin(), polar.cos());
            vertices_m.push(d * r);
        }
    }
    vertices_m.push(DVec3::new(0.0, 0.0, -r.z));
    let bottom = vertices_m.len() as u32 - 1;
    let at = |ring: u32, k: u32| 1 + (ring - 1) * AROUND + k % AROUND;
    let mut triangles = Vec::new();
    for k in 0..AROUND {
        triangles.push([0, at(1, k), at(1, k + 1)]);
        for ring in 1..RINGS - 1 {
            let (a, b, c, d) = (
                at(ring, k),
                at(ring + 1, k),
                at(ring + 1, k + 1),
                at(ring, k + 1),
            );
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
        triangles.push([bottom, at(RINGS - 1, k + 1), at(RINGS - 1, k)]);
    }
    ConvexMesh {
        vertices_m,
        triangles,
    }
}

/// A geom's mass, centre of mass and inertia about it, in the body frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct MassPart {
    pub mass_kg: f64,
    pub com_m: DVec3,
    pub inertia_kg_m2: DMat3,
}

/// What one `<geom>` gives its body: collision geoms (none for a visual geom; several for a
/// decomposed mesh) and its mass properties.
pub(super) struct ReadGeom {
    pub geoms: Vec<Geom>,
    pub mass: Option<MassPart>,
}

/// Reads a `<geom>` with its class values; `default_name` names it when it has no name.
pub(super) fn read_geom(
    ctx: &Ctx,
    el: &Element,
    childclass: &str,
    default_name: String,
    in_world: bool,
) -> Result<ReadGeom, MjcfError> {
    let class = super::defaults::Defaults::class_of(el, childclass);
    let a = Attrs::new(el, ctx.defaults.get(class, "geom", el)?);
    a.str("class");
    let name = a.str("name").map_or(default_name, str::to_string);
    let kind = a
        .keyword(
            "type",
            &[
                "sphere",
                "capsule",
                "box",
                "cylinder",
                "ellipsoid",
                "mesh",
                "plane",
                "hfield",
                "sdf",
            ],
        )?
        .unwrap_or_else(|| "sphere".into());
    let size = a.list("size", 1, 3)?.unwrap_or_default();
    let size_at = |i: usize| -> Result<f64, MjcfError> {
        match size.get(i) {
            Some(&v) if v > 0.0 => Ok(v),
            _ => Err(a.invalid(
                "size",
                format!("a {kind} needs {} positive size value(s)", i + 1),
            )),
        }
    };
    let mut pose = ctx.compiler.pose(&a)?;
    if let Some(ft) = a.array::<6>("fromto")? {
        if !matches!(kind.as_str(), "capsule" | "cylinder") {
            return Err(a.invalid("fromto", "only capsules and cylinders are read with fromto"));
        }
        let (p0, p1) = (
            DVec3::new(ft[0], ft[1], ft[2]),
            DVec3::new(ft[3], ft[4], ft[5]),
        );
        let axis = super::frames::unit(&a, "fromto", p1 - p0)?;
        pose = Pose::new((p0 + p1) / 2.0, DQuat::from_rotation_arc(DVec3::Z, axis));
    }
    let from_to_half = a
        .array::<6>("fromto")?
        .map(|f| (DVec3::new(f[3], f[4], f[5]) - DVec3::new(f[0], f[1], f[2])).length() / 2.0);
    let half_length = |i: usize| from_to_half.map_or_else(|| size_at(i), Ok);
    let shapes: Vec<Shape> = match kind.as_str() {
        "sphere" => vec![Shape::Sphere {
            radius_m: size_at(0)?,
        }],
        "capsule" => vec![Shape::Capsule {
            radius_m: size_at(0)?,
            half_length_m: half_length(1)?,
        }],
        "cylinder" => vec![Shape::ConvexHull(Arc::new(cylinder_hull(
            size_at(0)?,
            2.0 * half_length(1)?,
            32,
        )))],
        "box" => vec![Shape::Box {
            half_extents_m: DVec3::new(size_at(0)?, size_at(1)?, size_at(2)?),
        }],
        "ellipsoid" => vec![Shape::ConvexHull(Arc::new(ellipsoid_hull(DVec3::new(
            size_at(0)?,
            size_at(1)?,
            size_at(2)?,
        ))))],
        "plane" if in_world => vec![Shape::Plane],
        "plane" => return Err(a.invalid("type", "planes may only be static (in <worldbody>)")),
        "hfield" if in_world => {
            let name = a
                .str("hfield")
                .ok_or_else(|| a.invalid("hfield", "an hfield geom names its hfield asset"))?;
            let field = ctx.meshes.hfields.get(name).ok_or_else(|| MjcfError::UnknownReference {
                element: a.element.clone(),
                kind: "hfield",
                name: name.to_string(),
                line: a.line,
            })?;
            vec![Shape::HeightField(field.clone())]
        }
        "hfield" => {
            return Err(a.invalid("type", "height fields may only be static (in <worldbody>)"))
        }
        "mesh" => {
            let mesh = a
                .str("mesh")
                .ok_or_else(|| a.invalid("mesh", "a mesh geom needs a mesh"))?
                .to_string();
            ctx.meshes
                .hulls(&mesh, ctx, &a)?
                .iter()
                .map(|h| Shape::ConvexHull(Arc::new(h.clone())))
                .collect()
        }
        other => {
            return Err(a.invalid(
                "type",
                format!("{other} geoms are not supported (sphere, capsule, box, cylinder, ellipsoid, mesh, plane, hfield are)"),
            ))
        }
    };
    let friction = a.list("friction", 1, 3)?.map_or(1.0, |f| f[0]);
    if friction < 0.0 {
        return Err(a.invalid("friction", "must be >= 0"));
    }
    let contype = a.int("contype")?.unwrap_or(1);
    let conaffinity = a.int("conaffinity")?.unwrap_or(1);
    // C ints in MuJoCo: the bit pattern is what matters.
    let (group, mask) = (contype as i32 as u32, conaffinity as i32 as u32);
    let rgb = a
        .list("rgba", 3, 4)?
        .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32]);
    let mass_attr = a.float("mass")?;
    let density = a.non_negative("density", 1000.0)?;
    if mass_attr.is_some_and(|m| m < 0.0) {
        return Err(a.invalid("mass", "must be >= 0"));
    }
    if a.tristate("shellinertia")? == Some(true) {
        return Err(a.invalid("shellinertia", "shell inertia is not supported"));
    }
    a.finish(&[IGNORED_EVERYWHERE, &["fluidshape", "fluidcoef", "fitscale"]].concat())?;

    let count = shapes.len();
    let geoms: Vec<Geom> = shapes
        .iter()
        .enumerate()
        .map(|(i, shape)| {
            let n = if count == 1 {
                name.clone()
            } else {
                format!("{name}_{i}")
            };
            let mut g = Geom::new(n, shape.clone(), pose, friction);
            g.collision_group = group;
            g.collision_mask = mask;
            g.rgb = rgb;
            g
        })
        .collect();
    let mass = if in_world {
        None
    } else {
        mass_of(&geoms, mass_attr, density)
    };
    let visual = group == 0 && mask == 0;
    Ok(ReadGeom {
        geoms: if visual { Vec::new() } else { geoms },
        mass,
    })
}

/// The mass properties of one geom's shapes: `mass` when given, else `density` × volume.
fn mass_of(geoms: &[Geom], mass_kg: Option<f64>, density: f64) -> Option<MassPart> {
    let props: Vec<_> = geoms
        .iter()
        .filter_map(|g| shape_mass_properties(&g.shape).map(|p| (p, g.pose)))
        .collect();
    let volume: f64 = props.iter().map(|(p, _)| p.volume_m3).sum();
    if volume <= 0.0 {
        return None;
    }
    let rho = mass_kg.map_or(density, |m| m / volume);
    let parts: Vec<MassPart> = props
        .iter()
        .map(|(p, pose)| {
            let r = DMat3::from_quat(pose.rotation);
            MassPart {
                mass_kg: rho * p.volume_m3,
                com_m: pose.transform_point(p.com_m),
                inertia_kg_m2: r * p.inertia_per_density * r.transpose() * rho,
            }
        })
        .collect();
    combine(&parts)
}

/// Parts summed about their joint centre of mass (parallel-axis theorem); `None` when
/// massless.
pub(super) fn combine(parts: &[MassPart]) -> Option<MassPart> {
    let mass: f64 = parts.iter().map(|p| p.mass_kg).sum();
    if mass.is_nan() || mass <= 0.0 {
        return None;
    }
    let com = parts.iter().map(|p| p.com_m * p.mass_kg).sum::<DVec3>() / mass;
    let mut inertia = DMat3::ZERO;
    for p in parts {
        let d = p.com_m - com;
        let outer = DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        inertia += p.inertia_kg_m2
            + (DMat3::from_diagonal(DVec3::splat(d.length_squared())) - outer) * p.mass_kg;
    }
    Some(MassPart {
        mass_kg: mass,
        com_m: com,
        inertia_kg_m2: inertia,
    })
}
