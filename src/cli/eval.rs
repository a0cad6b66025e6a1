//! `inhand eval`: a checkpoint (or a uniform random policy, the baseline) through the task's
//! evaluation harness — every object `N` times for several seeds, success rate mean ± std over
//! seeds, overall and per object (CSV), at one or more success thresholds θ̄. Pendulum, which
//! has no objects, gets the learners' episode harness instead.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use inhand_learners::agent::Agent;
use inhand_learners::checkpoint::{self, load_agent, read_meta};
use inhand_learners::rollout::to_env_actions;
use inhand_tasks::evaluation::{evaluate, EvalConfig, EvalPolicy, EvalReport, MeanStd};
use inhand_tasks::HandVecEnv;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::envs::{make_env, make_hand_env, Preset};
use super::learn::{resolve_task_config, split_overrides};
use inhand_tasks::goals::{GoalConfig, GoalDistribution};
use inhand_tasks::TaskConfig;

#[derive(Args, Clone, Debug)]
pub struct EvalArgs {
    /// Checkpoint (a checkpoint directory or a run directory); omit with `--random-policy`.
    pub checkpoint: Option<PathBuf>,
    /// Evaluate uniform random actions instead of a checkpoint (the baseline; needs `--task`).
    #[arg(long)]
    pub random_policy: bool,
    /// Physics backend (default: the checkpoint's, else the first compiled in).
    #[arg(long)]
    pub backend: Option<String>,
    /// Task (defaults to the one the checkpoint was trained on).
    #[arg(long)]
    pub task: Option<String>,
    /// Counted episodes per object and seed (paper: 100).
    #[arg(long, default_value_t = 100)]
    pub episodes_per_object: usize,
    /// Seeds; statistics are mean ± sample std over them.
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    pub seeds: Vec<u64>,
    /// Success thresholds θ̄ in rad, one evaluation each (paper: 0.1; success ends an episode,
    /// so a looser threshold is a separate run, not a re-count).
    #[arg(long, value_delimiter = ',', default_value = "0.1")]
    pub success_threshold_rad: Vec<f64>,
    #[arg(long, default_value_t = 16)]
    pub num_envs: usize,
    /// Also record `max_i |τ_i|` per step (torque analysis) and write it as CSV.
    #[arg(long)]
    pub torques: bool,
    /// Directory for the CSVs (default: the checkpoint, or `runs/random-<task>-<backend>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `train`: the goal distribution the checkpoint was trained towards (its curriculum's
    /// target); `reached`: the goal distribution its curriculum had reached when it was saved;
    /// `paper`: the paper's protocol, uniform SO(3) goals and 5 s episodes whatever the run
    /// trained with. All end episodes on success, with no curriculum and no goal resampling;
    /// `--set task.KEY=VALUE` overrides any of these rules.
    #[arg(long, value_enum, default_value = "train")]
    pub protocol: Protocol,
    /// With `--random-policy`: take the task settings (and curriculum level) of this
    /// checkpoint, so the baseline runs on the same goal distribution.
    #[arg(long, value_name = "CKPT")]
    pub like: Option<PathBuf>,
    /// Task settings for `--random-policy` (and checkpoints saved without them).
    #[arg(long, value_enum, default_value = "default")]
    pub preset: Preset,
    /// Task overrides, `--set task.KEY=VALUE` (e.g. the goal range of a baseline).
    #[arg(long = "set", value_name = "task.KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Name this evaluation: its files become `eval_<LABEL>_theta_<θ̄>.csv` (and `.json`), so
    /// several protocols, backends and baselines can sit in one policy folder (letters,
    /// digits, `-` and `_`).
    #[arg(long)]
    pub label: Option<String>,
}

/// Which goal distribution an evaluation measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Protocol {
    Train,
    Reached,
    Paper,
}

/// The success threshold a saved curriculum had reached.
pub fn reached_threshold(env_state: &serde_json::Value) -> Option<f64> {
    env_state
        .get("goal_curriculum")?
        .get("threshold_rad")?
        .as_f64()
}

