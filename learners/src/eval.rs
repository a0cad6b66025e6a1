//! Evaluation harness: deterministic (mean) actions until enough episodes finished.

use inhand_core::env::{EpisodeRecord, VecEnv};

use crate::agent::{ActState, Agent};
use crate::error::{LearnError, Result};
use crate::rollout::to_env_actions;

/// Episode statistics of an evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalReport {
    /// Every evaluated episode.
    pub episodes: Vec<EpisodeRecord>,
    /// Mean episode return.
    pub return_mean: f64,
    /// Population standard deviation of the returns.
    pub return_std: f64,
    /// Fraction of successful episodes.
    pub success_mean: f64,
    /// Population standard deviation of the 0/1 success flags.
    pub success_std: f64,
}

fn mean_std(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = values.clone().count().max(1) as f64;
    let mean = values.clone().sum::<f64>() / n;
    let var = values.map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

impl EvalReport {
    /// Statistics of `episodes`.
    pub fn from_episodes(episodes: Vec<EpisodeRecord>) -> Self {
        let (return_mean, return_std) = mean_std(episodes.iter().map(|e| e.episode_return));
        let (success_mean, success_std) =
            mean_std(episodes.iter().map(|e| if e.success { 1.0 } else { 0.0 }));
        Self {
            episodes,
            return_mean,
            return_std,
            success_mean,
            success_std,
        }
    }
}

/// A policy the harness can run with its mean actions.
pub trait MeanPolicy {
    /// Acting state across steps (recurrent state, episode starts).
    type State;
    /// Fresh state: every environment at an episode start.
    fn start(&self, envs: usize) -> Result<Self::State>;
    /// Mean normalized actions `[envs × action_dim]` for the current observations of `env`.
    fn mean_actions(&self, env: &mut dyn VecEnv, state: &mut Self::State) -> Result<Vec<f32>>;
    /// After an environment step with the `applied` actions.
    fn advance(&self, state: &mut Self::State, applied: &[f32], dones: &[bool]);
}

impl MeanPolicy for Agent {
    type State = ActState;

    fn start(&self, envs: usize) -> Result<ActState> {
        Agent::start(self, envs)
    }

    fn mean_actions(&self, env: &mut dyn VecEnv, state: &mut ActState) -> Result<Vec<f32>> {
        let mut inputs = Vec::new();
        self.env_inputs(env, state, &mut inputs);
        Ok(self.act(&inputs, state)?.mean)
    }

    fn advance(&self, state: &mut ActState, applied: &[f32], dones: &[bool]) {
        state.advance(applied, dones);
    }
}

/// Resets `env` with `seed` and runs the policy's mean action until every instance finished
/// its first `ceil(episodes / num_envs)` episodes (keeping a per-instance quota avoids
/// favouring short episodes).
pub fn evaluate<P: MeanPolicy + ?Sized>(
    policy: &P,
    env: &mut dyn VecEnv,
    seed: u64,
    episodes: usize,
) -> Result<EvalReport> {
    env.reset(seed)?;
    let n = env.spec().num_envs;
    let (low, high) = (
        env.spec().action_low.clone(),
        env.spec().action_high.clone(),
    );
    let mut state = policy.start(n)?;
    let mut env_actions = Vec::new();
    let mut done_episodes = Vec::new();
    let per_env = episodes.div_ceil(n).max(1);
    let mut counts = vec![0usize; n];
    let max_steps = (per_env + 1) * env.spec().max_episode_steps.max(1);
    for _ in 0..max_steps {
        if inhand_core::stop::stop_requested() {
            return Err(LearnError::Stopped {
                what: "the evaluation",
            });
        }
        let mean = policy.mean_actions(env, &mut state)?;
        let applied: Vec<f32> = mean.iter().map(|a| a.clamp(-1.0, 1.0)).collect();
        to_env_actions(&applied, &low, &high, &mut env_actions);
        env.step(&env_actions)?;
        let dones = env.dones();
        policy.advance(&mut state, &applied, &dones);
        for e in env.take_finished_episodes() {
            if counts[e.env_index] < per_env {
                counts[e.env_index] += 1;
                done_episodes.push(e);
            }
        }
        if counts.iter().all(|&c| c >= per_env) {
            break;
        }
    }
    Ok(EvalReport::from_episodes(done_episodes))
}
