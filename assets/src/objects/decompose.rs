//! Convex decomposition for collision with parry3d's V-HACD, cached on disk.
//!
//! The cache key is the SHA-256 of the mesh content (vertex bits and indices) together with
//! the parameters and a format version, so a changed mesh or setting never hits a stale entry.
//! Hull triangles are re-oriented outward (counter-clockwise seen from outside), as
//! `inhand_core::inertia` requires.

use glam::DVec3;
use inhand_core::geometry::TriMesh;
use inhand_core::scene::ConvexMesh;
use parry3d::math::Vector as PVec;
use parry3d::transformation::vhacd::{VHACDParameters, VHACD};
use rayon::prelude::*;
use sha2::{Digest, Sha256};

use super::cache::{Decoder, DiskCache, Encoder};

/// Cache namespace (and format version) of decompositions.
const NAMESPACE: &str = "vhacd-v1";

/// V-HACD settings we expose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecompositionParams {
    /// Voxels along the longest side.
    pub resolution: u32,
    /// Allowed concavity per part (relative to the mesh size).
    pub concavity: f64,
    /// Most hulls per object.
    pub max_hulls: u32,
    /// Build hulls from the original triangles inside each part (tighter) instead of from
    /// voxel corners.
    pub exact_hulls: bool,
}

impl Default for DecompositionParams {
    /// Settings for simulation: 40 voxels along the longest side, concavity 0.01, at most 16
    /// hulls (64 costs about 3× the time for a 1% tighter fit on EGAD-like shapes).
    fn default() -> Self {
        Self {
            resolution: 40,
            concavity: 0.01,
            max_hulls: 16,
            exact_hulls: true,
        }
    }
}

impl DecompositionParams {
    /// Coarser settings for quick tests and previews.
    pub fn fast() -> Self {
        Self {
            resolution: 32,
            concavity: 0.02,
            max_hulls: 8,
            exact_hulls: true,
        }
    }
}

/// SHA-256 over the mesh content and the parameters.
pub fn decomposition_key(mesh: &TriMesh, params: &DecompositionParams) -> [u8; 32] {
    let mut h = Sha256::new();
    h.update(NAMESPACE.as_bytes());
    h.update(format!("{params:?}").as_bytes());
    h.update((mesh.vertices_m.len() as u64).to_le_bytes());
    for v in &mesh.vertices_m {
        for x in v.to_array() {
            h.update(x.to_bits().to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        for i in t {
            h.update(i.to_le_bytes());
        }
    }
    h.finalize().into()
}

/// Decomposes `mesh` into convex hulls (no cache). Errors are reasons in words.
pub fn decompose(mesh: &TriMesh, params: &DecompositionParams) -> Result<Vec<ConvexMesh>, String> {
    mesh.validate_basic().map_err(|e| e.to_string())?;
    let points: Vec<PVec> = mesh
        .vertices_m
        .iter()
        .map(|v| PVec::new(v.x as f32, v.y as f32, v.z as f32))
        .collect();
    let vhacd_params = VHACDParameters {
        resolution: params.resolution,
        concavity: params.concavity as f32,
        max_convex_hulls: params.max_hulls,
        ..Default::default()
    };
    // parry's hull builder unwraps on degenerate point sets; contain that to this object.
    let raw = std::panic::catch_unwind(|| {
        let d = VHACD::decompose(&vhacd_params, &points, &mesh.triangles, params.exact_hulls);
        if params.exact_hulls {
            d.compute_exact_convex_hulls(&points, &mesh.triangles)
        } else {
            d.compute_convex_hulls(vhacd_params.convex_hull_downsampling)
        }
    })
    .map_err(|_| "V-HACD failed on this mesh (degenerate geometry)".to_string())?;
    let hulls: Vec<ConvexMesh> = raw
        .into_iter()
        .filter_map(|(pts, tris)| outward_hull(&pts, &tris))
        .collect();
    if hulls.is_empty() {
        return Err("V-HACD produced no hull with volume".into());
    }
    Ok(hulls)
}

/// Turns parry's hull into a compact `ConvexMesh` with outward winding; `None` when flat.
fn outward_hull(points: &[PVec], triangles: &[[u32; 3]]) -> Option<ConvexMesh> {
    let mesh = TriMesh::new(
        points
            .iter()
            .map(|p| DVec3::new(p.x as f64, p.y as f64, p.z as f64))
            .collect(),
        triangles
            .iter()
            .copied()
            .filter(|t| t.iter().all(|&i| (i as usize) < points.len()))
            .collect(),
    )
    .compact();
    if mesh.vertices_m.len() < 4 || mesh.triangles.len() < 4 {
        return None;
    }
    let centre = mesh.vertices_m.iter().sum::<DVec3>() / mesh.vertices_m.len() as f64;
    let triangles: Vec<[u32; 3]> = (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            let n = (b - a).cross(c - a);
            let tri = mesh.triangles[t];
            // A convex hull contains its centroid: every face must look away from it.
            if n.dot((a + b + c) / 3.0 - centre) < 0.0 {
                [tri[0], tri[2], tri[1]]
            } else {
                tri
            }
        })
        .collect();
    let hull = TriMesh::new(mesh.vertices_m, triangles);
    let extent = hull.longest_side_m();
    (hull.signed_volume_m3() > 1e-9 * extent.powi(3)).then_some(ConvexMesh {
        vertices_m: hull.vertices_m,
        triangles: hull.triangles,
    })
}

/// Decomposes with the cache: returns the hulls and whether they came from the cache.
/// A missing or corrupt entry is recomputed and rewritten; a failed write is only logged.
pub fn decompose_cached(
    mesh: &TriMesh,
    params: &DecompositionParams,
    cache: Option<&DiskCache>,
) -> Result<(Vec<ConvexMesh>, bool), String> {
    let Some(cache) = cache else {
        return decompose(mesh, params).map(|h| (h, false));
    };
    let key = decomposition_key(mesh, params);
    if let Some(bytes) = cache.get(NAMESPACE, &key) {
        let mut d = Decoder::new(&bytes);
        match d.hulls() {
            Some(hulls) if d.is_empty() && !hulls.is_empty() => return Ok((hulls, true)),
            _ => log::warn!("undecodable V-HACD cache entry; recomputing"),
        }
    }
    let hulls = decompose(mesh, params)?;
    let mut e = Encoder::default();
    e.hulls(&hulls);
    if let Err(err) = cache.put(NAMESPACE, &key, &e.0) {
        log::warn!("could not write V-HACD cache entry: {err}");
    }
    Ok((hulls, false))
}

/// Decomposes many meshes in parallel (rayon), results in input order.
pub fn decompose_all(
    meshes: &[&TriMesh],
    params: &DecompositionParams,
    cache: Option<&DiskCache>,
) -> Vec<Result<(Vec<ConvexMesh>, bool), String>> {
    let progress = super::Progress::new("convex decomposition", meshes.len());
    meshes
        .par_iter()
        .map(|m| {
            let r = decompose_cached(m, params, cache);
            progress.tick();
            r
        })
        .collect()
}

/// The cache path of a mesh's decomposition (for tools and tests).
pub fn cache_entry_path(
    cache: &DiskCache,
    mesh: &TriMesh,
    params: &DecompositionParams,
) -> std::path::PathBuf {
    cache.entry_path(NAMESPACE, &decomposition_key(mesh, params))
}
