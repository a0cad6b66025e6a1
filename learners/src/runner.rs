//! The training loop shared by PPO and DAgger: collect, update, log (CSV + progress bar),
//! checkpoint, and draw the learning curve at the end.

use std::path::PathBuf;
use std::time::Instant;

use inhand_core::env::{EpisodeRecord, VecEnv};
use inhand_nn::NetSpec;
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self, CheckpointMeta, RngState, Role, RunState};
use crate::config::Config;
use crate::dagger::Dagger;
use crate::error::{LearnError, Result};
use crate::metrics::{MetricsLog, MetricsRow};
use crate::plot::plot_learning_curve;
use crate::ppo::{Counters, Ppo};
use crate::progress::Progress;

/// A learner the loop can drive.
pub trait Learner {
    /// Collects one rollout from `env`; returns the episodes that finished during it. A learner
    /// whose rollouts are slow may return [`LearnError::Stopped`] on a stop request to abandon
    /// the rollout; the loop then saves as at the end of a run.
    fn collect(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>>;
    /// One update; returns the values named by [`Learner::extra_names`].
    fn update(&mut self) -> Result<Vec<f64>>;
    /// Names of the learner's metrics columns, in the order `update` returns them.
    fn extra_names(&self) -> &'static [&'static str];
    /// The run's settings.
    fn config(&self) -> &Config;
    /// Updates and environment steps so far.
    fn counters(&self) -> Counters;
    /// Environment steps the run should reach.
    fn total_env_steps(&self) -> u64 {
        self.config().total_env_steps
    }
    /// Save a checkpoint every this many updates (0: only at the end).
    fn checkpoint_every(&self) -> u64 {
        self.config().checkpoint_every
    }
    /// Writes a checkpoint under `dir`; returns its path.
    fn save(&self, dir: &std::path::Path, task: &SaveContext) -> Result<PathBuf>;
}

/// What a checkpoint records besides the learner: the task and the environment's curricula.
#[derive(Clone, Debug, Default)]
pub struct SaveContext {
    /// The task name as given to `make_env`.
    pub task: String,
    /// The physics backend (`None` for tasks without one).
    pub backend: Option<String>,
    /// The resolved task configuration (JSON; `null` when the task has none).
    pub task_config: serde_json::Value,
    /// [`VecEnv::training_state`] at the save.
    pub env_state: serde_json::Value,
    /// [`VecEnv::run_state`] at the save (`None`: the checkpoint gets no run state).
    pub env_run_state: Option<serde_json::Value>,
}

impl SaveContext {
    /// The metadata every learner records alike: `role`, this context's task and curricula, the
    /// run's settings, counters and sampling stream, and the network `net`. The rest (inputs,
    /// normalizers, optimizer steps, teacher) is blank for the learner to fill in.
    pub fn meta(
        &self,
        role: Role,
        config: &Config,
        counters: Counters,
        rng: &ChaCha8Rng,
        net: NetSpec,
    ) -> CheckpointMeta {
        CheckpointMeta {
            role,
            task: self.task.clone(),
            backend: self.backend.clone(),
            config: config.clone(),
            net,
            space_name: String::new(),
            prev_action_input: false,
            counters,
            rng: RngState::of(rng),
            optimizer_steps: 0,
            teacher: None,
            obs_norm: None,
            value_norm: None,
            lr_scale: None,
            task_config: self.task_config.clone(),
            env_state: self.env_state.clone(),
            vision: None,
            checksums: Default::default(),
        }
    }

    /// The checkpoint's [`RunState`]: the environment's with the learner's acting state.
    pub fn run_state(&self, learner: serde_json::Value) -> Option<RunState> {
        self.env_run_state.as_ref().map(|env| RunState {
            env: env.clone(),
            learner,
        })
    }
}

/// A learner's acting state as the JSON of a [`RunState`].
pub fn acting_json<T: serde::Serialize>(state: Option<T>) -> Result<serde_json::Value> {
    serde_json::to_value(state).map_err(|e| LearnError::Config(e.to_string()))
}

impl Learner for Ppo {
    fn collect(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        Ppo::collect(self, env)
    }
    fn update(&mut self) -> Result<Vec<f64>> {
        let s = Ppo::update(self)?;
        Ok([
            s.policy_loss,
            s.value_loss,
            s.entropy,
            s.approx_kl,
            s.clip_fraction,
            s.grad_norm,
            s.sigma,
            s.explained_variance,
            s.actor_lr,
        ]
        .iter()
        .map(|&v| v as f64)
        .collect())
    }
    fn extra_names(&self) -> &'static [&'static str] {
        &[
            "policy_loss",
            "value_loss",
            "entropy",
            "approx_kl",
            "clip_fraction",
            "grad_norm",
            "sigma",
            "explained_variance",
            "actor_lr",
        ]
    }
    fn config(&self) -> &Config {
        &self.cfg
    }
    fn counters(&self) -> Counters {
        self.counters
    }
    fn save(&self, dir: &std::path::Path, ctx: &SaveContext) -> Result<PathBuf> {
        save_ppo(self, dir, ctx, acting_json(self.acting_state()?)?)
    }
}

