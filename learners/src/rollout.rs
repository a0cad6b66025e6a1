//! Rollout storage (`[steps × envs]`, host memory), GAE with the value bootstrap on truncation,
//! and minibatch index sets (random rows for MLPs, whole env sequences for recurrent nets).

use candle_core::{Device, Tensor};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::device::{available_memory_bytes, GIB};
use crate::error::{LearnError, Result};
use inhand_nn::nets::Hidden;

/// One rollout of `steps × envs` transitions; per-step arrays are step-major.
#[derive(Clone, Debug, Default)]
pub struct RolloutBuffer {
    /// Time steps per environment.
    pub steps: usize,
    /// Environments.
    pub envs: usize,
    /// Width of a network input row.
    pub input_dim: usize,
    /// Width of an action row.
    pub action_dim: usize,
    /// Network inputs (observation, then the previous action when enabled).
    pub inputs: Vec<f32>,
    /// Sampled (unclipped, normalized) actions.
    pub actions: Vec<f32>,
    /// Log-probability of each sampled action under the acting policy.
    pub log_probs: Vec<f32>,
    /// Critic value of each input row.
    pub values: Vec<f32>,
    /// Learning rewards (scaled, plus `γ·V(final)` on truncation).
    pub rewards: Vec<f32>,
    /// Episode ended after this step (terminated or truncated).
    pub dones: Vec<bool>,
    /// 0.0 where this step starts an episode (hidden state reset before it), else 1.0.
    pub keep: Vec<f32>,
    /// GAE advantages.
    pub advantages: Vec<f32>,
    /// GAE returns (advantage + value), the critic's targets.
    pub returns: Vec<f32>,
    /// Extra per-step targets (DAgger: teacher mean and log-std), `target_dim` wide.
    pub targets: Vec<f32>,
    /// Width of a `targets` row (0 when unused).
    pub target_dim: usize,
}

impl RolloutBuffer {
    /// A buffer of `steps × envs` rows. Refused (a config error naming the sizes) when it
    /// would not fit in the memory the system reports available, counting the minibatch copies
    /// an update makes of it.
    pub fn new(
        steps: usize,
        envs: usize,
        input_dim: usize,
        action_dim: usize,
        target_dim: usize,
    ) -> Result<Self> {
        let n = steps.saturating_mul(envs);
        // Floats per row: inputs, actions, targets, and six scalars (log-prob, value, reward,
        // keep, advantage, return); ×2 for the update's gathered minibatch copies.
        let floats_per_row = input_dim + action_dim + target_dim + 6;
        let bytes = (n as u128) * (floats_per_row as u128) * 4 * 2;
        if let Some(available) = available_memory_bytes() {
            if bytes > u128::from(available) {
                return Err(LearnError::Config(format!(
                    "a rollout of rollout_steps × num_envs = {steps} × {envs} rows needs about \
                     {:.1} GiB, more than the {:.1} GiB of memory available: lower num_envs or \
                     rollout_steps",
                    bytes as f64 / GIB,
                    available as f64 / GIB
                )));
            }
        }
        Ok(Self {
            steps,
            envs,
            input_dim,
            action_dim,
            inputs: vec![0.0; n * input_dim],
            actions: vec![0.0; n * action_dim],
            log_probs: vec![0.0; n],
            values: vec![0.0; n],
            rewards: vec![0.0; n],
            dones: vec![false; n],
            keep: vec![1.0; n],
            advantages: vec![0.0; n],
            returns: vec![0.0; n],
            targets: vec![0.0; n * target_dim],
            target_dim,
        })
    }

