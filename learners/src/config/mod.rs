//! One hyperparameter struct for PPO and DAgger, read from JSON/TOML and overridden from the
//! command line (`key=value`, the value parsed as JSON, else taken as a string).
//!
//! The defaults are the paper's hyperparameter table (teacher on the hand); tests and small
//! problems override what they need.

use std::path::Path;

use serde::{Deserialize, Serialize};

mod migrate;
mod validate;

pub use migrate::{deserialize_migrating, migrate_flat_keys, moved_key, MOVED_KEYS};

use crate::error::{LearnError, Result};
use inhand_nn::nets::sparse_impala::SparseImpalaConfig;
use inhand_nn::nets::NetworkKind;

/// Every hyperparameter of a run, nested by concern: the run itself at the top, then the
/// policy's network and inputs, the update shared by PPO and DAgger, PPO's own settings, the
/// DAgger student's, and the vision student's network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Seeds the environment, the initial weights and the sampling streams.
    pub seed: u64,
    /// Environment instances stepped together.
    pub num_envs: usize,
    /// Stop after this many environment steps (summed over instances).
    pub total_env_steps: u64,
    /// Observation space the policy sees (`None` = the environment's first space).
    pub observation_space: Option<String>,
    /// The policy's network and inputs (the teacher's; a student takes the widths).
    pub network: NetworkConfig,
    /// How an update passes over a rollout, for PPO and DAgger alike.
    pub update: UpdateConfig,
    /// PPO's losses, learning rates and exploration.
    pub ppo: PpoConfig,
    /// The DAgger student.
    pub student: StudentConfig,
    /// Sparse3D-IMPALA-Net's sizes for a student on a point-cloud space (`student.space =
    /// "points"`); its input and action widths come from the environment.
    pub vision: SparseImpalaConfig,
    /// Save a checkpoint every this many updates (0 = only at the end).
    pub checkpoint_every: u64,
    /// Worker threads for kernels and matrix products (0 = all cores).
    pub threads: usize,
}

/// The policy's architecture and what it reads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetworkConfig {
    /// Actor-critic architecture of the policy (teacher).
    pub kind: NetworkKind,
    /// Hidden widths of the MLP (ELU).
    pub hidden: Vec<usize>,
    /// Width of the GRU (recurrent networks only).
    pub gru_hidden: usize,
    /// Widths of the layers after the GRU (ELU).
    pub post_gru: Vec<usize>,
    /// Append the previous (normalized) action to the observation.
    pub prev_action_input: bool,
    /// Initial value of the state-independent log-std.
    pub init_log_std: f32,
    /// Running observation normalization (Welford mean/std; saved in checkpoints, frozen at
    /// evaluation and in a DAgger teacher).
    pub normalize_observations: bool,
    /// Normalized observations are clipped to `±observation_clip`.
    pub observation_clip: f32,
}

/// The passes of one update over its rollout and the optimizer, shared by PPO and DAgger.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UpdateConfig {
    /// Rollout length per update; `None` = 8 for MLP, 50 for GRU (the paper).
    pub rollout_steps: Option<usize>,
    /// Passes over each rollout per update.
    pub epochs: usize,
    /// Minibatches per epoch (the rollout is split into this many).
    pub minibatches: usize,
    /// Global-norm gradient clipping (over all parameters together); 0 disables.
    pub max_grad_norm: f32,
    /// Adam's first-moment decay β₁.
    pub adam_beta1: f64,
    /// Adam's second-moment decay β₂.
    pub adam_beta2: f64,
    /// Adam's ε (denominator guard).
    pub adam_eps: f64,
}

