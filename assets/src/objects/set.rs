//! Building whole sets: shapes → normalization → parallel cached V-HACD → random-scale variants.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use inhand_core::geometry::TriMesh;
use rayon::prelude::*;
use sha2::{Digest, Sha256};

use super::cache::{Decoder, DiskCache, Encoder};
use super::complexity::{complexity_bin, shape_complexity};
use super::daily::{daily_mesh, DailyConfig, CLASSES};
use super::decompose::{decompose_all, DecompositionParams};
use super::egad::{select_shapes, EgadConfig};
use super::folder::find_meshes;
use super::mesh_io::read_mesh;
use super::{
    normalize_mesh, rng_stream, BaseShape, Object, ObjectsError, Progress, ScaleRange, Skipped,
};

/// Base meshes in the paper's EGAD set.
pub const PAPER_EGAD_SHAPES: usize = 2282;
/// YCB objects used in the paper.
pub const PAPER_YCB_SHAPES: usize = 78;
/// Random-scale variants per mesh in the paper.
pub const PAPER_VARIANTS: usize = 5;

const VARIANT_SALT: u64 = 0x7661_7269_616e_7473;
const DAILY_SALT: u64 = 0x6461_696c_7973_6574;

/// Which set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum SetKind {
    /// EGAD-like CPPN shapes.
    Egad,
    /// Parametric daily objects standing in for YCB.
    Daily,
    /// Meshes loaded from a user folder.
    Folder,
}

impl SetKind {
    /// Lower-case name (`"egad"`, `"daily"`, `"folder"`), as in configs and manifests.
    pub fn name(self) -> &'static str {
        match self {
            SetKind::Egad => "egad",
            SetKind::Daily => "daily",
            SetKind::Folder => "folder",
        }
    }

    /// The paper's scaling for this kind of set (folders are scaled like YCB).
    pub fn paper_scale(self) -> ScaleRange {
        match self {
            SetKind::Egad => ScaleRange::EGAD,
            _ => ScaleRange::YCB,
        }
    }

    /// Objects in the paper's set: 2282 × 5 (EGAD), 78 × 5 (YCB).
    pub fn paper_count(self) -> usize {
        match self {
            SetKind::Egad => PAPER_EGAD_SHAPES * PAPER_VARIANTS,
            _ => PAPER_YCB_SHAPES * PAPER_VARIANTS,
        }
    }

    /// Disk cache written per object by [`SetConfig::fast`] (the settings hand tasks use) with
    /// [`PAPER_VARIANTS`] variants per shape, bytes; 0 for folders (their meshes are not cached).
    ///
    /// Measured on a cold cache with 200 objects (40 shapes): EGAD 5.29 MB (26 KB per object:
    /// the selected meshes, the rejected candidates' summaries and the hulls), daily 33.0 MB
    /// (165 KB per object: finer meshes). Rounded up.
    pub fn fast_cache_bytes_per_object(self) -> u64 {
        match self {
            SetKind::Egad => 27_000,
            SetKind::Daily => 170_000,
            SetKind::Folder => 0,
        }
    }
}

/// `bytes` in words: `12.3 MB`, `4.5 GB`.
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.0} kB", b / 1e3)
    }
}

/// Everything that determines a generated set.
#[derive(Clone, Debug, PartialEq)]
pub struct SetConfig {
    /// Which pipeline builds the shapes.
    pub kind: SetKind,
    /// Objects wanted (base shapes × variants, truncated to this).
    pub count: usize,
    /// Seed of shape generation, scaling and masses.
    pub seed: u64,
    /// Random-scale variants made of each base shape (paper: 5).
    pub variants_per_shape: usize,
    /// Ranges of the longest side and the mass of each variant.
    pub scale: ScaleRange,
    /// V-HACD settings of the collision compounds.
    pub decomposition: DecompositionParams,
    /// EGAD generation settings (`Egad` sets).
    pub egad: EgadConfig,
    /// Daily-object generation settings (`Daily` sets).
    pub daily: DailyConfig,
    /// Folders only: accept open meshes (scans) instead of skipping them.
    pub allow_open_meshes: bool,
}

