//! What cameras see of a scene: one visual part per geom (or a body's visual mesh), each with
//! a colour, built once per scene.

use std::sync::Arc;

use glam::DVec3;
use parry3d::math::Vector;
use parry3d::shape::TriMesh as ParryMesh;
use serde::{Deserialize, Serialize};

use super::CameraError;
use crate::geometry::mesh::TriMesh;
use crate::math::Pose;
use crate::scene::{BodyId, Joint, Scene, Shape};

/// Default colours of the parts whose geom has no `rgb`, linear RGB in `[0, 1]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ColourScheme {
    /// Bodies of the articulated tree (the hand), in their geoms' absence of a colour.
    pub articulated: [f32; 3],
    /// Static boxes, spheres, capsules and hulls (the table).
    pub static_solid: [f32; 3],
    /// Static planes (the floor).
    pub static_plane: [f32; 3],
    /// Free bodies (objects) pick `palette[fnv1a(body name) % len]`, so an object keeps its
    /// colour across scenes and runs.
    pub free_palette: Vec<[f32; 3]>,
    /// Shading: a surface shows `colour · (ambient + (1 − ambient)·|cos θ|)`, θ the angle
    /// between its normal and the viewing ray (a head light). 1 gives flat colours.
    pub ambient: f32,
}

impl Default for ColourScheme {
    fn default() -> Self {
        Self {
            articulated: [0.62, 0.62, 0.65],
            static_solid: [0.55, 0.38, 0.22],
            static_plane: [0.8, 0.8, 0.78],
            free_palette: vec![
                [0.85, 0.16, 0.14],
                [0.12, 0.47, 0.85],
                [0.18, 0.7, 0.25],
                [0.95, 0.65, 0.1],
                [0.6, 0.25, 0.75],
                [0.1, 0.75, 0.75],
                [0.9, 0.4, 0.6],
                [0.55, 0.7, 0.15],
            ],
            ambient: 0.45,
        }
    }
}

impl ColourScheme {
    fn validate(&self) -> Result<(), CameraError> {
        let ok = |c: &[f32; 3]| c.iter().all(|v| (0.0..=1.0).contains(v));
        let all = [&self.articulated, &self.static_solid, &self.static_plane];
        if !all.into_iter().chain(self.free_palette.iter()).all(ok) || self.free_palette.is_empty()
        {
            return Err(CameraError::InvalidConfig(
                "colours must lie in [0, 1] and the free palette must not be empty".into(),
            ));
        }
        if !(0.0..=1.0).contains(&self.ambient) {
            return Err(CameraError::InvalidConfig(format!(
                "ambient must lie in [0, 1], got {}",
                self.ambient
            )));
        }
        Ok(())
    }

    /// The colour of a free body called `name`.
    pub fn free_body_colour(&self, name: &str) -> [f32; 3] {
        // FNV-1a: stable across runs and platforms (std's hasher is randomly seeded).
        let hash = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        });
        self.free_palette[(hash % self.free_palette.len() as u64) as usize]
    }
}

/// How an object's surface is coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Paint {
    /// One colour (the part's `rgb`). The default.
    #[default]
    Solid,
    /// Each surface point in the colour of the direction (+x, −x, +y, −y, +z, −z of its
    /// body's frame) it lies furthest along from the body's origin ([`SIX_DIRECTION_RGB`]): a
    /// cube centred on its origin gets six face colours, so its 24 symmetric poses no longer
    /// look alike; any other shape gets six patches.
    SixDirections,
}

/// The colours of [`Paint::SixDirections`], for +x, −x, +y, −y, +z, −z (linear RGB).
pub const SIX_DIRECTION_RGB: [[f32; 3]; 6] = [
    [0.9, 0.1, 0.1],
    [0.1, 0.75, 0.2],
    [0.15, 0.3, 0.95],
    [0.95, 0.85, 0.1],
    [0.85, 0.2, 0.85],
    [0.1, 0.85, 0.85],
];

impl Paint {
    /// The colour of the surface point `point_body_m` (in its body's frame) of a part whose
    /// own colour is `rgb`.
    pub fn colour(self, rgb: [f32; 3], point_body_m: DVec3) -> [f32; 3] {
        match self {
            Paint::Solid => rgb,
            Paint::SixDirections => {
                let a = point_body_m.abs();
                let axis = if a.x >= a.y && a.x >= a.z {
                    0
                } else if a.y >= a.z {
                    1
                } else {
                    2
                };
                let negative = point_body_m[axis] < 0.0;
                SIX_DIRECTION_RGB[2 * axis + usize::from(negative)]
            }
        }
    }
}