/// PPO's losses, learning rates and exploration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Adam learning rate of the actor.
    pub actor_lr: f64,
    /// Adam learning rate of the critic.
    pub critic_lr: f64,
    /// Anneal learning rates linearly to zero over `total_env_steps`.
    pub anneal_lr: bool,
    /// KL-adaptive learning rate (rl_games' rule, per minibatch: ÷1.5 when approx-KL exceeds
    /// 2× the target, ×1.5 when it is below half); 0 keeps the learning rates fixed.
    pub kl_target: f32,
    /// Bounds of the adapted actor learning rate (the critic's keeps its ratio to it).
    pub adaptive_lr_bounds: [f64; 2],
    /// Ratio clip ε: the ratio is clipped to `[1 − ε, 1 + ε]`.
    pub clip: f32,
    /// GAE λ.
    pub gae_lambda: f32,
    /// Discount factor γ per control step.
    pub gamma: f32,
    /// Weight of the value loss in `policy + value_coef · value − entropy_coef · entropy`.
    pub value_coef: f32,
    /// Weight of the entropy bonus in the same loss.
    pub entropy_coef: f32,
    /// Normalize advantages to zero mean, unit std per minibatch.
    pub normalize_advantages: bool,
    /// Rewards are multiplied by this before learning (logging uses raw rewards).
    pub reward_scale: f32,
    /// The critic learns normalized returns (running mean/std of the GAE returns).
    pub normalize_values: bool,
    /// Floor of the state-independent log-std, applied after every optimizer step.
    pub min_log_std: Option<f32>,
    /// Ceiling of the state-independent log-std, applied the same way: a fine-tuning stage
    /// can lower the exploration noise at once, where the KL-adaptive rate would move log-std
    /// by ≈ lr per Adam step (≈ 3e-4 per update at the rates trained hand policies adapt to).
    pub max_log_std: Option<f32>,
}

/// The DAgger student.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudentConfig {
    /// The student's observation space (`None` = same as the teacher's).
    pub space: Option<String>,
    /// The student's architecture (with the widths of [`NetworkConfig`]).
    pub network: NetworkKind,
    /// The student's Adam learning rate.
    pub lr: f64,
    /// The student's log-std is a head of the network (else a free parameter).
    pub state_dependent_std: bool,
    /// Act with the student's mean instead of sampling.
    pub deterministic: bool,
    /// Vision DAgger: weight of an auxiliary loss, the mean squared error of a linear head on
    /// the student's GRU output predicting the teacher's normalized observation (its privileged
    /// state), added to KL(teacher ‖ student); 0 = off (the paper's loss alone).
    pub aux_coef: f32,
    /// Vision DAgger: how many of the latest rollouts each update draws its sequences from
    /// (1 = the paper's online DAgger, the latest rollout only). Each update still trains on
    /// one rollout's worth of sequences, drawn from the pool, so its cost does not grow: the
    /// pool only widens what a minibatch mixes (more episodes per gradient step). The logged
    /// `kl_teacher_student` is then measured on the pool's sequences (states earlier students
    /// visited too), so compare runs by evaluation, not by that column. Measured on the cube's
    /// vision student (docs/experiments/vision-student.md): a pool of 8 learned slower than
    /// the latest rollout alone, as pooled sequences start from hidden states an earlier
    /// student computed.
    pub replay_rollouts: usize,
    /// Vision DAgger: the fraction of each update's minibatches (sequences of the rollout, drawn
    /// at random) it trains on; 1 = all of them (the paper's online DAgger). An update then costs
    /// this fraction of a full one: `ceil(fraction × update.minibatches)` backward passes over
    /// `1 / update.minibatches` of the rollout each. Consecutive frames of one episode are
    /// nearly the same clouds, so a student may learn as much per wall-hour from fewer of them
    /// (measured in docs/experiments/vision-student.md).
    pub update_fraction: f64,
    /// Vision DAgger: the fraction of each minibatch's frames (drawn at random) whose cloud
    /// embeddings are backpropagated through the sparse encoder; 1 = all of them (the exact
    /// gradient). Below 1 the other frames are embedded by a forward pass without gradient
    /// (with the current weights), so the GRU and the action head still learn from every frame
    /// at every step while the encoder's backward pass, ≈ ¾ of its cost, runs on this fraction.
    /// Embeddings kept from acting instead (the weights before the update) made the KL stall
    /// (docs/experiments/vision-student.md).
    pub encoder_grad_fraction: f64,
    /// DAgger's mixture: the probability, per environment and step, that the teacher's mean
    /// action is applied instead of the student's (the teacher still labels every state), at
    /// the start of the run; 0 = the student always acts (the paper's online DAgger).
    pub teacher_action_prob: f64,
    /// Env steps over which `teacher_action_prob` falls linearly to 0; 0 = it stays constant.
    pub teacher_action_decay_env_steps: u64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            seed: 0,
            num_envs: 64,
            total_env_steps: 10_000_000,
            observation_space: None,
            network: NetworkConfig::default(),
            update: UpdateConfig::default(),
            ppo: PpoConfig::default(),
            student: StudentConfig::default(),
            vision: SparseImpalaConfig::default(),
            checkpoint_every: 50,
            threads: 0,
        }
    }
}

impl Default for NetworkConfig {
    fn default() -> Self {
        Self {
            kind: NetworkKind::Mlp,
            hidden: vec![512, 256, 256],
            gru_hidden: 256,
            post_gru: vec![256],
            prev_action_input: true,
            init_log_std: 0.0,
            normalize_observations: false,
            observation_clip: 5.0,
        }
    }
}

