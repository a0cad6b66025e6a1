//! The EGAD-like procedural set: random CPPN → voxels (threshold, fill, opening, largest
//! component) → marching tetrahedra → largest piece → Taubin smoothing, then selection across
//! shape-complexity bins so a set spans simple to complex shapes.
//!
//! Candidate `i` of seed `s` depends only on `(s, i)` and the config (its own ChaCha stream),
//! so candidates are built in parallel and the result is the same on every machine and for
//! every thread count. Each candidate's outcome is cached (its complexity or why it was
//! rejected; the mesh too when it is selected), so a warm second run only reads files.

use glam::DVec3;
use inhand_core::geometry::TriMesh;
use rayon::prelude::*;
use sha2::{Digest, Sha256};

use super::cache::{Decoder, DiskCache, Encoder};
use super::complexity::{complexity_bin, shape_complexity};
use super::cppn::Cppn;
use super::surface::{largest_mesh_component, marching_tetrahedra, taubin_smooth, ScalarGrid};
use super::voxel::VoxelGrid;
use super::{normalize_mesh, rng_stream, Skipped};

const NAMESPACE: &str = "egad-v1";

/// Generator settings.
#[derive(Clone, Debug, PartialEq)]
pub struct EgadConfig {
    /// Voxels per side of the CPPN grid (EGAD: 25).
    pub grid: usize,
    /// Taubin λ|μ iterations after meshing.
    pub smoothing_iterations: usize,
    /// Number of complexity bins (EGAD's archive has 25 along complexity).
    pub complexity_bins: usize,
    /// Complexity (bits) mapped onto the bins; values outside go to the end bins.
    pub complexity_range: [f64; 2],
    /// Most candidates tried per selected shape before the bins' caps are relaxed.
    pub candidates_per_shape: usize,
    /// Shapes must fill at least this fraction of the grid after opening.
    pub min_fill_fraction: f64,
    /// Shapes filling more of the grid's border cells are cut flat by the grid (box-like).
    pub max_border_fraction: f64,
}

impl Default for EgadConfig {
    fn default() -> Self {
        Self {
            grid: 25,
            smoothing_iterations: 6,
            complexity_bins: 25,
            complexity_range: [2.5, 5.0],
            candidates_per_shape: 3,
            min_fill_fraction: 0.03,
            max_border_fraction: 0.04,
        }
    }
}

impl EgadConfig {
    /// A coarser grid for tests and quick previews.
    pub fn fast() -> Self {
        Self {
            grid: 16,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<(), String> {
        if !(8..=128).contains(&self.grid) {
            return Err(format!("grid must be in 8..=128, got {}", self.grid));
        }
        let [lo, hi] = self.complexity_range;
        if self.complexity_bins == 0
            || lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less)
            || self.candidates_per_shape == 0
        {
            return Err("need complexity bins > 0, range lo < hi, candidates > 0".into());
        }
        Ok(())
    }
}

/// A generated shape: unit mesh and its complexity.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Candidate number (it seeds the CPPN).
    pub index: u64,
    /// Angle-deficit entropy, bits.
    pub complexity: f64,
    /// Complexity bin.
    pub bin: usize,
    /// The mesh at unit size.
    pub mesh: TriMesh,
}

/// Builds candidate `index` from scratch; `Err` says why it is unusable.
pub fn generate_candidate(config: &EgadConfig, seed: u64, index: u64) -> Result<Candidate, String> {
    let n = config.grid;
    let cppn = Cppn::random(&mut rng_stream(seed, index));
    let field = cppn.sample_grid(n);
    let mut voxels = VoxelGrid::threshold([n; 3], &field, 0.5);
    voxels.fill_holes();
    voxels.open();
    voxels.keep_largest_component();
    let fill = voxels.count() as f64 / (n * n * n) as f64;
    if fill < config.min_fill_fraction {
        return Err(format!(
            "too small after opening ({:.1}% of grid)",
            fill * 100.0
        ));
    }
    let border = voxels.border_fill_fraction();
    if border > config.max_border_fraction {
        return Err(format!(
            "clipped by the grid ({:.0}% of border cells filled)",
            border * 100.0
        ));
    }
    let padded = voxels.padded(2);
    let smooth = padded.blurred();
    let spacing = 2.0 / n as f64;
    let grid = ScalarGrid {
        dims: padded.dims,
        values: &smooth,
        origin: DVec3::splat(-1.0 - 1.5 * spacing),
        spacing: DVec3::splat(spacing),
    };
    // The blurred field takes multiples of 1/64; an iso between them never hits a sample.
    let mut mesh = largest_mesh_component(&marching_tetrahedra(&grid, 0.5 - 1.0 / 128.0));
    taubin_smooth(&mut mesh, config.smoothing_iterations, 0.5, -0.53);
    let mesh = normalize_mesh(&mesh, true)?;
    let complexity = shape_complexity(&mesh);
    let [lo, hi] = config.complexity_range;
    Ok(Candidate {
        index,
        complexity,
        bin: complexity_bin(complexity, lo, hi, config.complexity_bins),
        mesh,
    })
}

