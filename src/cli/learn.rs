//! `inhand train` (PPO teacher) and the run machinery it shares with `distill`
//! (`cli/distill.rs`): run directories, resolved configs, resume; `eval` is in `cli/eval.rs`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use inhand_learners::checkpoint::{self, load_optimizer, load_weights, read_meta, CheckpointMeta};
use inhand_learners::config::{read_config_file, TASK_TABLE};
use inhand_learners::run_dir::{RunDir, RunMode};
use inhand_learners::runner::{run, RunOutput};
use inhand_learners::{Config, NetworkConfig, Ppo};
use inhand_tasks::TaskConfig;
use inhand_tasks::POINTS_SPACE;

pub use super::cluster::ClusterLaunch;
use super::cluster::{print_cluster_stats, run_env, set_cluster_envs, RunEnv};
use super::envs::{hand_task_kind, make_env, preset_task_config, Preset};
use super::resume::{continue_episodes, Continuation};

/// Options shared by `train` and `distill`.
#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// Task: `up`, `down-table`, `down-air`, `lift` (optionally `TASK@egad:N`,
    /// `TASK@daily:N`, `TASK@cube`, `TASK@egad:N#I` for object I of the set alone,
    /// `TASK@egad:N:S` for the set drawn from generation stream S, held out from `egad:N`; a bare task
    /// uses `@egad:8`) or `pendulum`; see `src/envs.rs`. The default is the cube stage of the
    /// palm-up task (`up@cube`), for `distill` the teacher's task; a resumed run continues its
    /// own task.
    #[arg(long)]
    pub task: Option<String>,
    /// Physics backend (tasks without physics ignore it). Default: the first compiled in
    /// (`rapier`); a resumed run continues on its own.
    #[arg(long)]
    pub backend: Option<String>,
    /// Starting point of every setting: `default` (the recipe that learns on a small CPU
    /// budget) or `paper` (the paper's tables exactly).
    #[arg(long, value_enum, default_value = "default")]
    pub preset: Preset,
    /// Settings from a JSON or TOML file over the preset: learner keys at the top, task keys in
    /// a `[task]` table.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override any setting: `--set key=value` for the learner, `--set task.key.sub=value` for
    /// the task (repeatable; value parsed as JSON, `null` turns an optional section off).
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
    /// Stop after the update that passes this many minutes of wall time (this invocation's),
    /// writing the final checkpoint and curve as at `--total-steps`: equal-time comparisons,
    /// or a fixed budget on a shared machine.
    #[arg(long, value_name = "MINUTES")]
    pub max_wall_min: Option<f64>,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Clone, Debug)]
pub struct TrainArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Hand tasks: after training, evaluate the final checkpoint and random actions on this
    /// many episodes per object (mean actions, seed 0; 0 skips it).
    #[arg(long, default_value_t = 16)]
    pub final_eval_episodes: usize,
    /// Start a new run from this checkpoint's weights and observation/value normalizers (a
    /// checkpoint or run directory of the same network and observation space, e.g. a cube-stage
    /// teacher to fine-tune on more objects). Optimizer, counters and curricula start fresh; a
    /// KL-adaptive run starts at the learning rate the source had adapted to.
    #[arg(long, conflicts_with = "resume")]
    pub init_from: Option<PathBuf>,
    /// With `--init-from`: accept a checkpoint of another hand task (e.g. a palm-up teacher to
    /// warm-start `down-table` or `down-air`). The observation layout is the same but the hand
    /// is flipped, so the weights are a starting point to fine-tune, not a policy for the task.
    #[arg(long, requires = "init_from")]
    pub init_across_tasks: bool,
}

/// The task of a run when `--task` is not given.
const DEFAULT_TASK: &str = "up@cube";