impl Default for UpdateConfig {
    fn default() -> Self {
        Self {
            rollout_steps: None,
            epochs: 8,
            minibatches: 5,
            max_grad_norm: 1.0,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
        }
    }
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            actor_lr: 3e-4,
            critic_lr: 1e-3,
            anneal_lr: false,
            kl_target: 0.0,
            adaptive_lr_bounds: [1e-6, 1e-2],
            clip: 0.1,
            gae_lambda: 0.95,
            gamma: 0.99,
            value_coef: 0.0005,
            entropy_coef: 0.0,
            normalize_advantages: true,
            reward_scale: 1.0,
            normalize_values: false,
            min_log_std: None,
            max_log_std: None,
        }
    }
}

impl Default for StudentConfig {
    fn default() -> Self {
        Self {
            space: None,
            network: NetworkKind::Mlp,
            lr: 3e-4,
            state_dependent_std: true,
            deterministic: false,
            aux_coef: 0.0,
            replay_rollouts: 1,
            update_fraction: 1.0,
            encoder_grad_fraction: 1.0,
            teacher_action_prob: 0.0,
            teacher_action_decay_env_steps: 0,
        }
    }
}

/// Name of the config-file table that holds the task's settings.
pub const TASK_TABLE: &str = "task";

/// Reads a `.json` or `.toml` config file as a JSON tree: learner keys at the top, task keys in
/// a `task` table.
pub fn read_config_file(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
    let is_toml = path.extension().is_some_and(|e| e == "toml");
    parse_config_text(&text, is_toml, &path.display().to_string())
}

/// [`read_config_file`] on text already read: TOML when `is_toml`, else JSON; `origin` (the
/// file name) prefixes every error.
pub fn parse_config_text(text: &str, is_toml: bool, origin: &str) -> Result<serde_json::Value> {
    let value: serde_json::Value = if is_toml {
        let table: toml::Value =
            toml::from_str(text).map_err(|e| LearnError::Config(format!("{origin}: {e}")))?;
        // JSON has no inf/nan: they would turn into `null` and fail later as a type error.
        if let Some(key) = non_finite_key(&table, "") {
            return Err(LearnError::Config(format!(
                "{origin}: `{key}` is not a finite number"
            )));
        }
        serde_json::to_value(table).map_err(|e| LearnError::Config(format!("{origin}: {e}")))?
    } else {
        inhand_core::strict_json::from_str(text)
            .map_err(|e| LearnError::Config(format!("{origin}: {e}")))?
    };
    if !value.is_object() {
        return Err(LearnError::Config(format!(
            "{origin}: a config file is a table of keys"
        )));
    }
    Ok(value)
}

/// The dotted key of the first non-finite float in a TOML tree.
fn non_finite_key(value: &toml::Value, prefix: &str) -> Option<String> {
    let child = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match value {
        toml::Value::Float(f) if !f.is_finite() => Some(prefix.to_string()),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| non_finite_key(v, &child(k))),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, v)| non_finite_key(v, &format!("{prefix}[{i}]"))),
        _ => None,
    }
}

impl Config {
    /// The paper's hyperparameter table (the same as `Config::default()`).
    pub fn paper() -> Self {
        Self::default()
    }

    /// The PPO recipe for the hand tasks on hundreds of environments (docs/training.md, "The PPO
    /// recipe"): observation and value normalization, reward ×0.01, a KL-adaptive learning
    /// rate (target 0.016), clip 0.2, rollouts of 16 steps over 256 environments in 4 epochs ×
    /// 4 minibatches (1 024 rows each), initial σ = e⁻¹ with a floor at e^−2.5. The paper's
    /// table is sized for 40 000 environments; at a few hundred it moves the policy far past
    /// its trust region every update.
    pub fn recommended_hand() -> Self {
        let paper = Self::default();
        Self {
            num_envs: 256,
            // Measured: 14.7 minutes on 2 cores with Rapier (the default backend); MuJoCo runs
            // the recipe at 4 449 env steps/s, under 6 minutes.
            total_env_steps: 1_500_000,
            network: NetworkConfig {
                normalize_observations: true,
                init_log_std: -1.0,
                prev_action_input: false,
                ..paper.network
            },
            update: UpdateConfig {
                rollout_steps: Some(16),
                epochs: 4,
                minibatches: 4,
                ..paper.update
            },
            ppo: PpoConfig {
                clip: 0.2,
                value_coef: 1.0,
                reward_scale: 0.01,
                normalize_values: true,
                kl_target: 0.016,
                min_log_std: Some(-2.5),
                ..paper.ppo
            },
            ..paper
        }
    }