/// Writes a PPO teacher's checkpoint; `acting` is the acting state of the episodes in flight
/// (JSON of an optional [`crate::agent::SavedActState`]), kept when `ctx` has a run state.
pub(crate) fn save_ppo(
    ppo: &Ppo,
    dir: &std::path::Path,
    ctx: &SaveContext,
    acting: serde_json::Value,
) -> Result<PathBuf> {
    let meta = CheckpointMeta {
        space_name: ppo.agent.space_name.clone(),
        prev_action_input: ppo.agent.prev_action_input,
        optimizer_steps: ppo.optim.step_count,
        obs_norm: ppo.agent.obs_norm.clone(),
        value_norm: ppo.value_norm.clone(),
        lr_scale: Some(ppo.lr_scale),
        ..ctx.meta(
            Role::Teacher,
            &ppo.cfg,
            ppo.counters,
            ppo.rng(),
            ppo.agent.net.spec.clone(),
        )
    };
    let run_state = ctx.run_state(acting);
    checkpoint::save(dir, &ppo.agent, &ppo.optim, &meta, run_state.as_ref())
}

impl Learner for Dagger {
    fn collect(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        Dagger::collect(self, env)
    }
    fn update(&mut self) -> Result<Vec<f64>> {
        Ok(vec![Dagger::update(self)? as f64])
    }
    fn extra_names(&self) -> &'static [&'static str] {
        &["kl_teacher_student"]
    }
    fn config(&self) -> &Config {
        &self.cfg
    }
    fn counters(&self) -> Counters {
        self.counters
    }
    fn save(&self, dir: &std::path::Path, ctx: &SaveContext) -> Result<PathBuf> {
        save_dagger(self, dir, ctx, acting_json(self.acting_state()?)?)
    }
}

/// Writes a DAgger student's checkpoint; `acting` as for [`save_ppo`].
pub(crate) fn save_dagger(
    dagger: &Dagger,
    dir: &std::path::Path,
    ctx: &SaveContext,
    acting: serde_json::Value,
) -> Result<PathBuf> {
    let meta = CheckpointMeta {
        space_name: dagger.student.space_name.clone(),
        prev_action_input: dagger.student.prev_action_input,
        optimizer_steps: dagger.optim.step_count,
        teacher: dagger.teacher_path.clone(),
        obs_norm: dagger.student.obs_norm.clone(),
        ..ctx.meta(
            Role::Student,
            &dagger.cfg,
            dagger.counters,
            dagger.rng(),
            dagger.student.net.spec.clone(),
        )
    };
    let run_state = ctx.run_state(acting);
    checkpoint::save(
        dir,
        &dagger.student,
        &dagger.optim,
        &meta,
        run_state.as_ref(),
    )
}

/// Where a run writes (all optional: tests run without files).
#[derive(Clone, Debug, Default)]
pub struct RunOutput {
    /// Run directory: `metrics.csv`, `learning_curve.png`, `checkpoints/`.
    pub dir: Option<PathBuf>,
    /// Task name, recorded in every checkpoint.
    pub task: String,
    /// The physics backend, recorded in every checkpoint (`None` for tasks without one).
    pub backend: Option<String>,
    /// The resolved task configuration, recorded in every checkpoint.
    pub task_config: serde_json::Value,
    /// Draw a progress bar on stderr.
    pub show_progress: bool,
    /// Stop after the first update that ends past this many seconds of this invocation's wall
    /// time (the final checkpoint and curve are written as at `total_env_steps`): runs of equal
    /// wall time, or "train for 30 minutes".
    pub max_wall_s: Option<f64>,
}

/// Columns every run logs after the learner's own: the episodes' mean final error (rotation
/// distance to the goal for reorientation, rad) and goals reached per episode.
pub const EPISODE_COLUMNS: [&str; 2] = ["final_error", "goals_per_episode"];

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// Updates and environment steps at the end.
    pub counters: Counters,
    /// Environment steps already done when this invocation started (resumed runs).
    pub start_env_steps: u64,
    /// One row per update of this invocation.
    pub rows: Vec<MetricsRow>,
    /// Wall time of the run, s, including earlier invocations of a resumed run.
    pub wall_s: f64,
    /// The last checkpoint written, if any.
    pub last_checkpoint: Option<PathBuf>,
    /// Whether the run ended early on a stop request ([`inhand_core::stop`]), final checkpoint
    /// written.
    pub stopped: bool,
}

fn save_context(out: &RunOutput, env: &dyn VecEnv) -> Result<SaveContext> {
    Ok(SaveContext {
        task: out.task.clone(),
        backend: out.backend.clone(),
        task_config: out.task_config.clone(),
        env_state: env.training_state(),
        env_run_state: env.run_state()?,
    })
}

