//! Builds the batched environment of a task by name. The only place the CLI maps task names to
//! environments; `backend` picks the physics engine for tasks that simulate one.

use anyhow::bail;
use inhand::core::env::VecEnv;

/// Task names `make_env` knows.
pub const TASKS: &[&str] = &["pendulum"];

/// The batched environment of `task` on `backend` (ignored by tasks without physics engine).
pub fn make_env(task: &str, backend: &str, num_envs: usize, seed: u64) -> anyhow::Result<Box<dyn VecEnv>> {
    match task {
        "pendulum" => {
            let _ = backend; // classic control: no physics engine
            Ok(Box::new(inhand_tasks::pendulum::PendulumVecEnv::new(num_envs, seed)?))
        }
        other => bail!("unknown task `{other}`; known tasks: {TASKS:?}"),
    }
}
