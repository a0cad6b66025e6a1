//! [`Config::validate`]: settings that cannot run are refused, naming the key and its value.

use super::{
    Config, LOG_STD_RANGE, MAX_LAYER_WIDTH, MAX_NUM_ENVS, MAX_REPLAY_ROLLOUTS, MAX_THREADS,
};
use crate::error::{LearnError, Result};
use inhand_nn::NetworkKind;

impl Config {
    /// Rejects settings that cannot run, naming the key and its value; sizes are bounded
    /// before anything is allocated.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(LearnError::Config(m));
        if self.num_envs == 0 || self.num_envs > MAX_NUM_ENVS {
            return bad(format!(
                "num_envs = {} must lie in [1, {MAX_NUM_ENVS}] (the paper ran 40 000 on a GPU)",
                self.num_envs
            ));
        }
        if self.threads > MAX_THREADS {
            return bad(format!(
                "threads = {} must be at most {MAX_THREADS} (0 = all cores)",
                self.threads
            ));
        }
        if self.update.epochs == 0 || self.update.minibatches == 0 {
            return bad("update.epochs and update.minibatches must be ≥ 1".into());
        }
        if self.update.epochs > 1000 || self.update.minibatches > 1_000_000 {
            return bad(format!(
                "update.epochs = {} (at most 1000) and update.minibatches = {} (at most 10⁶) are out of range",
                self.update.epochs, self.update.minibatches
            ));
        }
        if self.update.rollout_steps == Some(0) {
            return bad("update.rollout_steps must be ≥ 1".into());
        }
        // A minibatch needs at least one row (an MLP) or one sequence (a GRU) of the rollout;
        // more minibatches than that would silently be fewer.
        let batch = [self.network.kind, self.student.network]
            .iter()
            .map(|&k| match k {
                NetworkKind::Mlp => self.rollout_steps_for(k).saturating_mul(self.num_envs),
                NetworkKind::Gru => self.num_envs,
            })
            .max()
            .unwrap_or(1);
        if self.update.minibatches > batch {
            return bad(format!(
                "update.minibatches = {} is more than the {batch} rows (or sequences, for a GRU) of one rollout (num_envs = {} × update.rollout_steps = {})",
                self.update.minibatches,
                self.num_envs,
                self.rollout_steps_for(self.network.kind)
            ));
        }
        self.vision
            .validate()
            .map_err(|e| LearnError::Config(format!("vision: {e}")))?;
        if !(1..=MAX_REPLAY_ROLLOUTS).contains(&self.student.replay_rollouts) {
            return bad(format!(
                "student.replay_rollouts = {} must lie in [1, {MAX_REPLAY_ROLLOUTS}] (1 = the latest rollout only)",
                self.student.replay_rollouts
            ));
        }
        for (key, fraction, all) in [
            (
                "student.update_fraction",
                self.student.update_fraction,
                "every minibatch of the rollout",
            ),
            (
                "student.encoder_grad_fraction",
                self.student.encoder_grad_fraction,
                "every frame through the encoder",
            ),
        ] {
            if !(fraction > 0.0 && fraction <= 1.0) {
                return bad(format!("{key} = {fraction} must lie in (0, 1] (1 = {all})"));
            }
        }
        let beta = self.student.teacher_action_prob;
        if !(0.0..=1.0).contains(&beta) {
            return bad(format!(
                "student.teacher_action_prob = {beta} must lie in [0, 1] (0 = the student always acts)"
            ));
        }
        if self.network.hidden.is_empty() {
            return bad(
                "network.hidden must list at least one layer width, e.g. [256, 256]".into(),
            );
        }
        if self
            .network
            .hidden
            .iter()
            .chain(&self.network.post_gru)
            .chain(std::iter::once(&self.network.gru_hidden))
            .any(|&h| h == 0 || h > MAX_LAYER_WIDTH)
        {
            return bad(format!(
                "layer widths (network.hidden = {:?}, network.gru_hidden = {}, network.post_gru = {:?}) must lie in [1, {MAX_LAYER_WIDTH}]",
                self.network.hidden, self.network.gru_hidden, self.network.post_gru
            ));
        }
        let per_update = [self.network.kind, self.student.network]
            .iter()
            .map(|&k| self.rollout_steps_for(k) as u64)
            .min()
            .unwrap_or(1)
            .saturating_mul(self.num_envs as u64);
        if self.total_env_steps < per_update {
            return bad(format!(
                "total_env_steps = {} is less than one update (num_envs × update.rollout_steps = {per_update} env steps)",
                self.total_env_steps
            ));
        }
        if !(0.0..=1.0).contains(&self.ppo.gamma) || !(0.0..=1.0).contains(&self.ppo.gae_lambda) {
            return bad(format!(
                "ppo.gamma = {} and ppo.gae_lambda = {} must lie in [0, 1]",
                self.ppo.gamma, self.ppo.gae_lambda
            ));
        }
        for (key, lr) in [
            ("ppo.actor_lr", self.ppo.actor_lr),
            ("ppo.critic_lr", self.ppo.critic_lr),
            ("student.lr", self.student.lr),
        ] {
            if !(lr.is_finite() && lr > 0.0) {
                return bad(format!("{key} = {lr} must be finite and > 0"));
            }
        }
        for (key, beta) in [
            ("update.adam_beta1", self.update.adam_beta1),
            ("update.adam_beta2", self.update.adam_beta2),
        ] {
            if !(0.0..1.0).contains(&beta) {
                return bad(format!("{key} = {beta} must lie in [0, 1)"));
            }
        }
        if !(self.update.adam_eps.is_finite() && self.update.adam_eps > 0.0) {
            return bad(format!(
                "update.adam_eps = {} must be finite and > 0",
                self.update.adam_eps
            ));
        }
        if !(self.ppo.clip.is_finite() && self.ppo.clip > 0.0) {
            return bad(format!(
                "ppo.clip = {} must be finite and > 0",
                self.ppo.clip
            ));
        }
        for (key, v) in [
            ("ppo.value_coef", self.ppo.value_coef),
            ("ppo.entropy_coef", self.ppo.entropy_coef),
            ("update.max_grad_norm", self.update.max_grad_norm),
            ("student.aux_coef", self.student.aux_coef),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{key} = {v} must be finite and ≥ 0"));
            }
        }
        if !(self.ppo.reward_scale.is_finite() && self.ppo.reward_scale > 0.0) {
            return bad(format!(
                "ppo.reward_scale = {} must be finite and > 0",
                self.ppo.reward_scale
            ));
        }
        if !(LOG_STD_RANGE.0..=LOG_STD_RANGE.1).contains(&self.network.init_log_std) {
            return bad(format!(
                "network.init_log_std = {} must lie in [{}, {}] (σ = e^init_log_std of actions in [-1, 1])",
                self.network.init_log_std, LOG_STD_RANGE.0, LOG_STD_RANGE.1
            ));
        }
        for (key, bound) in [
            ("ppo.min_log_std", self.ppo.min_log_std),
            ("ppo.max_log_std", self.ppo.max_log_std),
        ] {
            if bound.is_some_and(|v| !(LOG_STD_RANGE.0..=LOG_STD_RANGE.1).contains(&v)) {
                return bad(format!(
                    "{key} = {bound:?} must lie in [{}, {}]",
                    LOG_STD_RANGE.0, LOG_STD_RANGE.1
                ));
            }
        }
        if let (Some(floor), Some(ceiling)) = (self.ppo.min_log_std, self.ppo.max_log_std) {
            if floor > ceiling {
                return bad(format!(
                    "ppo.min_log_std = {floor} is above ppo.max_log_std = {ceiling}"
                ));
            }
        }
        if !(self.ppo.kl_target.is_finite() && self.ppo.kl_target >= 0.0) {
            return bad(format!(
                "ppo.kl_target = {} must be ≥ 0 (0 = fixed learning rates)",
                self.ppo.kl_target
            ));
        }
        let [lo, hi] = self.ppo.adaptive_lr_bounds;
        if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
            return bad(format!(
                "ppo.adaptive_lr_bounds = [{lo}, {hi}] must be [low, high] with 0 < low ≤ high"
            ));
        }
        if !(self.network.observation_clip.is_finite() && self.network.observation_clip > 0.0) {
            return bad(format!(
                "network.observation_clip = {} must be finite and > 0",
                self.network.observation_clip
            ));
        }
        Ok(())
    }
}
