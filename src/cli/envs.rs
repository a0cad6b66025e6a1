//! Builds the batched environment of a task by name. The only place the CLI maps task names to
//! environments; `backend` picks the physics engine for tasks that simulate one.
//!
//! Task names: `pendulum`, or a hand task `up | down-table | down-air | lift`, optionally with
//! an object set: `TASK@cube`, `TASK@egad:N`, `TASK@daily:N` (N objects, generated once and
//! cached under `.inhand-cache/objects`). A bare hand task uses `egad:8`. `down-air` reads its
//! state bank from `.inhand-cache/banks/<set>.bank` (write one with `inhand bank seed`).

use std::path::PathBuf;
use std::str::FromStr;

use anyhow::{bail, Context};
use inhand::core::env::VecEnv;
use inhand_tasks::{HandVecEnv, TaskConfig, TaskKind};

use super::tasks::{ObjectChoice, ObjectsArg};

/// Task names `make_env` knows.
pub const TASKS: &[&str] = &["pendulum", "up", "down-table", "down-air", "lift"];

/// Object set used by a hand task given without `@SET`.
pub const DEFAULT_OBJECTS: &str = "egad:8";

/// Splits `TASK[@SET[:COUNT]]` and builds the object choice.
fn parse_hand_task(task: &str) -> anyhow::Result<(TaskKind, ObjectChoice, String)> {
    let (name, set) = task.split_once('@').unwrap_or((task, DEFAULT_OBJECTS));
    let kind = TaskKind::from_str(name)?;
    let (set_name, count) = match set.split_once(':') {
        Some((s, n)) => (
            s,
            n.parse::<usize>()
                .with_context(|| format!("object count `{n}` in task `{task}` is not a number"))?,
        ),
        None => (set, 4),
    };
    let objects = match set_name {
        "cube" => ObjectsArg::Cube,
        "egad" => ObjectsArg::Egad,
        "daily" => ObjectsArg::Daily,
        other => {
            bail!("unknown object set `{other}` in task `{task}`; known: cube, egad:N, daily:N")
        }
    };
    let choice = ObjectChoice {
        objects,
        count,
        object_seed: 0,
        cache: PathBuf::from(".inhand-cache/objects"),
    };
    Ok((kind, choice, set.replace(':', "-")))
}

/// The batched environment of `task` on `backend` (ignored by tasks without physics engine).
pub fn make_env(
    task: &str,
    backend: &str,
    num_envs: usize,
    seed: u64,
) -> anyhow::Result<Box<dyn VecEnv>> {
    if task == "pendulum" {
        let _ = backend; // classic control: no physics engine
        return Ok(Box::new(inhand_tasks::pendulum::PendulumVecEnv::new(
            num_envs, seed,
        )?));
    }
    Ok(Box::new(make_hand_env(
        task,
        backend,
        num_envs,
        seed,
        |_| {},
    )?))
}

/// The hand environment of `task` (not `pendulum`) on `backend`; `adjust` may change the task
/// configuration before the environment is built (e.g. the success threshold for evaluation).
pub fn make_hand_env(
    task: &str,
    backend: &str,
    num_envs: usize,
    seed: u64,
    adjust: impl FnOnce(&mut TaskConfig),
) -> anyhow::Result<HandVecEnv> {
    let (kind, objects, set_label) = parse_hand_task(task).with_context(|| {
        format!("task `{task}`; known tasks: {TASKS:?} (optionally TASK@SET:N)")
    })?;
    let factory = inhand::backends::factory(backend)?;
    let specs = objects.specs()?;
    let mut config = TaskConfig::new(kind);
    if kind == TaskKind::DownAir {
        config.state_bank.path = Some(PathBuf::from(format!(
            ".inhand-cache/banks/{set_label}.bank"
        )));
    }
    adjust(&mut config);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut env =
        HandVecEnv::new(config, factory, specs, num_envs, threads).with_context(|| {
            format!(
                "building {num_envs} `{}` environments on {backend}",
                kind.name()
            )
        })?;
    env.reset(seed)?;
    Ok(env)
}
