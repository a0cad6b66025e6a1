//! PPO (clipped surrogate, GAE, advantage normalization, global-norm clipping, value bootstrap
//! on truncation) for feed-forward and recurrent actor-critics. Recurrent networks train through
//! time over the stored sequences, starting from the hidden state the rollout began with and
//! resetting it at episode starts.

use candle_core::{Device, Tensor};
use inhand_core::env::{EnvSpec, EpisodeRecord, VecEnv};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::agent::{ActState, Agent, SavedActState};
use crate::config::Config;
use crate::distributions;
use crate::error::{LearnError, Result};
use crate::normalizer::RunningNorm;
use crate::optim::{vars_with_prefix, Adam, ParamGroup};
use crate::rollout::{
    gather, minibatches, sequence_inputs, to_env_actions, MinibatchIndex, RolloutBuffer,
};
use inhand_nn::nets::{Hidden, NetSpec, PolicyOut, StdKind, TrainPass};

/// Run counters, saved in checkpoints.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Policy updates done.
    pub updates: u64,
    /// Environment steps taken, summed over instances.
    pub env_steps: u64,
}

/// Averages over the minibatches of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Clipped-surrogate policy loss (negated, so lower is better).
    pub policy_loss: f32,
    /// Value loss, `½·mean((V − R)²)` (on normalized returns when `ppo.normalize_values`).
    pub value_loss: f32,
    /// Mean entropy of the action distribution, nats.
    pub entropy: f32,
    /// Approximate KL(old ‖ new), `mean((r − 1) − log r)` over rows.
    pub approx_kl: f32,
    /// Fraction of rows whose ratio left `[1 − clip, 1 + clip]`.
    pub clip_fraction: f32,
    /// Global gradient norm before clipping.
    pub grad_norm: f32,
    /// Mean policy standard deviation (normalized action units).
    pub sigma: f32,
    /// `1 − Var(returns − values) / Var(returns)` over the rollout.
    pub explained_variance: f32,
    /// Actor learning rate after the update (KL-adaptive when enabled).
    pub actor_lr: f32,
}

/// Name of the state-independent log-std parameter.
const LOG_STD_PARAM: &str = "actor.log_std";

/// The PPO learner: agent, optimizer, rollout storage and sampling stream.
pub struct Ppo {
    /// The run's hyperparameters.
    pub cfg: Config,
    /// Actor-critic and observation normalization.
    pub agent: Agent,
    /// Adam over the actor's and the critic's parameters (two groups).
    pub optim: Adam,
    /// Updates and environment steps so far.
    pub counters: Counters,
    /// Running statistics of the returns the critic learns in normalized form.
    pub value_norm: Option<RunningNorm>,
    /// Multiplier of both learning rates, adapted to the KL target (1 when fixed).
    pub lr_scale: f64,
    rng: ChaCha8Rng,
    state: Option<ActState>,
    buffer: RolloutBuffer,
    h0: Option<Hidden>,
    low: Vec<f32>,
    high: Vec<f32>,
}

/// The network spec of a PPO teacher from a config.
pub fn teacher_spec(cfg: &Config) -> NetSpec {
    NetSpec {
        input_dim: 0,
        action_dim: 0,
        kind: cfg.network.kind,
        hidden: cfg.network.hidden.clone(),
        gru_hidden: cfg.network.gru_hidden,
        post_gru: cfg.network.post_gru.clone(),
        std: StdKind::StateIndependent,
        with_critic: true,
    }
}

/// Learning-rate multiplier after `env_steps` (linear annealing when enabled; never below 1 %).
pub fn lr_fraction(cfg: &Config, env_steps: u64) -> f64 {
    if cfg.ppo.anneal_lr && cfg.total_env_steps > 0 {
        (1.0 - env_steps as f64 / cfg.total_env_steps as f64).max(0.01)
    } else {
        1.0
    }
}