/// After `train`: the final checkpoint and uniform random actions through the evaluation
/// harness on the goals the run had reached (or its target without a curriculum), mean
/// actions, one seed; prints both and where the CSVs are.
pub fn summary_after_training(
    checkpoint: &Path,
    backend: &str,
    episodes_per_object: usize,
    num_envs: usize,
) -> anyhow::Result<()> {
    let meta = read_meta(checkpoint)?;
    if meta.task_config.is_null() || episodes_per_object == 0 {
        return Ok(());
    }
    let reached = reached_threshold(&meta.env_state);
    let threshold = match reached {
        Some(t) => t,
        None => meta
            .task_config
            .pointer("/termination/success_threshold_rad")
            .and_then(|v| v.as_f64())
            .unwrap_or(0.1),
    };
    let protocol = if reached.is_some() {
        Protocol::Reached
    } else {
        Protocol::Train
    };
    println!("evaluation of the final checkpoint next to random actions (same goals):");
    let base = EvalArgs {
        checkpoint: Some(checkpoint.to_path_buf()),
        random_policy: false,
        backend: Some(backend.to_string()),
        task: None,
        episodes_per_object,
        seeds: vec![0],
        success_threshold_rad: vec![threshold],
        num_envs,
        torques: false,
        out: None,
        protocol,
        like: None,
        preset: Preset::Default,
        overrides: Vec::new(),
        label: None,
    };
    eval(base.clone())?;
    let run_dir = checkpoint
        .parent()
        .and_then(Path::parent)
        .unwrap_or(checkpoint);
    eval(EvalArgs {
        checkpoint: None,
        random_policy: true,
        like: Some(checkpoint.to_path_buf()),
        out: Some(run_dir.join("random_baseline")),
        ..base
    })
}

/// The goal distribution a saved curriculum had reached (`env_state.goal_curriculum.goals`).
pub(crate) fn reached_goals(env_state: &serde_json::Value) -> Option<GoalConfig> {
    let goals = env_state.get("goal_curriculum")?.get("goals")?;
    serde_json::from_value(goals.clone()).ok()
}

/// Episode duration of the paper's evaluation, s: its 300 control steps at 60 Hz.
pub const PAPER_EPISODE_S: f64 = 5.0;

/// The task configuration an evaluation runs: the checkpoint's (or the preset's) with
/// evaluation rules: no curriculum, no goal resampling (success ends the episode), goals that
/// start within θ̄ redrawn, θ̄ and the reward's bonus threshold from `--success-threshold-rad`,
/// and under `--protocol paper` uniform goals and the paper's 5 s episodes (a run may train
/// with longer ones).
pub fn evaluation_task_config(
    mut config: TaskConfig,
    protocol: Protocol,
    reached: Option<&GoalConfig>,
    threshold_rad: f64,
) -> TaskConfig {
    if let (Protocol::Reached, Some(goals)) = (protocol, reached) {
        config.goals = goals.clone();
    }
    config.goal_curriculum = None;
    config.goals.resample_on_success = false;
    config.goals.exclude_start_within_threshold = true;
    config.termination.success_threshold_rad = threshold_rad;
    config.reorient_reward.bonus_threshold_rad = threshold_rad;
    if protocol == Protocol::Paper {
        config.goals.distribution = GoalDistribution::Uniform;
        config.termination.max_episode_steps =
            (PAPER_EPISODE_S / config.control.control_period_s()).round() as usize;
    }
    if let Some(g) = &config.gravity_curriculum {
        // Evaluated at the final gravity, not where a curriculum starts.
        config.gravity_z_m_s2 = g.final_gravity_z_m_s2;
        config.gravity_curriculum = None;
    }
    config
}

/// What is evaluated.
enum Policy {
    Checkpoint {
        path: PathBuf,
        role: inhand_learners::checkpoint::Role,
    },
    Random,
}

impl EvalArgs {
    /// The backend to run on (resolved by [`eval`] from the flag and the checkpoint).
    fn backend_name(&self) -> &str {
        match &self.backend {
            Some(name) => name,
            None => inhand::backends::default_backend(),
        }
    }

