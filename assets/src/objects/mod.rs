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

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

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
    /// A mesh file could not be read.
    #[error("{0}")]
    MeshIo(#[from] mesh_io::MeshIoError),
    /// A file or directory of the pipeline could not be read or written.
    #[error("{what} {path}: {source}")]
    Io {
        /// What was being accessed (cache, folder, manifest …).
        what: &'static str,
        /// The path.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A set configuration is out of range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// Every candidate mesh was skipped.
    #[error("no usable object: {0}")]
    Empty(String),
    /// A contact sheet too large to allocate (see [`render::sheet_size`]).
    #[error(
        "contact sheet of {columns} column(s) x {rows} row(s) of {cell_px}-pixel pictures would be \
         {width} x {height} pixels; the limits are {}..={} pixels per picture, {} pixels per side \
         and {} pixels in all",
        render::MIN_CELL_PX,
        render::MAX_CELL_PX,
        render::MAX_SHEET_SIDE_PX,
        render::MAX_SHEET_PIXELS
    )]
    SheetTooLarge {
        /// Columns of the sheet.
        columns: u64,
        /// Rows of the sheet.
        rows: u64,
        /// Side of one picture, pixels.
        cell_px: u32,
        /// Sheet width, pixels.
        width: u64,
        /// Sheet height, pixels.
        height: u64,
    },
}

/// Paper scaling: longest bounding-box side and mass, both uniform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleRange {
    /// Bounds of the longest bounding-box side, m.
    pub longest_side_m: [f64; 2],
    /// Bounds of the mass, kg.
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
    /// Shape name (EGAD: `egad_NNNNN`; daily and folder meshes: their name).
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
    /// Object name, `{shape name}_v{variant}`.
    pub name: String,
    /// The shape at unit size.
    pub base: Arc<BaseShape>,
    /// Variant number among the shape's random-scale variants.
    pub variant: u32,
    /// Longest bounding-box side, m (the scale factor applied to the unit base shape).
    pub longest_side_m: f64,
    /// Mass, kg.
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
    /// The mesh or candidate's name.
    pub name: String,
    /// Why it was left out.
    pub reason: String,
}

/// Largest triangle count accepted from a file ("huge" meshes are skipped).
pub const MAX_TRIANGLES: usize = 2_000_000;

/// Largest absolute vertex coordinate accepted, in the file's units (`|x|, |y|, |z| ≤ 1e6`).
///
/// Object meshes come in metres or millimetres; 1e6 allows a kilometre-sized model in
/// millimetres. Beyond it a coordinate is a corrupt or stray value: welding at 1e-7 of the
/// bounding box would merge every real vertex into one and the mesh would read as empty.
pub const MAX_MESH_COORDINATE: f64 = 1e6;

/// Relative weld tolerance of [`normalize_mesh`]: vertices closer than this times the longest
/// bounding-box side are merged.
pub const WELD_TOLERANCE: f64 = 1e-7;