/// The surface of one visual part in its own frame. Primitives are intersected analytically
/// (exactly, in f64); meshes through parry's BVH.
#[derive(Clone)]
pub enum PartShape {
    /// A sphere centred on the part origin.
    Sphere {
        /// Radius, m.
        radius_m: f64,
    },
    /// Along the local z axis, like [`Shape::Capsule`].
    Capsule {
        /// Radius of the cylinder and of its caps, m.
        radius_m: f64,
        /// Half the length of the cylinder part, m.
        half_length_m: f64,
    },
    /// A box centred on the part origin, aligned with its axes.
    Box {
        /// Half the side lengths along x, y, z, m.
        half_extents_m: DVec3,
    },
    /// The plane z = 0 seen from above (+z).
    Plane,
    /// A triangle mesh with its BVH (built once).
    Mesh(Arc<ParryMesh>),
}

impl std::fmt::Debug for PartShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PartShape::Sphere { radius_m } => write!(f, "Sphere({radius_m})"),
            PartShape::Capsule {
                radius_m,
                half_length_m,
            } => write!(f, "Capsule({radius_m}, {half_length_m})"),
            PartShape::Box { half_extents_m } => write!(f, "Box({half_extents_m:?})"),
            PartShape::Plane => write!(f, "Plane"),
            PartShape::Mesh(m) => write!(f, "Mesh({} triangles)", m.num_triangles()),
        }
    }
}

impl PartShape {
    /// Local bounding box `(min, max)`; `None` for the unbounded plane.
    pub fn local_bounds(&self) -> Option<(DVec3, DVec3)> {
        let sym = |h: DVec3| Some((-h, h));
        match self {
            PartShape::Sphere { radius_m } => sym(DVec3::splat(*radius_m)),
            PartShape::Capsule {
                radius_m,
                half_length_m,
            } => sym(DVec3::new(*radius_m, *radius_m, radius_m + half_length_m)),
            PartShape::Box { half_extents_m } => sym(*half_extents_m),
            PartShape::Plane => None,
            PartShape::Mesh(m) => {
                let aabb = m.local_aabb();
                let v = |p: Vector| DVec3::new(p.x as f64, p.y as f64, p.z as f64);
                Some((v(aabb.mins), v(aabb.maxs)))
            }
        }
    }
}

/// One coloured surface attached to a body (or to the world).
#[derive(Clone, Debug)]
pub struct VisualPart {
    /// Owning body; `None` for static geometry.
    pub body: Option<BodyId>,
    /// Pose in the body frame (the world for static parts).
    pub pose_in_body: Pose,
    /// The surface's shape, in the part's frame.
    pub shape: PartShape,
    /// Linear RGB in `[0, 1]`.
    pub rgb: [f32; 3],
    /// How `rgb` is laid on the surface.
    pub paint: Paint,
    /// The geom it was made from (or `"<body>/visual_mesh"`).
    pub name: String,
}

/// Everything the cameras can see of one scene. Build once; render any number of states.
#[derive(Clone, Debug)]
pub struct VisualModel {
    parts: Vec<VisualPart>,
    num_bodies: usize,
    body_names: Vec<String>,
    colours: ColourScheme,
}

impl VisualModel {
    /// One part per geom of the scene, coloured by the geom's `rgb` or the default scheme.
    pub fn new(scene: &Scene) -> Result<Self, CameraError> {
        Self::with_colours(scene, ColourScheme::default())
    }

    /// [`VisualModel::new`] with another colour scheme.
    ///
    /// Spheres, capsules, boxes and planes are drawn exactly; convex hulls become triangle
    /// meshes. A body whose collision shapes are hulls of a finer visual mesh (set objects)
    /// should get that mesh with [`VisualModel::set_body_mesh`]: hulls are fatter than the
    /// surface and distort depth.
    pub fn with_colours(scene: &Scene, colours: ColourScheme) -> Result<Self, CameraError> {
        colours.validate()?;
        let mut parts = Vec::new();
        for (b, body) in scene.bodies.iter().enumerate() {
            let default = match body.joint {
                Joint::Free(_) => colours.free_body_colour(&body.name),
                _ => colours.articulated,
            };
            for g in &body.geoms {
                parts.push(VisualPart {
                    body: Some(b),
                    pose_in_body: g.pose,
                    shape: part_shape(&g.shape, b)?,
                    rgb: g.rgb.unwrap_or(default),
                    paint: Paint::Solid,
                    name: g.name.clone(),
                });
            }
        }
        for g in &scene.static_geoms {
            let default = match g.shape {
                Shape::Plane | Shape::HeightField(_) => colours.static_plane,
                _ => colours.static_solid,
            };
            parts.push(VisualPart {
                body: None,
                pose_in_body: g.pose,
                shape: part_shape(&g.shape, usize::MAX)?,
                rgb: g.rgb.unwrap_or(default),
                paint: Paint::Solid,
                name: g.name.clone(),
            });
        }
        Ok(Self {
            parts,
            num_bodies: scene.bodies.len(),
            body_names: scene.bodies.iter().map(|b| b.name.clone()).collect(),
            colours,
        })
    }