    /// Rejects requests that cannot give a meaningful result.
    fn validate(&self) -> anyhow::Result<()> {
        if self.episodes_per_object == 0 || self.num_envs == 0 {
            bail!("--episodes-per-object and --num-envs must be ≥ 1");
        }
        if self.seeds.is_empty() {
            bail!("--seeds needs at least one seed");
        }
        let mut seeds = self.seeds.clone();
        seeds.sort_unstable();
        if let Some(w) = seeds.windows(2).find(|w| w[0] == w[1]) {
            bail!(
                "--seeds lists seed {} twice: repeated seeds would count the same episodes twice",
                w[0]
            );
        }
        if let Some(label) = &self.label {
            if label.is_empty()
                || !label
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                bail!("--label {label:?}: use letters, digits, `-` and `_` (it names files)");
            }
        }
        for &t in &self.success_threshold_rad {
            if !(t > 0.0 && t < std::f64::consts::PI) {
                bail!(
                    "--success-threshold-rad {t}: a threshold must lie in (0, π) rad (every orientation is within π of the goal)"
                );
            }
        }
        let mut thresholds = self.success_threshold_rad.clone();
        thresholds.sort_by(f64::total_cmp);
        if let Some(w) = thresholds.windows(2).find(|w| w[0] == w[1]) {
            bail!(
                "--success-threshold-rad lists {} twice: it would evaluate (and write) the same threshold twice",
                w[0]
            );
        }
        Ok(())
    }
}

