//! Checkpoints: one directory per save with `model.safetensors` (weights), `config.json`
//! (hyperparameters, network spec, counters, sampling-stream position),
//! `optimizer.safetensors` (Adam moments) and, in the newest checkpoint of a run whose
//! environment can save it, `run_state.json.gz` ([`RunState`]: what an exact resume restores). A save is written into a hidden temporary directory
//! and renamed into place, then the `latest` pointer is replaced atomically, so a kill mid-write
//! leaves the previous checkpoint intact and `latest` always names a complete one.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use candle_core::Device;
use inhand_core::env::EnvSpec;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::agent::Agent;
use crate::config::{Config, MAX_LAYER_WIDTH};
use crate::error::{LearnError, Result};
use crate::normalizer::RunningNorm;
use crate::optim::Adam;
use crate::ppo::Counters;
use inhand_nn::nets::sparse_impala::SparseImpalaConfig;
use inhand_nn::nets::NetSpec;
use inhand_nn::NetworkKind;

pub use inhand_core::rng::RngState;

/// What a checkpoint's policy is: a PPO teacher or a DAgger student (`"teacher"` /
/// `"student"` in `config.json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// A PPO teacher (actor-critic).
    Teacher,
    /// A DAgger student (vector or vision).
    Student,
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Role::Teacher => "teacher",
            Role::Student => "student",
        })
    }
}

/// What `config.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// A PPO teacher or a DAgger student.
    pub role: Role,
    /// The task the policy was trained on (as given to `make_env`).
    pub task: String,
    /// The physics backend it was trained on (`None` in checkpoints older than the field and
    /// for tasks without physics).
    #[serde(default)]
    pub backend: Option<String>,
    /// The run's hyperparameters (a checkpoint in the flat layout of before their nesting
    /// is read through [`crate::config::migrate_flat_keys`]).
    #[serde(deserialize_with = "crate::config::deserialize_migrating")]
    pub config: Config,
    /// Network architecture, to rebuild it before loading the weights.
    pub net: NetSpec,
    /// Observation space the policy reads.
    pub space_name: String,
    /// Whether the previous action is part of the policy's input.
    pub prev_action_input: bool,
    /// Updates and environment steps when saved.
    pub counters: Counters,
    /// The learner's sampling stream when saved.
    pub rng: RngState,
    /// Adam steps taken (its bias correction resumes from here).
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
    /// The vision student's network (Sparse3D-IMPALA-Net; `net` then describes its dense part
    /// only); `None` for vector policies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vision: Option<SparseImpalaConfig>,
    /// SHA-256 (lowercase hex) of every weight file of the checkpoint, by file name
    /// (`model.safetensors`, `optimizer.safetensors`), filled in by [`save`] and checked before
    /// a file is loaded. A checkpoint without them does not load.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub checksums: BTreeMap<String, String>,
}

/// Most hidden layers a checkpoint's network may list (a corrupt `config.json` is refused
/// before anything is allocated).
pub const MAX_LAYERS: usize = 64;

/// SHA-256 of a byte string as lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Writes tensors as safetensors and returns the SHA-256 of the bytes written; a failure
/// (full disk, missing folder) names the file. The bytes are serialized in memory and written
/// atomically ([`inhand_core::atomic_file`]), so the error is the file's own I/O error.
pub fn save_tensors(
    path: &Path,
    tensors: &std::collections::HashMap<String, candle_core::Tensor>,
) -> Result<String> {
    let bytes = safetensors::tensor::serialize(tensors.iter(), None).map_err(|e| {
        LearnError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("cannot serialize: {e}"),
        }
    })?;
    inhand_core::atomic_file::write(path, &bytes).map_err(|e| LearnError::io(path, e))?;
    Ok(sha256_hex(&bytes))
}

/// The SHA-256 of a file on disk.
fn file_checksum(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
    Ok(sha256_hex(&bytes))
}

/// Checks a weight file against the checksum `config.json` records for it. A checkpoint
/// without checksums is an error: the file cannot be verified.
pub fn verify_file(checkpoint: &Path, meta: &CheckpointMeta, file: &str) -> Result<()> {
    let path = checkpoint.join(file);
    let Some(expected) = meta.checksums.get(file) else {
        let reason = if meta.checksums.is_empty() {
            format!(
                "{META} records no `checksums`, so {file} cannot be verified (every checkpoint since the field was added has them; a removed field is refused, not trusted)"
            )
        } else {
            format!("{META} records checksums but none for {file}")
        };
        return Err(LearnError::Checkpoint { path, reason });
    };
    let actual = file_checksum(&path)?;
    if !actual.eq_ignore_ascii_case(expected) {
        return Err(LearnError::Checkpoint {
            path,
            reason: format!(
                "the file is corrupt or was altered: its SHA-256 is {actual}, {META} records {expected}"
            ),
        });
    }
    Ok(())
}

