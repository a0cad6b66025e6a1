//! Builds the batched environment of a hand task by name: the one place that maps task names
//! (`up@cube`, `down-table@egad:8`, …) to object sets, task presets and environments. The CLI
//! (`src/cli/envs.rs`) and the Python package (`python/`) both go through here.
//!
//! Task names: a hand task `up | down-table | down-air | lift`, optionally with an object set:
//! `TASK@cube`, `TASK@egad:N`, `TASK@daily:N` (N objects, generated once and cached under
//! `.inhand-cache/objects`), and `TASK@egad:N#I` for object I (0-based) of that set alone (the
//! paper trains one vision policy per object). A bare hand task uses `egad:8`. `down-air` reads
//! its state bank from `.inhand-cache/banks/<set>.bank` (write one with `inhand bank seed`). `pendulum` (classic
//! control, no physics engine) is built by the CLI's `make_env`.

use std::path::PathBuf;
use std::str::FromStr;

use anyhow::{bail, Context};
use inhand_assets::objects::set::{human_bytes, PAPER_VARIANTS};
use inhand_assets::objects::{ObjectSet, SetConfig, SetKind};
use inhand_assets::scenes::ObjectSpec;
use inhand_core::env::VecEnv;
use inhand_core::math::Pose;
use inhand_tasks::points_env::PointsEnv;
use inhand_tasks::{HandVecEnv, TaskConfig, TaskKind};

/// Task names `make_env` knows.
pub const TASKS: &[&str] = &["pendulum", "up", "down-table", "down-air", "lift"];

/// Object set used by a hand task given without `@SET`.
pub const DEFAULT_OBJECTS: &str = "egad:8";

/// Where a hand task's objects come from.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSource {
    /// `None`: one 5 cm, 0.1 kg cube (the paper's block); otherwise a generated set.
    pub set: Option<SetKind>,
    /// Number of objects of a generated set.
    pub count: usize,
    /// Only this object (0-based index into the set), if set.
    pub pick: Option<usize>,
    /// Seed of a generated set.
    pub object_seed: u64,
    /// Cache directory of generated sets.
    pub cache: PathBuf,
}

impl ObjectSource {
    /// The object specs, each named after its object (the env's per-object label).
    pub fn specs(&self) -> anyhow::Result<Vec<ObjectSpec>> {
        let Some(kind) = self.set else {
            let mut cube = ObjectSpec::cube(0.05, 0.1, Pose::IDENTITY);
            cube.name = "cube".into();
            return Ok(vec![cube]);
        };
        let set = self.generate(kind)?;
        Ok(self
            .picked(&set.objects)?
            .iter()
            .map(|o| {
                let mut spec = o.to_object_spec(Pose::IDENTITY);
                spec.name = o.name.clone();
                spec
            })
            .collect())
    }

    /// The visual triangle mesh of each object (object frame, m), in the order of
    /// [`ObjectSource::specs`]: what cameras should see instead of the collision hulls.
    pub fn visual_meshes(&self) -> anyhow::Result<Vec<inhand_core::geometry::TriMesh>> {
        let Some(kind) = self.set else {
            return Ok(vec![inhand_core::geometry::TriMesh::cuboid(
                inhand_core::glam::DVec3::splat(0.025),
            )]);
        };
        let set = self.generate(kind)?;
        Ok(self
            .picked(&set.objects)?
            .iter()
            .map(|o| o.mesh())
            .collect())
    }

    fn generate(&self, kind: SetKind) -> anyhow::Result<ObjectSet> {
        let config = SetConfig::fast(kind, self.count, self.object_seed);
        ObjectSet::generate_with(&config, Some(self.cache.as_path()))
            .context("building the object set")
    }

    /// The picked object alone, or all of them.
    fn picked<'a, T>(&self, objects: &'a [T]) -> anyhow::Result<&'a [T]> {
        match self.pick {
            None => Ok(objects),
            Some(i) => objects.get(i..=i).with_context(|| {
                format!(
                    "object index {i} is outside the set's {} objects",
                    objects.len()
                )
            }),
        }
    }
}