impl Ppo {
    /// Builds the learner for an environment of `spec` (validates `cfg`; `spec.num_envs` must equal
    /// `cfg.num_envs`).
    pub fn new(cfg: Config, spec: &EnvSpec, device: &Device) -> Result<Self> {
        cfg.validate()?;
        inhand_nn::threads::configure(cfg.threads);
        if spec.num_envs != cfg.num_envs {
            return Err(LearnError::Mismatch(format!(
                "environment has {} instances, config says {}",
                spec.num_envs, cfg.num_envs
            )));
        }
        let mut agent = Agent::new(
            spec,
            cfg.observation_space.as_deref(),
            teacher_spec(&cfg),
            cfg.network.prev_action_input,
            cfg.seed,
            cfg.network.init_log_std,
            device,
        )?;
        if cfg.network.normalize_observations {
            agent.enable_obs_norm(cfg.network.observation_clip);
        }
        let optim = Adam::new(
            vec![
                ParamGroup::new(cfg.ppo.actor_lr, vars_with_prefix(&agent.varmap, "actor.")?)?,
                ParamGroup::new(
                    cfg.ppo.critic_lr,
                    vars_with_prefix(&agent.varmap, "critic.")?,
                )?,
            ],
            cfg.update.adam_beta1,
            cfg.update.adam_beta2,
            cfg.update.adam_eps,
            cfg.update.max_grad_norm,
        );
        let steps = cfg.rollout_steps_for(cfg.network.kind);
        let buffer =
            RolloutBuffer::new(steps, spec.num_envs, agent.input_dim(), spec.action_dim, 0)?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(1);
        let value_norm = cfg.ppo.normalize_values.then(|| RunningNorm::new(1, 0.0));
        Ok(Self {
            cfg,
            agent,
            optim,
            counters: Counters::default(),
            value_norm,
            lr_scale: 1.0,
            rng,
            state: None,
            buffer,
            h0: None,
            low: spec.action_low.clone(),
            high: spec.action_high.clone(),
        })
    }

    /// Holds the state-independent log-std within `min_log_std..=max_log_std` (after every
    /// optimizer step, and once after weights are loaded so a warm start acts within them).
    pub fn clamp_log_std(&mut self) -> Result<()> {
        if self.cfg.ppo.min_log_std.is_some() || self.cfg.ppo.max_log_std.is_some() {
            let floor = self.cfg.ppo.min_log_std.unwrap_or(f32::MIN);
            let ceiling = self.cfg.ppo.max_log_std.unwrap_or(f32::MAX);
            self.optim.clamp_parameter(LOG_STD_PARAM, floor, ceiling)?;
        }
        Ok(())
    }

    /// Starts a KL-adaptive run at the actor learning rate another run had adapted to
    /// (`source_actor_lr · source_scale`, within `ppo.adaptive_lr_bounds`). A trained network's
    /// policy moves far more per Adam step than a fresh one's (measured on the 30 Hz cube
    /// teacher: 1e-5 gives an approx. KL of 0.011 per update where a fresh network gives 3e-5),
    /// so a warm start at scale 1 would leave the trust region by orders of magnitude in its
    /// first update. Fixed learning rates (`ppo.kl_target = 0`) are left as configured.
    pub fn adopt_adapted_lr(&mut self, source_actor_lr: f64, source_scale: f64) {
        if self.cfg.ppo.kl_target <= 0.0 || !(source_actor_lr * source_scale).is_finite() {
            return;
        }
        let [lo, hi] = self.cfg.ppo.adaptive_lr_bounds;
        let actor_lr = (source_actor_lr * source_scale).clamp(lo, hi);
        self.lr_scale = actor_lr / self.cfg.ppo.actor_lr;
    }

    /// The sampling stream (saved in checkpoints so a resumed run continues it).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Replaces the sampling stream (a resumed run restores the saved one).
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// The acting state of the episodes in flight (`None` before the first rollout).
    pub fn acting_state(&self) -> Result<Option<SavedActState>> {
        self.state.as_ref().map(ActState::to_saved).transpose()
    }

    /// Continues the episodes in flight from a saved acting state (a resumed run).
    pub fn restore_acting_state(&mut self, saved: &SavedActState, envs: usize) -> Result<()> {
        self.state = Some(self.agent.restore_state(saved, envs)?);
        Ok(())
    }

    /// The last rollout and the hidden state it began from (what a cluster worker sends).
    pub fn last_rollout(&self) -> (&RolloutBuffer, Option<&Hidden>) {
        (&self.buffer, self.h0.as_ref())
    }