/// Rejects a network spec no checkpoint of ours can hold (sizes bounded before allocation).
fn check_net(meta: &CheckpointMeta) -> std::result::Result<(), String> {
    let net = &meta.net;
    if net.hidden.is_empty() || net.hidden.len() > MAX_LAYERS || net.post_gru.len() > MAX_LAYERS {
        return Err(format!(
            "network lists {} hidden and {} post-GRU layers (want 1..={MAX_LAYERS} and at most {MAX_LAYERS})",
            net.hidden.len(),
            net.post_gru.len()
        ));
    }
    let widths = net.hidden.iter().chain(&net.post_gru).chain([
        &net.gru_hidden,
        &net.input_dim,
        &net.action_dim,
    ]);
    if let Some(w) = widths.copied().find(|&w| w > MAX_LAYER_WIDTH) {
        return Err(format!(
            "network width {w} is larger than {MAX_LAYER_WIDTH}"
        ));
    }
    if net.hidden.contains(&0) || net.post_gru.contains(&0) {
        return Err("network has a layer of width 0".into());
    }
    Ok(())
}

/// A lower bound on the parameters of a network spec (the actor's weight matrices).
fn min_parameters(net: &NetSpec) -> u64 {
    let mut widths: Vec<u64> = std::iter::once(net.input_dim as u64)
        .chain(net.hidden.iter().map(|&w| w as u64))
        .collect();
    if net.kind == NetworkKind::Gru {
        let g = net.gru_hidden as u64;
        // Three gates over the input and the state.
        let last = *widths.last().unwrap_or(&0);
        widths.clear();
        widths.push(g);
        widths.extend(net.post_gru.iter().map(|&w| w as u64));
        return 3 * g * (last + g) + chain_products(&widths);
    }
    chain_products(&widths)
}

fn chain_products(widths: &[u64]) -> u64 {
    widths.windows(2).map(|w| w[0].saturating_mul(w[1])).sum()
}

/// The weights file of a checkpoint.
pub const MODEL: &str = "model.safetensors";
/// The run-state file of a checkpoint ([`RunState`] as gzip-compressed JSON), when the
/// environment can save one.
pub const RUN_STATE: &str = "run_state.json.gz";
const META: &str = "config.json";
const OPTIM: &str = "optimizer.safetensors";
const LATEST: &str = "latest";

/// What a resumed run needs, besides the weights, the optimizer and `config.json`, to continue
/// exactly as the run would have gone on (the [`RUN_STATE`] file, checksummed like the weights).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// The environment's `VecEnv::run_state`: simulators, episodes, random streams, buffers.
    pub env: serde_json::Value,
    /// The learner's acting state of the episodes in flight (recurrent state, previous
    /// actions); `null` before the first rollout.
    pub learner: serde_json::Value,
}

/// Writes a checkpoint `dir/update_NNNNNNNN` and points `dir/latest` at it.
pub fn save(
    dir: &Path,
    agent: &Agent,
    optim: &Adam,
    meta: &CheckpointMeta,
    run_state: Option<&RunState>,
) -> Result<PathBuf> {
    save_vars(dir, &agent.varmap, optim, meta, run_state)
}

