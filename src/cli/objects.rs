//! `inhand objects`: generate, load, render and benchmark object sets.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, Subcommand, ValueEnum};
use inhand_assets::objects::manifest::{write_atomic, Manifest};
use inhand_assets::objects::mesh_io::write_obj_groups;
use inhand_assets::objects::render::{save_png, set_contact_sheet, sheet_size};
use inhand_assets::objects::{ObjectSet, SetConfig, SetKind};
use inhand_core::geometry::TriMesh;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SetArg {
    /// EGAD-like CPPN shapes (paper default: 2282 × 5 objects).
    Egad,
    /// Parametric daily objects standing in for YCB (default: 78 × 5).
    Daily,
}

impl SetArg {
    fn kind(self) -> SetKind {
        match self {
            SetArg::Egad => SetKind::Egad,
            SetArg::Daily => SetKind::Daily,
        }
    }
}

/// Which set and how it is built (shared by every subcommand).
#[derive(Args, Clone)]
pub struct SetOptions {
    /// Procedural set to generate.
    #[arg(long, value_enum, default_value = "egad")]
    pub set: SetArg,
    /// Load OBJ/STL meshes from this folder instead of generating (e.g. a YCB download).
    #[arg(long)]
    pub folder: Option<PathBuf>,
    /// Objects wanted (base shapes × variants); default: the paper's set size.
    #[arg(long)]
    pub count: Option<usize>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Random-scale variants per mesh (default 5; 1 for folders).
    #[arg(long)]
    pub variants: Option<usize>,
    /// Coarser meshes and decomposition (quick previews).
    #[arg(long)]
    pub fast: bool,
    /// Accept open (non-watertight) meshes from folders instead of skipping them.
    #[arg(long)]
    pub allow_open: bool,
    /// Cache directory for meshes and convex decompositions.
    #[arg(long, default_value = ".inhand-cache/objects")]
    pub cache: PathBuf,
    /// Do not read or write the cache.
    #[arg(long)]
    pub no_cache: bool,
}

impl SetOptions {
    fn config(&self) -> SetConfig {
        let kind = if self.folder.is_some() {
            SetKind::Folder
        } else {
            self.set.kind()
        };
        let count = self.count.unwrap_or(if self.folder.is_some() {
            usize::MAX
        } else {
            kind.paper_count()
        });
        let mut config = if self.fast {
            SetConfig::fast(kind, count, self.seed)
        } else {
            SetConfig::new(kind, count, self.seed)
        };
        config.variants_per_shape =
            self.variants
                .unwrap_or(if self.folder.is_some() { 1 } else { 5 });
        config.allow_open_meshes = self.allow_open;
        config
    }

    fn build(&self) -> anyhow::Result<ObjectSet> {
        let config = self.config();
        let cache = (!self.no_cache).then_some(self.cache.as_path());
        let set = match &self.folder {
            Some(dir) => ObjectSet::load_folder_with(dir, &config, cache),
            None => ObjectSet::generate_with(&config, cache),
        }?;
        let s = &set.stats;
        log::info!(
            "{} objects from {} shapes ({} skipped); meshes {:.2} s ({} built), decomposition {:.2} s ({} computed, {} cached, {} cache entries rejected)",
            set.objects.len(),
            s.shapes,
            set.skipped.len(),
            s.mesh_s,
            s.meshes_built,
            s.decomposition_s,
            s.decompositions_computed,
            s.decompositions_cached,
            s.cache_entries_rejected
        );
        Ok(set)
    }
}

#[derive(Args)]
pub struct ObjectsArgs {
    #[command(subcommand)]
    pub command: ObjectsCommand,
}