/// Task and backend of a run: a resumed run's own (a different `--task` or `--backend` is an
/// error), else the flags or their defaults.
fn run_identity(
    args: &RunArgs,
    resumed: Option<&CheckpointMeta>,
) -> anyhow::Result<(String, String)> {
    let default_backend = inhand::backends::default_backend();
    if let Some(name) = &args.backend {
        inhand::backends::check_known(name)?;
    }
    let Some(meta) = resumed else {
        return Ok((
            args.task
                .clone()
                .unwrap_or_else(|| DEFAULT_TASK.to_string()),
            args.backend
                .clone()
                .unwrap_or_else(|| default_backend.to_string()),
        ));
    };
    if let Some(task) = args.task.as_ref().filter(|t| **t != meta.task) {
        anyhow::bail!(
            "--resume: this run trains `{}`, not `{task}`; drop --task to continue it, or start a new run (another --out)",
            meta.task
        );
    }
    let backend = match (&args.backend, &meta.backend) {
        (Some(flag), Some(saved)) if flag != saved => anyhow::bail!(
            "--resume: this run trains on `{saved}`, not `{flag}`; drop --backend to continue it, or start a new run (another --out)"
        ),
        (_, Some(saved)) => saved.clone(),
        (Some(flag), None) => flag.clone(),
        // Checkpoints from before the backend was recorded: a physics task must not silently
        // continue on another engine than the one it was trained on.
        (None, None) if meta.task == "pendulum" => default_backend.to_string(),
        (None, None) => anyhow::bail!(
            "--resume: this checkpoint (saved by an older version) does not record its physics backend; pass --backend with the one the run was trained on"
        ),
    };
    Ok((meta.task.clone(), backend))
}

/// Prefix of `--set` keys that go to the task configuration.
const TASK_PREFIX: &str = "task.";

/// Splits `--set` items into learner and task (`task.`-prefixed, prefix removed) overrides.
pub fn split_overrides(items: &[String]) -> (Vec<String>, Vec<String>) {
    let (task, learner): (Vec<&String>, Vec<&String>) = items
        .iter()
        .partition(|s| s.trim_start().starts_with(TASK_PREFIX));
    (
        learner.into_iter().cloned().collect(),
        task.into_iter()
            .map(|s| s.trim_start()[TASK_PREFIX.len()..].to_string())
            .collect(),
    )
}

/// The task configuration of a run: `saved` (a resumed run's or a teacher's) or else the
/// preset's, then the config file's `[task]` table, then the `--set task.*` overrides. `None`
/// for Pendulum.
pub fn resolve_task_config(
    task: &str,
    preset: Preset,
    saved: Option<&serde_json::Value>,
    file_table: Option<&serde_json::Value>,
    task_overrides: &[String],
) -> anyhow::Result<Option<TaskConfig>> {
    let table = file_table.and_then(|t| t.get(TASK_TABLE));
    if hand_task_kind(task)?.is_none() {
        if table.is_some() || !task_overrides.is_empty() {
            anyhow::bail!("task `{task}` has no task settings: drop the `task` keys");
        }
        return Ok(None);
    }
    let base = match saved.filter(|v| !v.is_null()) {
        Some(saved) => serde_json::from_value::<TaskConfig>(saved.clone())
            .context("the checkpoint's task configuration does not fit this version of inhand")?,
        None => preset_task_config(task, preset)?,
    };
    let config = base
        .with_overrides(table, task_overrides)
        .context("task settings (`--set task.KEY=VALUE`, or a `[task]` table)")?;
    Ok(Some(config))
}

/// What a run is: its task and backend (see [`run_identity`]) and its directory.
pub(super) struct RunTarget {
    pub(super) task: String,
    pub(super) backend: String,
    pub(super) dir: PathBuf,
}