fn key(config: &EgadConfig, seed: u64, index: u64, what: &str) -> [u8; 32] {
    let mut h = Sha256::new();
    h.update(NAMESPACE.as_bytes());
    h.update(what.as_bytes());
    h.update(format!("{config:?}").as_bytes());
    h.update(seed.to_le_bytes());
    h.update(index.to_le_bytes());
    h.finalize().into()
}

/// Outcome of one candidate: complexity and bin, or the reason it was rejected.
type Summary = Result<(f64, usize), String>;

fn load_summary(cache: &DiskCache, config: &EgadConfig, seed: u64, index: u64) -> Option<Summary> {
    let bytes = cache.get(NAMESPACE, &key(config, seed, index, "summary"))?;
    let mut d = Decoder::new(&bytes);
    match d.u32()? {
        0 => Some(Ok((d.f64()?, d.u32()? as usize))),
        _ => Some(Err(d.str()?)),
    }
}

fn store_summary(cache: &DiskCache, config: &EgadConfig, seed: u64, index: u64, s: &Summary) {
    let mut e = Encoder::default();
    match s {
        Ok((c, bin)) => {
            e.u32(0);
            e.f64(*c);
            e.u32(*bin as u32);
        }
        Err(reason) => {
            e.u32(1);
            e.str(reason);
        }
    }
    if let Err(err) = cache.put(NAMESPACE, &key(config, seed, index, "summary"), &e.0) {
        log::warn!("cannot write EGAD cache: {err}");
    }
}

/// The selected candidate's mesh from the cache, or generated (and cached).
fn load_or_generate(
    cache: Option<&DiskCache>,
    config: &EgadConfig,
    seed: u64,
    index: u64,
) -> Result<Candidate, String> {
    let mesh_key = key(config, seed, index, "mesh");
    if let Some(cache) = cache {
        if let Some(bytes) = cache.get(NAMESPACE, &mesh_key) {
            let mut d = Decoder::new(&bytes);
            if let (Some(complexity), Some(bin), Some(mesh)) = (d.f64(), d.u32(), d.mesh()) {
                return Ok(Candidate {
                    index,
                    complexity,
                    bin: bin as usize,
                    mesh,
                });
            }
        }
    }
    let c = generate_candidate(config, seed, index)?;
    if let Some(cache) = cache {
        cache_mesh(cache, config, seed, &c);
    }
    Ok(c)
}

/// What [`select_shapes`] returns.
pub struct Selection {
    /// Selected shapes, in selection order.
    pub shapes: Vec<Candidate>,
    /// Rejected candidates with reasons.
    pub skipped: Vec<Skipped>,
    /// Candidates examined.
    pub candidates: u64,
    /// Candidates that had to be generated (not read from the cache).
    pub generated: u64,
}