    /// Makes `buffer`, collected elsewhere (a cluster's workers, merged), the rollout the next
    /// [`update`](Self::update) learns from, with what [`collect`](Self::collect) does after
    /// its rollout: the value normalizer folds in its returns and its steps are counted.
    /// `h0` is the hidden state it began from (recurrent networks).
    pub fn install_rollout(&mut self, buffer: RolloutBuffer, h0: Option<Hidden>) -> Result<()> {
        self.buffer
            .check_replacement(&buffer, self.agent.net.is_recurrent(), h0.is_some())?;
        if let Some(norm) = self.value_norm.as_mut() {
            norm.update(&buffer.returns);
        }
        self.counters.env_steps += (buffer.steps * buffer.envs) as u64;
        self.buffer = buffer;
        self.h0 = h0;
        Ok(())
    }

    /// Forgets the acting state (call after resetting the environment).
    pub fn restart_episodes(&mut self) {
        self.state = None;
    }

    /// Critic outputs in return units (undoes value normalization).
    fn denormalize(&self, values: &mut [f32]) {
        if let Some(norm) = &self.value_norm {
            let (mean, std) = (norm.mean1(), norm.std1());
            values.iter_mut().for_each(|v| *v = *v * std + mean);
        }
    }

    /// Collects one rollout; returns the episodes that finished during it.
    #[allow(clippy::needless_range_loop)] // per-env rows of several arrays
    pub fn collect(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        let n = env.spec().num_envs;
        let a_dim = self.agent.action_dim();
        let d = self.agent.input_dim();
        if self.state.is_none() {
            self.state = Some(self.agent.start(n)?);
        }
        let mut state = self.state.take().expect("set above");
        self.h0 = Some(state.hidden.clone());
        let (gamma, scale) = (self.cfg.ppo.gamma, self.cfg.ppo.reward_scale);
        let mut finished = Vec::new();
        let mut inputs = Vec::with_capacity(n * d);
        let mut env_actions = Vec::with_capacity(n * a_dim);
        let mut applied = vec![0.0f32; n * a_dim];
        for t in 0..self.buffer.steps {
            self.agent.observe(env.observations(self.agent.space));
            self.agent.env_inputs(env, &state, &mut inputs);
            let keep_now = state.keep.clone();
            let out = self.agent.act(&inputs, &mut state)?;
            let mut values = out
                .value
                .ok_or_else(|| LearnError::Mismatch("PPO needs a critic".into()))?;
            self.denormalize(&mut values);
            let base = t * n;
            for i in 0..n {
                let row = i * a_dim..(i + 1) * a_dim;
                let dst = (base + i) * a_dim;
                for k in row.clone() {
                    let eps: f32 = StandardNormal.sample(&mut self.rng);
                    let a = out.mean[k] + out.log_std[k].exp() * eps;
                    self.buffer.actions[dst + k - row.start] = a;
                    applied[k] = a.clamp(-1.0, 1.0);
                }
                self.buffer.log_probs[base + i] = distributions::log_prob_row(
                    &self.buffer.actions[dst..dst + a_dim],
                    &out.mean[row.clone()],
                    &out.log_std[row],
                );
                self.buffer.values[base + i] = values[i];
                self.buffer.keep[base + i] = keep_now[i];
            }
            self.buffer.inputs[base * d..(base + n) * d].copy_from_slice(&inputs);
            to_env_actions(&applied, &self.low, &self.high, &mut env_actions);
            env.step(&env_actions)?;
            let dones = env.dones();
            for i in 0..n {
                self.buffer.rewards[base + i] = env.rewards()[i] * scale;
                self.buffer.dones[base + i] = dones[i];
            }
            // Truncation is not termination: bootstrap with V(final observation), evaluated
            // with the action just applied as "previous action" and the hidden state after it.
            let truncated: Vec<usize> = (0..n)
                .filter(|&i| env.truncated()[i] && !env.terminated()[i])
                .collect();
            if !truncated.is_empty() {
                state.prev_action.copy_from_slice(&applied);
                self.agent.inputs(
                    env.final_observations(self.agent.space),
                    &state,
                    &mut inputs,
                );
                let mut final_values = self.agent.values(&inputs, &state)?;
                self.denormalize(&mut final_values);
                for &i in &truncated {
                    self.buffer.rewards[base + i] += gamma * final_values[i];
                }
            }
            state.advance(&applied, &dones);
            finished.extend(env.take_finished_episodes());
        }
        self.agent.env_inputs(env, &state, &mut inputs);
        let mut masked = ActState {
            hidden: state.hidden.clone(),
            prev_action: state.prev_action.clone(),
            keep: state.keep.clone(),
        };
        if let Some(h) = masked.hidden.critic.take() {
            let keep = Tensor::from_slice(&state.keep, (n, 1), &self.agent.device)?;
            masked.hidden.critic = Some(h.broadcast_mul(&keep)?);
        }
        let mut last_values = self.agent.values(&inputs, &masked)?;
        self.denormalize(&mut last_values);
        self.buffer
            .compute_gae(&last_values, gamma, self.cfg.ppo.gae_lambda);
        if let Some(norm) = self.value_norm.as_mut() {
            norm.update(&self.buffer.returns);
        }
        self.state = Some(state);
        self.counters.env_steps += (self.buffer.steps * n) as u64;
        Ok(finished)
    }

