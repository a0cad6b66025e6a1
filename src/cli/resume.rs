//! Where a resumed run's episodes continue: exactly where the checkpoint left them when it
//! holds a run state that fits, or else from a seed derived from the run's position (the
//! behaviour of checkpoints saved before run states existed).

use anyhow::Context;
use inhand::core::env::VecEnv;
use inhand_learners::checkpoint::read_run_state;
use inhand_learners::Config;

use super::learn::Resumed;

/// How a resumed run's episodes continue.
pub(super) enum Continuation {
    /// As if the run had never stopped: the environment is restored; the learner's acting
    /// state of the episodes in flight (JSON, `null` before the first rollout) follows.
    Exact(serde_json::Value),
    /// New episodes from a derived seed (the environment has been reset).
    Reseeded,
}

/// Restores `env` (its curricula already restored) to where the checkpoint left it, when it
/// can: same seed and instance count as the checkpoint's run, and no `refused` reason (an
/// environment that cannot take one). Otherwise resets it from `seed + updates` and says why
/// in the log.
pub(super) fn continue_episodes(
    env: &mut dyn VecEnv,
    resumed: &Resumed,
    cfg: &Config,
    refused: Option<&str>,
) -> anyhow::Result<Continuation> {
    let Resumed { ckpt, meta } = resumed;
    let saved =
        read_run_state(ckpt, meta).with_context(|| format!("--resume from {}", ckpt.display()))?;
    let why_not = match &saved {
        None => Some(
            "the checkpoint holds no run state (saved by an older version, or an older checkpoint whose run state the next one replaced)"
                .to_string(),
        ),
        Some(_) if meta.config.seed != cfg.seed => Some(format!(
            "--seed {} differs from the run's {}",
            cfg.seed, meta.config.seed
        )),
        Some(_) if meta.config.num_envs != cfg.num_envs => Some(format!(
            "{} environments instead of the run's {}",
            cfg.num_envs, meta.config.num_envs
        )),
        Some(_) => refused.map(str::to_string),
    };
    match (saved, why_not) {
        (Some(state), None) => {
            env.restore_run_state(&state.env)
                .with_context(|| format!("--resume from {}", ckpt.display()))?;
            log::info!("resuming exactly where the checkpoint left every episode");
            Ok(Continuation::Exact(state.learner))
        }
        (_, why) => {
            log::warn!(
                "--resume: {}; the episodes restart from a derived seed, so the continuation is not the uninterrupted run's",
                why.unwrap_or_default()
            );
            env.reset(cfg.seed.wrapping_add(meta.counters.updates))?;
            Ok(Continuation::Reseeded)
        }
    }
}