pub fn eval(mut args: EvalArgs) -> anyhow::Result<()> {
    args.validate()?;
    let (learner_keys, task_overrides) = split_overrides(&args.overrides);
    if !learner_keys.is_empty() {
        bail!("eval takes only task settings (`--set task.KEY=VALUE`), got {learner_keys:?}");
    }
    let like = match (&args.like, args.random_policy) {
        (Some(_), false) => bail!("--like CKPT is for --random-policy"),
        (Some(path), true) => Some(read_meta(&checkpoint::resolve(path)?)?),
        (None, _) => None,
    };
    let (policy, task, saved_task_config, env_state) = match (&args.checkpoint, args.random_policy)
    {
        (Some(_), true) => bail!("give a checkpoint or --random-policy, not both"),
        (None, false) => bail!("give a checkpoint to evaluate (or --random-policy --task TASK)"),
        (None, true) => {
            let task = match (&args.task, &like) {
                (Some(t), _) => t.clone(),
                (None, Some(meta)) => meta.task.clone(),
                (None, None) => bail!("--random-policy needs --task (or --like CKPT)"),
            };
            let (saved, state) = like
                .as_ref()
                .map(|m| (m.task_config.clone(), m.env_state.clone()))
                .unwrap_or_default();
            (Policy::Random, task, saved, state)
        }
        (Some(path), false) => {
            let path = checkpoint::resolve(path)?;
            let meta = read_meta(&path)?;
            if args.backend.is_none() {
                args.backend = meta.backend.clone();
            }
            let task = args.task.clone().unwrap_or(meta.task.clone());
            let saved = meta.task_config.clone();
            super::envs::check_same_task_kind(&path, &saved, &task, "evaluate it")?;
            (
                Policy::Checkpoint {
                    path,
                    role: meta.role,
                },
                task,
                saved,
                meta.env_state.clone(),
            )
        }
    };
    let reached = reached_goals(&env_state);
    if args.protocol == Protocol::Reached && reached.is_none() {
        bail!("--protocol reached needs a checkpoint saved with a goal curriculum");
    }
    let task_config = resolve_task_config(
        &task,
        args.preset,
        Some(&saved_task_config),
        None,
        &task_overrides,
    )?;
    let out_dir = match (&args.out, &policy) {
        (Some(dir), _) => dir.clone(),
        (None, Policy::Checkpoint { path, .. }) => path.clone(),
        (None, Policy::Random) => {
            PathBuf::from("runs").join(format!("random-{task}-{}", args.backend_name()))
        }
    };
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    if task == "pendulum" {
        return eval_episodes(&args, &policy, &task, &out_dir);
    }
    let label = match &policy {
        Policy::Checkpoint { path, role } => format!("{} ({role})", path.display()),
        Policy::Random => "uniform random actions".to_string(),
    };
    for &threshold in &args.success_threshold_rad {
        if super::signals::stopped() {
            log::warn!("stop requested: thresholds from {threshold} rad on are not evaluated");
            break;
        }
        let config = evaluation_task_config(
            task_config
                .clone()
                .context("the hand tasks have a task configuration")?,
            args.protocol,
            reached.as_ref(),
            threshold,
        )
        // An explicit `--set task.KEY` wins over the protocol's rules (a diagnostic with
        // longer episodes, say).
        .with_overrides(None, &task_overrides)
        .context("task settings (`--set task.KEY=VALUE`)")?;
        let mut env = make_hand_env(
            &task,
            args.backend_name(),
            args.num_envs,
            args.seeds[0],
            config,
        )?;
        let report = run_harness(&args, &policy, &task, &mut env)?;
        let overall = report.overall();
        let per_seed = |f: fn(&inhand_tasks::evaluation::SeedResult) -> f64| {
            MeanStd::of(&report.seeds.iter().map(f).collect::<Vec<_>>())
        };
        let (length, ret) = (per_seed(|s| s.mean_length()), per_seed(|s| s.mean_return()));
        let early = per_seed(|s| s.early_failure_rate());
        let c = env.config();
        let criterion = if c.kind.is_reorientation() {
            format!(
                "{:?} protocol, {:?} goals), θ̄ = {threshold} rad",
                args.protocol, c.goals.distribution
            )
        } else {
            format!(
                "a lift: Δh < {} m for {} steps)",
                c.lift_reward.threshold_m, c.termination.lift_hold_steps
            )
        };
        println!(
            "{label} on {task} ({}, {criterion}: success {:.4} ± {:.4} over {} seeds × {} objects × {} episodes; episode length {:.1} ± {:.1} steps, return {:.2} ± {:.2}; ended early without success (dropped) {:.4} ± {:.4}",
            args.backend_name(),
            overall.mean,
            overall.std,
            report.seeds.len(),
            report.object_labels.len(),
            args.episodes_per_object,
            length.mean,
            length.std,
            ret.mean,
            ret.std,
            early.mean,
            early.std
        );
        for (o, name) in report.object_labels.iter().enumerate() {
            let m = report.object(o);
            println!("  {name:<24} {:.4} ± {:.4}", m.mean, m.std);
        }
        let stem = match &args.label {
            Some(label) => format!("eval_{label}_theta_{threshold}"),
            None => format!("eval_theta_{threshold}"),
        };
        let csv = out_dir.join(format!("{stem}.csv"));
        report.write_csv(&csv)?;
        let record = EvalRecord {
            csv: format!("{stem}.csv"),
            policy: match &policy {
                Policy::Checkpoint { .. } => "checkpoint".into(),
                Policy::Random => "random".into(),
            },
            checkpoint: match &policy {
                Policy::Checkpoint { path, .. } => Some(path.display().to_string()),
                Policy::Random => None,
            },
            task: task.clone(),
            backend: args.backend_name().to_string(),
            engines: inhand::backends::backend_builds(),
            protocol: format!("{:?}", args.protocol).to_lowercase(),
            goals: goals_description(c),
            success_threshold_rad: threshold,
            chamfer_threshold: c.termination.chamfer.as_ref().map(|ch| ch.threshold),
            seeds: args.seeds.clone(),
            objects: report.object_labels.len(),
            episodes_per_object: args.episodes_per_object,
            success_mean: overall.mean,
            success_std: overall.std,
            command: std::env::args().collect::<Vec<_>>().join(" "),
        };
        let json_path = out_dir.join(format!("{stem}.json"));
        let json = serde_json::to_string_pretty(&record)?;
        inhand_tasks::state_bank::write_atomically(&json_path, format!("{json}\n").as_bytes())?;
        println!(
            "per-object results: {} (settings: {})",
            csv.display(),
            json_path.display()
        );
        if args.torques {
            let path = out_dir.join(format!("torques_theta_{threshold}.csv"));
            report.write_torque_csv(&path)?;
            if let Some(p99) = report.torque_quantile(0.99) {
                println!(
                    "max |τ| per step, 99th percentile: {p99:.3} N·m ({})",
                    path.display()
                );
            }
        }
    }
    Ok(())
}