impl SetConfig {
    /// Paper settings: 25³ CPPN grid, 5 variants, paper scaling, V-HACD at 64³.
    pub fn new(kind: SetKind, count: usize, seed: u64) -> Self {
        Self {
            kind,
            count,
            seed,
            variants_per_shape: PAPER_VARIANTS,
            scale: kind.paper_scale(),
            decomposition: DecompositionParams::default(),
            egad: EgadConfig::default(),
            daily: DailyConfig::default(),
            allow_open_meshes: false,
        }
    }

    /// Coarser meshes and decomposition for tests and previews (same pipeline).
    pub fn fast(kind: SetKind, count: usize, seed: u64) -> Self {
        Self {
            decomposition: DecompositionParams::fast(),
            egad: EgadConfig::fast(),
            daily: DailyConfig::fast(),
            ..Self::new(kind, count, seed)
        }
    }
}

/// Where the time went and how much came from the cache.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct BuildStats {
    /// Base shapes that made it into the set.
    pub shapes: usize,
    /// Meshes generated or read from files now (not taken from the cache).
    pub meshes_built: u64,
    /// EGAD candidates examined.
    pub candidates: u64,
    /// Convex decompositions computed now.
    pub decompositions_computed: usize,
    /// Convex decompositions read from the cache.
    pub decompositions_cached: usize,
    /// Cache entries refused by their check (damaged, altered, or another key's entry) and
    /// rebuilt.
    pub cache_entries_rejected: u64,
    /// Wall time of mesh generation / loading, s.
    pub mesh_s: f64,
    /// Wall time of decomposition (including cache reads), s.
    pub decomposition_s: f64,
}

/// A set of objects ready for simulation.
#[derive(Clone, Debug)]
pub struct ObjectSet {
    /// The pipeline that built the set.
    pub kind: SetKind,
    /// The objects, in build order.
    pub objects: Vec<Object>,
    /// Meshes or candidates left out, with reasons.
    pub skipped: Vec<Skipped>,
    /// Timings and cache use of the build.
    pub stats: BuildStats,
}

/// A base mesh before decomposition.
struct Prepared {
    name: String,
    class: String,
    mesh: TriMesh,
    complexity: f64,
    bin: usize,
}

impl ObjectSet {
    /// Generates `count` objects of a procedural set with the paper's settings, caching
    /// meshes and decompositions under `cache_dir`.
    pub fn generate(
        kind: SetKind,
        count: usize,
        seed: u64,
        cache_dir: Option<&Path>,
    ) -> Result<ObjectSet, ObjectsError> {
        Self::generate_with(&SetConfig::new(kind, count, seed), cache_dir)
    }

    /// Generates a procedural set with explicit settings.
    pub fn generate_with(
        config: &SetConfig,
        cache_dir: Option<&Path>,
    ) -> Result<ObjectSet, ObjectsError> {
        validate(config)?;
        let cache = open_cache(cache_dir)?;
        let shapes_wanted = config.count.div_ceil(config.variants_per_shape);
        let t0 = Instant::now();
        let mut stats = BuildStats::default();
        let (prepared, skipped) = match config.kind {
            SetKind::Egad => {
                let sel = select_shapes(&config.egad, config.seed, shapes_wanted, cache.as_ref())
                    .map_err(ObjectsError::InvalidConfig)?;
                stats.candidates = sel.candidates;
                stats.meshes_built = sel.generated;
                let prepared = sel
                    .shapes
                    .into_iter()
                    .map(|c| Prepared {
                        name: format!("egad_{:05}", c.index),
                        class: "egad".into(),
                        mesh: c.mesh,
                        complexity: c.complexity,
                        bin: c.bin,
                    })
                    .collect();
                (prepared, sel.skipped)
            }
            SetKind::Daily => daily_shapes(config, shapes_wanted, cache.as_ref(), &mut stats),
            SetKind::Folder => {
                return Err(ObjectsError::InvalidConfig(
                    "folder sets are loaded with ObjectSet::load_folder".into(),
                ))
            }
        };
        stats.mesh_s = t0.elapsed().as_secs_f64();
        finish(config, prepared, skipped, cache.as_ref(), stats)
    }