    /// PPO epochs over the last rollout.
    pub fn update(&mut self) -> Result<UpdateStats> {
        let _flush = inhand_nn::threads::FlushSubnormals::enter();
        let mut sum = UpdateStats::default();
        let mut count = 0usize;
        let recurrent = self.agent.net.is_recurrent();
        let frac = lr_fraction(&self.cfg, self.counters.env_steps);
        for _ in 0..self.cfg.update.epochs {
            let mbs = minibatches(
                self.buffer.steps,
                self.buffer.envs,
                self.cfg.update.minibatches,
                recurrent,
                &mut self.rng,
            );
            for mb in &mbs {
                self.optim.groups[0].lr = self.cfg.ppo.actor_lr * frac * self.lr_scale;
                self.optim.groups[1].lr = self.cfg.ppo.critic_lr * frac * self.lr_scale;
                let s = self.minibatch_step(mb)?;
                self.clamp_log_std()?;
                self.adapt_lr(s.approx_kl);
                sum.sigma += s.sigma;
                sum.policy_loss += s.policy_loss;
                sum.value_loss += s.value_loss;
                sum.entropy += s.entropy;
                sum.approx_kl += s.approx_kl;
                sum.clip_fraction += s.clip_fraction;
                sum.grad_norm += s.grad_norm;
                count += 1;
            }
        }
        self.counters.updates += 1;
        let c = count.max(1) as f32;
        Ok(UpdateStats {
            policy_loss: sum.policy_loss / c,
            value_loss: sum.value_loss / c,
            entropy: sum.entropy / c,
            approx_kl: sum.approx_kl / c,
            clip_fraction: sum.clip_fraction / c,
            grad_norm: sum.grad_norm / c,
            sigma: sum.sigma / c,
            explained_variance: explained_variance(&self.buffer.values, &self.buffer.returns),
            actor_lr: (self.cfg.ppo.actor_lr * frac * self.lr_scale) as f32,
        })
    }

    /// rl_games' adaptive rule on the minibatch's approx-KL.
    fn adapt_lr(&mut self, approx_kl: f32) {
        let target = self.cfg.ppo.kl_target;
        if target <= 0.0 || !approx_kl.is_finite() {
            return;
        }
        let [lo, hi] = self.cfg.ppo.adaptive_lr_bounds;
        let (min_scale, max_scale) = (lo / self.cfg.ppo.actor_lr, hi / self.cfg.ppo.actor_lr);
        if approx_kl > 2.0 * target {
            self.lr_scale = (self.lr_scale / 1.5).max(min_scale);
        } else if approx_kl < 0.5 * target {
            self.lr_scale = (self.lr_scale * 1.5).min(max_scale);
        }
    }

