//! The flat layout of the learner settings (every key at the top, `student_*` prefixes) that
//! checkpoints and config files had before the settings were nested, and its way into the
//! nested one.
//!
//! A checkpoint's `config.json` in the flat layout still loads: [`migrate_flat_keys`] moves each
//! key to its place. A flat key typed by a user (`--set`, a config file) is an error that names
//! its new place ([`moved_key`]): silently accepting both spellings would leave two ways to say
//! one thing.

use serde::{Deserialize, Deserializer};
use serde_json::{Map, Value};

use super::Config;

/// Each key of the flat layout and its dotted place in the nested one.
pub const MOVED_KEYS: &[(&str, &str)] = &[
    ("network", "network.kind"),
    ("hidden", "network.hidden"),
    ("gru_hidden", "network.gru_hidden"),
    ("post_gru", "network.post_gru"),
    ("prev_action_input", "network.prev_action_input"),
    ("init_log_std", "network.init_log_std"),
    ("normalize_observations", "network.normalize_observations"),
    ("observation_clip", "network.observation_clip"),
    ("rollout_steps", "update.rollout_steps"),
    ("epochs", "update.epochs"),
    ("minibatches", "update.minibatches"),
    ("max_grad_norm", "update.max_grad_norm"),
    ("adam_beta1", "update.adam_beta1"),
    ("adam_beta2", "update.adam_beta2"),
    ("adam_eps", "update.adam_eps"),
    ("actor_lr", "ppo.actor_lr"),
    ("critic_lr", "ppo.critic_lr"),
    ("anneal_lr", "ppo.anneal_lr"),
    ("kl_target", "ppo.kl_target"),
    ("adaptive_lr_bounds", "ppo.adaptive_lr_bounds"),
    ("clip", "ppo.clip"),
    ("gae_lambda", "ppo.gae_lambda"),
    ("gamma", "ppo.gamma"),
    ("value_coef", "ppo.value_coef"),
    ("entropy_coef", "ppo.entropy_coef"),
    ("normalize_advantages", "ppo.normalize_advantages"),
    ("reward_scale", "ppo.reward_scale"),
    ("normalize_values", "ppo.normalize_values"),
    ("min_log_std", "ppo.min_log_std"),
    ("max_log_std", "ppo.max_log_std"),
    ("student_space", "student.space"),
    ("student_network", "student.network"),
    ("student_lr", "student.lr"),
    ("student_state_dependent_std", "student.state_dependent_std"),
    ("student_deterministic", "student.deterministic"),
    ("student_aux_coef", "student.aux_coef"),
    ("student_replay_rollouts", "student.replay_rollouts"),
    ("student_vision", "vision"),
];

/// The nested place of a flat `key` (dotted, as `--set` takes it) holding `value`, or `None`
/// when the key is not a flat one. `network` is flat only with a value that is not a table
/// (`network = "gru"`); `student_vision.stage_channels` moves to `vision.stage_channels`.
pub fn moved_key(key: &str, value: &Value) -> Option<String> {
    let (head, rest) = match key.split_once('.') {
        Some((head, rest)) => (head, Some(rest)),
        None => (key, None),
    };
    if head == "network" && (rest.is_some() || value.is_object()) {
        return None;
    }
    let (_, new) = MOVED_KEYS.iter().find(|(old, _)| *old == head)?;
    Some(match rest {
        Some(rest) => format!("{new}.{rest}"),
        None => (*new).to_string(),
    })
}

/// The error of a flat key given by a user: it names the key's new place.
pub(crate) fn moved_key_message(key: &str, new: &str) -> String {
    format!(
        "`{key}` is now `{new}`: the learner settings are nested by concern (network, update, \
         ppo, student, vision), so write `--set {new}=…` or put it in the config file's `[{}]` \
         table",
        new.split('.').next().unwrap_or(new)
    )
}

/// Moves every flat key of a config tree (a checkpoint's `config`) to its nested place;
/// returns the flat keys it moved. A key present in both layouts is an error.
pub fn migrate_flat_keys(value: &mut Value) -> Result<Vec<&'static str>, String> {
    let Some(map) = value.as_object_mut() else {
        return Ok(Vec::new());
    };
    let mut moved = Vec::new();
    for &(old, new) in MOVED_KEYS {
        let Some(v) = map.get(old) else { continue };
        if old == "network" && v.is_object() {
            continue;
        }
        let v = map.remove(old).unwrap_or(Value::Null);
        insert_path(map, new, v).map_err(|()| {
            format!("the flat key `{old}` and its nested place `{new}` are both set")
        })?;
        moved.push(old);
    }
    Ok(moved)
}

/// Sets `map[a][b]… = value` for the dotted `path`; `Err` when the place is already taken.
fn insert_path(map: &mut Map<String, Value>, path: &str, value: Value) -> Result<(), ()> {
    match path.split_once('.') {
        None => match map.get(path) {
            Some(_) => Err(()),
            None => {
                map.insert(path.to_string(), value);
                Ok(())
            }
        },
        Some((head, rest)) => {
            let child = map
                .entry(head.to_string())
                .or_insert_with(|| Value::Object(Map::new()));
            match child.as_object_mut() {
                Some(child) => insert_path(child, rest, value),
                None => Err(()),
            }
        }
    }
}

/// Deserializes a [`Config`] in either layout (for the `config` of a checkpoint).
pub fn deserialize_migrating<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Config, D::Error> {
    let mut value = Value::deserialize(deserializer)?;
    let moved = migrate_flat_keys(&mut value).map_err(serde::de::Error::custom)?;
    if !moved.is_empty() {
        log::debug!(
            "config in the flat layout: moved {} keys to their nested places",
            moved.len()
        );
    }
    serde_json::from_value(value).map_err(serde::de::Error::custom)
}