    /// Loads every OBJ/STL mesh below `dir` with YCB scaling, one variant each, no cache.
    pub fn load_folder(dir: &Path) -> Result<ObjectSet, ObjectsError> {
        let mut config = SetConfig::new(SetKind::Folder, usize::MAX, 0);
        config.variants_per_shape = 1;
        Self::load_folder_with(dir, &config, None)
    }

    /// Loads a folder with explicit settings (`count` caps the number of objects).
    pub fn load_folder_with(
        dir: &Path,
        config: &SetConfig,
        cache_dir: Option<&Path>,
    ) -> Result<ObjectSet, ObjectsError> {
        validate(config)?;
        let cache = open_cache(cache_dir)?;
        let t0 = Instant::now();
        let found = find_meshes(dir)?;
        let loaded: Vec<Result<Prepared, Skipped>> = found
            .par_iter()
            .map(|f| {
                let skip = |reason: String| Skipped {
                    name: f.name.clone(),
                    reason,
                };
                let raw = read_mesh(&f.path).map_err(|e| skip(e.to_string()))?;
                let mesh = normalize_mesh(&raw, !config.allow_open_meshes)
                    .map_err(|r| skip(format!("{}: {r}", f.path.display())))?;
                let complexity = shape_complexity(&mesh);
                let [lo, hi] = config.egad.complexity_range;
                Ok(Prepared {
                    name: f.name.clone(),
                    class: if f.group.is_empty() {
                        "folder".into()
                    } else {
                        f.group.clone()
                    },
                    bin: complexity_bin(complexity, lo, hi, config.egad.complexity_bins),
                    mesh,
                    complexity,
                })
            })
            .collect();
        let mut prepared = Vec::new();
        let mut skipped = Vec::new();
        for r in loaded {
            match r {
                Ok(p) => prepared.push(p),
                Err(s) => {
                    log::warn!("skipping {}: {}", s.name, s.reason);
                    skipped.push(s);
                }
            }
        }
        prepared.truncate(config.count.div_ceil(config.variants_per_shape));
        let stats = BuildStats {
            meshes_built: prepared.len() as u64,
            mesh_s: t0.elapsed().as_secs_f64(),
            ..Default::default()
        };
        finish(config, prepared, skipped, cache.as_ref(), stats)
    }

    /// The distinct base shapes, in set order.
    pub fn base_shapes(&self) -> Vec<Arc<BaseShape>> {
        let mut out: Vec<Arc<BaseShape>> = Vec::new();
        for o in &self.objects {
            if !out.last().is_some_and(|b| Arc::ptr_eq(b, &o.base)) {
                out.push(o.base.clone());
            }
        }
        out
    }
}

fn validate(config: &SetConfig) -> Result<(), ObjectsError> {
    config.scale.validate()?;
    if config.count == 0 || config.variants_per_shape == 0 {
        return Err(ObjectsError::InvalidConfig(
            "count and variants per shape must be at least 1".into(),
        ));
    }
    Ok(())
}

fn open_cache(dir: Option<&Path>) -> Result<Option<DiskCache>, ObjectsError> {
    dir.map(|d| {
        DiskCache::new(d).map_err(|source| ObjectsError::Io {
            what: "creating cache",
            path: d.display().to_string(),
            source,
        })
    })
    .transpose()
}