    /// Rollout steps per update for a network kind.
    pub fn rollout_steps_for(&self, kind: NetworkKind) -> usize {
        self.update.rollout_steps.unwrap_or(match kind {
            NetworkKind::Mlp => 8,
            NetworkKind::Gru => 50,
        })
    }

    /// Reads a `.json` or `.toml` file over the paper's table (unknown keys are errors; a
    /// `task` table is left to the task, see [`read_config_file`]).
    pub fn from_file(path: &Path) -> Result<Self> {
        let mut table = read_config_file(path)?;
        if let Some(map) = table.as_object_mut() {
            map.remove(TASK_TABLE);
        }
        Self::default()
            .with_table(&table)
            .map_err(|e| LearnError::Config(format!("{}: {e}", path.display())))
    }

    /// Applies a config file's learner keys (everything but its `task` table).
    pub fn with_table(&self, table: &serde_json::Value) -> Result<Self> {
        use inhand_core::overrides::merge_table;
        let mut value =
            serde_json::to_value(self).map_err(|e| LearnError::Config(e.to_string()))?;
        let mut learner_keys = table.clone();
        if let Some(map) = learner_keys.as_object_mut() {
            map.remove(TASK_TABLE);
            if let Some((key, new)) = map
                .iter()
                .find_map(|(key, v)| moved_key(key, v).map(|new| (key, new)))
            {
                return Err(LearnError::Config(migrate::moved_key_message(key, &new)));
            }
        }
        merge_table(&mut value, &Self::schema(), &learner_keys)
            .map_err(|e| LearnError::Config(e.to_string()))?;
        Self::from_value(value)
    }

    /// Applies `key=value` overrides; values are parsed as JSON (`3e-4`, `[64,64]`, `"gru"`),
    /// falling back to a plain string (`network=gru`). Unknown keys are errors that list the
    /// valid ones.
    pub fn with_overrides<S: AsRef<str>>(&self, overrides: &[S]) -> Result<Self> {
        use inhand_core::overrides::{set_path, split_key_value};
        let mut value =
            serde_json::to_value(self).map_err(|e| LearnError::Config(e.to_string()))?;
        let schema = Self::schema();
        for item in overrides {
            let (key, v) =
                split_key_value(item.as_ref()).map_err(|e| LearnError::Config(e.to_string()))?;
            if let Some(new) = moved_key(key, &v) {
                return Err(LearnError::Config(migrate::moved_key_message(key, &new)));
            }
            set_path(&mut value, &schema, key, v).map_err(|e| LearnError::Config(e.to_string()))?;
        }
        Self::from_value(value)
    }

    /// Reads a JSON tree (a config file's learner keys), unknown keys are errors.
    pub fn from_value(value: serde_json::Value) -> Result<Self> {
        let cfg: Self =
            serde_json::from_value(value).map_err(|e| LearnError::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Every key with a value (optional ones filled): the valid keys of `--set`.
    pub fn schema() -> serde_json::Value {
        let paper = Self::default();
        let full = Self {
            observation_space: Some(String::new()),
            update: UpdateConfig {
                rollout_steps: Some(1),
                ..paper.update
            },
            ppo: PpoConfig {
                min_log_std: Some(0.0),
                max_log_std: Some(0.0),
                ..paper.ppo
            },
            student: StudentConfig {
                space: Some(String::new()),
                ..paper.student
            },
            ..paper
        };
        serde_json::to_value(full).unwrap_or(serde_json::Value::Null)
    }
}

/// Most environments one process steps (the paper's GPU ran 40 000).
pub const MAX_NUM_ENVS: usize = 65_536;
/// Most rollouts a vision DAgger update may draw from (each keeps its clouds in memory).
pub const MAX_REPLAY_ROLLOUTS: usize = 64;
/// Most worker threads a config may ask for.
pub const MAX_THREADS: usize = 1024;
/// Widest layer a config may ask for.
pub const MAX_LAYER_WIDTH: usize = 16_384;
/// Range of `network.init_log_std`, `ppo.min_log_std` and `ppo.max_log_std` (σ from 2e-9 to 7.4 on actions in [-1, 1]).
pub const LOG_STD_RANGE: (f32, f32) = (-20.0, 2.0);

#[cfg(test)]
mod tests;
