//! A policy acting in a batched environment: composes inputs (observation + previous action),
//! carries the recurrent state across steps and resets it at episode starts.

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use inhand_core::env::{EnvSpec, VecEnv};

use crate::error::{LearnError, Result};
use crate::normalizer::RunningNorm;
use crate::rollout::compose_inputs;
use inhand_nn::nets::{ActorCritic, Hidden, NetSpec};

/// Network, its variables, and how it reads an environment.
pub struct Agent {
    /// The actor-critic network.
    pub net: ActorCritic,
    /// The network's variables (what optimizers and checkpoints see).
    pub varmap: VarMap,
    /// Device the network runs on.
    pub device: Device,
    /// Observation-space index in the environment.
    pub space: usize,
    /// Name of that observation space.
    pub space_name: String,
    /// Width of that observation space.
    pub obs_dim: usize,
    /// Whether the previous normalized action is appended to the input.
    pub prev_action_input: bool,
    /// Running observation statistics the observation part of the input is normalized with
    /// (updated only by [`Agent::observe`], i.e. by the learner that trains this agent).
    pub obs_norm: Option<RunningNorm>,
}

/// Per-environment acting state.
pub struct ActState {
    /// Recurrent state per environment (empty for feed-forward networks).
    pub hidden: Hidden,
    /// Previous normalized action (zero at episode starts), `[envs × action_dim]`.
    pub prev_action: Vec<f32>,
    /// 0.0 where the current observation starts an episode.
    pub keep: Vec<f32>,
}

/// An [`ActState`] as plain numbers, for a checkpoint's run state (a resumed run carries the
/// recurrent state and previous actions of the episodes in flight).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SavedActState {
    /// Actor GRU state, row-major `[envs × gru_hidden]`.
    pub actor_hidden: Option<Vec<f32>>,
    /// Critic GRU state, row-major `[envs × gru_hidden]`.
    pub critic_hidden: Option<Vec<f32>>,
    /// See [`ActState::prev_action`].
    pub prev_action: Vec<f32>,
    /// See [`ActState::keep`].
    pub keep: Vec<f32>,
}

fn host_rows(t: &Option<Tensor>) -> Result<Option<Vec<f32>>> {
    t.as_ref()
        .map(|t| Ok(t.flatten_all()?.to_vec1::<f32>()?))
        .transpose()
}

impl ActState {
    /// The state as plain numbers.
    pub fn to_saved(&self) -> Result<SavedActState> {
        Ok(SavedActState {
            actor_hidden: host_rows(&self.hidden.actor)?,
            critic_hidden: host_rows(&self.hidden.critic)?,
            prev_action: self.prev_action.clone(),
            keep: self.keep.clone(),
        })
    }
}

/// One variable of a network: name, shape and row-major values.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedWeights {
    /// The variable's name in the network's `VarMap`.
    pub name: String,
    /// Its shape.
    pub shape: Vec<usize>,
    /// Its values, row-major.
    pub values: Vec<f32>,
}

/// Host copies of a forward pass over `rows` inputs.
pub struct HostOut {
    /// Action means, normalized units, `[rows × action_dim]`.
    pub mean: Vec<f32>,
    /// Expanded to `[rows × action_dim]`.
    pub log_std: Vec<f32>,
    /// Critic values, `[rows]`; `None` without a critic.
    pub value: Option<Vec<f32>>,
}

impl Agent {
    /// Builds a fresh network for `space_name` of an environment.
    pub fn new(
        spec: &EnvSpec,
        space_name: Option<&str>,
        mut net_spec: NetSpec,
        prev_action_input: bool,
        seed: u64,
        init_log_std: f32,
        device: &Device,
    ) -> Result<Self> {
        let space = match space_name {
            Some(name) => spec.space(name)?,
            None => 0,
        };
        let space_spec = spec
            .observation_spaces
            .get(space)
            .ok_or_else(|| LearnError::Mismatch("environment has no observation space".into()))?;
        net_spec.action_dim = spec.action_dim;
        net_spec.input_dim = space_spec.dim
            + if prev_action_input {
                spec.action_dim
            } else {
                0
            };
        let varmap = VarMap::new();
        let net = ActorCritic::new(net_spec, &varmap, device, seed, init_log_std)?;
        Ok(Self {
            net,
            varmap,
            device: device.clone(),
            space,
            space_name: space_spec.name.clone(),
            obs_dim: space_spec.dim,
            prev_action_input,
            obs_norm: None,
        })
    }

