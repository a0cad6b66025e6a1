//! `inhand bank harvest`: the paper's lift-state initialization — run a trained lifting policy
//! and keep the end states of its successful lifts (object held under the palm, joints and the
//! targets that held them) as the in-air task's state bank, per object, written atomically.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use inhand::core::env::VecEnv as _;
use inhand_learners::checkpoint::{self, load_agent, read_meta};
use inhand_tasks::evaluation::{evaluate, EvalConfig};
use inhand_tasks::state_bank::StateBank;
use inhand_tasks::{TaskConfig, TaskKind};

use super::envs::make_hand_env;
use super::eval::{agent_policy, evaluation_task_config, Protocol};

#[derive(Args)]
pub struct HarvestArgs {
    /// A lifting policy's checkpoint (or its run directory).
    #[arg(long)]
    pub policy: PathBuf,
    /// Physics backend (default: the checkpoint's, else the first compiled in).
    #[arg(long)]
    pub backend: Option<String>,
    /// States kept per object (paper: about 250).
    #[arg(long, default_value_t = 250)]
    pub states: usize,
    /// Lifting episodes per object at most, before giving up on an object.
    #[arg(long, default_value_t = 2000)]
    pub max_episodes: usize,
    #[arg(long, default_value_t = 16)]
    pub num_envs: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output bank file (written atomically).
    #[arg(long)]
    pub out: PathBuf,
}

/// Episodes per object in one harvesting round (one seed each).
const ROUND_EPISODES: usize = 16;

pub fn harvest(args: HarvestArgs) -> anyhow::Result<()> {
    if args.states == 0 || args.num_envs == 0 || args.max_episodes == 0 {
        bail!("--states, --num-envs and --max-episodes must be ≥ 1");
    }
    let ckpt = checkpoint::resolve(&args.policy)?;
    let meta = read_meta(&ckpt)?;
    let saved: TaskConfig =
        serde_json::from_value(meta.task_config.clone()).with_context(|| {
            format!(
                "{}: no task configuration of a hand task in its checkpoint",
                ckpt.display()
            )
        })?;
    if saved.kind != TaskKind::Lift {
        bail!(
            "{} is a `{}` policy; harvesting needs a `lift` policy",
            ckpt.display(),
            saved.kind
        );
    }
    let backend = args
        .backend
        .clone()
        .or(meta.backend.clone())
        .unwrap_or_else(|| inhand::backends::default_backend().to_string());
    let threshold = saved.termination.success_threshold_rad;
    let config = evaluation_task_config(saved, Protocol::Train, None, threshold);
    let mut env = make_hand_env(&meta.task, &backend, args.num_envs, args.seed, config)?;
    env.set_record_final_states(true);
    let spec = env.spec().clone();
    let device = inhand_learners::device::default_device()?;
    let (agent, _) = load_agent(&ckpt, &spec, &device)?;
    let joints = env.instances()[0].simulator().layout().joint_names.clone();
    let mut bank = StateBank::new(joints);
    let objects = env.num_objects();
    let mut episodes = vec![0usize; objects];
    let mut round = 0u64;
    let full = |bank: &StateBank, episodes: &[usize], o: usize, label: &str| {
        bank.states(label).len() >= args.states || episodes[o] >= args.max_episodes
    };
    while (0..objects).any(|o| !full(&bank, &episodes, o, env.object_label(o))) {
        let config = EvalConfig {
            episodes_per_object: ROUND_EPISODES,
            seeds: vec![args.seed.wrapping_add(round)],
            space: agent.space_name.clone(),
            ..EvalConfig::default()
        };
        let mut failure = None;
        {
            let mut act = agent_policy(
                &agent,
                spec.num_envs,
                &spec.action_low,
                &spec.action_high,
                &mut failure,
            )?;
            evaluate(&mut env, &mut act, &config)?;
        }
        if let Some(e) = failure {
            return Err(e.context(format!("policy {}", ckpt.display())));
        }
        for (o, state) in env.take_final_states() {
            let label = env.object_label(o).to_string();
            bank.push_capped(&label, state, args.states)?;
        }
        for count in episodes.iter_mut() {
            *count += ROUND_EPISODES;
        }
        round += 1;
        log::info!(
            "harvest round {round}: {} states from {} episodes per object",
            bank.total_states(),
            episodes[0]
        );
    }
    println!("object                   states  episodes  yield");
    for (o, &n) in episodes.iter().enumerate() {
        let label = env.object_label(o);
        let kept = bank.states(label).len();
        println!(
            "{label:<24} {kept:>6} {n:>9} {:>6.3}",
            kept as f64 / n.max(1) as f64
        );
    }
    if bank.total_states() == 0 {
        bail!(
            "the policy lifted nothing in {} episodes per object: no bank written",
            args.max_episodes
        );
    }
    bank.save(&args.out)?;
    println!(
        "wrote {} states to {} (from {} on {backend})",
        bank.total_states(),
        args.out.display(),
        ckpt.display()
    );
    Ok(())
}
