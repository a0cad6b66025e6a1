//! Simulation subcommands: `export`, `compare`, `bench`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use inhand::assets::scenes::{hand_scene, HandSceneConfig, ObjectSpec};
use inhand::assets::shadow_hand::HandMount;
use inhand::assets::urdf::{scene_from_urdf_file, scene_to_urdf, UrdfImportOptions};
use inhand::backends::{compiled_backends, factory};
use inhand::core::glam::DVec3;
use inhand::core::math::{rotation_distance_rad, Pose};
use inhand::core::trajectory::open_close_targets;
use inhand::core::{Scene, Simulator};

/// Built-in scenes.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum BuiltinScene {
    /// Palm up, a 5 cm cube above the palm.
    Up,
    /// Palm down over a table, a cube between hand and table.
    DownTable,
    /// Palm down, no table, a cube under the palm.
    DownAir,
    /// The palm-up hand alone.
    Hand,
}

/// Which scene a subcommand runs.
#[derive(Args, Clone, Debug)]
pub struct SceneArgs {
    /// Built-in scene (ignored with --urdf).
    #[arg(long, value_enum, default_value = "up")]
    pub scene: BuiltinScene,
    /// Any robot as URDF instead (fixed base at the origin, a position servo per joint).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
}

impl SceneArgs {
    pub fn build(&self) -> anyhow::Result<Scene> {
        if let Some(path) = &self.urdf {
            let scene =
                scene_from_urdf_file(path, &UrdfImportOptions::default(), Some(&load_mesh_hulls))
                    .with_context(|| format!("importing {}", path.display()))?;
            return Ok(scene);
        }
        Ok(hand_scene(&builtin_config(self.scene)))
    }
}

/// Mesh geometry referenced by a URDF (OBJ or STL), decomposed into convex pieces by V-HACD.
fn load_mesh_hulls(
    path: &Path,
    scale: DVec3,
) -> Result<Vec<inhand::core::scene::ConvexMesh>, String> {
    use inhand::assets::objects::{decompose, mesh_io};
    let mut mesh = mesh_io::read_mesh(path).map_err(|e| e.to_string())?;
    for v in &mut mesh.vertices_m {
        *v *= scale;
    }
    decompose::decompose(&mesh, &decompose::DecompositionParams::default())
}

