//! The evaluation harness (paper §4): every object `N` times (paper: 100) from random starts
//! and goals, for several seeds; success rate mean ± std overall and per object, written as
//! CSV; optionally per-step joint torques for the torque analysis (appendix "Torque analysis":
//! the distribution of `max_i |τ_i|` over steps).
//!
//! Statistics: a seed's success rate is successes / episodes counted for that seed (the first
//! `N` finished episodes of each object); mean and standard deviation are taken over seeds
//! (sample standard deviation, `n − 1`; zero for one seed).

use std::fmt::Write as _;
use std::path::Path;

use inhand_core::env::VecEnv;

use crate::error::TaskError;
use crate::observation::NUM_ACTIONS;
use crate::state_bank::write_atomically;
use crate::vec_env::HandVecEnv;

/// A policy under evaluation, batched over instances.
pub trait EvalPolicy {
    /// Writes `[num_envs × 20]` actions for `[num_envs × obs_dim]` observations.
    /// `episode_starts[i]` is true when row `i` begins a new episode (recurrent policies reset
    /// their state there).
    fn act(&mut self, observations: &[f32], episode_starts: &[bool], actions: &mut [f32]);

    /// [`act`](Self::act) with the environment at hand, for policies that see more than one
    /// observation space (a vision policy renders its cameras from the instances). The
    /// harness calls this; the default ignores `env`.
    fn act_in(
        &mut self,
        env: &HandVecEnv,
        observations: &[f32],
        episode_starts: &[bool],
        actions: &mut [f32],
    ) {
        let _ = env;
        self.act(observations, episode_starts, actions);
    }
}

impl<F: FnMut(&[f32], &[bool], &mut [f32])> EvalPolicy for F {
    fn act(&mut self, observations: &[f32], episode_starts: &[bool], actions: &mut [f32]) {
        self(observations, episode_starts, actions)
    }
}

/// What to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalConfig {
    /// Episodes per object per seed (paper: 100).
    pub episodes_per_object: usize,
    /// Evaluation seeds; each runs every object's episodes once.
    pub seeds: Vec<u64>,
    /// Observation space the policy reads (`"full"` or `"reduced"`).
    pub space: String,
    /// Record `max_i |τ_i|` of every step of every counted episode.
    pub record_torques: bool,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            episodes_per_object: 100,
            seeds: vec![0, 1, 2],
            space: crate::vec_env::FULL_SPACE.to_string(),
            record_torques: false,
        }
    }
}

/// Mean and sample standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanStd {
    /// Mean (NaN for no values).
    pub mean: f64,
    /// Sample standard deviation (0 for one value, NaN for none).
    pub std: f64,
}

impl MeanStd {
    /// Mean and sample standard deviation of `values`.
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                std: f64::NAN,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self { mean, std }
    }
}

/// Counts of one seed.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedResult {
    /// The seed the counts belong to.
    pub seed: u64,
    /// `(successes, episodes)` per object.
    pub per_object: Vec<(usize, usize)>,
    /// Sum of the counted episodes' lengths (control steps) and returns.
    pub total_steps: usize,
    /// Sum of the counted episodes' returns.
    pub total_return: f64,
    /// Failed episodes that ran to the time limit (the rest of the failures ended early: a
    /// drop or a blow-up).
    pub timeouts: usize,
}

impl SeedResult {
    fn episodes(&self) -> usize {
        self.per_object.iter().map(|p| p.1).sum()
    }

    /// Mean length of the counted episodes, control steps.
    pub fn mean_length(&self) -> f64 {
        self.total_steps as f64 / self.episodes().max(1) as f64
    }

    /// Mean return of the counted episodes.
    pub fn mean_return(&self) -> f64 {
        self.total_return / self.episodes().max(1) as f64
    }

    /// Failed episodes that ended before the time limit (object dropped), as a fraction of
    /// all counted episodes.
    pub fn early_failure_rate(&self) -> f64 {
        let episodes = self.episodes();
        let successes: usize = self.per_object.iter().map(|p| p.0).sum();
        (episodes - successes - self.timeouts) as f64 / episodes.max(1) as f64
    }

    /// Successes over counted episodes, all objects together.
    pub fn success_rate(&self) -> f64 {
        let (s, e) = self
            .per_object
            .iter()
            .fold((0, 0), |(s, e), &(a, b)| (s + a, e + b));
        s as f64 / e.max(1) as f64
    }
}

/// Results of [`evaluate`].
#[derive(Clone, Debug, PartialEq)]
pub struct EvalReport {
    /// Object names, in the order of each seed's `per_object`.
    pub object_labels: Vec<String>,
    /// Counts per seed, in `EvalConfig::seeds` order.
    pub seeds: Vec<SeedResult>,
    /// `max_i |τ_i|` per recorded step, N·m (empty unless recording).
    pub max_abs_torque_nm: Vec<f32>,
}

