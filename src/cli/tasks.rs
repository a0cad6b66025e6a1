//! Task subcommands: `inhand bank seed` (scripted-grasp state bank for the in-air task),
//! `inhand bank show`, and `inhand bench-env` (full env steps/s against raw physics).

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use inhand::assets::objects::SetKind;
use inhand::assets::scenes::ObjectSpec;
use inhand::envs::ObjectSource;
use inhand_tasks::grasp::{seed_bank_scripted, ScriptedGraspConfig};
use inhand_tasks::state_bank::StateBank;
use inhand_tasks::throughput::measure_throughput;
use inhand_tasks::{TaskConfig, TaskKind};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ObjectsArg {
    /// One 5 cm, 0.1 kg cube (the paper's block).
    Cube,
    /// EGAD-like procedural shapes (coarse, quick build).
    Egad,
    /// Parametric daily objects (coarse, quick build).
    Daily,
}

/// Which objects a task runs on.
#[derive(Args, Clone)]
pub struct ObjectChoice {
    #[arg(long, value_enum, default_value = "cube")]
    pub objects: ObjectsArg,
    /// Number of objects for generated sets.
    #[arg(long, default_value_t = 4)]
    pub count: usize,
    #[arg(long, default_value_t = 0)]
    pub object_seed: u64,
    /// Cache directory for generated sets.
    #[arg(long, default_value = ".inhand-cache/objects")]
    pub cache: PathBuf,
}

impl ObjectChoice {
    /// The object specs, each named after its object (the env's per-object label).
    pub fn specs(&self) -> anyhow::Result<Vec<ObjectSpec>> {
        ObjectSource {
            set: match self.objects {
                ObjectsArg::Cube => None,
                ObjectsArg::Egad => Some(SetKind::Egad),
                ObjectsArg::Daily => Some(SetKind::Daily),
            },
            count: self.count,
            pick: None,
            object_seed: self.object_seed,
            cache: self.cache.clone(),
        }
        .specs()
    }
}

#[derive(Args)]
pub struct BankArgs {
    #[command(subcommand)]
    pub command: BankCommand,
}

#[derive(Subcommand)]
pub enum BankCommand {
    /// Fill a state bank for `down-air` with scripted grasps.
    Seed(BankSeedArgs),
    /// Fill a state bank for `down-air` with the end states of a lifting policy's successful
    /// lifts (the paper's initialization).
    Harvest(super::harvest::HarvestArgs),
    /// Print how many states a bank holds per object.
    Show {
        /// Bank file.
        path: PathBuf,
    },
}