/// The hand-scene configuration of a built-in scene.
pub fn builtin_config(scene: BuiltinScene) -> HandSceneConfig {
    let mut config = HandSceneConfig::palm_up_with_cube();
    match scene {
        BuiltinScene::Up => {}
        BuiltinScene::Hand => config.object = None,
        BuiltinScene::DownTable | BuiltinScene::DownAir => {
            config.hand.mount = HandMount::PalmDown;
            config.table = matches!(scene, BuiltinScene::DownTable);
            config.object = Some(ObjectSpec::cube(
                0.05,
                0.1,
                Pose::from_position(DVec3::new(0.075, 0.0, -0.06)),
            ));
        }
    }
    config
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ExportFormat {
    Mjcf,
    Urdf,
}

#[derive(Args)]
pub struct ExportArgs {
    /// Output format.
    #[arg(long, value_enum, default_value = "mjcf")]
    pub format: ExportFormat,
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output file (stdout when omitted). URDF convex hulls are written as OBJ files beside it.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn export(args: ExportArgs) -> anyhow::Result<()> {
    let scene = args.scene.build()?;
    let (text, side_files) = match args.format {
        ExportFormat::Mjcf => (inhand::assets::mjcf::scene_to_mjcf(&scene)?, Vec::new()),
        ExportFormat::Urdf => {
            let export = scene_to_urdf(&scene)?;
            (export.urdf, export.meshes)
        }
    };
    match args.out {
        Some(path) => {
            let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
            for (relative, obj) in side_files {
                let file = dir.join(relative);
                if let Some(parent) = file.parent() {
                    std::fs::create_dir_all(parent)?;
                }
                std::fs::write(&file, obj)
                    .with_context(|| format!("writing {}", file.display()))?;
            }
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            eprintln!("wrote {}", path.display());
        }
        None => {
            if !side_files.is_empty() {
                bail!("this scene has convex-hull meshes: give --out so they can be written beside it");
            }
            print!("{text}");
        }
    }
    Ok(())
}

#[derive(Args)]
pub struct CompareArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Simulated duration, s.
    #[arg(long, default_value_t = 4.0)]
    pub seconds: f64,
    /// Period of the scripted open/close sweep, s.
    #[arg(long, default_value_t = 2.0)]
    pub period: f64,
    /// How far the sweep closes, as a fraction of each target range.
    #[arg(long, default_value_t = 0.6)]
    pub closure: f64,
    /// Write the full time series (long format CSV) here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Per-quantity deviation between two engines over a run.
#[derive(Default, Clone)]
struct Deviation {
    max: f64,
    sum_sq: f64,
    count: usize,
}

impl Deviation {
    fn add(&mut self, value: f64) {
        self.max = self.max.max(value);
        self.sum_sq += value * value;
        self.count += 1;
    }
    fn rms(&self) -> f64 {
        (self.sum_sq / self.count.max(1) as f64).sqrt()
    }
}

pub fn compare(args: CompareArgs) -> anyhow::Result<()> {
    let backends = compiled_backends();
    if backends.len() < 2 {
        bail!("compare needs two backends, but only {backends:?} is compiled in: rebuild with `--features mujoco`");
    }
    let scene = args.scene.build()?;
    let mut sims: Vec<Box<dyn Simulator>> = Vec::new();
    for name in &backends {
        sims.push(factory(name)?(&scene).with_context(|| format!("building the scene on {name}"))?);
    }
    let layout = sims[0].layout().clone();
    let period_s = scene.options.control_period_s();
    let steps = (args.seconds / period_s).round().max(1.0) as usize;
    let mut csv = match &args.out {
        Some(path) => {
            let mut f = std::io::BufWriter::new(
                std::fs::File::create(path)
                    .with_context(|| format!("creating {}", path.display()))?,
            );
            writeln!(
                f,
                "time_s,kind,name,{},{},deviation",
                backends[0], backends[1]
            )?;
            Some(f)
        }
        None => None,
    };
    let n_joints = layout.num_joints();
    let mut joint_dev = vec![Deviation::default(); n_joints];
    let mut body_pos_dev = vec![Deviation::default(); layout.body_names.len()];
    let mut body_rot_dev = vec![Deviation::default(); layout.body_names.len()];
    let (mut qa, mut qb) = (vec![0.0; n_joints], vec![0.0; n_joints]);
    for step in 0..steps {
        let t = step as f64 * period_s;
        let targets = open_close_targets(&layout, t, args.period, args.closure);
        for sim in sims.iter_mut() {
            sim.set_actuator_targets(&targets)?;
            sim.step()
                .with_context(|| format!("stepping {} at t = {t:.3} s", sim.backend_name()))?;
        }
        let t = t + period_s;
        sims[0].joint_positions(&mut qa);
        sims[1].joint_positions(&mut qb);
        for j in 0..n_joints {
            let d = (qa[j] - qb[j]).abs();
            joint_dev[j].add(d);
            if let Some(f) = csv.as_mut() {
                writeln!(
                    f,
                    "{t:.5},joint_rad,{},{},{},{d}",
                    layout.joint_names[j], qa[j], qb[j]
                )?;
            }
        }
        for b in 0..layout.body_names.len() {
            let (pa, pb) = (sims[0].body_pose(b), sims[1].body_pose(b));
            let dp = (pa.position_m - pb.position_m).length();
            let dr = rotation_distance_rad(pa.rotation, pb.rotation);
            body_pos_dev[b].add(dp);
            body_rot_dev[b].add(dr);
            if let Some(f) = csv.as_mut() {
                writeln!(f, "{t:.5},body_position_m,{},,,{dp}", layout.body_names[b])?;
                writeln!(
                    f,
                    "{t:.5},body_rotation_rad,{},,,{dr}",
                    layout.body_names[b]
                )?;
            }
        }
    }
    if let Some(mut f) = csv {
        f.flush()?;
    }
    println!(
        "{} vs {} on `{}`: {steps} control steps ({:.2} s), scripted open/close sweep",
        backends[0], backends[1], scene.name, args.seconds
    );
    println!("{:<14} {:>12} {:>12}", "joint", "max |Δq| rad", "rms rad");
    for (j, d) in joint_dev.iter().enumerate() {
        println!(
            "{:<14} {:>12.5} {:>12.5}",
            layout.joint_names[j],
            d.max,
            d.rms()
        );
    }
    println!(
        "{:<16} {:>12} {:>12} {:>12}",
        "body", "max |Δp| mm", "rms mm", "max Δθ rad"
    );
    for (b, d) in body_pos_dev.iter().enumerate() {
        println!(
            "{:<16} {:>12.3} {:>12.3} {:>12.4}",
            layout.body_names[b],
            d.max * 1e3,
            d.rms() * 1e3,
            body_rot_dev[b].max
        );
    }
    Ok(())
}

#[derive(Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Control steps per measurement (per thread).
    #[arg(long, default_value_t = 600)]
    pub steps: usize,
    /// Thread counts to measure (default: 1 and all cores).
    #[arg(long, value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// Only this backend (default: every compiled one).
    #[arg(long)]
    pub backend: Option<String>,
}

/// Runs `threads` independent simulators for `steps` control steps each; returns aggregate
/// control steps per second.
fn measure(backend: &str, scene: &Scene, steps: usize, threads: usize) -> anyhow::Result<f64> {
    let make = factory(backend)?;
    let mut sims = Vec::with_capacity(threads);
    for _ in 0..threads {
        sims.push(make(scene)?);
    }
    let start = Instant::now();
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let handles: Vec<_> = sims
            .iter_mut()
            .map(|sim| scope.spawn(move || run_scripted(sim.as_mut(), steps)))
            .collect();
        for h in handles {
            h.join()
                .map_err(|_| anyhow::anyhow!("benchmark thread panicked"))??;
        }
        Ok(())
    })?;
    Ok((steps * threads) as f64 / start.elapsed().as_secs_f64())
}