    /// Checks that `incoming`, collected elsewhere (a cluster's merged workers), can replace
    /// this buffer: same steps and row widths, at least one environment, and a starting hidden
    /// state for a `recurrent` network.
    pub fn check_replacement(
        &self,
        incoming: &RolloutBuffer,
        recurrent: bool,
        has_h0: bool,
    ) -> Result<()> {
        if incoming.steps != self.steps
            || incoming.input_dim != self.input_dim
            || incoming.action_dim != self.action_dim
            || incoming.target_dim != self.target_dim
            || incoming.envs == 0
        {
            return Err(LearnError::Mismatch(format!(
                "a rollout of {} steps × {} envs with {}-wide inputs, {}-wide actions and {}-wide labels; this learner collects {} steps with {}, {} and {}",
                incoming.steps, incoming.envs, incoming.input_dim, incoming.action_dim,
                incoming.target_dim, self.steps, self.input_dim, self.action_dim, self.target_dim
            )));
        }
        if recurrent && !has_h0 {
            return Err(LearnError::Mismatch(
                "a recurrent network's rollout needs the hidden state it began from".into(),
            ));
        }
        Ok(())
    }

    /// Generalized advantage estimation. `last_values[i]` is `V` of the observation after the
    /// last step. Truncated episodes were already bootstrapped through their reward, so every
    /// `done` cuts the recursion.
    #[allow(clippy::needless_range_loop)] // per-env recursion over step-major arrays
    pub fn compute_gae(&mut self, last_values: &[f32], gamma: f32, lambda: f32) {
        let (steps, envs) = (self.steps, self.envs);
        for i in 0..envs {
            let mut next_value = last_values[i];
            let mut next_adv = 0.0f32;
            for t in (0..steps).rev() {
                let k = t * envs + i;
                let not_done = if self.dones[k] { 0.0 } else { 1.0 };
                let delta = self.rewards[k] + gamma * next_value * not_done - self.values[k];
                next_adv = delta + gamma * lambda * not_done * next_adv;
                self.advantages[k] = next_adv;
                self.returns[k] = next_adv + self.values[k];
                next_value = self.values[k];
            }
        }
    }
}

/// Row indices (`t · envs + i`) of one minibatch; for sequences, step-major over `batch` envs.
#[derive(Clone, Debug)]
pub struct MinibatchIndex {
    /// Row indices into the rollout's step-major arrays.
    pub rows: Vec<usize>,
    /// `(steps, batch, envs)` when the rows are whole sequences.
    pub sequence: Option<(usize, usize, Vec<usize>)>,
}

/// How a minibatch runs through a network: `(steps, batch, keep, h0)` for
/// [`inhand_nn::nets::ActorCritic::forward_train`]. Whole sequences start from the hidden state
/// their environments had when the rollout began (`rollout_h0`), with `keep` (`[steps × batch
/// × 1]`, from the buffer's per-row flags) zeroing it at episode starts; loose rows run as one
/// step of a feed-forward network.
pub fn sequence_inputs(
    mb: &MinibatchIndex,
    keep: &[f32],
    rollout_h0: Option<&Hidden>,
    device: &Device,
) -> Result<(usize, usize, Option<Tensor>, Hidden)> {
    let Some((steps, batch, envs)) = &mb.sequence else {
        let none = Hidden {
            actor: None,
            critic: None,
        };
        return Ok((1, mb.rows.len(), None, none));
    };
    let keep = Tensor::from_vec(gather(keep, 1, &mb.rows), (*steps, *batch, 1), device)?;
    let idx = Tensor::from_vec(
        envs.iter().map(|&e| e as u32).collect::<Vec<_>>(),
        envs.len(),
        device,
    )?;
    let h0 = rollout_h0.ok_or_else(|| LearnError::Mismatch("update before collect".into()))?;
    let pick = |h: &Option<Tensor>| h.as_ref().map(|h| h.index_select(&idx, 0)).transpose();
    let h0 = Hidden {
        actor: pick(&h0.actor)?,
        critic: pick(&h0.critic)?,
    };
    Ok((*steps, *batch, Some(keep), h0))
}