/// [`save`] for any network's variables (the vision student has no [`Agent`]).
pub fn save_vars(
    dir: &Path,
    varmap: &candle_nn::VarMap,
    optim: &Adam,
    meta: &CheckpointMeta,
    run_state: Option<&RunState>,
) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
    let name = format!("update_{:08}", meta.counters.updates);
    let final_dir = dir.join(&name);
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    let weights: std::collections::HashMap<String, candle_core::Tensor> = {
        let data = varmap
            .data()
            .lock()
            .map_err(|_| LearnError::Config("the network's variables are poisoned".into()))?;
        data.iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
            .collect()
    };
    let mut meta = meta.clone();
    meta.checksums = BTreeMap::new();
    let model_sum = save_tensors(&tmp.join(MODEL), &weights)?;
    meta.checksums.insert(MODEL.to_string(), model_sum);
    let optim_sum = save_tensors(&tmp.join(OPTIM), &optim.state_tensors()?)?;
    meta.checksums.insert(OPTIM.to_string(), optim_sum);
    if let Some(state) = run_state {
        let path = tmp.join(RUN_STATE);
        let bytes = encode_run_state(state).map_err(|e| LearnError::io(&path, e))?;
        inhand_core::atomic_file::write(&path, &bytes).map_err(|e| LearnError::io(&path, e))?;
        meta.checksums
            .insert(RUN_STATE.to_string(), sha256_hex(&bytes));
    }
    let json =
        serde_json::to_string_pretty(&meta).map_err(|e| LearnError::Config(e.to_string()))?;
    inhand_core::atomic_file::write(&tmp.join(META), json.as_bytes())
        .map_err(|e| LearnError::io(tmp.join(META), e))?;
    if final_dir.exists() {
        // Same update saved twice (e.g. a resumed run): replace it, old copy removed last.
        let old = dir.join(format!(".{name}.old-{}", std::process::id()));
        std::fs::rename(&final_dir, &old).map_err(|e| LearnError::io(&final_dir, e))?;
        std::fs::rename(&tmp, &final_dir).map_err(|e| LearnError::io(&final_dir, e))?;
        std::fs::remove_dir_all(&old).map_err(|e| LearnError::io(&old, e))?;
    } else {
        std::fs::rename(&tmp, &final_dir).map_err(|e| LearnError::io(&final_dir, e))?;
    }
    inhand_core::atomic_file::write(&dir.join(LATEST), name.as_bytes())
        .map_err(|e| LearnError::io(dir.join(LATEST), e))?;
    if run_state.is_some() {
        prune_run_states(dir, &name);
    }
    Ok(final_dir)
}

/// Removes the run states of every checkpoint under `dir` but `keep` (the newest, which
/// `latest` names): a resume continues from the newest, and a run state (whole simulator
/// worlds) can outweigh the weights. Their weights stay; a resume from one of them restarts
/// its episodes from a derived seed. Failures are logged, not fatal: the new checkpoint is
/// complete.
fn prune_run_states(dir: &Path, keep: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name == keep || !name.starts_with("update_") {
            continue;
        }
        let path = entry.path().join(RUN_STATE);
        if path.is_file() {
            if let Err(e) = std::fs::remove_file(&path) {
                log::warn!("cannot remove the older run state {}: {e}", path.display());
            }
        }
    }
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

/// The run state a checkpoint holds, checked against its recorded checksum; `None` for
/// checkpoints saved without one (older versions, environments that cannot save theirs).
pub fn read_run_state(checkpoint: &Path, meta: &CheckpointMeta) -> Result<Option<RunState>> {
    let path = checkpoint.join(RUN_STATE);
    if !meta.checksums.contains_key(RUN_STATE) {
        return Ok(None);
    }
    if !path.exists() {
        log::warn!(
            "{} had a run state, removed when a newer checkpoint was saved",
            checkpoint.display()
        );
        return Ok(None);
    }
    verify_file(checkpoint, meta, RUN_STATE)?;
    let bytes = std::fs::read(&path).map_err(|e| LearnError::io(&path, e))?;
    let json = flate2::read::GzDecoder::new(bytes.as_slice());
    serde_json::from_reader(json)
        .map(Some)
        .map_err(|e| LearnError::Checkpoint {
            path,
            reason: e.to_string(),
        })
}

/// [`RunState`] as gzip-compressed JSON (level 1: the checkpoint is written in the training
/// loop, and higher levels gain little on packed simulator worlds).
fn encode_run_state(state: &RunState) -> std::io::Result<Vec<u8>> {
    use std::io::Write;
    let json = serde_json::to_vec(state)?;
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(&json)?;
    gz.finish()
}

