//! Checkpoints: one directory per save with `model.safetensors` (weights), `config.json`
//! (hyperparameters, network spec, counters, sampling-stream position) and
//! `optimizer.safetensors` (Adam moments). A save is written into a hidden temporary directory
//! and renamed into place, then the `latest` pointer is replaced atomically, so a kill mid-write
//! leaves the previous checkpoint intact and `latest` always names a complete one.

use std::path::{Path, PathBuf};

use candle_core::Device;
use inhand_core::env::EnvSpec;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::agent::Agent;
use crate::config::Config;
use crate::error::{LearnError, Result};
use crate::nets::NetSpec;
use crate::normalizer::RunningNorm;
use crate::optim::Adam;
use crate::ppo::Counters;

/// Position of a ChaCha8 stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RngState {
    pub seed: [u8; 32],
    pub stream: u64,
    pub word_pos: u128,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos(),
        }
    }

    pub fn restore(&self) -> ChaCha8Rng {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        rng
    }
}

/// What `config.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// `"teacher"` (PPO) or `"student"` (DAgger).
    pub role: String,
    /// The task the policy was trained on (as given to `make_env`).
    pub task: String,
    /// The physics backend it was trained on (`None` in checkpoints older than the field and
    /// for tasks without physics).
    #[serde(default)]
    pub backend: Option<String>,
    pub config: Config,
    pub net: NetSpec,
    pub space_name: String,
    pub prev_action_input: bool,
    pub counters: Counters,
    pub rng: RngState,
    pub optimizer_steps: u64,
    /// The teacher checkpoint a student was distilled from.
    pub teacher: Option<PathBuf>,
    /// Observation statistics the policy's inputs are normalized with (frozen when loaded).
    #[serde(default)]
    pub obs_norm: Option<RunningNorm>,
    /// Return statistics of a value-normalized critic (resumed training).
    #[serde(default)]
    pub value_norm: Option<RunningNorm>,
    /// Learning-rate multiplier of a KL-adaptive run.
    #[serde(default)]
    pub lr_scale: Option<f64>,
    /// The full resolved task configuration the policy was trained with (JSON), so `eval`
    /// rebuilds the same task; `null` for tasks without one.
    #[serde(default)]
    pub task_config: serde_json::Value,
    /// Training state of the environment (curricula) at the save.
    #[serde(default)]
    pub env_state: serde_json::Value,
}

const MODEL: &str = "model.safetensors";
const META: &str = "config.json";
const OPTIM: &str = "optimizer.safetensors";
const LATEST: &str = "latest";

/// Writes a checkpoint `dir/update_NNNNNNNN` and points `dir/latest` at it.
pub fn save(dir: &Path, agent: &Agent, optim: &Adam, meta: &CheckpointMeta) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
    let name = format!("update_{:08}", meta.counters.updates);
    let final_dir = dir.join(&name);
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    agent.varmap.save(tmp.join(MODEL))?;
    candle_core::safetensors::save(&optim.state_tensors()?, tmp.join(OPTIM))?;
    let json = serde_json::to_string_pretty(meta).map_err(|e| LearnError::Config(e.to_string()))?;
    std::fs::write(tmp.join(META), json).map_err(|e| LearnError::io(tmp.join(META), e))?;
    if final_dir.exists() {
        // Same update saved twice (e.g. a resumed run): replace it, old copy removed last.
        let old = dir.join(format!(".{name}.old-{}", std::process::id()));
        std::fs::rename(&final_dir, &old).map_err(|e| LearnError::io(&final_dir, e))?;
        std::fs::rename(&tmp, &final_dir).map_err(|e| LearnError::io(&final_dir, e))?;
        std::fs::remove_dir_all(&old).map_err(|e| LearnError::io(&old, e))?;
    } else {
        std::fs::rename(&tmp, &final_dir).map_err(|e| LearnError::io(&final_dir, e))?;
    }
    let pointer_tmp = dir.join(format!(".{LATEST}.tmp-{}", std::process::id()));
    std::fs::write(&pointer_tmp, &name).map_err(|e| LearnError::io(&pointer_tmp, e))?;
    std::fs::rename(&pointer_tmp, dir.join(LATEST))
        .map_err(|e| LearnError::io(dir.join(LATEST), e))?;
    Ok(final_dir)
}

