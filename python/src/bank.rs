//! `inhand._native.seed_state_bank`: the in-air task's state bank from scripted grasps, as
//! `inhand bank seed` writes it (`inhand_tasks::grasp::seed_bank_scripted`).

use std::path::PathBuf;

use inhand_tasks::grasp::{seed_bank_scripted, ScriptedGraspConfig};
use pyo3::prelude::*;

use crate::{guard, value_error};

/// Most states per object a call may ask for (the paper keeps about 250).
const MAX_STATES_PER_OBJECT: usize = 100_000;

/// Seeds a state bank for `down-air@OBJECTS` with `states_per_object` scripted grasps per
/// object on `backend` and writes it (atomically) to `path`; returns the number of states.
/// `gymnasium.make("inhand/DownAir-v0", config={"state_bank.path": path})` then resets from
/// it.
#[pyfunction]
#[pyo3(signature = (path, objects = "cube", backend = "rapier", states_per_object = 4, seed = 0, num_threads = 1))]
pub fn seed_state_bank(
    py: Python<'_>,
    path: PathBuf,
    objects: &str,
    backend: &str,
    states_per_object: usize,
    seed: u64,
    num_threads: usize,
) -> PyResult<usize> {
    guard("seed_state_bank", || {
        if states_per_object == 0 || states_per_object > MAX_STATES_PER_OBJECT {
            return Err(value_error(anyhow::anyhow!(
                "states_per_object = {states_per_object} must lie in [1, {MAX_STATES_PER_OBJECT}]"
            )));
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if num_threads == 0 || num_threads > 4 * cores {
            return Err(value_error(anyhow::anyhow!(
                "num_threads = {num_threads} must lie in [1, {}]",
                4 * cores
            )));
        }
        py.detach(|| -> anyhow::Result<usize> {
            let (_, source, _) = inhand::envs::parse_hand_task(&format!("down-air@{objects}"))?;
            let specs = source.specs()?;
            let factory = inhand::backends::factory(backend)?;
            let config = ScriptedGraspConfig {
                states_per_object,
                seed,
                ..ScriptedGraspConfig::default()
            };
            let (bank, _) = seed_bank_scripted(factory, &specs, &config, num_threads)?;
            bank.save(&path)?;
            Ok(bank.total_states())
        })
        .map_err(value_error)
    })
}