impl EvalReport {
    /// Success rate over all objects, mean ± std over seeds.
    pub fn overall(&self) -> MeanStd {
        MeanStd::of(
            &self
                .seeds
                .iter()
                .map(SeedResult::success_rate)
                .collect::<Vec<_>>(),
        )
    }

    /// Success rate of one object, mean ± std over seeds.
    pub fn object(&self, object: usize) -> MeanStd {
        let rates: Vec<f64> = self
            .seeds
            .iter()
            .map(|s| {
                let (succ, eps) = s.per_object[object];
                succ as f64 / eps.max(1) as f64
            })
            .collect();
        MeanStd::of(&rates)
    }

    /// The `q`-quantile (0..=1) of the recorded per-step maximum torques, N·m.
    pub fn torque_quantile(&self, q: f64) -> Option<f32> {
        if self.max_abs_torque_nm.is_empty() {
            return None;
        }
        let mut v = self.max_abs_torque_nm.clone();
        v.sort_by(f32::total_cmp);
        let i = ((q.clamp(0.0, 1.0) * (v.len() - 1) as f64).round()) as usize;
        Some(v[i])
    }

    /// CSV: one row per object, then `overall`; columns `object, seeds, episodes_per_seed,
    /// success_mean, success_std`, then one `seed_<s>` success-rate column per seed.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("object,seeds,episodes_per_seed,success_mean,success_std");
        for s in &self.seeds {
            let _ = write!(out, ",seed_{}", s.seed);
        }
        out.push('\n');
        let episodes = |o: Option<usize>| {
            self.seeds.first().map_or(0, |s| match o {
                Some(o) => s.per_object[o].1,
                None => s.per_object.iter().map(|p| p.1).sum(),
            })
        };
        for (o, label) in self.object_labels.iter().enumerate() {
            let m = self.object(o);
            let _ = write!(
                out,
                "{},{},{},{:.6},{:.6}",
                csv_field(label),
                self.seeds.len(),
                episodes(Some(o)),
                m.mean,
                m.std
            );
            for s in &self.seeds {
                let (succ, eps) = s.per_object[o];
                let _ = write!(out, ",{:.6}", succ as f64 / eps.max(1) as f64);
            }
            out.push('\n');
        }
        let m = self.overall();
        let _ = write!(
            out,
            "overall,{},{},{:.6},{:.6}",
            self.seeds.len(),
            episodes(None),
            m.mean,
            m.std
        );
        for s in &self.seeds {
            let _ = write!(out, ",{:.6}", s.success_rate());
        }
        out.push('\n');
        out
    }

    /// Writes [`to_csv`](Self::to_csv) atomically.
    pub fn write_csv(&self, path: &Path) -> Result<(), TaskError> {
        write_atomically(path, self.to_csv().as_bytes())
    }

    /// Writes the per-step maximum torques, one value (N·m) per line under a header.
    pub fn write_torque_csv(&self, path: &Path) -> Result<(), TaskError> {
        let mut out = String::from("max_abs_torque_nm\n");
        for t in &self.max_abs_torque_nm {
            let _ = writeln!(out, "{t}");
        }
        write_atomically(path, out.as_bytes())
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Runs the policy until every object has `episodes_per_object` finished episodes, per seed.
///
/// Episodes count in the order they finish; instances whose object is complete keep running
/// (their episodes are not counted) so the batch stays full. Errors if the episode budget
/// (`4 ×` the expected steps) runs out, e.g. with more objects than instances.
pub fn evaluate(
    env: &mut HandVecEnv,
    policy: &mut dyn EvalPolicy,
    config: &EvalConfig,
) -> Result<EvalReport, TaskError> {
    if config.episodes_per_object == 0 || config.seeds.is_empty() {
        return Err(TaskError::InvalidConfig {
            field: "eval",
            reason: "need episodes_per_object >= 1 and at least one seed".into(),
        });
    }
    let space = env
        .spec()
        .space(&config.space)
        .map_err(|e| TaskError::InvalidConfig {
            field: "eval.space",
            reason: e.to_string(),
        })?;
    let num_envs = env.spec().num_envs;
    let num_objects = env.num_objects();
    if num_envs < num_objects {
        return Err(TaskError::InvalidConfig {
            field: "eval",
            reason: format!("{num_envs} instances cannot hold all {num_objects} objects"),
        });
    }
    let max_len = env.spec().max_episode_steps;
    let per_instance_episodes = (config.episodes_per_object * num_objects).div_ceil(num_envs);
    let step_budget = 4 * (per_instance_episodes + 1) * max_len;

    env.set_record_torques(config.record_torques);
    let mut report = EvalReport {
        object_labels: (0..num_objects)
            .map(|o| env.object_label(o).to_string())
            .collect(),
        seeds: Vec::new(),
        max_abs_torque_nm: Vec::new(),
    };
    let mut actions = vec![0.0f32; num_envs * NUM_ACTIONS];
    for &seed in &config.seeds {
        env.reset_with_seed(seed)?;
        let mut counts = vec![(0usize, 0usize); num_objects];
        let (mut total_steps, mut total_return, mut timeouts) = (0usize, 0.0f64, 0usize);
        // Per-instance torque trace of the running episode.
        let mut traces: Vec<Vec<f32>> = vec![Vec::new(); num_envs];
        let mut starts = vec![true; num_envs];
        let mut steps = 0;
        while counts.iter().any(|c| c.1 < config.episodes_per_object) {
            if inhand_core::stop::stop_requested() {
                return Err(TaskError::Stopped {
                    what: "the evaluation",
                });
            }
            if steps >= step_budget {
                return Err(TaskError::InvalidConfig {
                    field: "eval",
                    reason: format!("episode budget of {step_budget} steps ran out"),
                });
            }
            policy.act_in(env, env.observations(space), &starts, &mut actions);
            env.step_actions(&actions)?;
            steps += 1;
            if config.record_torques {
                for (i, trace) in traces.iter_mut().enumerate() {
                    let row = &env.torques()[i * NUM_ACTIONS..(i + 1) * NUM_ACTIONS];
                    trace.push(row.iter().fold(0.0f32, |m, t| m.max(t.abs())));
                }
            }
            for (i, s) in starts.iter_mut().enumerate() {
                *s = env.terminated()[i] || env.truncated()[i];
            }
            for ep in env.take_finished_episodes() {
                let o = env.object_of(ep.env_index);
                let trace = std::mem::take(&mut traces[ep.env_index]);
                if counts[o].1 < config.episodes_per_object {
                    counts[o].1 += 1;
                    counts[o].0 += usize::from(ep.success);
                    total_steps += ep.length;
                    total_return += ep.episode_return;
                    timeouts += usize::from(!ep.success && ep.length >= max_len);
                    report.max_abs_torque_nm.extend(trace);
                }
            }
        }
        report.seeds.push(SeedResult {
            seed,
            per_object: counts,
            total_steps,
            total_return,
            timeouts,
        });
    }
    env.set_record_torques(false);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> EvalReport {
        EvalReport {
            object_labels: vec!["cube".into(), "mug, small".into()],
            seeds: vec![
                SeedResult {
                    seed: 0,
                    per_object: vec![(8, 10), (2, 10)],
                    total_steps: 2000,
                    total_return: -20.0,
                    timeouts: 3,
                },
                SeedResult {
                    seed: 1,
                    per_object: vec![(6, 10), (4, 10)],
                    total_steps: 1000,
                    total_return: 40.0,
                    timeouts: 0,
                },
            ],
            max_abs_torque_nm: vec![0.1, 0.5, 0.2, 0.3, 0.4],
        }
    }

    #[test]
    fn statistics_over_seeds() {
        let r = report();
        let all = r.overall();
        assert!((all.mean - 0.5).abs() < 1e-12);
        assert!(all.std.abs() < 1e-12, "both seeds have 10/20");
        let cube = r.object(0);
        assert!((cube.mean - 0.7).abs() < 1e-12);
        // Sample std of {0.8, 0.6} = 0.1414.
        assert!((cube.std - 0.02f64.sqrt()).abs() < 1e-12);
        assert_eq!(r.torque_quantile(0.5), Some(0.3));
        assert_eq!(r.torque_quantile(1.0), Some(0.5));
        assert_eq!(MeanStd::of(&[0.3]).std, 0.0);
        assert_eq!(r.seeds[0].mean_length(), 100.0);
        assert_eq!(r.seeds[1].mean_return(), 2.0);
        // Seed 0: 20 episodes, 10 successes, 3 timeouts → 7 early failures.
        assert!((r.seeds[0].early_failure_rate() - 0.35).abs() < 1e-12);
    }

    #[test]
    fn csv_has_a_row_per_object_and_overall() {
        let csv = report().to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "object,seeds,episodes_per_seed,success_mean,success_std,seed_0,seed_1"
        );
        assert!(lines[1].starts_with("cube,2,10,0.700000,0.141421,0.800000,0.600000"));
        assert!(lines[2].starts_with("\"mug, small\",2,10,0.300000"));
        assert!(lines[3].starts_with("overall,2,20,0.500000,0.000000"));
        assert_eq!(lines.len(), 4);
    }
}
