//! The training loop shared by PPO and DAgger: collect, update, log (CSV + progress bar),
//! checkpoint, and draw the learning curve at the end.

use std::path::PathBuf;
use std::time::Instant;

use inhand_core::env::{EpisodeRecord, VecEnv};

use crate::checkpoint::{self, CheckpointMeta, RngState};
use crate::dagger::Dagger;
use crate::error::Result;
use crate::metrics::{plot_learning_curve, MetricsLog, MetricsRow};
use crate::ppo::{Counters, Ppo};
use crate::progress::Progress;

/// A learner the loop can drive.
pub trait Learner {
    fn collect(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>>;
    /// One update; returns the values named by [`Learner::extra_names`].
    fn update(&mut self) -> Result<Vec<f64>>;
    fn extra_names(&self) -> &'static [&'static str];
    fn counters(&self) -> Counters;
    fn total_env_steps(&self) -> u64;
    fn checkpoint_every(&self) -> u64;
    fn save(&self, dir: &std::path::Path, task: &str) -> Result<PathBuf>;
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
        ]
    }
    fn counters(&self) -> Counters {
        self.counters
    }
    fn total_env_steps(&self) -> u64 {
        self.cfg.total_env_steps
    }
    fn checkpoint_every(&self) -> u64 {
        self.cfg.checkpoint_every
    }
    fn save(&self, dir: &std::path::Path, task: &str) -> Result<PathBuf> {
        let meta = CheckpointMeta {
            role: "teacher".into(),
            task: task.into(),
            config: self.cfg.clone(),
            net: self.agent.net.spec.clone(),
            space_name: self.agent.space_name.clone(),
            prev_action_input: self.agent.prev_action_input,
            counters: self.counters,
            rng: RngState::of(self.rng()),
            optimizer_steps: self.optim.step_count,
            teacher: None,
        };
        checkpoint::save(dir, &self.agent, &self.optim, &meta)
    }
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
    fn counters(&self) -> Counters {
        self.counters
    }
    fn total_env_steps(&self) -> u64 {
        self.cfg.total_env_steps
    }
    fn checkpoint_every(&self) -> u64 {
        self.cfg.checkpoint_every
    }
    fn save(&self, dir: &std::path::Path, task: &str) -> Result<PathBuf> {
        let meta = CheckpointMeta {
            role: "student".into(),
            task: task.into(),
            config: self.cfg.clone(),
            net: self.student.net.spec.clone(),
            space_name: self.student.space_name.clone(),
            prev_action_input: self.student.prev_action_input,
            counters: self.counters,
            rng: RngState::of(self.rng()),
            optimizer_steps: self.optim.step_count,
            teacher: self.teacher_path.clone(),
        };
        checkpoint::save(dir, &self.student, &self.optim, &meta)
    }
}

/// Where a run writes (all optional: tests run without files).
#[derive(Clone, Debug, Default)]
pub struct RunOutput {
    /// Run directory: `metrics.csv`, `learning_curve.png`, `checkpoints/`.
    pub dir: Option<PathBuf>,
    pub task: String,
    pub show_progress: bool,
}

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub counters: Counters,
    /// Environment steps already done when this invocation started (resumed runs).
    pub start_env_steps: u64,
    /// One row per update of this invocation.
    pub rows: Vec<MetricsRow>,
    pub wall_s: f64,
    pub last_checkpoint: Option<PathBuf>,
}

/// Trains until the learner's `total_env_steps`. The environment must be reset by the caller.
pub fn run(learner: &mut dyn Learner, env: &mut dyn VecEnv, out: &RunOutput) -> Result<RunSummary> {
    let start = Instant::now();
    let start_env_steps = learner.counters().env_steps;
    let mut log = match &out.dir {
        Some(dir) => {
            let mut log = MetricsLog::open(&dir.join("metrics.csv"), learner.extra_names())?;
            log.truncate_after(learner.counters().updates)?;
            Some(log)
        }
        None => None,
    };
    let progress = Progress::new(
        learner.total_env_steps(),
        learner.counters().env_steps,
        out.show_progress,
    );
    let mut rows = Vec::new();
    let mut last_checkpoint = None;
    let ckpt_dir = out.dir.as_ref().map(|d| d.join("checkpoints"));
    let mut recent: Vec<EpisodeRecord> = Vec::new();
    while learner.counters().env_steps < learner.total_env_steps() {
        let t0 = Instant::now();
        let steps_before = learner.counters().env_steps;
        let episodes = learner.collect(env)?;
        let extra = learner.update()?;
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
            wall_s: start.elapsed().as_secs_f64(),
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
                last_checkpoint = Some(learner.save(dir, &out.task)?);
            }
        }
    }
    progress.finish();
    if let (Some(dir), Some(log)) = (&out.dir, &log) {
        if let Some(ckpt) = &ckpt_dir {
            last_checkpoint = Some(learner.save(ckpt, &out.task)?);
        }
        plot_learning_curve(log.rows(), &dir.join("learning_curve.png"))?;
    }
    Ok(RunSummary {
        counters: learner.counters(),
        start_env_steps,
        rows,
        wall_s: start.elapsed().as_secs_f64(),
        last_checkpoint,
    })
}
