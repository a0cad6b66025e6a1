//! Builds the batched environment of a task by name for the CLI. Hand tasks are built by the
//! library's [`inhand::envs`] (shared with the Python package); `pendulum` (classic control,
//! no physics engine) is added here.

use anyhow::bail;
use inhand::core::env::VecEnv;
use inhand_tasks::TaskConfig;

pub use inhand::envs::{hand_task_kind, make_hand_env, preset_task_config, Preset};

/// The batched environment of `task` on `backend` (ignored by tasks without physics engine);
/// hand tasks need their configuration.
pub fn make_env(
    task: &str,
    backend: &str,
    num_envs: usize,
    seed: u64,
    task_config: Option<&TaskConfig>,
) -> anyhow::Result<Box<dyn VecEnv>> {
    match task_config {
        None if task == "pendulum" => {
            let _ = backend; // classic control: no physics engine
            Ok(Box::new(inhand_tasks::pendulum::PendulumVecEnv::new(
                num_envs, seed,
            )?))
        }
        None => bail!("task `{task}` needs a task configuration"),
        Some(config) => Ok(Box::new(make_hand_env(
            task,
            backend,
            num_envs,
            seed,
            config.clone(),
        )?)),
    }
}