    fn minibatch_step(&mut self, mb: &MinibatchIndex) -> Result<UpdateStats> {
        let dev = self.agent.device.clone();
        let b = &self.buffer;
        let rows = mb.rows.len();
        let x = Tensor::from_vec(
            gather(&b.inputs, b.input_dim, &mb.rows),
            (rows, b.input_dim),
            &dev,
        )?;
        let actions = Tensor::from_vec(
            gather(&b.actions, b.action_dim, &mb.rows),
            (rows, b.action_dim),
            &dev,
        )?;
        let old_logp = Tensor::from_vec(gather(&b.log_probs, 1, &mb.rows), rows, &dev)?;
        let mut returns = gather(&b.returns, 1, &mb.rows);
        if let Some(norm) = &self.value_norm {
            let (mean, std) = (norm.mean1(), norm.std1());
            returns.iter_mut().for_each(|r| *r = (*r - mean) / std);
        }
        let returns = Tensor::from_vec(returns, rows, &dev)?;
        let mut adv = gather(&b.advantages, 1, &mb.rows);
        if self.cfg.ppo.normalize_advantages && rows > 1 {
            let mean = adv.iter().map(|&v| v as f64).sum::<f64>() / rows as f64;
            let var =
                adv.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / (rows - 1) as f64;
            let inv = 1.0 / (var.sqrt() + 1e-8);
            adv.iter_mut()
                .for_each(|v| *v = ((*v as f64 - mean) * inv) as f32);
        }
        let adv = Tensor::from_vec(adv, rows, &dev)?;
        let (steps, batch, keep, h0) = sequence_inputs(mb, &b.keep, self.h0.as_ref(), &dev)?;
        let batch = Batch {
            x,
            actions,
            old_logp,
            advantages: adv,
            returns,
            steps,
            batch,
            keep,
            h0,
        };
        ppo_step(&self.agent.net, &mut self.optim, &self.cfg, &batch)
    }
}

/// `1 − Var(returns − values) / Var(returns)` (NaN when the returns are constant).
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
    let n = values.len().min(returns.len());
    if n < 2 {
        return f32::NAN;
    }
    let var = |f: &dyn Fn(usize) -> f64| {
        let mean = (0..n).map(f).sum::<f64>() / n as f64;
        (0..n).map(|i| (f(i) - mean).powi(2)).sum::<f64>() / n as f64
    };
    let var_returns = var(&|i| f64::from(returns[i]));
    if var_returns <= 0.0 {
        return f32::NAN;
    }
    let var_residual = var(&|i| f64::from(returns[i]) - f64::from(values[i]));
    (1.0 - var_residual / var_returns) as f32
}

/// One PPO minibatch as tensors (rows step-major when `steps > 1`).
pub struct Batch {
    /// `[rows × input_dim]`.
    pub x: Tensor,
    /// `[rows × action_dim]`.
    pub actions: Tensor,
    /// `[rows]`: log-probability of each action under the rollout's policy.
    pub old_logp: Tensor,
    /// Already normalized if wanted.
    pub advantages: Tensor,
    /// `[rows]`: GAE returns, the critic's targets (normalized if wanted).
    pub returns: Tensor,
    /// Time steps per sequence (1 for loose rows).
    pub steps: usize,
    /// Sequences (or rows when `steps == 1`).
    pub batch: usize,
    /// `[steps × batch × 1]`: 0 where an episode starts (resets the hidden state); `None` for loose
    /// rows.
    pub keep: Option<Tensor>,
    /// Hidden state each sequence starts from.
    pub h0: Hidden,
}

/// Forward, clipped-surrogate + value + entropy loss, backward and one Adam step. On the CPU
/// the forward pass is taped with hand-written backward passes, feed-forward or through time
/// ([`inhand_nn::nets::ActorCritic::forward_train`]).
pub fn ppo_step(
    net: &inhand_nn::nets::ActorCritic,
    optim: &mut Adam,
    cfg: &Config,
    b: &Batch,
) -> Result<UpdateStats> {
    let pass = net.forward_train(&b.x, b.steps, b.batch, b.keep.as_ref(), &b.h0)?;
    ppo_step_with(pass, optim, cfg, b)
}

/// [`ppo_step`] on a forward pass already made (taped, or candle's graph as a reference).
pub fn ppo_step_with(
    pass: TrainPass<'_>,
    optim: &mut Adam,
    cfg: &Config,
    b: &Batch,
) -> Result<UpdateStats> {
    let loss = ppo_loss(&pass.out, cfg, b)?;
    let grads = pass.backward(&loss.total)?;
    let grad_norm = optim.step(&grads)?;
    let clip = cfg.ppo.clip as f64;
    let approx_kl = ((&loss.ratio - 1.0)? - &loss.log_ratio)?
        .mean_all()?
        .to_scalar::<f32>()?;
    let clipped = (&loss.ratio - 1.0)?
        .abs()?
        .gt(clip)?
        .to_dtype(candle_core::DType::F32)?
        .mean_all()?;
    let stats = UpdateStats {
        policy_loss: loss.policy.to_scalar::<f32>()?,
        value_loss: loss.value.to_scalar::<f32>()?,
        entropy: loss.entropy.to_scalar::<f32>()?,
        approx_kl,
        clip_fraction: clipped.to_scalar::<f32>()?,
        grad_norm,
        sigma: loss.sigma,
        explained_variance: f32::NAN,
        actor_lr: f32::NAN,
    };
    if !stats.policy_loss.is_finite() || !stats.value_loss.is_finite() {
        return Err(LearnError::NonFinite(format!("losses {stats:?}")));
    }
    Ok(stats)
}