/// Picks `target` shapes spread across complexity bins: candidates are examined in index
/// order and accepted while their bin holds fewer than twice its even share; if the candidate
/// budget runs out first, the capped-out shapes fill up in index order, then any further
/// usable candidate (up to 20× the budget, after which the set is smaller than asked).
pub fn select_shapes(
    config: &EgadConfig,
    seed: u64,
    target: usize,
    cache: Option<&DiskCache>,
) -> Result<Selection, String> {
    config.validate()?;
    let bins = config.complexity_bins;
    let cap = (target.div_ceil(bins) * 2).max(1);
    let budget = (target * config.candidates_per_shape + 32) as u64;
    let mut per_bin = vec![0usize; bins];
    let mut accepted: Vec<u64> = Vec::new();
    let mut overflow: Vec<(u64, usize)> = Vec::new();
    let mut skipped = Vec::new();
    let mut in_memory: std::collections::HashMap<u64, Candidate> = Default::default();
    let (mut next, mut generated) = (0u64, 0u64);
    let batch = (rayon::current_num_threads() * 8) as u64;
    // Past the budget the caps are dropped: first the overflow, then any usable candidate.
    let hard_limit = budget * 20;
    let mut drained = false;
    let progress = super::Progress::new("EGAD shapes", target);
    while accepted.len() < target && next < hard_limit {
        if next >= budget && !drained {
            drained = true;
            let need = target - accepted.len();
            accepted.extend(overflow.iter().take(need).map(|(i, _)| *i));
            continue;
        }
        let capped = next < budget;
        let end = if capped {
            (next + batch).min(budget)
        } else {
            next + batch
        };
        // (index, outcome, the shape when it was generated now rather than read)
        type Examined = (u64, Summary, Option<Candidate>, bool);
        let results: Vec<Examined> = (next..end)
            .into_par_iter()
            .map(|i| {
                if let Some(s) = cache.and_then(|c| load_summary(c, config, seed, i)) {
                    return (i, s, None, false);
                }
                let r = generate_candidate(config, seed, i);
                let s = r
                    .as_ref()
                    .map(|c| (c.complexity, c.bin))
                    .map_err(Clone::clone);
                if let Some(cache) = cache {
                    store_summary(cache, config, seed, i, &s);
                }
                (i, s, r.ok(), true)
            })
            .collect();
        for (i, summary, candidate, fresh) in results {
            generated += u64::from(fresh);
            match summary {
                Ok((_, bin)) if accepted.len() < target && (!capped || per_bin[bin] < cap) => {
                    per_bin[bin] += 1;
                    accepted.push(i);
                    if let Some(c) = candidate {
                        in_memory.insert(i, c);
                    }
                }
                Ok((_, bin)) => overflow.push((i, bin)),
                Err(reason) => skipped.push(Skipped {
                    name: format!("egad_candidate_{i:05}"),
                    reason,
                }),
            }
        }
        next = end;
        progress.set(
            accepted.len().min(target),
            &format!(" accepted, {next} candidates examined"),
        );
    }
    let shapes: Vec<Candidate> = accepted
        .par_iter()
        .map(|i| match in_memory.get(i) {
            Some(c) => {
                // Store the freshly generated mesh so the next run only reads it.
                if let Some(cache) = cache {
                    cache_mesh(cache, config, seed, c);
                }
                Ok(c.clone())
            }
            None => load_or_generate(cache, config, seed, *i),
        })
        .filter_map(|r| r.ok())
        .collect();
    Ok(Selection {
        shapes,
        skipped,
        candidates: next,
        generated,
    })
}

fn cache_mesh(cache: &DiskCache, config: &EgadConfig, seed: u64, c: &Candidate) {
    let mut e = Encoder::default();
    e.f64(c.complexity);
    e.u32(c.bin as u32);
    e.mesh(&c.mesh.vertices_m, &c.mesh.triangles);
    if let Err(err) = cache.put(NAMESPACE, &key(config, seed, c.index, "mesh"), &e.0) {
        log::warn!("cannot write EGAD cache: {err}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_are_deterministic_closed_and_unit_sized() {
        let config = EgadConfig::fast();
        let mut ok = 0;
        for i in 0..20 {
            let a = generate_candidate(&config, 5, i);
            let b = generate_candidate(&config, 5, i);
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(a.mesh, b.mesh);
                    a.mesh.validate_closed_manifold().unwrap();
                    assert!((a.mesh.longest_side_m() - 1.0).abs() < 1e-9);
                    assert!(a.mesh.volume_centroid_m().length() < 1e-9);
                    ok += 1;
                }
                (Err(a), Err(b)) => assert_eq!(a, b),
                _ => panic!("candidate {i} not deterministic"),
            }
        }
        assert!(ok >= 5, "only {ok} of 20 candidates usable");
    }

    #[test]
    fn selection_reaches_the_count_and_spreads_over_bins() {
        let config = EgadConfig::fast();
        let sel = select_shapes(&config, 2, 30, None).unwrap();
        assert_eq!(sel.shapes.len(), 30);
        assert!(sel.candidates as usize >= 30 + sel.skipped.len());
        let mut bins: Vec<usize> = sel.shapes.iter().map(|c| c.bin).collect();
        bins.sort_unstable();
        bins.dedup();
        assert!(bins.len() >= 4, "only bins {bins:?}");
        let mut idx: Vec<u64> = sel.shapes.iter().map(|c| c.index).collect();
        idx.sort_unstable();
        idx.dedup();
        assert_eq!(idx.len(), 30, "a candidate was selected twice");
    }
}