/// Shuffled minibatches for one epoch.
pub fn minibatches(
    steps: usize,
    envs: usize,
    count: usize,
    sequences: bool,
    rng: &mut ChaCha8Rng,
) -> Vec<MinibatchIndex> {
    if sequences {
        let mut order: Vec<usize> = (0..envs).collect();
        order.shuffle(rng);
        split(&order, count.min(envs))
            .into_iter()
            .map(|group| {
                let rows = (0..steps)
                    .flat_map(|t| group.iter().map(move |&i| t * envs + i))
                    .collect();
                MinibatchIndex {
                    rows,
                    sequence: Some((steps, group.len(), group)),
                }
            })
            .collect()
    } else {
        let mut order: Vec<usize> = (0..steps * envs).collect();
        order.shuffle(rng);
        split(&order, count.min(steps * envs))
            .into_iter()
            .map(|rows| MinibatchIndex {
                rows,
                sequence: None,
            })
            .collect()
    }
}

/// Splits into `count` nearly equal contiguous parts.
fn split(items: &[usize], count: usize) -> Vec<Vec<usize>> {
    let count = count.max(1);
    (0..count)
        .map(|c| items[c * items.len() / count..(c + 1) * items.len() / count].to_vec())
        .filter(|p| !p.is_empty())
        .collect()
}

/// Copies rows of a `width`-wide array.
pub fn gather(src: &[f32], width: usize, rows: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(rows.len() * width);
    for &r in rows {
        out.extend_from_slice(&src[r * width..(r + 1) * width]);
    }
    out
}

/// Network input rows: each observation row, then the previous action when `prev_action` is
/// given.
pub fn compose_inputs(
    obs: &[f32],
    obs_dim: usize,
    prev_action: Option<(&[f32], usize)>,
    out: &mut Vec<f32>,
) {
    out.clear();
    let rows = obs.len() / obs_dim.max(1);
    for r in 0..rows {
        out.extend_from_slice(&obs[r * obs_dim..(r + 1) * obs_dim]);
        if let Some((a, dim)) = prev_action {
            out.extend_from_slice(&a[r * dim..(r + 1) * dim]);
        }
    }
}

/// Maps normalized actions (clipped to [−1, 1]) to the environment's bounds.
pub fn to_env_actions(normalized: &[f32], low: &[f32], high: &[f32], out: &mut Vec<f32>) {
    out.clear();
    let dim = low.len();
    for (k, &a) in normalized.iter().enumerate() {
        let (lo, hi) = (low[k % dim], high[k % dim]);
        out.push(lo + (a.clamp(-1.0, 1.0) + 1.0) * 0.5 * (hi - lo));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn gae_matches_hand_computation() {
        let mut b = RolloutBuffer::new(3, 1, 1, 1, 0).unwrap();
        b.rewards = vec![1.0, 2.0, 3.0];
        b.values = vec![0.5, 0.5, 0.5];
        b.dones = vec![false, true, false];
        b.compute_gae(&[10.0], 0.9, 0.8);
        // t=2: δ = 3 + 0.9·10 − 0.5 = 11.5; t=1 (done): δ = 2 − 0.5 = 1.5; t=0: δ = 1 + 0.45 − 0.5.
        let a2 = 11.5f32;
        let a1 = 1.5f32;
        let a0 = 0.95 + 0.9 * 0.8 * a1;
        for (got, want) in b.advantages.iter().zip([a0, a1, a2]) {
            assert!((got - want).abs() < 1e-5);
        }
        assert!((b.returns[2] - 12.0).abs() < 1e-5);
    }

    #[test]
    fn minibatches_cover_every_row_once() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for seq in [false, true] {
            let mbs = minibatches(4, 10, 3, seq, &mut rng);
            let mut all: Vec<usize> = mbs.iter().flat_map(|m| m.rows.clone()).collect();
            all.sort();
            assert_eq!(all, (0..40).collect::<Vec<_>>());
        }
        let mut out = Vec::new();
        to_env_actions(&[-2.0, 0.0, 1.0], &[-2.0], &[2.0], &mut out);
        assert_eq!(out, vec![-2.0, 0.0, 2.0]);
    }
}