fn daily_shapes(
    config: &SetConfig,
    shapes_wanted: usize,
    cache: Option<&DiskCache>,
    stats: &mut BuildStats,
) -> (Vec<Prepared>, Vec<Skipped>) {
    let progress = Progress::new("daily meshes", shapes_wanted);
    let results: Vec<(Result<Prepared, Skipped>, bool)> = (0..shapes_wanted)
        .into_par_iter()
        .map(|i| {
            let class = CLASSES[i % CLASSES.len()];
            let name = format!("{class}_{:03}", i / CLASSES.len());
            let key: [u8; 32] = Sha256::new()
                .chain_update(format!("daily-v1 {:?} {} {i}", config.daily, config.seed))
                .finalize()
                .into();
            let cached = cache
                .and_then(|c| c.get("daily-v1", &key))
                .and_then(|b| Decoder::new(&b).mesh());
            let fresh = cached.is_none();
            let mesh = match cached {
                Some(m) => Ok(m),
                None => {
                    let mut rng = rng_stream(config.seed ^ DAILY_SALT, i as u64);
                    daily_mesh(class, &mut rng, &config.daily)
                        .ok_or_else(|| "unknown class".to_string())
                        .and_then(|m| normalize_mesh(&m, true))
                        .inspect(|m| {
                            if let Some(c) = cache {
                                let mut e = Encoder::default();
                                e.mesh(&m.vertices_m, &m.triangles);
                                if let Err(err) = c.put("daily-v1", &key, &e.0) {
                                    log::warn!("cannot write daily cache: {err}");
                                }
                            }
                        })
                }
            };
            let r = mesh
                .map(|mesh| {
                    let complexity = shape_complexity(&mesh);
                    let [lo, hi] = config.egad.complexity_range;
                    Prepared {
                        name: name.clone(),
                        class: class.to_string(),
                        bin: complexity_bin(complexity, lo, hi, config.egad.complexity_bins),
                        mesh,
                        complexity,
                    }
                })
                .map_err(|reason| Skipped { name, reason });
            progress.tick();
            (r, fresh)
        })
        .collect();
    let mut prepared = Vec::new();
    let mut skipped = Vec::new();
    for (r, fresh) in results {
        stats.meshes_built += u64::from(fresh);
        match r {
            Ok(p) => prepared.push(p),
            Err(s) => skipped.push(s),
        }
    }
    (prepared, skipped)
}

/// Decomposes the prepared meshes (parallel, cached) and draws the random-scale variants.
fn finish(
    config: &SetConfig,
    prepared: Vec<Prepared>,
    mut skipped: Vec<Skipped>,
    cache: Option<&DiskCache>,
    mut stats: BuildStats,
) -> Result<ObjectSet, ObjectsError> {
    let t0 = Instant::now();
    let meshes: Vec<&TriMesh> = prepared.iter().map(|p| &p.mesh).collect();
    let hulls = decompose_all(&meshes, &config.decomposition, cache);
    stats.decomposition_s = t0.elapsed().as_secs_f64();
    if let Some(c) = cache.filter(|c| c.rejected() > 0) {
        stats.cache_entries_rejected = c.rejected();
        log::warn!(
            "{} cache entries under {} failed their check (damaged, altered, or another key's entry) and were rebuilt",
            c.rejected(),
            c.dir().display()
        );
    }
    let mut objects = Vec::new();
    for (shape_index, (p, result)) in prepared.into_iter().zip(hulls).enumerate() {
        let hulls = match result {
            Ok((hulls, hit)) => {
                if hit {
                    stats.decompositions_cached += 1;
                } else {
                    stats.decompositions_computed += 1;
                }
                hulls
            }
            Err(reason) => {
                log::warn!("skipping {}: decomposition failed: {reason}", p.name);
                skipped.push(Skipped {
                    name: p.name,
                    reason: format!("decomposition failed: {reason}"),
                });
                continue;
            }
        };
        stats.shapes += 1;
        let base = Arc::new(BaseShape {
            name: p.name,
            class: p.class,
            complexity: p.complexity,
            complexity_bin: p.bin,
            mesh: p.mesh,
            hulls,
        });
        for v in 0..config.variants_per_shape {
            if objects.len() >= config.count {
                break;
            }
            let mut rng = rng_stream(
                config.seed ^ VARIANT_SALT,
                (shape_index as u64) << 16 | v as u64,
            );
            let (longest_side_m, mass_kg) = config.scale.sample(&mut rng);
            objects.push(Object {
                name: format!("{}_v{v}", base.name),
                base: base.clone(),
                variant: v as u32,
                longest_side_m,
                mass_kg,
            });
        }
    }
    if objects.is_empty() {
        return Err(ObjectsError::Empty(format!(
            "all {} meshes were skipped{}",
            skipped.len(),
            skipped
                .first()
                .map(|s| format!(" (first: {}: {})", s.name, s.reason))
                .unwrap_or_default()
        )));
    }
    Ok(ObjectSet {
        kind: config.kind,
        objects,
        skipped,
        stats,
    })
}