#[derive(Subcommand)]
pub enum ObjectsCommand {
    /// Write the set's meshes (OBJ, unit size) and a manifest (JSON + CSV).
    Generate {
        #[command(flatten)]
        set: SetOptions,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Also write each shape's convex hulls as one OBJ with one group per hull.
        #[arg(long)]
        hulls: bool,
    },
    /// Render a PNG contact sheet of the set (one picture per base shape).
    Show {
        #[command(flatten)]
        set: SetOptions,
        /// Output PNG.
        #[arg(long, default_value = "objects.png")]
        out: PathBuf,
        /// Draw the convex hulls (one colour each) instead of the visual mesh.
        #[arg(long)]
        hulls: bool,
        /// Most shapes drawn.
        #[arg(long, default_value_t = 48)]
        max_shapes: usize,
        /// Pictures per row (at least 1).
        #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..))]
        columns: u32,
        /// Picture size, pixels: 32 to 2048. The whole sheet may be at most 16384 pixels wide
        /// or high and 100 Mpx in all (checked before the set is built).
        #[arg(long, default_value_t = 128)]
        cell: u32,
    },
    /// Time generation and decomposition cold (fresh cache) and warm (second run).
    Bench {
        #[command(flatten)]
        set: SetOptions,
        /// Write the figures as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

pub fn run(args: ObjectsArgs) -> anyhow::Result<()> {
    match args.command {
        ObjectsCommand::Generate { set, out, hulls } => generate(&set, &out, hulls),
        ObjectsCommand::Show {
            set,
            out,
            hulls,
            max_shapes,
            columns,
            cell,
        } => show(&set, &out, hulls, max_shapes, columns, cell),
        ObjectsCommand::Bench { set, json } => bench(&set, json.as_deref()),
    }
}

fn generate(options: &SetOptions, out: &Path, hulls: bool) -> anyhow::Result<()> {
    let set = options.build()?;
    let meshes = out.join("meshes");
    std::fs::create_dir_all(&meshes).with_context(|| format!("creating {}", meshes.display()))?;
    if hulls {
        std::fs::create_dir_all(out.join("hulls"))?;
    }
    for base in set.base_shapes() {
        let mut text = Vec::new();
        write_obj_groups(&mut text, &[(base.name.clone(), &base.mesh)])?;
        write_atomic(&meshes.join(format!("{}.obj", base.name)), &text)?;
        if hulls {
            let pieces: Vec<TriMesh> = base
                .hulls
                .iter()
                .map(|h| TriMesh::new(h.vertices_m.clone(), h.triangles.clone()))
                .collect();
            let groups: Vec<(String, &TriMesh)> = pieces
                .iter()
                .enumerate()
                .map(|(i, m)| (format!("hull{i}"), m))
                .collect();
            let mut text = Vec::new();
            write_obj_groups(&mut text, &groups)?;
            write_atomic(&out.join("hulls").join(format!("{}.obj", base.name)), &text)?;
        }
    }
    Manifest::new(&set, |name| format!("meshes/{name}.obj")).write(out)?;
    println!(
        "wrote {} objects ({} meshes, {} skipped) to {}",
        set.objects.len(),
        set.stats.shapes,
        set.skipped.len(),
        out.display()
    );
    Ok(())
}

fn show(
    options: &SetOptions,
    out: &Path,
    hulls: bool,
    max_shapes: usize,
    columns: u32,
    cell: u32,
) -> anyhow::Result<()> {
    // Cell size and sheet width first (cheap), the full size once the shape count is known.
    sheet_size(1, columns, cell).context("--cell / --columns")?;
    let set = options.build()?;
    let shown = set.base_shapes().len().min(max_shapes);
    let img = set_contact_sheet(&set, hulls, max_shapes, columns, cell)
        .context("--cell / --columns / --max-shapes")?;
    save_png(&img, out).with_context(|| format!("writing {}", out.display()))?;
    println!("wrote {} ({shown} shapes)", out.display());
    Ok(())
}

fn bench(options: &SetOptions, json: Option<&Path>) -> anyhow::Result<()> {
    if options.no_cache {
        bail!("bench compares a cold and a warm cache; drop --no-cache");
    }
    let mut cold_options = options.clone();
    cold_options.cache = options.cache.join(format!("bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cold_options.cache);
    let t = Instant::now();
    let cold = cold_options.build()?;
    let cold_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let warm = cold_options.build()?;
    let warm_s = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&cold_options.cache);
    let shapes = cold.stats.shapes as f64;
    let report = serde_json::json!({
        "set": cold.kind.name(),
        "objects": cold.objects.len(),
        "shapes": cold.stats.shapes,
        "skipped": cold.skipped.len(),
        "threads": rayon::current_num_threads(),
        "cold_total_s": cold_s,
        "cold_mesh_s": cold.stats.mesh_s,
        "cold_decomposition_s": cold.stats.decomposition_s,
        "generation_shapes_per_s": cold.stats.meshes_built as f64 / cold.stats.mesh_s.max(1e-9),
        "decomposition_shapes_per_s": shapes / cold.stats.decomposition_s.max(1e-9),
        "objects_per_s_cold": cold.objects.len() as f64 / cold_s.max(1e-9),
        "warm_total_s": warm_s,
        "warm_mesh_s": warm.stats.mesh_s,
        "warm_decomposition_s": warm.stats.decomposition_s,
        "warm_decompositions_computed": warm.stats.decompositions_computed,
        "warm_speedup": cold_s / warm_s.max(1e-9),
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    if let Some(path) = json {
        write_atomic(path, serde_json::to_string_pretty(&report)?.as_bytes())?;
    }
    Ok(())
}
