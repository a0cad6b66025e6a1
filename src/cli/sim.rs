//! Simulation subcommands: `export`, `compare`, `bench`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use inhand::assets::urdf::read_gains_file;
use inhand::backends::{backend_builds, compiled_backends, factory};
use inhand::compare::compare_engines;
use inhand::core::comparison::CompareSettings;
use inhand::core::layout::ModelLayout;
use inhand::core::trajectory::open_close_targets;
use inhand::core::{Scene, Simulator};
pub use inhand::scenes::BuiltinScene;
use inhand::scenes::{export_scene, ExportFormat, SceneSource};

/// Which scene a subcommand runs.
#[derive(Args, Clone, Debug)]
pub struct SceneArgs {
    /// Built-in scene (ignored with --urdf or --mjcf).
    #[arg(long, value_enum, default_value = "up")]
    pub scene: BuiltinScene,
    /// Any robot as URDF instead (fixed base at the origin, or the URDF's own `world` link; a
    /// position servo per revolute or prismatic joint, its gains derived from the joint's
    /// inertia unless --gains gives them; `spherical` joints passive ball joints).
    #[arg(long, conflicts_with = "mjcf")]
    pub urdf: Option<PathBuf>,
    /// Any robot as MJCF (MuJoCo XML) instead: its bodies, hinge/slide/ball/free joints, geoms,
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
    /// The scene these flags name.
    pub fn source(&self) -> anyhow::Result<SceneSource> {
        if let Some(path) = &self.urdf {
            let joint_gains = match &self.gains {
                Some(file) => read_gains_file(file).context("--gains")?,
                None => Default::default(),
            };
            return Ok(SceneSource::Urdf {
                path: path.clone(),
                package_paths: self.package_paths.clone(),
                joint_gains,
            });
        }
        if self.gains.is_some() {
            bail!("--gains only applies to --urdf");
        }
        if let Some(path) = &self.mjcf {
            return Ok(SceneSource::Mjcf {
                path: path.clone(),
                package_paths: self.package_paths.clone(),
            });
        }
        if !self.package_paths.is_empty() {
            bail!("--package-path only applies to --urdf and --mjcf");
        }
        Ok(SceneSource::Builtin(self.scene))
    }

    pub fn build(&self) -> anyhow::Result<Scene> {
        self.source()?.build()
    }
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
    let export = export_scene(&args.scene.build()?, args.format)?;
    match args.out {
        Some(path) => {
            export.write(&path)?;
            eprintln!("wrote {}", path.display());
        }
        None => {
            if !export.side_files.is_empty() {
                bail!("this scene has convex-hull meshes: give --out so they can be written beside it");
            }
            print!("{}", export.text);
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

pub fn compare(args: CompareArgs) -> anyhow::Result<()> {
    let settings = CompareSettings {
        seconds: args.seconds,
        sweep_period_s: args.period,
        closure: args.closure,
    };
    let scene = args.scene.build()?;
    // The series is kept in memory and written atomically at the end.
    let mut csv: Option<Vec<u8>> = args.out.as_ref().map(|_| Vec::new());
    let report = compare_engines(
        &scene,
        &settings,
        csv.as_mut().map(|f| f as &mut dyn std::io::Write),
    )?;
    if let (Some(path), Some(bytes)) = (&args.out, &csv) {
        inhand::core::atomic_file::write(path, bytes)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    println!("engines: {}", backend_builds());
    print!("{report}");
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

/// Steps per CPU second of this thread for `run` (which takes `steps` steps).
#[cfg(feature = "mujoco")]
pub(crate) fn cpu_rate(
    steps: usize,
    run: impl FnOnce() -> anyhow::Result<()>,
) -> anyhow::Result<f64> {
    let origin = Instant::now();
    let t0 = thread_cpu_time_s(origin);
    run()?;
    Ok(steps as f64 / (thread_cpu_time_s(origin) - t0).max(1e-9))
}

/// The median, lowest and highest of a comparison's per-round ratios.
#[cfg(feature = "mujoco")]
pub(crate) fn median_and_range(mut ratios: Vec<f64>) -> [f64; 3] {
    ratios.sort_by(f64::total_cmp);
    [
        ratios[ratios.len() / 2],
        ratios[0],
        ratios[ratios.len() - 1],
    ]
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

/// One backend's speed against another's on the same scene and controls: rounds alternate
/// (fresh simulators each), one thread, CPU time, so a machine shared with other work (or a
/// virtual machine whose host steals time) moves both sides alike. Returns the median, lowest
/// and highest `backend / reference` ratio of control steps per CPU second.
#[cfg(feature = "mujoco")]
pub(crate) fn backend_against_backend(
    backend: &str,
    reference: &str,
    scene: &Scene,
    targets: &[Vec<f64>],
) -> anyhow::Result<[f64; 3]> {
    let (make, make_reference) = (factory(backend)?, factory(reference)?);
    let mut ratios = Vec::with_capacity(RAW_ROUNDS);
    for _ in 0..RAW_ROUNDS {
        let mut sim = make(scene)?;
        let rate = cpu_rate(targets.len(), || run_targets(sim.as_mut(), targets))?;
        let mut reference_sim = make_reference(scene)?;
        let reference_rate = cpu_rate(targets.len(), || {
            run_targets(reference_sim.as_mut(), targets)
        })?;
        ratios.push(rate / reference_rate);
    }
    Ok(median_and_range(ratios))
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
    println!("engines: {}", backend_builds());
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
    #[cfg(feature = "mujoco")]
    if backends.iter().any(|b| b == "rapier") && backends.iter().any(|b| b == "mujoco") {
        let [median, low, high] = backend_against_backend("rapier", "mujoco", &scene, &targets)?;
        println!(
            "rapier / mujoco (same scene and controls; {RAW_ROUNDS} alternating rounds, CPU time, 1 thread): {median:.3} (range {low:.3}–{high:.3})"
        );
    }
    Ok(())
}