/// Resolves a checkpoint path: a checkpoint directory, or a directory with a `latest` pointer
/// (a run's `checkpoints/` or the run directory itself).
pub fn resolve(path: &Path) -> Result<PathBuf> {
    if path.join(META).is_file() {
        return Ok(path.to_path_buf());
    }
    for base in [path.to_path_buf(), path.join("checkpoints")] {
        let pointer = base.join(LATEST);
        if pointer.is_file() {
            let name =
                std::fs::read_to_string(&pointer).map_err(|e| LearnError::io(&pointer, e))?;
            let name = name.trim();
            if !is_plain_name(name) {
                return Err(LearnError::Checkpoint {
                    path: pointer,
                    reason: format!(
                        "`{LATEST}` must name a checkpoint inside its directory, not `{name}`"
                    ),
                });
            }
            let dir = base.join(name);
            if dir.join(META).is_file() {
                return Ok(dir);
            }
        }
    }
    Err(LearnError::Checkpoint {
        path: path.to_path_buf(),
        reason: format!(
            "neither a checkpoint (no {META}) nor a directory with a `{LATEST}` pointer"
        ),
    })
}

/// Whether `name` is one plain path component (no separator, not `.`/`..`, not absolute).
fn is_plain_name(name: &str) -> bool {
    let mut parts = Path::new(name).components();
    matches!(
        (parts.next(), parts.next()),
        (Some(std::path::Component::Normal(_)), None)
    ) && !name.contains(['/', '\\'])
}

/// Reads `config.json` of a checkpoint.
pub fn read_meta(checkpoint: &Path) -> Result<CheckpointMeta> {
    let path = checkpoint.join(META);
    let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
    serde_json::from_str(&text).map_err(|e| LearnError::Checkpoint {
        path,
        reason: e.to_string(),
    })
}

/// Loads a checkpoint's weights into an existing agent of the same network spec.
pub fn load_weights(checkpoint: &Path, agent: &mut Agent) -> Result<CheckpointMeta> {
    let meta = read_meta(checkpoint)?;
    if agent.net.spec != meta.net || agent.space_name != meta.space_name {
        return Err(LearnError::Mismatch(format!(
            "checkpoint network {:?} on space `{}` does not fit {:?} on `{}`",
            meta.net, meta.space_name, agent.net.spec, agent.space_name
        )));
    }
    let model = checkpoint.join(MODEL);
    agent
        .varmap
        .load(&model)
        .map_err(|e| LearnError::Checkpoint {
            path: model.clone(),
            reason: e.to_string(),
        })?;
    if let Some(norm) = &meta.obs_norm {
        norm.check(agent.obs_dim)
            .map_err(|reason| LearnError::Checkpoint {
                path: checkpoint.join(META),
                reason,
            })?;
    }
    agent.obs_norm = meta.obs_norm.clone();
    Ok(meta)
}

/// Rebuilds the agent of a checkpoint for an environment and loads its weights.
pub fn load_agent(
    checkpoint: &Path,
    spec: &EnvSpec,
    device: &Device,
) -> Result<(Agent, CheckpointMeta)> {
    let meta = read_meta(checkpoint)?;
    let mut agent = Agent::new(
        spec,
        Some(&meta.space_name),
        meta.net.clone(),
        meta.prev_action_input,
        0,
        0.0,
        device,
    )?;
    let meta = load_weights(checkpoint, &mut agent)?;
    Ok((agent, meta))
}

/// Restores the optimizer moments of a checkpoint (after its weights were loaded).
pub fn load_optimizer(checkpoint: &Path, optim: &mut Adam, steps: u64) -> Result<()> {
    let path = checkpoint.join(OPTIM);
    let tensors = candle_core::safetensors::load(&path, &Device::Cpu).map_err(|e| {
        LearnError::Checkpoint {
            path: path.clone(),
            reason: e.to_string(),
        }
    })?;
    optim.load_state_tensors(&tensors, steps)
}
