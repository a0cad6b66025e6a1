//! Building the environment behind a Python `HandEnv` or rollout: the same task, backend,
//! preset and overrides the CLI would build, checked before anything is allocated.

use std::str::FromStr;

use anyhow::{bail, Context};
use inhand::envs::{make_hand_env_threads, preset_task_config, Preset};
use inhand::tasks::points_env::PointsEnv;
use inhand_core::env::VecEnv;
use inhand_tasks::pendulum::PendulumVecEnv;
use inhand_tasks::{HandVecEnv, POINTS_SPACE};

/// Most instances one environment may hold (the CLI's bound).
pub(crate) const MAX_NUM_ENVS: usize = 65_536;

/// What a Python caller asks for; checked by [`build`].
pub(crate) struct EnvArgs<'a> {
    pub task: &'a str,
    pub backend: &'a str,
    pub num_envs: usize,
    pub seed: u64,
    /// A JSON object of task-configuration keys (dotted keys or nested tables) applied over the
    /// preset, as `inhand train --set task.KEY=VALUE` does.
    pub config_json: &'a str,
    /// `None`: the environment's first space.
    pub observation_space: Option<&'a str>,
    pub num_threads: Option<usize>,
    pub preset: &'a str,
}

/// The environment behind a [`HandEnv`].
pub(crate) enum Inner {
    Hand(Box<HandVecEnv>),
    /// A hand task with its cameras: the `points` space.
    Points(Box<PointsEnv>),
    Plain(Box<dyn VecEnv>),
}

impl Inner {
    pub(crate) fn env(&self) -> &dyn VecEnv {
        match self {
            Inner::Hand(e) => e.as_ref(),
            Inner::Points(e) => e.as_ref(),
            Inner::Plain(e) => e.as_ref(),
        }
    }

    pub(crate) fn env_mut(&mut self) -> &mut dyn VecEnv {
        match self {
            Inner::Hand(e) => e.as_mut(),
            Inner::Points(e) => e.as_mut(),
            Inner::Plain(e) => e.as_mut(),
        }
    }

    /// The hand task's environment, with or without cameras; `None` for the pendulum.
    pub(crate) fn hand(&self) -> Option<&HandVecEnv> {
        match self {
            Inner::Hand(e) => Some(e),
            Inner::Points(e) => Some(e.inner()),
            Inner::Plain(_) => None,
        }
    }
}

/// A built environment and what the Python side needs to know about it.
pub(crate) struct Built {
    pub inner: Inner,
    pub space: usize,
    /// The resolved task configuration (`null` for the pendulum).
    pub config: serde_json::Value,
    pub object_labels: Vec<String>,
    /// Object index of every instance.
    pub object_ids: Vec<i64>,
    /// `Some(true)` for reorientation tasks, `Some(false)` for lifting, `None` without task
    /// error measure (pendulum).
    pub reorientation: Option<bool>,
}

/// Parses the configuration object the Python side sent.
fn config_table(config_json: &str) -> anyhow::Result<Option<serde_json::Value>> {
    let value: serde_json::Value =
        serde_json::from_str(config_json).context("task configuration is not valid JSON")?;
    match value {
        serde_json::Value::Object(ref map) if map.is_empty() => Ok(None),
        serde_json::Value::Object(_) => Ok(Some(value)),
        other => bail!("task configuration must be a dict of keys, got {other}"),
    }
}

/// Builds the environment the CLI would build for the same task, backend, preset and
/// overrides, on `num_threads` threads (default: every core), reset with `seed`.
pub(crate) fn build(args: &EnvArgs<'_>) -> anyhow::Result<Built> {
    if args.num_envs == 0 || args.num_envs > MAX_NUM_ENVS {
        bail!(
            "num_envs = {} must lie in [1, {MAX_NUM_ENVS}]",
            args.num_envs
        );
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = args.num_threads.unwrap_or(cores);
    if threads == 0 || threads > 4 * cores {
        bail!(
            "num_threads = {threads} must lie in [1, {}] (4 × the {cores} cores)",
            4 * cores
        );
    }
    let preset = Preset::from_str(args.preset)?;
    // An unknown backend is an error for every task, also the pendulum (which ignores it).
    inhand::backends::factory(args.backend)?;
    let table = config_table(args.config_json)?;
    let (inner, config) = if args.task == "pendulum" {
        if table.is_some() {
            bail!(
                "task `pendulum` takes no task configuration (got {})",
                args.config_json
            );
        }
        let env = PendulumVecEnv::new(args.num_envs, args.seed)?;
        (Inner::Plain(Box::new(env)), serde_json::Value::Null)
    } else {
        let base = preset_task_config(args.task, preset)?;
        let config = base
            .with_overrides::<&str>(table.as_ref(), &[])
            .with_context(|| format!("task configuration {}", args.config_json))?;
        if args.observation_space == Some(POINTS_SPACE) {
            let env = inhand::envs::make_points_env(
                args.task,
                args.backend,
                args.num_envs,
                args.seed,
                config,
                threads,
            )?;
            let json = serde_json::to_value(env.inner().config())?;
            (Inner::Points(Box::new(env)), json)
        } else {
            let env = make_hand_env_threads(
                args.task,
                args.backend,
                args.num_envs,
                args.seed,
                config,
                threads,
            )?;
            let json = serde_json::to_value(env.config())?;
            (Inner::Hand(Box::new(env)), json)
        }
    };
    let space = match args.observation_space {
        Some(name) => inner.env().spec().space(name)?,
        None => 0,
    };
    let (object_labels, object_ids, reorientation) = match inner.hand() {
        Some(env) => (
            (0..env.num_objects())
                .map(|o| env.object_label(o).to_string())
                .collect(),
            (0..args.num_envs)
                .map(|i| env.object_of(i) as i64)
                .collect(),
            Some(env.config().kind.is_reorientation()),
        ),
        None => (Vec::new(), vec![0; args.num_envs], None),
    };
    Ok(Built {
        inner,
        space,
        config,
        object_labels,
        object_ids,
        reorientation,
    })
}