/// The PPO loss of one minibatch and its parts (scalar tensors unless noted).
pub struct PpoLoss {
    /// `policy + value_coef · value − entropy_coef · entropy`, what is differentiated.
    pub total: Tensor,
    /// Clipped-surrogate policy loss.
    pub policy: Tensor,
    /// Value loss, `½·mean((V − R)²)`.
    pub value: Tensor,
    /// Mean entropy of the action distribution.
    pub entropy: Tensor,
    /// Per row: `π(a) / π_old(a)`.
    pub ratio: Tensor,
    /// Per row: `log π(a) − log π_old(a)`.
    pub log_ratio: Tensor,
    /// Mean policy standard deviation.
    pub sigma: f32,
}

/// Clipped surrogate + value + entropy loss of the network outputs `out` on minibatch `b`.
pub fn ppo_loss(out: &PolicyOut, cfg: &Config, b: &Batch) -> Result<PpoLoss> {
    let value = out
        .value
        .as_ref()
        .ok_or_else(|| LearnError::Mismatch("PPO needs a critic".into()))?;
    let logp = distributions::log_prob(&b.actions, &out.mean, &out.log_std)?;
    let log_ratio = (&logp - &b.old_logp)?;
    let ratio = log_ratio.exp()?;
    let clip = cfg.ppo.clip as f64;
    let surr1 = (&ratio * &b.advantages)?;
    let surr2 = (ratio.clamp(1.0 - clip, 1.0 + clip)? * &b.advantages)?;
    let policy = surr1.minimum(&surr2)?.mean_all()?.neg()?;
    let value = ((value - &b.returns)?.sqr()?.mean_all()? * 0.5)?;
    let entropy = distributions::entropy(&out.log_std)?.mean_all()?;
    let sigma = out.log_std.exp()?.mean_all()?.to_scalar::<f32>()?;
    let total = ((&policy + (&value * cfg.ppo.value_coef as f64)?)?
        - (&entropy * cfg.ppo.entropy_coef as f64)?)?;
    Ok(PpoLoss {
        total,
        policy,
        value,
        entropy,
        ratio,
        log_ratio,
        sigma,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_tasks::pendulum::PendulumVecEnv;

    fn ppo(overrides: &[&str]) -> Ppo {
        let cfg = Config::default()
            .with_overrides(&[&["num_envs=2", "network.hidden=[8]"], overrides].concat())
            .expect("valid test config");
        let env = PendulumVecEnv::new(2, 0).expect("pendulum");
        Ppo::new(cfg, env.spec(), &Device::Cpu).expect("ppo")
    }

    #[test]
    fn a_warm_start_adopts_the_adapted_learning_rate_within_the_bounds() {
        let mut adaptive = ppo(&[
            "ppo.kl_target=0.016",
            "ppo.actor_lr=1e-3",
            "ppo.adaptive_lr_bounds=[1e-6, 1e-2]",
        ]);
        // The source ran at 3e-4 and had adapted down to ×0.02: 6e-6.
        adaptive.adopt_adapted_lr(3e-4, 0.02);
        assert!((adaptive.cfg.ppo.actor_lr * adaptive.lr_scale - 6e-6).abs() < 1e-12);
        adaptive.adopt_adapted_lr(3e-4, 1e-6);
        assert!((adaptive.cfg.ppo.actor_lr * adaptive.lr_scale - 1e-6).abs() < 1e-12);
        adaptive.adopt_adapted_lr(3e-4, f64::NAN);
        assert!((adaptive.cfg.ppo.actor_lr * adaptive.lr_scale - 1e-6).abs() < 1e-12);
        let mut fixed = ppo(&["ppo.kl_target=0.0"]);
        fixed.adopt_adapted_lr(3e-4, 0.02);
        assert_eq!(fixed.lr_scale, 1.0);
    }
}