/// Reads `config.json` of a checkpoint.
pub fn read_meta(checkpoint: &Path) -> Result<CheckpointMeta> {
    let path = checkpoint.join(META);
    let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
    let meta: CheckpointMeta = serde_json::from_str(&text).map_err(|e| LearnError::Checkpoint {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    check_net(&meta).map_err(|reason| LearnError::Checkpoint {
        path: path.clone(),
        reason,
    })?;
    // A damaged `config.json` must not make us allocate a network its weights cannot fill.
    if let Ok(model) = std::fs::metadata(checkpoint.join(MODEL)) {
        let needed = min_parameters(&meta.net).saturating_mul(4);
        if needed > model.len() {
            return Err(LearnError::Checkpoint {
                path,
                reason: format!(
                    "its network needs at least {needed} bytes of weights, {MODEL} has {}",
                    model.len()
                ),
            });
        }
    }
    meta.config.validate().map_err(|e| LearnError::Checkpoint {
        path,
        reason: e.to_string(),
    })?;
    Ok(meta)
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
    verify_file(checkpoint, &meta, MODEL)?;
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

/// Loads a checkpoint trained on a space whose rows are the first entries of `agent`'s rows
/// (the caller vouches for that: `full` into `full_goal_error`). The first layers get zero
/// weights for the new inputs and the observation normalizer takes `new_stats` (mean and
/// variance of each new input), so the widened agent acts exactly as the checkpoint's until
/// training puts weight on the new inputs. Every other tensor must match in shape.
pub fn load_weights_widened(
    checkpoint: &Path,
    agent: &mut Agent,
    new_stats: (&[f64], &[f64]),
) -> Result<CheckpointMeta> {
    let meta = read_meta(checkpoint)?;
    let (old_inputs, new_inputs) = (meta.net.input_dim, agent.net.spec.input_dim);
    let added = new_inputs.saturating_sub(old_inputs);
    // Inputs are the observation, then (optionally) the previous action: the new observation
    // entries go between them.
    let old_obs = agent.obs_dim.saturating_sub(added);
    let same_otherwise = NetSpec {
        input_dim: new_inputs,
        ..meta.net.clone()
    } == agent.net.spec;
    let mismatch = |why: &str| {
        LearnError::Mismatch(format!(
            "checkpoint {} ({:?} on `{}`) does not fit {:?} on `{}`, even widened: {why}",
            checkpoint.display(),
            meta.net,
            meta.space_name,
            agent.net.spec,
            agent.space_name
        ))
    };
    if added == 0 || !same_otherwise || agent.prev_action_input != meta.prev_action_input {
        return Err(mismatch("only the observation width may differ, growing"));
    }
    if new_stats.0.len() != added || new_stats.1.len() != added {
        return Err(mismatch("statistics for every new input are needed"));
    }
    let model = checkpoint.join(MODEL);
    verify_file(checkpoint, &meta, MODEL)?;
    let saved = candle_core::safetensors::load(&model, &agent.device).map_err(|e| {
        LearnError::Checkpoint {
            path: model.clone(),
            reason: e.to_string(),
        }
    })?;
    let vars = agent
        .varmap
        .data()
        .lock()
        .map_err(|_| mismatch("poisoned variables"))?;
    for (name, var) in vars.iter() {
        let tensor = saved
            .get(name)
            .ok_or_else(|| mismatch(&format!("`{name}` is not in the checkpoint")))?;
        // The trunks' first layers (`[input × width]`) read the observation.
        let tensor = if name.ends_with(".mlp.0.weight") && tensor.dims()[0] == old_inputs {
            let zeros = candle_core::Tensor::zeros(
                (added, tensor.dims()[1]),
                tensor.dtype(),
                tensor.device(),
            )?;
            let rest = old_inputs - old_obs;
            candle_core::Tensor::cat(
                &[
                    &tensor.narrow(0, 0, old_obs)?,
                    &zeros,
                    &tensor.narrow(0, old_obs, rest)?,
                ],
                0,
            )?
        } else {
            tensor.clone()
        };
        if tensor.dims() != var.dims() {
            return Err(mismatch(&format!(
                "`{name}` is {:?} in the checkpoint, {:?} here (widening needs an MLP first layer)",
                tensor.dims(),
                var.dims()
            )));
        }
        var.set(&tensor)?;
    }
    drop(vars);
    agent.obs_norm = match &meta.obs_norm {
        Some(norm) => {
            norm.check(old_obs)
                .map_err(|reason| LearnError::Checkpoint {
                    path: checkpoint.join(META),
                    reason,
                })?;
            let mut wide = norm.clone();
            wide.mean.extend_from_slice(new_stats.0);
            wide.var.extend_from_slice(new_stats.1);
            Some(wide)
        }
        None => None,
    };
    Ok(meta)
}

/// Rebuilds the agent of a checkpoint for an environment and loads its weights.
pub fn load_agent(
    checkpoint: &Path,
    spec: &EnvSpec,
    device: &Device,
) -> Result<(Agent, CheckpointMeta)> {
    let meta = read_meta(checkpoint)?;
    if meta.vision.is_some() {
        return Err(LearnError::Mismatch(format!(
            "{} is a vision student: it reads the `{}` space's clouds (see vision_student::VisionStudent::load)",
            checkpoint.display(),
            meta.space_name
        )));
    }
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
    verify_file(checkpoint, &read_meta(checkpoint)?, OPTIM)?;
    let tensors = candle_core::safetensors::load(&path, &Device::Cpu).map_err(|e| {
        LearnError::Checkpoint {
            path: path.clone(),
            reason: e.to_string(),
        }
    })?;
    optim.load_state_tensors(&tensors, steps)
}