fn run_scripted(sim: &mut dyn Simulator, steps: usize) -> anyhow::Result<()> {
    let layout = sim.layout().clone();
    let period_s = sim.scene().options.control_period_s();
    for step in 0..steps {
        let targets = open_close_targets(&layout, step as f64 * period_s, 2.0, 0.6);
        sim.set_actuator_targets(&targets)?;
        sim.step()?;
    }
    Ok(())
}

pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let scene = args.scene.build()?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = if args.threads.is_empty() {
        let mut t = vec![1];
        if cores > 1 {
            t.push(cores);
        }
        t
    } else {
        args.threads.clone()
    };
    let backends: Vec<String> = match &args.backend {
        Some(b) => vec![b.clone()],
        None => compiled_backends().iter().map(|s| s.to_string()).collect(),
    };
    let substeps = scene.options.substeps;
    let control_period_s = scene.options.control_period_s();
    println!(
        "scene `{}`: physics dt {:.5} s, {substeps} substeps, {} solver iterations; {} control steps per thread",
        scene.name, scene.options.timestep_s, scene.options.solver_iterations, args.steps
    );
    println!(
        "{:<8} {:>8} {:>16} {:>18}",
        "backend", "threads", "control steps/s", "sim s / wall s"
    );
    for backend in &backends {
        for &t in &threads {
            let rate = measure(backend, &scene, args.steps, t.max(1))?;
            println!(
                "{backend:<8} {t:>8} {rate:>16.1} {:>18.2}",
                rate * control_period_s
            );
        }
        #[cfg(feature = "mujoco")]
        if backend == "mujoco" {
            // The same compiled model, stepped by bare mj_step calls with constant controls.
            // Rounds alternate and the best of each is kept, so background load hits both alike.
            let mut raw_sim = inhand::mujoco::MujocoSimulator::new(&scene)?;
            let physics_steps = args.steps * substeps as usize;
            let (mut best_raw, mut best_ours) = (0.0f64, 0.0f64);
            for _ in 0..3 {
                let start = Instant::now();
                raw_sim.step_raw(physics_steps);
                best_raw = best_raw.max(physics_steps as f64 / start.elapsed().as_secs_f64());
                best_ours = best_ours.max(measure(backend, &scene, args.steps, 1)?);
            }
            let raw_control = best_raw / substeps as f64;
            println!(
                "mujoco raw mj_step: {best_raw:.0} steps/s = {raw_control:.1} control steps/s; backend {best_ours:.1} control steps/s = {:.3}x raw",
                best_ours / raw_control
            );
        }
    }
    Ok(())
}
