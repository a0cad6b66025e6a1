//! The PPO minibatch update measured by `benches/ppo_update.rs` (and mirrored exactly by
//! `scripts/ppo_update_torch.py`): 4096 rows × 134 inputs, 512-256-256 ELU actor and critic,
//! 20 actions, forward + PPO loss + backward + Adam (+ global-norm clipping).

use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::Config;
use crate::error::Result;
use crate::nets::{ActorCritic, Hidden};
use crate::optim::{vars_with_prefix, Adam, ParamGroup};
use crate::ppo::{ppo_step, teacher_spec, Batch, UpdateStats};

pub const ROWS: usize = 4096;
pub const INPUT_DIM: usize = 134;
pub const ACTION_DIM: usize = 20;

/// Network, optimizer and one fixed minibatch.
pub struct UpdateBench {
    pub net: ActorCritic,
    pub optim: Adam,
    pub cfg: Config,
    pub batch: Batch,
}

impl UpdateBench {
    pub fn new(device: &Device) -> Result<Self> {
        crate::threads::configure(0);
        let cfg = Config::default();
        let mut spec = teacher_spec(&cfg);
        spec.input_dim = INPUT_DIM;
        spec.action_dim = ACTION_DIM;
        let varmap = candle_nn::VarMap::new();
        let net = ActorCritic::new(spec, &varmap, device, 0, 0.0)?;
        let optim = Adam::new(
            vec![
                ParamGroup::new(cfg.actor_lr, vars_with_prefix(&varmap, "actor.")?)?,
                ParamGroup::new(cfg.critic_lr, vars_with_prefix(&varmap, "critic.")?)?,
            ],
            0.9,
            0.999,
            1e-8,
            cfg.max_grad_norm,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut uniform =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect() };
        let batch = Batch {
            x: Tensor::from_vec(uniform(ROWS * INPUT_DIM), (ROWS, INPUT_DIM), device)?,
            actions: Tensor::from_vec(uniform(ROWS * ACTION_DIM), (ROWS, ACTION_DIM), device)?,
            old_logp: (Tensor::from_vec(uniform(ROWS), ROWS, device)? - 18.0)?,
            advantages: Tensor::from_vec(uniform(ROWS), ROWS, device)?,
            returns: Tensor::from_vec(uniform(ROWS), ROWS, device)?,
            steps: 1,
            batch: ROWS,
            keep: None,
            h0: Hidden {
                actor: None,
                critic: None,
            },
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
}
