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
use inhand::assets::objects::set::{human_bytes, PAPER_VARIANTS};
use inhand::assets::objects::SetKind;
use inhand::core::env::VecEnv;
use inhand_tasks::{HandVecEnv, TaskConfig, TaskKind};

use super::tasks::{ObjectChoice, ObjectsArg};

/// Task names `make_env` knows.
pub const TASKS: &[&str] = &["pendulum", "up", "down-table", "down-air", "lift"];

/// Object set used by a hand task given without `@SET`.
pub const DEFAULT_OBJECTS: &str = "egad:8";

/// Splits `TASK[@SET[:COUNT]]` and builds the object choice.
///
/// `cube` takes no count. `egad:N` and `daily:N` need `1 <= N <=` the paper's set size
/// ([`SetKind::paper_count`]: 11410 EGAD objects, 2282 shapes x 5 variants; 390 daily objects,
/// 78 x 5): a set is generated and cached on first use (EGAD about 27 kB, daily about 170 kB of
/// cache per object, [`SetKind::fast_cache_bytes_per_object`]), so a larger N is refused with
/// the disk it would need rather than filling the disk.
fn parse_hand_task(task: &str) -> anyhow::Result<(TaskKind, ObjectChoice, String)> {
    let (name, set) = task.split_once('@').unwrap_or((task, DEFAULT_OBJECTS));
    let kind = TaskKind::from_str(name)?;
    let (set_name, count) =
        match set.split_once(':') {
            Some((s, n)) => (
                s,
                Some(n.parse::<usize>().with_context(|| {
                    format!("object count `{n}` in task `{task}` is not a number")
                })?),
            ),
            None => (set, None),
        };
    let (objects, set_kind) = match set_name {
        "cube" => (ObjectsArg::Cube, None),
        "egad" => (ObjectsArg::Egad, Some(SetKind::Egad)),
        "daily" => (ObjectsArg::Daily, Some(SetKind::Daily)),
        other => {
            bail!("unknown object set `{other}` in task `{task}`; known: cube, egad:N, daily:N")
        }
    };
    let count = match (set_kind, count) {
        (None, Some(_)) => bail!(
            "object set `cube` takes no count (got `{set}` in task `{task}`); write `{name}@cube`"
        ),
        (_, None) => 4,
        (Some(_), Some(0)) => bail!("object count in task `{task}` must be at least 1"),
        (Some(k), Some(n)) => {
            let max = k.paper_count();
            if n > max {
                let per = k.fast_cache_bytes_per_object();
                bail!(
                    "`{set}` in task `{task}` asks for {n} objects ({} shapes), which would write \
                     about {} of cache under .inhand-cache/objects (about {} per object); a task \
                     takes at most {max} `{set_name}` objects, the paper's set ({} shapes x {} \
                     variants, about {}): use `{name}@{set_name}:{max}` or fewer",
                    n.div_ceil(PAPER_VARIANTS),
                    human_bytes(per.saturating_mul(n as u64)),
                    human_bytes(per),
                    max / PAPER_VARIANTS,
                    PAPER_VARIANTS,
                    human_bytes(per * max as u64)
                );
            }
            n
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

/// The hand-task kind of a task name (`None` for `pendulum`).
pub fn hand_task_kind(task: &str) -> anyhow::Result<Option<TaskKind>> {
    if task == "pendulum" {
        return Ok(None);
    }
    let (kind, _, _) = parse_hand_task(task).with_context(|| {
        format!("task `{task}`; known tasks: {TASKS:?} (optionally TASK@SET:N)")
    })?;
    Ok(Some(kind))
}

/// The task configuration a hand task starts from: the preset's, with the state bank of the
/// object set for `down-air` (`.inhand-cache/banks/<set>.bank`).
pub fn preset_task_config(task: &str, preset: Preset) -> anyhow::Result<TaskConfig> {
    let (kind, _, set_label) = parse_hand_task(task).with_context(|| {
        format!("task `{task}`; known tasks: {TASKS:?} (optionally TASK@SET:N)")
    })?;
    let mut config = match preset {
        Preset::Paper => TaskConfig::paper(kind),
        Preset::Default => TaskConfig::recommended(kind),
    };
    if kind == TaskKind::DownAir {
        config.state_bank.path = Some(PathBuf::from(format!(
            ".inhand-cache/banks/{set_label}.bank"
        )));
    }
    Ok(config)
}

/// Named starting points for the task and learner settings (`--preset`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// The paper's tables exactly (PPO hyperparameters, rewards, uniform goals, no curriculum).
    Paper,
    /// The recipe that learns on a small CPU budget (README, "Training recipe").
    Default,
}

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

/// The hand environment of `task` (not `pendulum`) on `backend` with a task configuration of
/// the same kind.
pub fn make_hand_env(
    task: &str,
    backend: &str,
    num_envs: usize,
    seed: u64,
    config: TaskConfig,
) -> anyhow::Result<HandVecEnv> {
    let (kind, objects, _) = parse_hand_task(task).with_context(|| {
        format!("task `{task}`; known tasks: {TASKS:?} (optionally TASK@SET:N)")
    })?;
    if config.kind != kind {
        bail!(
            "the task configuration is for `{}` but the task is `{task}`",
            config.kind
        );
    }
    let factory = inhand::backends::factory(backend)?;
    let specs = objects.specs()?;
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