    /// Draws `body` with `mesh` (body frame, m) instead of its collision geoms, in `rgb` or,
    /// when `None`, the colour its first geom had (the scheme's default for the body when it
    /// had none). The BVH is built here, once.
    pub fn set_body_mesh(
        &mut self,
        body: BodyId,
        mesh: &TriMesh,
        rgb: Option<[f32; 3]>,
    ) -> Result<(), CameraError> {
        if body >= self.num_bodies {
            return Err(CameraError::UnknownBody {
                body,
                bodies: self.num_bodies,
            });
        }
        mesh.validate_basic().map_err(|e| CameraError::BadMesh {
            body,
            reason: e.to_string(),
        })?;
        if let Some(c) = rgb {
            if !c.iter().all(|v| (0.0..=1.0).contains(v)) {
                return Err(CameraError::InvalidConfig(format!(
                    "mesh colour must lie in [0, 1], got {c:?}"
                )));
            }
        }
        let shape = PartShape::Mesh(Arc::new(parry_mesh(mesh, body)?));
        let previous = self
            .parts
            .iter()
            .find(|p| p.body == Some(body))
            .map(|p| p.rgb);
        let rgb = rgb
            .or(previous)
            .unwrap_or_else(|| self.colours.free_body_colour(&self.body_names[body]));
        self.parts.retain(|p| p.body != Some(body));
        let at = self
            .parts
            .iter()
            .position(|p| p.body.is_none_or(|b| b > body))
            .unwrap_or(self.parts.len());
        self.parts.insert(
            at,
            VisualPart {
                body: Some(body),
                pose_in_body: Pose::IDENTITY,
                shape,
                rgb,
                paint: Paint::Solid,
                name: format!("{}/visual_mesh", self.body_names[body]),
            },
        );
        Ok(())
    }

    /// Paints every part of `body` with `paint` (call after [`Self::set_body_mesh`]).
    pub fn set_body_paint(&mut self, body: BodyId, paint: Paint) -> Result<(), CameraError> {
        if body >= self.num_bodies {
            return Err(CameraError::UnknownBody {
                body,
                bodies: self.num_bodies,
            });
        }
        for part in self.parts.iter_mut().filter(|p| p.body == Some(body)) {
            part.paint = paint;
        }
        Ok(())
    }

    /// The parts, bodies in order then static geometry (the `part` index of an image).
    pub fn parts(&self) -> &[VisualPart] {
        &self.parts
    }

    /// Number of bodies of the scene (the length `render` expects of its poses).
    pub fn num_bodies(&self) -> usize {
        self.num_bodies
    }

    /// The colour scheme (for its shading).
    pub fn colours(&self) -> &ColourScheme {
        &self.colours
    }

    /// Colour of the first part of `body`, if it has one.
    pub fn body_colour(&self, body: BodyId) -> Option<[f32; 3]> {
        self.parts
            .iter()
            .find(|p| p.body == Some(body))
            .map(|p| p.rgb)
    }
}

/// The visual shape of a geom (`body` only names the owner in errors).
fn part_shape(shape: &Shape, body: BodyId) -> Result<PartShape, CameraError> {
    Ok(match shape {
        Shape::Sphere { radius_m } => PartShape::Sphere {
            radius_m: *radius_m,
        },
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => PartShape::Capsule {
            radius_m: *radius_m,
            half_length_m: *half_length_m,
        },
        Shape::Box { half_extents_m } => PartShape::Box {
            half_extents_m: *half_extents_m,
        },
        Shape::Plane => PartShape::Plane,
        Shape::HeightField(field) => PartShape::Mesh(Arc::new(parry_mesh(&field.surface(), body)?)),
        Shape::ConvexHull(hull) => {
            let mesh = TriMesh::new(hull.vertices_m.clone(), hull.triangles.clone());
            PartShape::Mesh(Arc::new(parry_mesh(&mesh, body)?))
        }
    })
}

fn parry_mesh(mesh: &TriMesh, body: BodyId) -> Result<ParryMesh, CameraError> {
    let vertices = mesh
        .vertices_m
        .iter()
        .map(|v| Vector::new(v.x as f32, v.y as f32, v.z as f32))
        .collect();
    ParryMesh::new(vertices, mesh.triangles.clone()).map_err(|e| CameraError::BadMesh {
        body,
        reason: e.to_string(),
    })
}
