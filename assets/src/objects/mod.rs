//! Object sets: EGAD-like procedural shapes, daily objects, user mesh folders.
//!
//! Every set ends as a list of [`Object`]s: a shared [`BaseShape`] (a closed triangle mesh
//! normalized to a longest side of 1 and centred on its volume centroid, plus its V-HACD
//! convex hulls) and a random-scale variant of it (longest bounding-box side and mass drawn
//! as in the paper). [`Object::to_object_spec`] turns one into the compound of convex hulls
//! that both backends simulate; the visual mesh stays the original triangle mesh.
//!
//! ```no_run
//! use inhand_assets::objects::{ObjectSet, SetKind};
//! let set = ObjectSet::generate(SetKind::Egad, 50, 7, Some(std::path::Path::new("cache")))?;
//! let spec = set.objects[0].to_object_spec(inhand_core::Pose::IDENTITY);
//! # Ok::<(), inhand_assets::objects::ObjectsError>(())
//! ```

pub mod cache;
pub mod complexity;
pub mod cppn;
pub mod daily;
pub mod decompose;
pub mod egad;
pub mod folder;
pub mod manifest;
pub mod mesh_io;
pub mod render;
pub mod set;
pub mod surface;
#[cfg(test)]
mod tests;
pub mod voxel;

use std::sync::Arc;

use glam::DVec3;
use inhand_core::geometry::{sample_surface_points, TriMesh};
use inhand_core::math::Pose;
use inhand_core::scene::{ConvexMesh, Shape};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

use crate::scenes::{ObjectSpec, OBJECT_BODY};

pub use decompose::DecompositionParams;
pub use set::{BuildStats, ObjectSet, SetConfig, SetKind};

/// Errors of the object-set pipeline. Per-mesh problems are not errors: those meshes are
/// skipped and listed in [`ObjectSet::skipped`].
#[derive(Debug, Error)]
pub enum ObjectsError {
    #[error("{0}")]
    MeshIo(#[from] mesh_io::MeshIoError),
    #[error("{what} {path}: {source}")]
    Io {
        what: &'static str,
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    #[error("no usable object: {0}")]
    Empty(String),
}

/// Paper scaling: longest bounding-box side and mass, both uniform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleRange {
    pub longest_side_m: [f64; 2],
    pub mass_kg: [f64; 2],
}

impl ScaleRange {
    /// EGAD objects: l_max ∈ [0.05, 0.08] m, mass ∈ [0.05, 0.15] kg.
    pub const EGAD: ScaleRange = ScaleRange {
        longest_side_m: [0.05, 0.08],
        mass_kg: [0.05, 0.15],
    };
    /// YCB (and our daily objects): l_max ∈ [0.05, 0.12] m, mass ∈ [0.05, 0.15] kg.
    pub const YCB: ScaleRange = ScaleRange {
        longest_side_m: [0.05, 0.12],
        mass_kg: [0.05, 0.15],
    };

    fn validate(&self) -> Result<(), ObjectsError> {
        let ok = |[lo, hi]: [f64; 2]| lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi;
        if ok(self.longest_side_m) && ok(self.mass_kg) {
            Ok(())
        } else {
            Err(ObjectsError::InvalidConfig(format!(
                "scale range needs 0 < lo <= hi: {self:?}"
            )))
        }
    }

    /// Draws `(longest side, mass)`.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> (f64, f64) {
        let draw = |rng: &mut R, [lo, hi]: [f64; 2]| lo + (hi - lo) * rng.gen::<f64>();
        let side = draw(rng, self.longest_side_m);
        (side, draw(rng, self.mass_kg))
    }
}

/// One mesh of a set at unit size with its collision hulls.
#[derive(Clone, Debug)]
pub struct BaseShape {
    pub name: String,
    /// Daily class (`mug`, `box`, …), `egad`, or the folder the mesh came from.
    pub class: String,
    /// Angle-deficit entropy, bits.
    pub complexity: f64,
    /// Complexity bin among the set's bins.
    pub complexity_bin: usize,
    /// Visual mesh: closed, outward, longest side 1, volume centroid at the origin.
    pub mesh: TriMesh,
    /// Convex pieces of the collision compound, in the same frame and units as `mesh`.
    pub hulls: Vec<ConvexMesh>,
}