/// Makes a raw mesh a base-shape mesh: welds, checks it is a closed manifold of positive
/// volume and of sane size, centres it on its volume centroid and scales the longest side to 1.
///
/// Closed meshes must also be manifold at every vertex ([`check_vertex_manifold`]); every
/// coordinate must be finite and within [`MAX_MESH_COORDINATE`].
pub fn normalize_mesh(raw: &TriMesh, require_closed: bool) -> Result<TriMesh, String> {
    if raw.triangles.len() > MAX_TRIANGLES {
        return Err(format!(
            "huge mesh: {} triangles (limit {MAX_TRIANGLES})",
            raw.triangles.len()
        ));
    }
    check_coordinates(raw)?;
    raw.validate_basic().map_err(|e| e.to_string())?;
    let tolerance = raw.longest_side_m() * WELD_TOLERANCE;
    let mut mesh = raw.weld(tolerance).compact();
    if mesh.triangles.len() < 4 || mesh.vertices_m.len() < 4 {
        let (lo, hi) = raw.bbox().unwrap_or_default();
        return Err(format!(
            "welding vertices closer than {tolerance:e} ({WELD_TOLERANCE:e} of the longest side) \
             leaves {} of {} triangles: the bounding box {:?} .. {:?} is far larger than the \
             shape (a stray vertex?)",
            mesh.triangles.len(),
            raw.triangles.len(),
            lo.to_array(),
            hi.to_array()
        ));
    }
    let side = mesh.longest_side_m();
    if require_closed {
        if mesh.signed_volume_m3() < 0.0 {
            // Consistently inside-out files are common; fix rather than skip them.
            mesh.flip_orientation();
        }
        mesh.validate_closed_manifold().map_err(|e| e.to_string())?;
        check_vertex_manifold(&mesh)?;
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

/// Errors on a non-finite coordinate or one beyond [`MAX_MESH_COORDINATE`], naming the vertex
/// and the value.
pub fn check_coordinates(mesh: &TriMesh) -> Result<(), String> {
    for (i, v) in mesh.vertices_m.iter().enumerate() {
        if let Some(c) = v
            .to_array()
            .into_iter()
            .find(|c| !c.is_finite() || c.abs() > MAX_MESH_COORDINATE)
        {
            return Err(coordinate_message(&format!("vertex {i}"), c));
        }
    }
    Ok(())
}

/// The words of a bad-coordinate error (shared with the file readers).
pub(crate) fn coordinate_message(location: &str, value: f64) -> String {
    let kind = if value.is_finite() {
        "out of range"
    } else {
        "not finite"
    };
    format!(
        "{location}: coordinate {value:e} is {kind} (|coordinate| must be at most {MAX_MESH_COORDINATE:e} mesh units)"
    )
}

/// Checks that the triangles around every vertex form a single fan, i.e. the surface is a
/// manifold at its vertices too. Needs a mesh that passed
/// [`TriMesh::validate_closed_manifold`] (every directed edge once, its reverse once), which
/// only looks at edges: two closed surfaces touching at one vertex (a "bowtie") pass it.
///
/// At vertex `v` each triangle `(v, a, b)` links `a → b`; on a manifold these links form one
/// cycle through all of `v`'s triangles, at a bowtie vertex two or more.
pub fn check_vertex_manifold(mesh: &TriMesh) -> Result<(), String> {
    let mut corners: Vec<(u32, u32, u32)> = Vec::with_capacity(mesh.triangles.len() * 3);
    for t in &mesh.triangles {
        for k in 0..3 {
            corners.push((t[k], t[(k + 1) % 3], t[(k + 2) % 3]));
        }
    }
    corners.sort_unstable();
    for fan in corners.chunk_by(|x, y| x.0 == y.0) {
        let start = fan[0].1;
        let (mut at, mut steps) = (start, 0usize);
        while steps < fan.len() {
            match fan.binary_search_by_key(&at, |c| c.1) {
                Ok(pos) => at = fan[pos].2,
                Err(_) => break,
            }
            steps += 1;
            if at == start {
                break;
            }
        }
        if steps != fan.len() || at != start {
            let v = fan[0].0;
            let p = mesh.vertices_m[v as usize];
            return Err(format!(
                "mesh is not manifold at vertex {v} ({:?}): its {} triangles form more than one \
                 fan (surfaces touch at a single point, a \"bowtie\"); split or separate them",
                p.to_array(),
                fan.len()
            ));
        }
    }
    Ok(())
}

/// Progress of a long build step, logged at `info` level: every 10 % and at 100 % for steps
/// of at least [`Progress::MIN_ITEMS_FOR_STEPS`] items or running longer than
/// [`Progress::INTERVAL_S`] seconds, and at least every [`Progress::INTERVAL_S`] seconds for
/// any step, with the count and the elapsed time. Thread-safe (parallel iterators tick it).
pub(crate) struct Progress {
    what: String,
    total: usize,
    done: AtomicUsize,
    start: Instant,
    last_log_ms: AtomicU64,
}

impl Progress {
    pub(crate) const MIN_ITEMS_FOR_STEPS: usize = 50;
    pub(crate) const INTERVAL_S: u64 = 5;

    pub(crate) fn new(what: impl Into<String>, total: usize) -> Self {
        Self {
            what: what.into(),
            total,
            done: AtomicUsize::new(0),
            start: Instant::now(),
            last_log_ms: AtomicU64::new(0),
        }
    }

    /// One more item done.
    pub(crate) fn tick(&self) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        self.report(done - 1, done, "");
    }

    /// `done` items done so far (sequential callers), with extra words for the log line.
    pub(crate) fn set(&self, done: usize, extra: &str) {
        let before = self.done.swap(done, Ordering::Relaxed);
        self.report(before, done, extra);
    }

    fn report(&self, before: usize, done: usize, extra: &str) {
        let ms = self.start.elapsed().as_millis() as u64;
        let last = self.last_log_ms.load(Ordering::Relaxed);
        let step = self.total.div_ceil(10).max(1);
        let long = self.total >= Self::MIN_ITEMS_FOR_STEPS || ms >= Self::INTERVAL_S * 1000;
        let crossed = before / step != done / step || (before < self.total && done >= self.total);
        let due = ms >= last + Self::INTERVAL_S * 1000;
        if ((long && crossed) || due)
            && self
                .last_log_ms
                .compare_exchange(last, ms.max(1), Ordering::Relaxed, Ordering::Relaxed)
                .is_ok()
        {
            log::info!(
                "{}: {done}/{} ({:.0}%){extra}, {:.1} s elapsed",
                self.what,
                self.total,
                100.0 * done as f64 / self.total.max(1) as f64,
                ms as f64 / 1000.0
            );
        }
    }
}

/// An independent, portable random stream for item `index` of seed `seed` (SplitMix64 mixing,
/// then ChaCha8), so items can be built in any order or in parallel with the same result.
pub fn rng_stream(seed: u64, index: u64) -> ChaCha8Rng {
    let mut z = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ChaCha8Rng::seed_from_u64(z ^ (z >> 31))
}