#[derive(Args)]
pub struct BankSeedArgs {
    /// Physics backend (default: the first compiled in).
    #[arg(long, default_value_t = inhand::backends::default_backend().to_string())]
    pub backend: String,
    #[command(flatten)]
    pub objects: ObjectChoice,
    /// States per object (paper: about 250).
    #[arg(long, default_value_t = 250)]
    pub states: usize,
    /// Attempts per object before giving up.
    #[arg(long, default_value_t = 1000)]
    pub max_attempts: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Output bank file (written atomically).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn bank(args: BankArgs) -> anyhow::Result<()> {
    match args.command {
        BankCommand::Seed(a) => {
            let factory = inhand::backends::factory(&a.backend)?;
            let objects = a.objects.specs()?;
            let config = ScriptedGraspConfig {
                states_per_object: a.states,
                max_attempts_per_object: a.max_attempts,
                seed: a.seed,
                ..ScriptedGraspConfig::default()
            };
            let (bank, report) = seed_bank_scripted(factory, &objects, &config, a.threads)?;
            for (label, attempts, kept) in &report.per_object {
                println!("{label}: {kept} states from {attempts} attempts");
            }
            bank.save(&a.out)?;
            println!(
                "wrote {} states to {}",
                bank.total_states(),
                a.out.display()
            );
            Ok(())
        }
        BankCommand::Harvest(a) => super::harvest::harvest(a),
        BankCommand::Show { path } => {
            let bank = StateBank::load(&path)?;
            // Banks reset the palm-down Shadow hand: its joints, ranges and actuators.
            let hand = inhand::assets::shadow_hand_scene(&inhand::assets::HandOptions {
                mount: inhand::assets::HandMount::PalmDown,
                ..Default::default()
            });
            bank.check_scene(&inhand::core::layout::ModelLayout::new(&hand))
                .with_context(|| format!("{} does not fit the Shadow hand", path.display()))?;
            for (object, n) in bank.objects() {
                println!("{object}: {n}");
            }
            println!(
                "total: {} (checked against the Shadow hand)",
                bank.total_states()
            );
            Ok(())
        }
    }
}

#[derive(Args)]
pub struct BenchEnvArgs {
    /// Backends to measure (default: every compiled one).
    #[arg(long)]
    pub backend: Vec<String>,
    #[arg(long, default_value = "up")]
    pub task: String,
    #[command(flatten)]
    pub objects: ObjectChoice,
    #[arg(long, default_value_t = 8)]
    pub envs: usize,
    #[arg(long, default_value_t = 200)]
    pub steps: usize,
    /// Thread counts to measure (`--threads 1,2`).
    #[arg(long, value_delimiter = ',', default_values_t = [1, 2])]
    pub threads: Vec<usize>,
    /// State bank of the `down-air` task (default: a few states per object seeded with the
    /// scripted grasp, which is what the bench needs: resets from a bank, not good grasps).
    #[arg(long)]
    pub bank: Option<PathBuf>,
}

/// States per object of the bank `bench-env` seeds for `down-air` when none is given.
const BENCH_BANK_STATES: usize = 4;

/// The bank a `down-air` bench resets from: `bank_file`, else a small scripted-grasp bank
/// (seeded on `threads` threads).
pub(crate) fn bench_bank(
    bank_file: Option<&std::path::Path>,
    threads: usize,
    kind: TaskKind,
    backend: &str,
    objects: &[ObjectSpec],
) -> anyhow::Result<Option<StateBank>> {
    if kind != TaskKind::DownAir {
        return Ok(None);
    }
    if let Some(path) = bank_file {
        return Ok(Some(StateBank::load(path)?));
    }
    let config = ScriptedGraspConfig {
        states_per_object: BENCH_BANK_STATES,
        ..ScriptedGraspConfig::default()
    };
    let (bank, _) = seed_bank_scripted(
        inhand::backends::factory(backend)?,
        objects,
        &config,
        threads,
    )?;
    eprintln!(
        "(down-air on {backend}: seeded {} states with the scripted grasp; --bank FILE uses yours)",
        bank.total_states()
    );
    Ok(Some(bank))
}

pub fn bench_env(args: BenchEnvArgs) -> anyhow::Result<()> {
    if args.envs == 0 || args.steps == 0 {
        anyhow::bail!("--envs and --steps must be ≥ 1");
    }
    if let Some(&t) = args.threads.iter().find(|&&t| t == 0 || t > 1024) {
        anyhow::bail!("--threads {t}: each thread count must lie in [1, 1024]");
    }
    println!("engines: {}", inhand::backends::backend_builds());
    let kind: TaskKind = args.task.parse()?;
    let objects = args.objects.specs()?;
    let backends: Vec<String> = if args.backend.is_empty() {
        inhand::backends::compiled_backends()
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        args.backend.clone()
    };
    println!("backend  task        envs threads  env_steps/s  sim_s/wall_s  raw_steps/s  env/raw");
    let mut banks = Vec::new();
    for backend in &backends {
        let factory = inhand::backends::factory(backend)?;
        let threads = args.threads.iter().copied().max().unwrap_or(1);
        let bank = bench_bank(args.bank.as_deref(), threads, kind, backend, &objects)?;
        banks.push(bank.clone());
        for &threads in &args.threads {
            let r = measure_throughput(
                &TaskConfig::new(kind),
                factory.clone(),
                &objects,
                bank.clone(),
                args.envs,
                threads,
                args.steps,
                20,
            )?;
            println!(
                "{:<8} {:<11} {:>4} {:>7} {:>12.0} {:>13.1} {:>12.0} {:>8.3}",
                r.backend,
                r.task,
                r.num_envs,
                r.threads,
                r.env_steps_per_s,
                r.simulated_s_per_s(),
                r.raw_steps_per_s,
                r.ratio()
            );
        }
    }
    #[cfg(feature = "mujoco")]
    {
        let position = |name: &str| backends.iter().position(|b| b == name);
        if let (Some(rapier), Some(mujoco)) = (position("rapier"), position("mujoco")) {
            let env_rate = |backend: usize| -> anyhow::Result<f64> {
                let factory = inhand::backends::factory(&backends[backend])?;
                super::sim::cpu_rate(args.envs * args.steps, || {
                    measure_throughput(
                        &TaskConfig::new(kind),
                        factory,
                        &objects,
                        banks[backend].clone(),
                        args.envs,
                        1,
                        args.steps,
                        20,
                    )?;
                    Ok(())
                })
            };
            let mut ratios = Vec::with_capacity(CPU_ROUNDS);
            for _ in 0..CPU_ROUNDS {
                ratios.push(env_rate(rapier)? / env_rate(mujoco)?);
            }
            let [median, low, high] = super::sim::median_and_range(ratios);
            println!(
                "rapier / mujoco env steps per CPU second (one thread, {CPU_ROUNDS} alternating rounds): {median:.3} (range {low:.3}–{high:.3})"
            );
        }
    }
    Ok(())
}

/// Alternating rounds of `bench-env`'s CPU-time comparison of the two backends.
#[cfg(feature = "mujoco")]
const CPU_ROUNDS: usize = 3;