/// Splits `TASK[@SET[:COUNT[:SEED]]][#INDEX]` into the task kind, its objects and the set's file
/// label (`egad-8`, `egad-8-1` for `egad:8#1`, `egad-8-s1` for `egad:8:1`).
///
/// `SEED` (default 0) picks the generation stream of a procedural set: `egad:40:1` is 40
/// objects whose shapes were drawn from another stream than `egad:40`'s, a held-out set for a
/// policy trained on `egad:N` (the shapes are continuous random draws: two streams share none).
///
/// `cube` takes no count. `egad:N` and `daily:N` need `1 <= N <=` the paper's set size
/// ([`SetKind::paper_count`]: 11410 EGAD objects, 2282 shapes x 5 variants; 390 daily objects,
/// 78 x 5): a set is generated and cached on first use (EGAD about 27 kB, daily about 170 kB of
/// cache per object, [`SetKind::fast_cache_bytes_per_object`]), so a larger N is refused with
/// the disk it would need rather than filling the disk.
pub fn parse_hand_task(task: &str) -> anyhow::Result<(TaskKind, ObjectSource, String)> {
    let (name, set) = task.split_once('@').unwrap_or((task, DEFAULT_OBJECTS));
    let kind = TaskKind::from_str(name)?;
    let (set, pick) = match set.split_once('#') {
        Some((s, i)) => (
            s,
            Some(i.parse::<usize>().with_context(|| {
                format!(
                    "object index `{i}` in task `{task}` is not a number (write `{name}@{s}#0`)"
                )
            })?),
        ),
        None => (set, None),
    };
    let (set_name, count, object_seed) = match set.split_once(':') {
        Some((s, rest)) => {
            let (n, seed) = match rest.split_once(':') {
                Some((n, seed)) => (
                    n,
                    seed.parse::<u64>().with_context(|| {
                        format!(
                            "object seed `{seed}` in task `{task}` is not a number (write `{name}@{s}:{n}:1`)"
                        )
                    })?,
                ),
                None => (rest, 0),
            };
            let count = n
                .parse::<usize>()
                .with_context(|| format!("object count `{n}` in task `{task}` is not a number"))?;
            (s, Some(count), seed)
        }
        None => (set, None, 0),
    };
    let set_kind = match set_name {
        "cube" => None,
        "egad" => Some(SetKind::Egad),
        "daily" => Some(SetKind::Daily),
        other => {
            bail!("unknown object set `{other}` in task `{task}`; known: cube, egad:N[:SEED], daily:N[:SEED]")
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
    let label = match pick {
        Some(i) if set_kind.is_none() => {
            bail!("object set `cube` has one object; drop `#{i}` from task `{task}`")
        }
        Some(i) if i >= count => bail!(
            "object index {i} in task `{task}` is outside its {count} objects (0..={})",
            count - 1
        ),
        Some(i) => format!("{}-{i}", set_label(set, object_seed)),
        None => set_label(set, object_seed),
    };
    let source = ObjectSource {
        set: set_kind,
        count,
        pick,
        object_seed,
        cache: PathBuf::from(".inhand-cache/objects"),
    };
    Ok((kind, source, label))
}

/// The file label of an object set as written in a task (`egad:8` → `egad-8`), the seed of a
/// seeded set as `-sS` (`egad:8:1` → `egad-8-s1`, apart from `egad:8#1` → `egad-8-1`).
fn set_label(set: &str, object_seed: u64) -> String {
    match set.rsplit_once(':') {
        Some((rest, _)) if object_seed != 0 => format!("{}-s{object_seed}", rest.replace(':', "-")),
        _ => set.replace(':', "-"),
    }
}

/// [`parse_hand_task`] with the list of known tasks in the error.
fn parse_named(task: &str) -> anyhow::Result<(TaskKind, ObjectSource, String)> {
    parse_hand_task(task)
        .with_context(|| format!("task `{task}`; known tasks: {TASKS:?} (optionally TASK@SET:N)"))
}

/// The hand-task kind of a task name (`None` for `pendulum`).
pub fn hand_task_kind(task: &str) -> anyhow::Result<Option<TaskKind>> {
    if task == "pendulum" {
        return Ok(None);
    }
    let (kind, _, _) = parse_named(task)?;
    Ok(Some(kind))
}

/// Named starting points for the task and learner settings (`--preset`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// The paper's tables exactly (PPO hyperparameters, rewards, uniform goals, no curriculum).
    Paper,
    /// The recipe that learns on a small CPU budget (docs/training.md, "The PPO recipe").
    Default,
}

impl FromStr for Preset {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> anyhow::Result<Self> {
        match s {
            "paper" => Ok(Preset::Paper),
            "default" => Ok(Preset::Default),
            other => bail!("unknown preset `{other}`; known presets: default, paper"),
        }
    }
}

/// The task configuration a hand task starts from: the preset's, with the state bank of the
/// object set for `down-air` (`.inhand-cache/banks/<set>.bank`).
pub fn preset_task_config(task: &str, preset: Preset) -> anyhow::Result<TaskConfig> {
    let (kind, _, set_label) = parse_named(task)?;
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

/// The hand environment of `task` (not `pendulum`) on `backend` with a task configuration of
/// the same kind, stepped on as many threads as the machine has cores, reset with `seed`.
pub fn make_hand_env(
    task: &str,
    backend: &str,
    num_envs: usize,
    seed: u64,
    config: TaskConfig,
) -> anyhow::Result<HandVecEnv> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    make_hand_env_threads(task, backend, num_envs, seed, config, threads)
}

/// [`make_hand_env`] on `threads` worker threads.
pub fn make_hand_env_threads(
    task: &str,
    backend: &str,
    num_envs: usize,
    seed: u64,
    config: TaskConfig,
    threads: usize,
) -> anyhow::Result<HandVecEnv> {
    let (kind, objects, _) = parse_named(task)?;
    if config.kind != kind {
        bail!(
            "the task configuration is for `{}` but the task is `{task}`",
            config.kind
        );
    }
    let factory = crate::backends::factory(backend)?;
    let specs = objects.specs()?;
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

/// The environment of a hand task with the `points` space on `backend`: its physics and its
/// cameras on `threads` workers, reset with `seed`.
pub fn make_points_env(
    task: &str,
    backend: &str,
    num_envs: usize,
    seed: u64,
    config: TaskConfig,
    threads: usize,
) -> anyhow::Result<PointsEnv> {
    let (_, objects, _) = parse_hand_task(task)?;
    let meshes = objects.visual_meshes()?;
    let inner = make_hand_env_threads(task, backend, num_envs, seed, config, threads)?;
    Ok(PointsEnv::new(inner, &meshes, threads, seed)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_picked_object_is_that_object_of_the_set_alone() {
        let cache = std::env::temp_dir().join(format!("inhand-pick-{}", std::process::id()));
        let with_cache = |task: &str| {
            let (_, mut source, label) = parse_hand_task(task).unwrap();
            source.cache = cache.clone();
            (source, label)
        };
        let (all, label) = with_cache("up@egad:3");
        assert_eq!(label, "egad-3");
        let (one, label) = with_cache("up@egad:3#1");
        assert_eq!(label, "egad-3-1");
        let all_specs = all.specs().unwrap();
        let one_specs = one.specs().unwrap();
        assert_eq!(all_specs.len(), 3);
        assert_eq!(one_specs.len(), 1);
        assert_eq!(one_specs[0].name, all_specs[1].name);
        assert_eq!(one.visual_meshes().unwrap().len(), 1);
        let outside = ObjectSource {
            pick: Some(3),
            ..one.clone()
        };
        assert!(
            outside.specs().is_err(),
            "an index outside the set is an error"
        );

        // Another generation stream: a held-out set with none of the first set's shapes.
        let (held_out, label) = with_cache("up@egad:3:1");
        assert_eq!(label, "egad-3-s1");
        assert_eq!(held_out.object_seed, 1);
        let (_, label) = with_cache("up@egad:3:1#2");
        assert_eq!(label, "egad-3-s1-2");
        let held_out_specs = held_out.specs().unwrap();
        assert_eq!(held_out_specs.len(), 3);
        for spec in &held_out_specs {
            let shapes = format!("{:?}", spec.shapes);
            assert!(
                all_specs
                    .iter()
                    .all(|a| format!("{:?}", a.shapes) != shapes),
                "{} of the seeded set is also in the first set",
                spec.name
            );
        }
        assert!(parse_hand_task("up@egad:3:x").is_err());
        assert!(parse_hand_task("up@cube:1:1").is_err());
        let _ = std::fs::remove_dir_all(&cache);
    }
}
