//! Simulation subcommands: `export`, `compare`, `bench`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use inhand::assets::scenes::{hand_scene, HandSceneConfig, ObjectSpec};
use inhand::assets::shadow_hand::HandMount;
use inhand::assets::urdf::{
    load_mesh_hulls, read_gains_file, scene_from_urdf_file, scene_to_urdf, UrdfImportOptions,
};
use inhand::assets::{scene_from_mjcf_file, MjcfImportOptions};
use inhand::backends::{compiled_backends, factory};
use inhand::core::glam::DVec3;
use inhand::core::layout::ModelLayout;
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
    /// Built-in scene (ignored with --urdf or --mjcf).
    #[arg(long, value_enum, default_value = "up")]
    pub scene: BuiltinScene,
    /// Any robot as URDF instead (fixed base at the origin, or the URDF's own `world` link; a
    /// position servo per revolute or prismatic joint, its gains derived from the joint's
    /// inertia unless --gains gives them).
    #[arg(long, conflicts_with = "mjcf")]
    pub urdf: Option<PathBuf>,
    /// Any robot as MJCF (MuJoCo XML) instead: its bodies, hinge/slide/free joints, geoms,
    /// `<position>` servos (`<motor>`s become servos with derived gains), fixed-tendon
    /// couplings and sites; unsupported elements are errors naming their line.
    #[arg(long, value_name = "FILE")]
    pub mjcf: Option<PathBuf>,
    /// With --urdf: servo gains per joint, a JSON object `{"JOINT": {"kp": N, "kd": N}, ...}`
    /// (N·m/rad and N·m·s/rad, or N/m and N·s/m on a slide; either may be left out and is
    /// then derived).
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// With --urdf or --mjcf: a directory searched for `package://PKG/...` meshes (holding
    /// `PKG/`, or being `PKG` itself) and, after the URDF's (MJCF's mesh) directory, for
    /// relative mesh paths. Repeatable; searched in the order given.
    #[arg(long = "package-path", value_name = "DIR")]
    pub package_paths: Vec<PathBuf>,
}

impl SceneArgs {
    pub fn build(&self) -> anyhow::Result<Scene> {
        if let Some(path) = &self.urdf {
            return urdf_scene(path, &self.package_paths, self.gains.as_deref());
        }
        if self.gains.is_some() {
            bail!("--gains only applies to --urdf");
        }
        if let Some(path) = &self.mjcf {
            return mjcf_scene(path, &self.package_paths);
        }
        if !self.package_paths.is_empty() {
            bail!("--package-path only applies to --urdf and --mjcf");
        }
        Ok(hand_scene(&builtin_config(self.scene)))
    }
}

/// The scene `--urdf FILE [--package-path DIR]... [--gains FILE]` describes: the default
/// import options, those package paths and per-joint gains, and mesh geometry decomposed into
/// convex pieces by V-HACD ([`load_mesh_hulls`]).
pub fn urdf_scene(
    path: &Path,
    package_paths: &[PathBuf],
    gains: Option<&Path>,
) -> anyhow::Result<Scene> {
    for dir in package_paths {
        if !dir.is_dir() {
            bail!("--package-path {}: not a directory", dir.display());
        }
    }
    let joint_gains = match gains {
        Some(file) => read_gains_file(file).context("--gains")?,
        None => Default::default(),
    };
    let options = UrdfImportOptions {
        package_paths: package_paths.to_vec(),
        joint_gains,
        ..UrdfImportOptions::default()
    };
    scene_from_urdf_file(path, &options, Some(&load_mesh_hulls))
        .with_context(|| format!("importing {}", path.display()))
}