/// Trains until the learner's `total_env_steps` (or [`RunOutput::max_wall_s`], or a stop
/// request of [`inhand_core::stop`], checked between updates). The environment must be reset by the
/// caller.
pub fn run(learner: &mut dyn Learner, env: &mut dyn VecEnv, out: &RunOutput) -> Result<RunSummary> {
    let start = Instant::now();
    let start_env_steps = learner.counters().env_steps;
    let env_names = env.iteration_metric_names();
    let mut names: Vec<&str> = learner.extra_names().to_vec();
    names.extend(EPISODE_COLUMNS);
    names.extend(env_names.iter().map(String::as_str));
    let mut log = match &out.dir {
        Some(dir) => {
            let mut log = MetricsLog::open(&dir.join("metrics.csv"), &names)?;
            log.truncate_after(learner.counters().updates)?;
            Some(log)
        }
        None => None,
    };
    let wall_offset_s = log
        .as_ref()
        .and_then(|l| l.rows().last())
        .map_or(0.0, |r| r.wall_s);
    let progress = Progress::new(
        learner.total_env_steps(),
        learner.counters().env_steps,
        out.show_progress,
    );
    let mut rows = Vec::new();
    let mut last_checkpoint = None;
    let ckpt_dir = out.dir.as_ref().map(|d| d.join("checkpoints"));
    let mut recent: Vec<EpisodeRecord> = Vec::new();
    let mut stopped = false;
    while learner.counters().env_steps < learner.total_env_steps() {
        if inhand_core::stop::stop_requested() {
            // A stop request (SIGTERM, SIGINT) after the last update finished: save as at the
            // end of a run.
            log::warn!(
                "stop requested: writing the final checkpoint at {} env steps",
                learner.counters().env_steps
            );
            stopped = true;
            break;
        }
        let t0 = Instant::now();
        let steps_before = learner.counters().env_steps;
        let episodes = match learner.collect(env) {
            Err(LearnError::Stopped { what }) => {
                log::warn!(
                    "stop requested: {what} abandoned, writing the final checkpoint at {} env steps",
                    learner.counters().env_steps
                );
                stopped = true;
                break;
            }
            other => other?,
        };
        let mut extra = learner.update()?;
        let errors: Vec<f64> = episodes.iter().filter_map(|e| e.final_error).collect();
        extra.push(if errors.is_empty() {
            f64::NAN
        } else {
            errors.iter().sum::<f64>() / errors.len() as f64
        });
        extra.push(if episodes.is_empty() {
            f64::NAN
        } else {
            episodes
                .iter()
                .map(|e| f64::from(e.goals_reached))
                .sum::<f64>()
                / episodes.len() as f64
        });
        extra.extend(env.end_iteration()?);
        let c = learner.counters();
        let dt = t0.elapsed().as_secs_f64().max(1e-9);
        // Progress shows a running window so that sparse episode ends do not blank it.
        recent.extend(episodes.iter().copied());
        let window = recent.len().saturating_sub(4 * env.spec().num_envs.max(1));
        recent.drain(..window);
        let mean = |v: &[EpisodeRecord], f: fn(&EpisodeRecord) -> f64| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().map(f).sum::<f64>() / v.len() as f64
            }
        };
        let row = MetricsRow {
            update: c.updates,
            env_steps: c.env_steps,
            // Resumed runs continue the wall clock of the rows before them.
            wall_s: wall_offset_s + start.elapsed().as_secs_f64(),
            env_steps_per_s: (c.env_steps - steps_before) as f64 / dt,
            mean_return: mean(&episodes, |e| e.episode_return),
            success_rate: mean(&episodes, |e| if e.success { 1.0 } else { 0.0 }),
            episodes: episodes.len(),
            extra,
        };
        progress.update(
            c.env_steps,
            row.env_steps_per_s,
            mean(&recent, |e| e.episode_return),
            mean(&recent, |e| if e.success { 1.0 } else { 0.0 }),
        );
        if let Some(log) = log.as_mut() {
            log.append(row.clone())?;
        }
        rows.push(row);
        if let Some(dir) = &ckpt_dir {
            let every = learner.checkpoint_every();
            #[allow(clippy::manual_is_multiple_of)] // keeps the workspace's rust-version 1.86
            if every > 0 && c.updates % every == 0 {
                last_checkpoint = Some(learner.save(dir, &save_context(out, env)?)?);
            }
        }
        if out
            .max_wall_s
            .is_some_and(|limit| start.elapsed().as_secs_f64() >= limit)
        {
            log::info!(
                "wall-time limit reached after {:.0} s at {} env steps",
                start.elapsed().as_secs_f64(),
                c.env_steps
            );
            break;
        }
    }
    progress.finish();
    if let (Some(dir), Some(log)) = (&out.dir, &log) {
        if let Some(ckpt) = &ckpt_dir {
            last_checkpoint = Some(learner.save(ckpt, &save_context(out, env)?)?);
        }
        plot_learning_curve(
            log.rows(),
            log.extra_names(),
            &out.task,
            &dir.join("learning_curve.png"),
        )?;
    }
    Ok(RunSummary {
        counters: learner.counters(),
        start_env_steps,
        rows,
        wall_s: start.elapsed().as_secs_f64(),
        last_checkpoint,
        stopped,
    })
}
