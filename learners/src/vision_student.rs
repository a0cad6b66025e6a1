//! The vision student as a policy: Sparse3D-IMPALA-Net reading an environment's point-cloud
//! space (its vector part `(q, a_{t−1})` from [`VecEnv::observations`], its voxels from
//! [`VecEnv::voxel_clouds`]), acting state across steps, and its checkpoints.
//!
//! A vision checkpoint is an ordinary checkpoint directory (`model.safetensors`,
//! `optimizer.safetensors`, `config.json`) whose [`CheckpointMeta::vision`] holds the network's
//! sizes; its `net` field describes the dense part only (the GRU over the cloud embedding and
//! the vector MLP), so the generic size checks still bound what is allocated.

use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarMap;
use inhand_core::env::{EnvSpec, VecEnv};
use inhand_core::geometry::cloud::VoxelCloud;

use crate::agent::SavedActState;
use crate::checkpoint::{read_meta, verify_file, CheckpointMeta, MODEL};
use crate::error::{LearnError, Result};
use crate::eval::MeanPolicy;
use inhand_nn::nets::sparse_impala::{SparseImpalaConfig, SparseImpalaNet};
use inhand_nn::nets::NetSpec;
use inhand_nn::NetworkKind;

/// Sparse3D-IMPALA-Net bound to an environment's point-cloud space.
pub struct VisionStudent {
    /// The network.
    pub net: SparseImpalaNet,
    /// Its variables (what the optimizer and checkpoints see).
    pub varmap: VarMap,
    /// Index of the point-cloud space in the environment.
    pub space: usize,
    /// Name of that space.
    pub space_name: String,
}

/// Per-environment acting state of a [`VisionStudent`].
pub struct VisionActState {
    /// GRU state `[envs × gru_width]`.
    pub hidden: Tensor,
    /// 0.0 where the current observation starts an episode.
    pub keep: Vec<f32>,
}

/// Host copies of one acting step.
pub struct VisionOut {
    /// Action means, normalized units, `[envs × action_dim]`.
    pub mean: Vec<f32>,
    /// Expanded to `[envs × action_dim]`.
    pub log_std: Vec<f32>,
}

impl VisionStudent {
    /// A fresh network for `space_name` of `spec`: the vector width and the action dimension
    /// come from the environment, everything else from `cfg`.
    pub fn new(
        spec: &EnvSpec,
        space_name: &str,
        mut cfg: SparseImpalaConfig,
        seed: u64,
        init_log_std: f32,
    ) -> Result<Self> {
        let space = spec.space(space_name)?;
        cfg.vector_dim = spec.observation_spaces[space].dim;
        cfg.action_dim = spec.action_dim;
        let varmap = VarMap::new();
        let net = SparseImpalaNet::new(cfg, &varmap, seed, init_log_std)?;
        Ok(Self {
            net,
            varmap,
            space,
            space_name: space_name.to_string(),
        })
    }

    /// The network's sizes.
    pub fn config(&self) -> &SparseImpalaConfig {
        self.net.config()
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.config().action_dim
    }

    /// The dense part of the network as a [`NetSpec`] (what `CheckpointMeta::net` records):
    /// the GRU over the cloud embedding and the vector MLP's output.
    pub fn dense_spec(&self) -> NetSpec {
        let c = self.config();
        let vector_out = c.vector_hidden.last().copied().unwrap_or(c.vector_dim);
        NetSpec {
            input_dim: c.vector_dim,
            action_dim: c.action_dim,
            kind: NetworkKind::Gru,
            hidden: vec![c.cloud_embedding + vector_out],
            gru_hidden: c.gru_width,
            post_gru: Vec::new(),
            std: c.std,
            with_critic: false,
        }
    }

    /// Fresh acting state: every environment at an episode start.
    pub fn start(&self, envs: usize) -> Result<VisionActState> {
        Ok(VisionActState {
            hidden: self.net.zero_hidden(envs)?,
            keep: vec![0.0; envs],
        })
    }

    /// An acting state for `envs` environments from its saved numbers (the hidden state in
    /// `actor_hidden`, no previous actions: they are part of the environment's vector).
    pub fn restore_state(&self, saved: &SavedActState, envs: usize) -> Result<VisionActState> {
        let zero = self.net.zero_hidden(envs)?;
        match &saved.actor_hidden {
            Some(h) if h.len() == zero.elem_count() && saved.keep.len() == envs => {
                Ok(VisionActState {
                    hidden: Tensor::from_vec(h.clone(), zero.shape(), zero.device())?,
                    keep: saved.keep.clone(),
                })
            }
            _ => Err(LearnError::Mismatch(format!(
                "saved acting state: it does not fit this vision student on {envs} environments"
            ))),
        }
    }