/// The scene `--mjcf FILE [--package-path DIR]...` describes: the default import options,
/// mesh files (relative to the file's `meshdir`, then the package paths) decomposed into
/// convex pieces by V-HACD ([`load_mesh_hulls`]).
pub fn mjcf_scene(path: &Path, package_paths: &[PathBuf]) -> anyhow::Result<Scene> {
    for dir in package_paths {
        if !dir.is_dir() {
            bail!("--package-path {}: not a directory", dir.display());
        }
    }
    let options = MjcfImportOptions {
        package_paths: package_paths.to_vec(),
        ..MjcfImportOptions::default()
    };
    scene_from_mjcf_file(path, &options, Some(&load_mesh_hulls))
        .with_context(|| format!("importing {}", path.display()))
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
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 86_400.0) {
        bail!(
            "--seconds {}: the simulated duration must lie in (0, 86400] s",
            args.seconds
        );
    }
    if !(args.period.is_finite() && args.period > 0.0) {
        bail!(
            "--period {}: the sweep period must be finite and > 0 s",
            args.period
        );
    }
    if !(0.0..=1.0).contains(&args.closure) {
        bail!(
            "--closure {}: a fraction of the target range, in [0, 1]",
            args.closure
        );
    }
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
                // `joint_rad` for revolute joints, `joint_m` for prismatic ones.
                writeln!(
                    f,
                    "{t:.5},joint_{},{},{},{},{d}",
                    layout.joint_kinds[j].position_unit(),
                    layout.joint_names[j],
                    qa[j],
                    qb[j]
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
    let width = layout
        .joint_names
        .iter()
        .chain(&layout.body_names)
        .map(|n| n.chars().count())
        .max()
        .unwrap_or(0)
        .max(16);
    println!(
        "{:<width$} {:>12} {:>12} {:>5} {:>11} {:>11}",
        "joint", "max |Δq|", "rms", "unit", "servo kp", "servo kd"
    );
    for (j, d) in joint_dev.iter().enumerate() {
        // The servo's gains (N·m/rad and N·m·s/rad, or N/m and N·s/m), "-" for unactuated joints.
        let servo = scene
            .actuators
            .iter()
            .find(|a| a.joint == layout.joint_names[j]);
        let gain = |g: Option<f64>| g.map_or("-".to_string(), |g| format!("{g:.4}"));
        println!(
            "{:<width$} {:>12.5} {:>12.5} {:>5} {:>11} {:>11}",
            layout.joint_names[j],
            d.max,
            d.rms(),
            layout.joint_kinds[j].position_unit(),
            gain(servo.map(|a| a.kp_nm_per_rad)),
            gain(servo.map(|a| a.kd_nm_s_per_rad))
        );
    }
    println!(
        "{:<width$} {:>12} {:>12} {:>12}",
        "body", "max |Δp| mm", "rms mm", "max Δθ rad"
    );
    for (b, d) in body_pos_dev.iter().enumerate() {
        println!(
            "{:<width$} {:>12.3} {:>12.3} {:>12.4}",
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

/// The scripted open/close sweep of a bench: actuator targets per control step, computed
/// before any timing so both sides of a comparison get the same inputs for free.
pub(crate) fn scripted_targets(
    layout: &ModelLayout,
    control_period_s: f64,
    steps: usize,
) -> Vec<Vec<f64>> {
    (0..steps)
        .map(|step| open_close_targets(layout, step as f64 * control_period_s, 2.0, 0.6))
        .collect()
}

/// Runs `threads` independent simulators through `targets`; returns aggregate control steps
/// per wall second.
pub(crate) fn measure(
    backend: &str,
    scene: &Scene,
    targets: &[Vec<f64>],
    threads: usize,
) -> anyhow::Result<f64> {
    let make = factory(backend)?;
    let mut sims = Vec::with_capacity(threads);
    for _ in 0..threads {
        sims.push(make(scene)?);
    }
    let start = Instant::now();
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let handles: Vec<_> = sims
            .iter_mut()
            .map(|sim| scope.spawn(move || run_targets(sim.as_mut(), targets)))
            .collect();
        for h in handles {
            h.join()
                .map_err(|_| anyhow::anyhow!("benchmark thread panicked"))??;
        }
        Ok(())
    })?;
    Ok((targets.len() * threads) as f64 / start.elapsed().as_secs_f64())
}

fn run_targets(sim: &mut dyn Simulator, targets: &[Vec<f64>]) -> anyhow::Result<()> {
    for t in targets {
        sim.set_actuator_targets(t)?;
        sim.step()?;
    }
    Ok(())
}

/// CPU time of the calling thread, s (wall time where the platform has no per-thread clock).
#[cfg(feature = "mujoco")]
fn thread_cpu_time_s(wall_start: Instant) -> f64 {
    #[cfg(target_os = "linux")]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec into the valid pointer it is given.
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0 {
            return ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9;
        }
    }
    wall_start.elapsed().as_secs_f64()
}