/// One object of a set: a base shape at one random scale and mass.
#[derive(Clone, Debug)]
pub struct Object {
    pub name: String,
    pub base: Arc<BaseShape>,
    /// Variant number among the shape's random-scale variants.
    pub variant: u32,
    /// Longest bounding-box side, m (the scale factor applied to the unit base shape).
    pub longest_side_m: f64,
    pub mass_kg: f64,
}

impl Object {
    /// The visual triangle mesh in the object frame, m.
    pub fn mesh(&self) -> TriMesh {
        self.base
            .mesh
            .translated_scaled(DVec3::ZERO, self.longest_side_m)
    }

    /// The collision hulls in the object frame, m.
    pub fn hulls(&self) -> Vec<Arc<ConvexMesh>> {
        self.base
            .hulls
            .iter()
            .map(|h| {
                Arc::new(ConvexMesh {
                    vertices_m: h
                        .vertices_m
                        .iter()
                        .map(|v| *v * self.longest_side_m)
                        .collect(),
                    triangles: h.triangles.clone(),
                })
            })
            .collect()
    }

    /// The loose object for a hand scene: one convex-hull geom per piece, paper mass.
    pub fn to_object_spec(&self, initial_pose: Pose) -> ObjectSpec {
        ObjectSpec {
            name: OBJECT_BODY.to_string(),
            shapes: self
                .hulls()
                .into_iter()
                .map(|h| (Shape::ConvexHull(h), Pose::IDENTITY))
                .collect(),
            mass_kg: self.mass_kg,
            friction: 1.0,
            initial_pose,
        }
    }

    /// `n` area-uniform points on the visual surface, object frame, m.
    pub fn surface_points<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Vec<DVec3> {
        sample_surface_points(&self.base.mesh, n, rng)
            .into_iter()
            .map(|p| p * self.longest_side_m)
            .collect()
    }

    /// Volume enclosed by the visual mesh, m³.
    pub fn mesh_volume_m3(&self) -> f64 {
        self.base.mesh.signed_volume_m3() * self.longest_side_m.powi(3)
    }
}

/// A mesh (or candidate) that was left out, with the reason in words.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Skipped {
    pub name: String,
    pub reason: String,
}

/// Largest triangle count accepted from a file ("huge" meshes are skipped).
pub const MAX_TRIANGLES: usize = 2_000_000;

/// Makes a raw mesh a base-shape mesh: welds, checks it is a closed manifold of positive
/// volume and of sane size, centres it on its volume centroid and scales the longest side to 1.
pub fn normalize_mesh(raw: &TriMesh, require_closed: bool) -> Result<TriMesh, String> {
    if raw.triangles.len() > MAX_TRIANGLES {
        return Err(format!(
            "huge mesh: {} triangles (limit {MAX_TRIANGLES})",
            raw.triangles.len()
        ));
    }
    raw.validate_basic().map_err(|e| e.to_string())?;
    let mut mesh = raw.weld(raw.longest_side_m() * 1e-7).compact();
    let side = mesh.longest_side_m();
    if require_closed {
        if mesh.signed_volume_m3() < 0.0 {
            // Consistently inside-out files are common; fix rather than skip them.
            mesh.flip_orientation();
        }
        mesh.validate_closed_manifold().map_err(|e| e.to_string())?;
    } else {
        mesh.validate_basic().map_err(|e| e.to_string())?;
    }
    let centre = if require_closed {
        mesh.volume_centroid_m()
    } else {
        let (lo, hi) = mesh.bbox().unwrap_or_default();
        (lo + hi) / 2.0
    };
    Ok(mesh.translated_scaled(-centre, 1.0 / side))
}

/// An independent, portable random stream for item `index` of seed `seed` (SplitMix64 mixing,
/// then ChaCha8), so items can be built in any order or in parallel with the same result.
pub fn rng_stream(seed: u64, index: u64) -> ChaCha8Rng {
    let mut z = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ChaCha8Rng::seed_from_u64(z ^ (z >> 31))
}