    /// One step for every environment from its current observations; advances the hidden
    /// state (reset where `state.keep` is 0).
    pub fn act(&self, env: &mut dyn VecEnv, state: &mut VisionActState) -> Result<VisionOut> {
        let vector = env.observations(self.space).to_vec();
        let clouds = env.voxel_clouds()?.ok_or_else(|| {
            LearnError::Mismatch(format!(
                "the environment renders no point clouds for space `{}`",
                self.space_name
            ))
        })?;
        self.act_on(&vector, clouds, state)
    }

    /// One step from explicit inputs: `vector: [envs × vector_dim]` and one cloud per env.
    pub fn act_on(
        &self,
        vector: &[f32],
        clouds: &[VoxelCloud],
        state: &mut VisionActState,
    ) -> Result<VisionOut> {
        let n = state.keep.len();
        let dim = self.config().vector_dim;
        if clouds.len() != n || vector.len() != n * dim {
            return Err(LearnError::Mismatch(format!(
                "{} clouds and {} vector values for {n} environments × {dim}",
                clouds.len(),
                vector.len()
            )));
        }
        let refs: Vec<&VoxelCloud> = clouds.iter().collect();
        let input = self.net.input_from_clouds(&refs)?;
        let vector = Tensor::from_slice(vector, (n, dim), &Device::Cpu)?;
        let keep = Tensor::from_slice(&state.keep, (1, n, 1), &Device::Cpu)?;
        let (out, hidden, _) = self.net.forward(
            &input,
            Some(&vector),
            1,
            n,
            Some(&keep),
            Some(&state.hidden),
        )?;
        state.hidden = hidden.detach();
        let a = self.action_dim();
        let mean = out.mean.flatten_all()?.to_vec1::<f32>()?;
        let log_std = out
            .log_std
            .broadcast_as((n, a))?
            .to_dtype(DType::F32)?
            .flatten_all()?
            .to_vec1::<f32>()?;
        if mean.iter().any(|v| !v.is_finite()) {
            return Err(LearnError::NonFinite("vision policy mean".into()));
        }
        Ok(VisionOut { mean, log_std })
    }

    /// Rebuilds a vision student from a checkpoint for an environment and loads its weights.
    pub fn load(checkpoint: &Path, spec: &EnvSpec) -> Result<(Self, CheckpointMeta)> {
        let meta = read_meta(checkpoint)?;
        let cfg = meta.vision.clone().ok_or_else(|| {
            LearnError::Mismatch(format!(
                "{} is not a vision student (its config.json has no `vision` network)",
                checkpoint.display()
            ))
        })?;
        let mut student = Self::new(spec, &meta.space_name, cfg.clone(), 0, 0.0)?;
        if student.config() != &cfg {
            return Err(LearnError::Mismatch(format!(
                "the checkpoint's network reads {} values and acts in {} dimensions; space `{}` \
                 of this environment has {} and {}",
                cfg.vector_dim,
                cfg.action_dim,
                meta.space_name,
                student.config().vector_dim,
                student.config().action_dim
            )));
        }
        student.load_weights(checkpoint, &meta)?;
        Ok((student, meta))
    }

    /// Loads the weights of a checkpoint written for this network.
    pub fn load_weights(&mut self, checkpoint: &Path, meta: &CheckpointMeta) -> Result<()> {
        if meta.vision.as_ref() != Some(self.config()) {
            return Err(LearnError::Mismatch(format!(
                "checkpoint network {:?} does not fit {:?}",
                meta.vision,
                self.config()
            )));
        }
        let model = checkpoint.join(MODEL);
        verify_file(checkpoint, meta, MODEL)?;
        self.varmap
            .load(&model)
            .map_err(|e| LearnError::Checkpoint {
                path: model.clone(),
                reason: e.to_string(),
            })
    }
}

impl VisionActState {
    /// The state as plain numbers (the hidden state as `actor_hidden`).
    pub fn to_saved(&self) -> Result<SavedActState> {
        Ok(SavedActState {
            actor_hidden: Some(self.hidden.flatten_all()?.to_vec1::<f32>()?),
            critic_hidden: None,
            prev_action: Vec::new(),
            keep: self.keep.clone(),
        })
    }

    /// After an environment step: mark the episode starts.
    pub fn advance(&mut self, dones: &[bool]) {
        for (k, &done) in self.keep.iter_mut().zip(dones) {
            *k = if done { 0.0 } else { 1.0 };
        }
    }
}

impl MeanPolicy for VisionStudent {
    type State = VisionActState;

    fn start(&self, envs: usize) -> Result<VisionActState> {
        VisionStudent::start(self, envs)
    }

    fn mean_actions(&self, env: &mut dyn VecEnv, state: &mut VisionActState) -> Result<Vec<f32>> {
        Ok(self.act(env, state)?.mean)
    }

    fn advance(&self, state: &mut VisionActState, _applied: &[f32], dones: &[bool]) {
        state.advance(dones);
    }
}