/// Learner and task settings of a run. A resumed run continues with its checkpoint's settings
/// (only `--set`, `--num-envs`, `--total-steps` and `--seed` change them); `task_base` is a
/// saved task configuration to start from (a DAgger teacher's).
fn config_of(
    args: &RunArgs,
    task: &str,
    resumed: Option<&CheckpointMeta>,
    task_base: Option<&serde_json::Value>,
) -> anyhow::Result<(Config, Option<TaskConfig>)> {
    let (learner_overrides, task_overrides) = split_overrides(&args.overrides);
    let file_table = match (&resumed, &args.config) {
        (None, Some(path)) => Some(read_config_file(path)?),
        (Some(_), Some(_)) => anyhow::bail!(
            "--resume continues with the run's own settings: drop --config (change single keys with --set)"
        ),
        (_, None) => None,
    };
    let kind = hand_task_kind(task)?;
    let hand = kind.is_some();
    let mut cfg = match resumed {
        Some(meta) => meta.config.clone(),
        None => {
            let base = match (args.preset, hand) {
                (Preset::Default, true) => Config {
                    // The reorientation tasks' best measured observation: the full state with
                    // the goal error appended (docs/training.md; twice the precision at
                    // θ̄ = 0.1 on the cube stage, better on EGAD-8). `--set
                    // observation_space=full` is the paper's.
                    observation_space: kind
                        .filter(|k| k.is_reorientation())
                        .map(|_| inhand_tasks::FULL_GOAL_ERROR_SPACE.to_string()),
                    ..Config::recommended_hand()
                },
                (Preset::Paper, true) => {
                    let paper = Config::paper();
                    Config {
                        network: NetworkConfig {
                            // The hand tasks' observations already end with the previous
                            // action (the paper's s_t, a_{t-1}); the learner must not append it
                            // a second time.
                            prev_action_input: false,
                            // The paper gives no initial σ; with σ = 1 the action penalty of
                            // Eq. 1 first teaches the policy to drop the object
                            // (docs/experiments/early-ppo.md).
                            init_log_std: -1.0,
                            ..paper.network
                        },
                        ..paper
                    }
                }
                (_, false) => Config::default(),
            };
            match (&file_table, &args.config) {
                (Some(table), Some(path)) => base
                    .with_table(table)
                    .with_context(|| format!("{}", path.display()))?,
                _ => base,
            }
        }
    };
    let saved = resumed.map(|m| &m.task_config).or(task_base);
    let task_config = resolve_task_config(
        task,
        args.preset,
        saved,
        file_table.as_ref(),
        &task_overrides,
    )?;
    let mut overrides = learner_overrides;
    for (flag, key, given) in [
        ("--num-envs", "num_envs", args.num_envs.is_some()),
        (
            "--total-steps",
            "total_env_steps",
            args.total_steps.is_some(),
        ),
        ("--seed", "seed", args.seed.is_some()),
    ] {
        let set_too = overrides
            .iter()
            .any(|item| item.split_once('=').is_some_and(|(k, _)| k.trim() == key));
        if given && set_too {
            anyhow::bail!("both {flag} and --set {key}=… set `{key}`: give one of them");
        }
    }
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
    if let Some(meta) = resumed {
        check_resume_keeps_the_network(&meta.config, &cfg)?;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cfg.threads > 4 * cores {
        anyhow::bail!(
            "threads = {} is far more than the {cores} cores of this machine (it would only slow training down); use --set threads=0 for all cores",
            cfg.threads
        );
    }
    if let (Some(meta), Some(total)) = (resumed, args.total_steps) {
        if total <= meta.counters.env_steps {
            anyhow::bail!(
                "--resume: the run already has {} env steps; --total-steps {total} leaves nothing to train",
                meta.counters.env_steps
            );
        }
    }
    if cfg.threads > 0 {
        // Ignore the error of a pool that already exists (tests, repeated calls).
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads)
            .build_global();
    }
    Ok((cfg, task_config))
}

/// Settings that shape a run's networks and inputs: a resumed run keeps its checkpoint's.
const NETWORK_KEYS: [&str; 10] = [
    "network.kind",
    "network.hidden",
    "network.gru_hidden",
    "network.post_gru",
    "network.prev_action_input",
    "observation_space",
    "student.space",
    "student.network",
    "student.state_dependent_std",
    "vision",
];

