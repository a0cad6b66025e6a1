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
            // Classic control: no physics engine, but a name that is no backend is an error.
            inhand::backends::check_known(backend)?;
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

/// A checkpoint trained on one hand task (`up`, `lift`, …) used on another is an error: its
/// observations mean other things there. `what` says how it is used (`evaluate it`, `start
/// from it`). Checkpoints without a task kind (Pendulum, older ones) pass.
pub fn check_same_task_kind(
    ckpt: &std::path::Path,
    saved_task_config: &serde_json::Value,
    task: &str,
    what: &str,
) -> anyhow::Result<()> {
    let saved_kind = saved_task_config.get("kind").and_then(|k| k.as_str());
    if let (Some(saved_kind), Some(kind)) = (saved_kind, hand_task_kind(task)?) {
        if saved_kind != kind.name() {
            bail!(
                "{} was trained on the `{saved_kind}` task; `--task {task}` is another task (its observations mean other things): {what} on a `{saved_kind}@…` task",
                ckpt.display()
            );
        }
    }
    Ok(())
}
