//! `inhand eval`: a checkpoint (or a uniform random policy, the baseline) through the task's
//! evaluation harness — every object `N` times for several seeds, success rate mean ± std over
//! seeds, overall and per object (CSV), at one or more success thresholds θ̄. Pendulum, which
//! has no objects, gets the learners' episode harness instead.

use std::io::Write as _;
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

use super::envs::{make_env, make_hand_env};

#[derive(Args, Clone, Debug)]
pub struct EvalArgs {
    /// Checkpoint (a checkpoint directory or a run directory); omit with `--random-policy`.
    pub checkpoint: Option<PathBuf>,
    /// Evaluate uniform random actions instead of a checkpoint (the baseline; needs `--task`).
    #[arg(long)]
    pub random_policy: bool,
    #[arg(long, default_value = "rapier")]
    pub backend: String,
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
}

/// What is evaluated.
enum Policy {
    Checkpoint { path: PathBuf, role: String },
    Random,
}

pub fn eval(args: EvalArgs) -> anyhow::Result<()> {
    let (policy, task) = match (&args.checkpoint, args.random_policy) {
        (Some(_), true) => bail!("give a checkpoint or --random-policy, not both"),
        (None, false) => bail!("give a checkpoint to evaluate (or --random-policy --task TASK)"),
        (None, true) => {
            let task = args.task.clone().context("--random-policy needs --task")?;
            (Policy::Random, task)
        }
        (Some(path), false) => {
            let path = checkpoint::resolve(path)?;
            let meta = read_meta(&path)?;
            let task = args.task.clone().unwrap_or(meta.task);
            (
                Policy::Checkpoint {
                    path,
                    role: meta.role,
                },
                task,
            )
        }
    };
    let out_dir = match (&args.out, &policy) {
        (Some(dir), _) => dir.clone(),
        (None, Policy::Checkpoint { path, .. }) => path.clone(),
        (None, Policy::Random) => {
            PathBuf::from("runs").join(format!("random-{task}-{}", args.backend))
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
        let mut env = make_hand_env(&task, &args.backend, args.num_envs, args.seeds[0], |c| {
            c.termination.success_threshold_rad = threshold;
        })?;
        let report = run_harness(&args, &policy, &mut env)?;
        let overall = report.overall();
        let per_seed = |f: fn(&inhand_tasks::evaluation::SeedResult) -> f64| {
            MeanStd::of(&report.seeds.iter().map(f).collect::<Vec<_>>())
        };
        let (length, ret) = (per_seed(|s| s.mean_length()), per_seed(|s| s.mean_return()));
        println!(
            "{label} on {task} ({}), θ̄ = {threshold} rad: success {:.4} ± {:.4} over {} seeds × {} objects × {} episodes; episode length {:.1} ± {:.1} steps, return {:.2} ± {:.2}",
            args.backend,
            overall.mean,
            overall.std,
            report.seeds.len(),
            report.object_labels.len(),
            args.episodes_per_object,
            length.mean,
            length.std,
            ret.mean,
            ret.std
        );
        for (o, name) in report.object_labels.iter().enumerate() {
            let m = report.object(o);
            println!("  {name:<24} {:.4} ± {:.4}", m.mean, m.std);
        }
        let csv = out_dir.join(format!("eval_theta_{threshold}.csv"));
        report.write_csv(&csv)?;
        println!("per-object results: {}", csv.display());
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

/// One pass of the task's harness with the chosen policy.
fn run_harness(
    args: &EvalArgs,
    policy: &Policy,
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
fn agent_policy<'a>(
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
    let mut env = make_env(task, &args.backend, args.num_envs, args.seeds[0])?;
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
    let tmp = csv.with_extension("csv.tmp");
    std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &csv).with_context(|| format!("writing {}", csv.display()))?;
    println!("per-episode results: {}", csv.display());
    Ok(())
}