    /// The network's variables by name (sorted), with their shapes and values: what a
    /// cluster's learner sends its workers after each update.
    pub fn weights(&self) -> Result<Vec<NamedWeights>> {
        varmap_weights(&self.varmap)
    }

    /// Sets every variable from [`weights`](Self::weights) of a network of the same spec; a
    /// missing, extra or misshapen variable is an error that leaves the weights unchanged.
    pub fn set_weights(&mut self, weights: &[NamedWeights]) -> Result<()> {
        set_varmap_weights(&self.varmap, weights, &self.device)
    }

    /// Turns on running observation normalization (fresh statistics).
    pub fn enable_obs_norm(&mut self, clip: f32) {
        self.obs_norm = Some(RunningNorm::new(self.obs_dim, clip));
    }

    /// Folds a batch of raw observations (`[envs × obs_dim]`) into the normalizer.
    pub fn observe(&mut self, obs: &[f32]) {
        if let Some(norm) = self.obs_norm.as_mut() {
            norm.update(obs);
        }
    }

    /// Action width of the network.
    pub fn action_dim(&self) -> usize {
        self.net.spec.action_dim
    }

    /// Input width: observation width plus the action width when `network.prev_action_input`.
    pub fn input_dim(&self) -> usize {
        self.net.spec.input_dim
    }

    /// Fresh acting state: every environment at an episode start.
    pub fn start(&self, envs: usize) -> Result<ActState> {
        Ok(ActState {
            hidden: self.net.zero_hidden(envs, &self.device)?,
            prev_action: vec![0.0; envs * self.action_dim()],
            keep: vec![0.0; envs],
        })
    }

    /// An acting state for `envs` environments from its saved numbers; every part must have
    /// the shape [`start`](Self::start) gives.
    pub fn restore_state(&self, saved: &SavedActState, envs: usize) -> Result<ActState> {
        let fresh = self.start(envs)?;
        let tensor = |part: &str, zero: &Option<Tensor>, saved: &Option<Vec<f32>>| {
            match (
            zero, saved,
        ) {
            (None, None) => Ok(None),
            (Some(z), Some(v)) if z.elem_count() == v.len() => {
                Ok(Some(Tensor::from_vec(v.clone(), z.shape(), &self.device)?))
            }
            _ => Err(LearnError::Mismatch(format!(
                "saved acting state: the {part} hidden state does not fit this network on {envs} environments"
            ))),
        }
        };
        let hidden = Hidden {
            actor: tensor("actor", &fresh.hidden.actor, &saved.actor_hidden)?,
            critic: tensor("critic", &fresh.hidden.critic, &saved.critic_hidden)?,
        };
        if saved.prev_action.len() != fresh.prev_action.len() || saved.keep.len() != envs {
            return Err(LearnError::Mismatch(format!(
                "saved acting state: {} previous-action values and {} episode flags, want {} and {envs}",
                saved.prev_action.len(),
                saved.keep.len(),
                fresh.prev_action.len()
            )));
        }
        Ok(ActState {
            hidden,
            prev_action: saved.prev_action.clone(),
            keep: saved.keep.clone(),
        })
    }

    /// Network inputs for the current observations of `env`.
    pub fn inputs(&self, obs: &[f32], state: &ActState, out: &mut Vec<f32>) {
        let prev = self
            .prev_action_input
            .then_some((state.prev_action.as_slice(), self.action_dim()));
        match &self.obs_norm {
            Some(norm) => {
                let mut normalized = obs.to_vec();
                norm.normalize(&mut normalized);
                compose_inputs(&normalized, self.obs_dim, prev, out);
            }
            None => compose_inputs(obs, self.obs_dim, prev, out),
        }
    }

    /// Inputs from the environment's current observations of this agent's space.
    pub fn env_inputs(&self, env: &dyn VecEnv, state: &ActState, out: &mut Vec<f32>) {
        self.inputs(env.observations(self.space), state, out);
    }

