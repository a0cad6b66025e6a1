//! The PPO minibatch updates measured by `benches/ppo_update.rs` and
//! `learners/examples/ppo_update_time.rs`, forward + PPO loss + backward + Adam (+ global-norm
//! clipping), 134 inputs, 20 actions, separate actor and critic:
//! - feed-forward ([`UpdateBench::new`], mirrored by `scripts/ppo_update_torch.py`): 4096 rows,
//!   512-256-256 ELU trunks;
//! - recurrent ([`UpdateBench::recurrent`], mirrored by `scripts/ppo_update_gru_torch.py`): the
//!   paper's RNN, 512-256-256 ELU → GRU 256 → 256 ELU, over [`SEQUENCES`] sequences of
//!   [`SEQ_STEPS`] steps with episode starts inside them ([`episode_start`]).

use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::Config;
use crate::error::Result;
use crate::optim::{vars_with_prefix, Adam, ParamGroup};
use crate::ppo::{ppo_step, ppo_step_with, teacher_spec, Batch, UpdateStats};
use inhand_nn::nets::{ActorCritic, Hidden};
use inhand_nn::NetworkKind;

/// Rows of the feed-forward benchmark minibatch.
pub const ROWS: usize = 4096;
/// Input width: the 134-d full state (teacher input without the previous action).
pub const INPUT_DIM: usize = 134;
/// Action width: the hand's 20 actuators.
pub const ACTION_DIM: usize = 20;
/// Steps per sequence of the recurrent update (the paper's 50-step rollouts).
pub const SEQ_STEPS: usize = 50;
/// Sequences per recurrent minibatch: 256 environments in 4 minibatches (3 200 rows).
pub const SEQUENCES: usize = 64;

/// Whether step `t` of sequence `b` starts an episode in the recurrent bench (about one start
/// per 40 steps, staggered; the PyTorch script uses the same rule).
#[allow(clippy::manual_is_multiple_of)] // keeps the workspace's rust-version 1.86
pub fn episode_start(t: usize, b: usize) -> bool {
    (t + 13 * b) % 40 == 0
}

/// Network, optimizer and one fixed minibatch.
pub struct UpdateBench {
    /// The network being updated.
    pub net: ActorCritic,
    /// Its optimizer.
    pub optim: Adam,
    /// The hyperparameters of the update.
    pub cfg: Config,
    /// The fixed minibatch every update runs on.
    pub batch: Batch,
}

impl UpdateBench {
    /// The feed-forward update.
    pub fn new(device: &Device) -> Result<Self> {
        Self::build(device, NetworkKind::Mlp)
    }

    /// The recurrent update: whole sequences from stored initial states, reset at episode
    /// starts.
    pub fn recurrent(device: &Device) -> Result<Self> {
        Self::build(device, NetworkKind::Gru)
    }

    fn build(device: &Device, kind: NetworkKind) -> Result<Self> {
        inhand_nn::threads::configure(0);
        let mut cfg = Config::default();
        cfg.network.kind = kind;
        let mut spec = teacher_spec(&cfg);
        spec.input_dim = INPUT_DIM;
        spec.action_dim = ACTION_DIM;
        let varmap = candle_nn::VarMap::new();
        let net = ActorCritic::new(spec, &varmap, device, 0, 0.0)?;
        let optim = Adam::new(
            vec![
                ParamGroup::new(cfg.ppo.actor_lr, vars_with_prefix(&varmap, "actor.")?)?,
                ParamGroup::new(cfg.ppo.critic_lr, vars_with_prefix(&varmap, "critic.")?)?,
            ],
            0.9,
            0.999,
            1e-8,
            cfg.update.max_grad_norm,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut uniform =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect() };
        let (steps, batch) = match kind {
            NetworkKind::Mlp => (1, ROWS),
            NetworkKind::Gru => (SEQ_STEPS, SEQUENCES),
        };
        let rows = steps * batch;
        let (keep, h0) = match kind {
            NetworkKind::Mlp => (
                None,
                Hidden {
                    actor: None,
                    critic: None,
                },
            ),
            NetworkKind::Gru => {
                let keep = (0..rows)
                    .map(|r| f32::from(u8::from(!episode_start(r / batch, r % batch))))
                    .collect();
                let width = cfg.network.gru_hidden;
                let mut state = || -> Result<Tensor> {
                    let v = uniform(batch * width).iter().map(|v| 0.5 * v).collect();
                    Ok(Tensor::from_vec(v, (batch, width), device)?)
                };
                let h0 = Hidden {
                    actor: Some(state()?),
                    critic: Some(state()?),
                };
                (Some(Tensor::from_vec(keep, (steps, batch, 1), device)?), h0)
            }
        };
        let batch = Batch {
            x: Tensor::from_vec(uniform(rows * INPUT_DIM), (rows, INPUT_DIM), device)?,
            actions: Tensor::from_vec(uniform(rows * ACTION_DIM), (rows, ACTION_DIM), device)?,
            old_logp: (Tensor::from_vec(uniform(rows), rows, device)? - 18.0)?,
            advantages: Tensor::from_vec(uniform(rows), rows, device)?,
            returns: Tensor::from_vec(uniform(rows), rows, device)?,
            steps,
            batch,
            keep,
            h0,
        };
        Ok(Self {
            net,
            optim,
            cfg,
            batch,
        })
    }

    /// One minibatch update.
    pub fn step(&mut self) -> Result<UpdateStats> {
        ppo_step(&self.net, &mut self.optim, &self.cfg, &self.batch)
    }

    /// One minibatch update through candle's autograd graph (the path the taped passes
    /// replaced on the CPU), for comparison.
    pub fn step_graph(&mut self) -> Result<UpdateStats> {
        let b = &self.batch;
        let pass = self
            .net
            .forward_train_graph(&b.x, b.steps, b.batch, b.keep.as_ref(), &b.h0)?;
        ppo_step_with(pass, &mut self.optim, &self.cfg, b)
    }
}