/// A `--set` on `--resume` that would change what the checkpoint's networks read or are is
/// an error naming the key (it would fail to load, or load into another input layout).
fn check_resume_keeps_the_network(saved: &Config, cfg: &Config) -> anyhow::Result<()> {
    let (old, new) = (serde_json::to_value(saved)?, serde_json::to_value(cfg)?);
    for key in NETWORK_KEYS {
        let pointer = format!("/{}", key.replace('.', "/"));
        let (was, is) = (old.pointer(&pointer), new.pointer(&pointer));
        if was != is {
            anyhow::bail!(
                "--resume: the run's checkpoint has {key} = {}; --set {key}={} would change its network: drop it, or start a new run (another --out, --init-from for the weights)",
                was.unwrap_or(&serde_json::Value::Null),
                is.unwrap_or(&serde_json::Value::Null)
            );
        }
    }
    Ok(())
}

pub(super) fn task_config_json(
    task_config: &Option<TaskConfig>,
) -> anyhow::Result<serde_json::Value> {
    Ok(match task_config {
        Some(c) => serde_json::to_value(c)?,
        None => serde_json::Value::Null,
    })
}

/// Writes the resolved settings of a run next to its metrics (`run_config.json`), atomically.
fn write_run_config(
    target: &RunTarget,
    cfg: &Config,
    task_config: &Option<TaskConfig>,
) -> anyhow::Result<()> {
    let dir = &target.dir;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let json = serde_json::json!({
        "task_name": target.task,
        "backend": target.backend,
        "learner": cfg,
        "task": task_config_json(task_config)?,
    });
    let path = dir.join("run_config.json");
    inhand::core::atomic_file::write(&path, serde_json::to_string_pretty(&json)?.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Locks the run directory (`--out`, or `runs/KIND-TASK-BACKEND`) and reads the checkpoint a
/// `--resume` continues: task and backend of a resumed run are its own.
pub(super) fn open_run(
    args: &RunArgs,
    kind: &str,
) -> anyhow::Result<(RunTarget, RunDir, Option<Resumed>)> {
    let dir = match &args.out {
        Some(dir) => dir.clone(),
        None => {
            let (task, backend) = run_identity(args, None)?;
            PathBuf::from("runs").join(format!("{kind}-{task}-{backend}"))
        }
    };
    let mode = if args.resume {
        RunMode::Resume
    } else {
        RunMode::Fresh
    };
    let lock = RunDir::acquire(&dir, mode)?;
    let resumed = if args.resume {
        let ckpt =
            checkpoint::resolve(&dir).with_context(
                || match inhand_learners::run_dir::holds_run(&dir) {
                    true => format!(
                        "--resume: {} {}",
                        dir.display(),
                        inhand_learners::run_dir::interrupted_before_first_checkpoint(&dir)
                    ),
                    false => format!("--resume: no checkpoint under {}", dir.display()),
                },
            )?;
        let meta = read_meta(&ckpt)?;
        Some(Resumed { ckpt, meta })
    } else {
        None
    };
    let (task, backend) = run_identity(args, resumed.as_ref().map(|r| &r.meta))?;
    Ok((RunTarget { task, backend, dir }, lock, resumed))
}

/// The checkpoint a `--resume` continues.
pub(super) struct Resumed {
    pub(super) ckpt: PathBuf,
    pub(super) meta: CheckpointMeta,
}

/// What a run starts from: learner and task settings, device, environment.
type PreparedRun = (
    Config,
    Option<TaskConfig>,
    inhand_learners::Device,
    Box<dyn inhand::core::env::VecEnv>,
);

/// Settings, recorded `run_config.json`, device and environment of a run: `instances`
/// instances instead of the run's `num_envs` when given (a cluster's learner builds one: its
/// workers build the run's environments).
pub(super) fn prepare_run(
    args: &RunArgs,
    target: &RunTarget,
    resumed: Option<&CheckpointMeta>,
    task_base: Option<&serde_json::Value>,
    instances: Option<usize>,
) -> anyhow::Result<PreparedRun> {
    let (cfg, task_config) = config_of(args, &target.task, resumed, task_base)?;
    write_run_config(target, &cfg, &task_config)?;
    let device = inhand_learners::device::default_device()?;
    if cfg.observation_space.as_deref() == Some(POINTS_SPACE) {
        anyhow::bail!(
            "PPO does not train on the `{POINTS_SPACE}` space: train a teacher on `full` and distill a vision student with `inhand distill --set student.space=\"{POINTS_SPACE}\"`"
        );
    }
    let env: Box<dyn inhand::core::env::VecEnv> = match &task_config {
        Some(config) if reads_points(&cfg) => {
            let threads = match cfg.threads {
                0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
                n => n,
            };
            Box::new(inhand::envs::make_points_env(
                &target.task,
                &target.backend,
                instances.unwrap_or(cfg.num_envs),
                cfg.seed,
                config.clone(),
                threads,
            )?)
        }
        None if reads_points(&cfg) => {
            anyhow::bail!(
                "task `{}` has no cameras: the `{POINTS_SPACE}` space is for the hand tasks",
                target.task
            )
        }
        _ => make_env(
            &target.task,
            &target.backend,
            instances.unwrap_or(cfg.num_envs),
            cfg.seed,
            task_config.as_ref(),
        )?,
    };
    Ok((cfg, task_config, device, env))
}

/// Whether the run's student reads the vision space.
pub(super) fn reads_points(cfg: &Config) -> bool {
    cfg.student.space.as_deref() == Some(POINTS_SPACE)
}

/// Where a run writes, with what its checkpoints record.
pub(super) fn run_output(
    args: &RunArgs,
    target: &RunTarget,
    task_config: &Option<TaskConfig>,
) -> anyhow::Result<RunOutput> {
    if let Some(minutes) = args.max_wall_min {
        if !(minutes.is_finite() && minutes > 0.0) {
            anyhow::bail!("--max-wall-min must be a positive number of minutes, got {minutes}");
        }
    }
    Ok(RunOutput {
        dir: Some(target.dir.clone()),
        task: target.task.clone(),
        backend: task_config.as_ref().map(|_| target.backend.clone()),
        task_config: task_config_json(task_config)?,
        show_progress: !args.quiet,
        max_wall_s: args.max_wall_min.map(|m| m * 60.0),
    })
}

/// `inhand train`: PPO teacher.
pub fn train(args: TrainArgs) -> anyhow::Result<()> {
    train_with(args, None)
}

/// `inhand train` on this process's environment, or on a cluster's workers: the same
/// options, learner, run directory and checkpoints either way.
pub fn train_with(mut args: TrainArgs, cluster: Option<ClusterLaunch>) -> anyhow::Result<()> {
    set_cluster_envs(&mut args.run, cluster.as_ref())?;
    let a = &args.run;
    let (target, _lock, resumed) = open_run(a, "train")?;
    let meta = resumed.as_ref().map(|r| &r.meta);
    let instances = cluster.as_ref().map(|_| 1);
    let (cfg, task_config, device, env) = prepare_run(a, &target, meta, None, instances)?;
    let mut env = run_env(env, cluster, &target, &task_config, &cfg, None)?;
    let exact_resume_refused = env.exact_resume_refused();
    let mut ppo = Ppo::new(cfg.clone(), env.as_mut().spec(), &device)?;
    if let Some(resumed_run @ Resumed { ckpt, meta }) = &resumed {
        load_weights(ckpt, &mut ppo.agent)?;
        load_optimizer(ckpt, &mut ppo.optim, meta.optimizer_steps)?;
        ppo.counters = meta.counters;
        ppo.set_rng(meta.rng.restore());
        ppo.value_norm = meta.value_norm.clone();
        ppo.lr_scale = meta.lr_scale.unwrap_or(1.0);
        env.as_mut().restore_training_state(&meta.env_state)?;
        if let Continuation::Exact(acting) =
            continue_episodes(env.as_mut(), resumed_run, &cfg, exact_resume_refused)?
        {
            if let Some(saved) =
                serde_json::from_value(acting).context("--resume: the checkpoint's acting state")?
            {
                ppo.restore_acting_state(&saved, cfg.num_envs)?;
            }
        }
        log::info!(
            "resuming {} at update {}",
            ckpt.display(),
            meta.counters.updates
        );
    }
    if let Some(init) = &args.init_from {
        let ckpt = checkpoint::resolve(init)
            .with_context(|| format!("--init-from: no checkpoint under {}", init.display()))?;
        let source = read_meta(&ckpt)?;
        if args.init_across_tasks {
            log::info!(
                "--init-across-tasks: starting from {} whatever its task",
                ckpt.display()
            );
        } else {
            super::envs::check_same_task_kind(
                &ckpt,
                &source.task_config,
                &target.task,
                "start from it (--init-from), or pass --init-across-tasks to fine-tune it on this one",
            )?;
        }
        let meta = init_weights(&ckpt, &mut ppo.agent)
            .with_context(|| format!("--init-from {}", ckpt.display()))?;
        ppo.optim.sync_from_vars()?;
        ppo.clamp_log_std()?;
        ppo.value_norm = meta.value_norm.clone();
        if let Some(scale) = meta.lr_scale {
            ppo.adopt_adapted_lr(meta.config.ppo.actor_lr, scale);
        }
        log::info!(
            "starting from the weights of {} (actor learning rate {:.2e})",
            ckpt.display(),
            ppo.cfg.ppo.actor_lr * ppo.lr_scale
        );
    }
    log::info!(
        "training on `{}` ({}), {} envs, run dir {}",
        target.task,
        target.backend,
        cfg.num_envs,
        target.dir.display()
    );
    let out = run_output(a, &target, &task_config)?;
    let summary = match &mut env {
        RunEnv::Local(env) => run(&mut ppo, env.as_mut(), &out)?,
        RunEnv::Cluster(cluster) => {
            let mut learner = cluster.learner(ppo);
            let summary = run(&mut learner, cluster, &out)?;
            print_cluster_stats(cluster)?;
            summary
        }
    };
    let sps =
        (summary.counters.env_steps - summary.start_env_steps) as f64 / summary.wall_s.max(1e-9);
    println!(
        "trained {} updates, {} env steps in {:.1} s ({:.0} env steps/s incl. inference and updates); checkpoint {}",
        summary.counters.updates,
        summary.counters.env_steps,
        summary.wall_s,
        sps,
        summary.last_checkpoint.as_ref().map(|p| p.display().to_string()).unwrap_or_default()
    );
    println!(
        "metrics: {}, learning curve: {}",
        target.dir.join("metrics.csv").display(),
        target.dir.join("learning_curve.png").display()
    );
    if summary.stopped {
        println!(
            "stopped early by a signal at update {}; continue with: inhand train --out {} --resume",
            summary.counters.updates,
            target.dir.display()
        );
        return Ok(());
    }
    if let (Some(ckpt), true) = (&summary.last_checkpoint, task_config.is_some()) {
        super::eval::summary_after_training(
            ckpt,
            &target.backend,
            args.final_eval_episodes,
            cfg.num_envs.min(16),
        )?;
    }
    Ok(())
}

/// `--init-from`: the checkpoint's weights, widened when it was trained on `full` and this run
/// reads `full_goal_error` (the full row plus the goal error: the policy starts unchanged).
fn init_weights(
    ckpt: &std::path::Path,
    agent: &mut inhand_learners::agent::Agent,
) -> anyhow::Result<CheckpointMeta> {
    use inhand_tasks::observation::goal_error_statistics;
    use inhand_tasks::{FULL_GOAL_ERROR_SPACE, FULL_SPACE};
    let source = read_meta(ckpt)?;
    if source.space_name == FULL_SPACE && agent.space_name == FULL_GOAL_ERROR_SPACE {
        let (mean, var) = goal_error_statistics(100_000);
        let meta = checkpoint::load_weights_widened(ckpt, agent, (&mean, &var))?;
        log::info!(
            "widened {} from `{FULL_SPACE}` onto `{FULL_GOAL_ERROR_SPACE}` (new inputs start at zero weight)",
            ckpt.display()
        );
        return Ok(meta);
    }
    Ok(load_weights(ckpt, agent)?)
}