/// What one evaluation measured and how, written beside its CSV (`eval_…_theta_θ.json`): the
/// policy tables (`inhand policies-table`) are generated from these.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct EvalRecord {
    /// The per-object CSV, beside this file.
    pub csv: String,
    /// `checkpoint` or `random` (uniform random actions).
    pub policy: String,
    /// The checkpoint evaluated, as given.
    pub checkpoint: Option<String>,
    pub task: String,
    pub backend: String,
    /// The engine builds of the binary ([`inhand::backends::backend_builds`]).
    pub engines: String,
    /// `train`, `reached` or `paper`.
    pub protocol: String,
    /// The goal distribution evaluated, in words.
    pub goals: String,
    pub success_threshold_rad: f64,
    /// With the paper's vision criterion: success also when the Chamfer distance is below this.
    pub chamfer_threshold: Option<f64>,
    pub seeds: Vec<u64>,
    pub objects: usize,
    pub episodes_per_object: usize,
    /// Success rate over all objects, mean ± sample std over seeds.
    pub success_mean: f64,
    pub success_std: f64,
    /// The command line that produced it.
    pub command: String,
}

/// The goal distribution of an evaluation's task configuration, in words.
fn goals_description(config: &TaskConfig) -> String {
    if !config.kind.is_reorientation() {
        return format!(
            "lift held {} steps within {} m",
            config.termination.lift_hold_steps, config.lift_reward.threshold_m
        );
    }
    let goals = &config.goals;
    let range = format!(
        "|angle| ∈ [{:.2}, {:.2}] rad",
        goals.min_angle_rad, goals.max_angle_rad
    );
    match goals.distribution {
        GoalDistribution::Uniform => "uniform SO(3)".to_string(),
        GoalDistribution::PalmNormal => format!("about the palm normal, {range}"),
        GoalDistribution::Tilted => format!(
            "about axes within {:.2} rad of the palm normal, {range}",
            goals.max_axis_tilt_rad
        ),
    }
}

/// One pass of the task's harness with the chosen policy.
fn run_harness(
    args: &EvalArgs,
    policy: &Policy,
    task: &str,
    env: &mut HandVecEnv,
) -> anyhow::Result<EvalReport> {
    use inhand::core::env::VecEnv as _;
    let spec = env.spec().clone();
    let (low, high) = (spec.action_low.clone(), spec.action_high.clone());
    let mut config = EvalConfig {
        episodes_per_object: args.episodes_per_object,
        seeds: args.seeds.clone(),
        record_torques: args.torques,
        ..EvalConfig::default()
    };
    let mut env_actions = Vec::new();
    match policy {
        Policy::Random => {
            let mut rng = ChaCha8Rng::seed_from_u64(args.seeds[0]);
            let mut act = |_obs: &[f32], _starts: &[bool], actions: &mut [f32]| {
                let normalized: Vec<f32> = (0..actions.len())
                    .map(|_| rng.gen_range(-1.0..=1.0))
                    .collect();
                to_env_actions(&normalized, &low, &high, &mut env_actions);
                actions.copy_from_slice(&env_actions);
            };
            Ok(evaluate(env, &mut act, &config)?)
        }
        Policy::Checkpoint { path, .. } if super::eval_vision::is_vision(&read_meta(path)?) => {
            let (_, objects, _) = inhand::envs::parse_hand_task(task)?;
            let meshes = objects.visual_meshes()?;
            config.space = inhand_tasks::REDUCED_SPACE.to_string();
            let mut failure = None;
            let report = {
                let mut act = super::eval_vision::VisionPolicy::new(
                    path,
                    env,
                    &meshes,
                    args.seeds[0],
                    &mut failure,
                )?;
                evaluate(env, &mut act, &config)?
            };
            match failure {
                Some(e) => Err(e.context(format!("policy {}", path.display()))),
                None => Ok(report),
            }
        }
        Policy::Checkpoint { path, .. } => {
            let device = inhand_learners::device::default_device()?;
            let (agent, _) = load_agent(path, &spec, &device)?;
            config.space = agent.space_name.clone();
            let mut failure = None;
            let report = {
                let mut act = agent_policy(&agent, spec.num_envs, &low, &high, &mut failure)?;
                evaluate(env, &mut act, &config)?
            };
            match failure {
                Some(e) => Err(e.context(format!("policy {}", path.display()))),
                None => Ok(report),
            }
        }
    }
}

