//! Learning subcommands: `train` (PPO teacher) and `distill` (DAgger student); `eval` is in
//! `cli/eval.rs`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use inhand_learners::checkpoint::{self, load_agent, load_optimizer, load_weights, read_meta};
use inhand_learners::runner::{run, RunOutput};
use inhand_learners::{Config, Dagger, Ppo};

use super::envs::make_env;

/// Options shared by `train` and `distill`.
#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// Task: `up`, `down-table`, `down-air`, `lift` (optionally `TASK@egad:N`,
    /// `TASK@daily:N`, `TASK@cube`) or `pendulum`; see `cli/envs.rs`.
    #[arg(long, default_value = "up")]
    pub task: String,
    /// Physics backend (tasks without physics ignore it).
    #[arg(long, default_value = "rapier")]
    pub backend: String,
    /// Hyperparameters from a JSON or TOML file (defaults: the paper's table).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override any hyperparameter: `--set key=value` (repeatable; value parsed as JSON).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    #[arg(long)]
    pub num_envs: Option<usize>,
    #[arg(long)]
    pub total_steps: Option<u64>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run directory (metrics.csv, learning_curve.png, checkpoints/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in `--out` from its latest checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Clone, Debug)]
pub struct TrainArgs {
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Args, Clone, Debug)]
pub struct DistillArgs {
    /// Teacher checkpoint (a checkpoint directory or a run directory).
    #[arg(long)]
    pub teacher: PathBuf,
    #[command(flatten)]
    pub run: RunArgs,
}

/// Initial log-std of the hand teachers (the paper does not give one). With σ = 1 the action
/// penalty −0.1·‖a‖² of Eq. 1 outweighs the rotation reward, and the policy first learns to end
/// episodes by dropping the object: measured on `up@egad:8`, σ = 1 needed ≈ 4.5 M steps to reach
/// a mean return of 55, σ = e⁻¹ ≈ 0.37 was at ≈ 60 after 0.5 M (README, documented runs).
const HAND_INIT_LOG_STD: f32 = -1.0;

fn config_of(args: &RunArgs, resumed: Option<Config>) -> anyhow::Result<Config> {
    let mut cfg = match (&resumed, &args.config) {
        (Some(c), _) => c.clone(),
        (None, Some(path)) => Config::from_file(path)?,
        (None, None) => Config::default(),
    };
    if resumed.is_none() && args.task != "pendulum" {
        // The hand tasks' observations already end with the previous action (the paper's
        // s_t, a_{t-1}); the learner must not append it a second time.
        cfg.prev_action_input = false;
        if args.config.is_none() {
            // A default only: a config file (and `--set`) keeps its own value.
            cfg.init_log_std = HAND_INIT_LOG_STD;
        }
    }
    let mut overrides = args.overrides.clone();
    if let Some(n) = args.num_envs {
        overrides.push(format!("num_envs={n}"));
    }
    if let Some(n) = args.total_steps {
        overrides.push(format!("total_env_steps={n}"));
    }
    if let Some(s) = args.seed {
        overrides.push(format!("seed={s}"));
    }
    cfg = cfg.with_overrides(&overrides)?;
    if cfg.threads > 0 {
        // Ignore the error of a pool that already exists (tests, repeated calls).
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads)
            .build_global();
    }
    Ok(cfg)
}

fn run_dir(args: &RunArgs, kind: &str) -> PathBuf {
    args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{kind}-{}-{}", args.task, args.backend))
    })
}

fn resume_point(args: &RunArgs, dir: &Path) -> anyhow::Result<Option<PathBuf>> {
    if !args.resume {
        return Ok(None);
    }
    Ok(Some(checkpoint::resolve(dir).with_context(|| {
        format!("--resume: no checkpoint under {}", dir.display())
    })?))
}

/// `inhand train`: PPO teacher.
pub fn train(args: TrainArgs) -> anyhow::Result<()> {
    let a = &args.run;
    let dir = run_dir(a, "train");
    let resume = resume_point(a, &dir)?;
    let meta = resume.as_deref().map(read_meta).transpose()?;
    let cfg = config_of(a, meta.as_ref().map(|m| m.config.clone()))?;
    let device = inhand_learners::device::default_device()?;
    let mut env = make_env(&a.task, &a.backend, cfg.num_envs, cfg.seed)?;
    let mut ppo = Ppo::new(cfg.clone(), env.spec(), &device)?;
    if let (Some(ckpt), Some(meta)) = (&resume, &meta) {
        load_weights(ckpt, &mut ppo.agent)?;
        load_optimizer(ckpt, &mut ppo.optim, meta.optimizer_steps)?;
        ppo.counters = meta.counters;
        ppo.set_rng(meta.rng.restore());
        // The environment cannot be saved: it restarts from a seed derived from the position.
        env.reset(cfg.seed.wrapping_add(meta.counters.updates))?;
        log::info!(
            "resuming {} at update {}",
            ckpt.display(),
            meta.counters.updates
        );
    }
    log::info!(
        "training on `{}` ({}), {} envs, run dir {}",
        a.task,
        a.backend,
        cfg.num_envs,
        dir.display()
    );
    let out = RunOutput {
        dir: Some(dir.clone()),
        task: a.task.clone(),
        show_progress: !a.quiet,
    };
    let summary = run(&mut ppo, env.as_mut(), &out)?;
    let sps =
        (summary.counters.env_steps - summary.start_env_steps) as f64 / summary.wall_s.max(1e-9);
    println!(
        "trained {} updates, {} env steps in {:.1} s ({:.0} env steps/s incl. inference and updates); checkpoint {}",
        summary.counters.updates,
        summary.counters.env_steps,
        summary.wall_s,
        sps,
        summary.last_checkpoint.map(|p| p.display().to_string()).unwrap_or_default()
    );
    Ok(())
}

/// `inhand distill`: DAgger student from a teacher checkpoint.
pub fn distill(args: DistillArgs) -> anyhow::Result<()> {
    let a = &args.run;
    let dir = run_dir(a, "distill");
    let resume = resume_point(a, &dir)?;
    let meta = resume.as_deref().map(read_meta).transpose()?;
    let cfg = config_of(a, meta.as_ref().map(|m| m.config.clone()))?;
    let device = inhand_learners::device::default_device()?;
    let mut env = make_env(&a.task, &a.backend, cfg.num_envs, cfg.seed)?;
    let teacher_path = checkpoint::resolve(&args.teacher)?;
    let (teacher, _) = load_agent(&teacher_path, env.spec(), &device)?;
    let mut dagger = Dagger::new(cfg.clone(), env.spec(), teacher, &device)?;
    dagger.teacher_path = Some(teacher_path);
    if let (Some(ckpt), Some(meta)) = (&resume, &meta) {
        load_weights(ckpt, &mut dagger.student)?;
        load_optimizer(ckpt, &mut dagger.optim, meta.optimizer_steps)?;
        dagger.counters = meta.counters;
        dagger.set_rng(meta.rng.restore());
        env.reset(cfg.seed.wrapping_add(meta.counters.updates))?;
    }
    let out = RunOutput {
        dir: Some(dir.clone()),
        task: a.task.clone(),
        show_progress: !a.quiet,
    };
    let summary = run(&mut dagger, env.as_mut(), &out)?;
    println!(
        "distilled {} updates, {} env steps in {:.1} s; checkpoint {}",
        summary.counters.updates,
        summary.counters.env_steps,
        summary.wall_s,
        summary
            .last_checkpoint
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    );
    Ok(())
}