/// Control steps per CPU second of this thread for `run` (which steps `steps` control steps).
#[cfg(feature = "mujoco")]
fn cpu_rate(steps: usize, run: impl FnOnce() -> anyhow::Result<()>) -> anyhow::Result<f64> {
    let origin = Instant::now();
    let t0 = thread_cpu_time_s(origin);
    run()?;
    Ok(steps as f64 / (thread_cpu_time_s(origin) - t0).max(1e-9))
}

/// Rounds of the backend-against-raw comparison.
#[cfg(feature = "mujoco")]
const RAW_ROUNDS: usize = 5;

/// The MuJoCo backend against bare `mj_step` (see [`backend_against_raw`]).
#[cfg(feature = "mujoco")]
pub(crate) struct RawComparison {
    /// Median over rounds of bare `mj_step` control steps per CPU second.
    pub raw_steps_per_s: f64,
    /// Median, lowest and highest backend/raw ratio over rounds.
    pub ratio_median: f64,
    pub ratio_range: [f64; 2],
}

/// The MuJoCo backend against bare `mj_step` on the same compiled model, from the same initial
/// state, with the same controls; rounds alternate (fresh simulators each), one thread, CPU
/// time. Prints the ratio's median and range, and fails when the backend beats the engine it
/// calls in every round: the two sides would then not be measuring the same work.
#[cfg(feature = "mujoco")]
pub(crate) fn backend_against_raw(
    scene: &Scene,
    targets: &[Vec<f64>],
) -> anyhow::Result<RawComparison> {
    use inhand::mujoco::MujocoSimulator;
    let substeps = scene.options.substeps as usize;
    let (mut raw_rates, mut ratios) = (Vec::new(), Vec::new());
    for _ in 0..RAW_ROUNDS {
        let mut raw = MujocoSimulator::new(scene)?;
        let raw_rate = cpu_rate(targets.len(), || {
            for t in targets {
                raw.write_controls_raw(t);
                raw.step_raw(substeps);
            }
            Ok(())
        })?;
        let mut ours = MujocoSimulator::new(scene)?;
        let our_rate = cpu_rate(targets.len(), || run_targets(&mut ours, targets))?;
        let (a, b) = (raw.state(), ours.state());
        if a.joint_positions_rad != b.joint_positions_rad {
            bail!("bench: the raw loop and the backend ended in different states; they did not run the same simulation");
        }
        raw_rates.push(raw_rate);
        ratios.push(our_rate / raw_rate);
    }
    let sorted = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v
    };
    let (raw_rates, ratios) = (sorted(raw_rates), sorted(ratios));
    let median = |v: &[f64]| v[v.len() / 2];
    if ratios[0] > 1.02 {
        bail!(
            "bench: the backend measured faster than the raw engine in every round (backend/raw ≥ {:.3}): a bench bug, the two sides are not doing the same work",
            ratios[0]
        );
    }
    Ok(RawComparison {
        raw_steps_per_s: median(&raw_rates),
        ratio_median: median(&ratios),
        ratio_range: [ratios[0], ratios[ratios.len() - 1]],
    })
}

pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    if args.steps == 0 {
        bail!("--steps must be ≥ 1");
    }
    if let Some(&t) = args.threads.iter().find(|&&t| t == 0 || t > 1024) {
        bail!("--threads {t}: each thread count must lie in [1, 1024]");
    }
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
    let targets = scripted_targets(&ModelLayout::new(&scene), control_period_s, args.steps);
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
            let rate = measure(backend, &scene, &targets, t)?;
            println!(
                "{backend:<8} {t:>8} {rate:>16.1} {:>18.2}",
                rate * control_period_s
            );
        }
        #[cfg(feature = "mujoco")]
        if backend == "mujoco" {
            let raw = backend_against_raw(&scene, &targets)?;
            println!(
                "mujoco raw mj_step (same model, state and controls; {RAW_ROUNDS} alternating rounds, CPU time): {:.1} control steps/s; backend/raw = {:.3} (range {:.3}–{:.3})",
                raw.raw_steps_per_s, raw.ratio_median, raw.ratio_range[0], raw.ratio_range[1]
            );
        }
    }
    Ok(())
}