/// The agent's mean action as a harness policy; the first error is kept in `failure` (the
/// harness's callback cannot fail) and zero actions are sent from then on.
pub fn agent_policy<'a>(
    agent: &'a Agent,
    num_envs: usize,
    low: &'a [f32],
    high: &'a [f32],
    failure: &'a mut Option<anyhow::Error>,
) -> anyhow::Result<impl EvalPolicy + 'a> {
    let mut state = agent.start(num_envs)?;
    let mut applied = vec![0.0f32; num_envs * agent.action_dim()];
    let mut inputs = Vec::new();
    let mut env_actions = Vec::new();
    Ok(move |obs: &[f32], starts: &[bool], actions: &mut [f32]| {
        if failure.is_some() {
            actions.fill(0.0);
            return;
        }
        // Rows that start an episode get a zero hidden state and previous action.
        state.advance(&applied, starts);
        agent.inputs(obs, &state, &mut inputs);
        match agent.act(&inputs, &mut state) {
            Ok(out) => {
                for (a, m) in applied.iter_mut().zip(&out.mean) {
                    *a = m.clamp(-1.0, 1.0);
                }
                to_env_actions(&applied, low, high, &mut env_actions);
                actions.copy_from_slice(&env_actions);
            }
            Err(e) => {
                *failure = Some(e.into());
                actions.fill(0.0);
            }
        }
    })
}

/// Pendulum: mean return and success over episodes, per-episode CSV.
fn eval_episodes(
    args: &EvalArgs,
    policy: &Policy,
    task: &str,
    out_dir: &Path,
) -> anyhow::Result<()> {
    let Policy::Checkpoint { path, role } = policy else {
        bail!("--random-policy is for the hand tasks");
    };
    let device = inhand_learners::device::default_device()?;
    let mut env = make_env(
        task,
        args.backend_name(),
        args.num_envs,
        args.seeds[0],
        None,
    )?;
    let (agent, _) = load_agent(path, env.spec(), &device)?;
    let episodes = args.episodes_per_object * args.seeds.len();
    let report = inhand_learners::eval::evaluate(&agent, env.as_mut(), args.seeds[0], episodes)?;
    println!(
        "{} ({role}, {task}): return {:.2} ± {:.2}, success {:.3} ± {:.3} over {} episodes",
        path.display(),
        report.return_mean,
        report.return_std,
        report.success_mean,
        report.success_std,
        report.episodes.len()
    );
    let csv = out_dir.join("eval.csv");
    let mut text = String::from("episode,env_index,return,length,success\n");
    for (i, e) in report.episodes.iter().enumerate() {
        text.push_str(&format!(
            "{i},{},{},{},{}\n",
            e.env_index, e.episode_return, e.length, e.success as u8
        ));
    }
    inhand::core::atomic_file::write(&csv, text.as_bytes())
        .with_context(|| format!("writing {}", csv.display()))?;
    println!("per-episode results: {}", csv.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_tasks::TaskKind;

    #[test]
    fn the_paper_protocol_evaluates_five_second_episodes_at_any_control_rate() {
        let mut trained = TaskConfig::new(TaskKind::Up);
        trained.termination.max_episode_steps = 300;
        trained.control.physics_substeps = Some(8); // 30 Hz: 300 steps would be 10 s
        let paper = evaluation_task_config(trained.clone(), Protocol::Paper, None, 0.1);
        assert_eq!(paper.termination.max_episode_steps, 150);
        assert_eq!(paper.goals.distribution, GoalDistribution::Uniform);
        let train = evaluation_task_config(trained.clone(), Protocol::Train, None, 0.1);
        assert_eq!(train.termination.max_episode_steps, 300);
        trained.control.physics_substeps = None; // the scenes' 60 Hz
        let paper = evaluation_task_config(trained, Protocol::Paper, None, 0.1);
        assert_eq!(paper.termination.max_episode_steps, 300);
    }
}