    /// One acting step: resets hidden rows at episode starts, runs the network, advances the
    /// hidden state.
    pub fn act(&self, inputs: &[f32], state: &mut ActState) -> Result<HostOut> {
        let envs = state.keep.len();
        let x = Tensor::from_slice(inputs, (envs, self.input_dim()), &self.device)?;
        let keep = if self.net.is_recurrent() {
            Some(Tensor::from_slice(&state.keep, (1, envs, 1), &self.device)?)
        } else {
            None
        };
        let (out, hidden) = self
            .net
            .forward(&x, 1, envs, keep.as_ref(), &state.hidden)?;
        // Acting never backpropagates: cut the graph, or every hidden state would keep the whole
        // history of the run alive (and training from it would walk all of it).
        state.hidden = Hidden {
            actor: hidden.actor.map(|h| h.detach()),
            critic: hidden.critic.map(|h| h.detach()),
        };
        let a = self.action_dim();
        let mean = out.mean.flatten_all()?.to_vec1::<f32>()?;
        let log_std = out
            .log_std
            .broadcast_as((envs, a))?
            .flatten_all()?
            .to_vec1::<f32>()?;
        let value = out.value.map(|v| v.to_vec1::<f32>()).transpose()?;
        if mean.iter().any(|v| !v.is_finite()) {
            return Err(LearnError::NonFinite("policy mean".into()));
        }
        Ok(HostOut {
            mean,
            log_std,
            value,
        })
    }

    /// Critic values of `inputs` from the given recurrent critic state (no state update).
    pub fn values(&self, inputs: &[f32], state: &ActState) -> Result<Vec<f32>> {
        let envs = state.keep.len();
        let x = Tensor::from_slice(inputs, (envs, self.input_dim()), &self.device)?;
        match self.net.value(&x, envs, state.hidden.critic.as_ref())? {
            Some(v) => Ok(v.to_vec1::<f32>()?),
            None => Err(LearnError::Mismatch("this network has no critic".into())),
        }
    }
}

impl ActState {
    /// After an environment step: remember the applied normalized action, mark episode starts.
    pub fn advance(&mut self, applied: &[f32], dones: &[bool]) {
        let dim = applied.len() / dones.len().max(1);
        self.prev_action.copy_from_slice(applied);
        for (i, &done) in dones.iter().enumerate() {
            self.keep[i] = if done { 0.0 } else { 1.0 };
            if done {
                self.prev_action[i * dim..(i + 1) * dim].fill(0.0);
            }
        }
    }
}

/// A `VarMap`'s variables by name (sorted), with their shapes and values.
pub fn varmap_weights(varmap: &VarMap) -> Result<Vec<NamedWeights>> {
    let vars = varmap
        .data()
        .lock()
        .map_err(|_| LearnError::Config("the network's variables are poisoned".into()))?;
    let mut out = vars
        .iter()
        .map(|(name, var)| {
            Ok(NamedWeights {
                name: name.clone(),
                shape: var.dims().to_vec(),
                values: var.as_tensor().flatten_all()?.to_vec1::<f32>()?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// Sets every variable of `varmap` from [`varmap_weights`] of a network of the same layout; a
/// missing, extra or misshapen variable is an error that leaves the weights unchanged.
pub fn set_varmap_weights(
    varmap: &VarMap,
    weights: &[NamedWeights],
    device: &Device,
) -> Result<()> {
    let vars = varmap
        .data()
        .lock()
        .map_err(|_| LearnError::Config("the network's variables are poisoned".into()))?;
    if weights.len() != vars.len() {
        return Err(LearnError::Mismatch(format!(
            "{} weight tensors for a network of {}",
            weights.len(),
            vars.len()
        )));
    }
    let mut tensors = Vec::with_capacity(weights.len());
    for w in weights {
        let var = vars.get(&w.name).ok_or_else(|| {
            LearnError::Mismatch(format!("this network has no variable `{}`", w.name))
        })?;
        if var.dims() != w.shape.as_slice() || w.values.len() != var.elem_count() {
            return Err(LearnError::Mismatch(format!(
                "variable `{}` is {:?} here, {:?} in the weights",
                w.name,
                var.dims(),
                w.shape
            )));
        }
        tensors.push((var, Tensor::from_slice(&w.values, var.shape(), device)?));
    }
    for (var, t) in tensors {
        var.set(&t)?;
    }
    Ok(())
}
