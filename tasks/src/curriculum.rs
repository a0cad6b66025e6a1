//! The gravity curriculum of the paper (Algorithm 1), as a component the trainer calls once per
//! training iteration.
//!
//! Gravity is the vertical component `g_z`: it starts at `+1 m/s²` (pointing up, which pushes
//! the object into the downward-facing palm) and moves by `0.5 m/s²` towards `−9.81 m/s²`.
//! Algorithm 1 prints `g = max(g − Δg, −9.81)` with `Δg = −0.5`, which would increase `g`; the
//! text says gravity is "gradually decreased", so we step by `−|Δg|`. Every `L = 20` iterations
//! the trainer's evaluation success rate `w` is pushed into a FIFO of size `K = 3`; when the
//! mean of the FIFO exceeds `w̄ = 0.8` and more than `ΔT_min = 40` iterations have passed since
//! the last change (strictly, as in Algorithm 1), gravity steps and the counter restarts.
//! The FIFO is kept across changes, as in Algorithm 1.

use std::collections::VecDeque;

use crate::error::TaskError;

/// Settings of Algorithm 1 (defaults are the paper's).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GravityCurriculumConfig {
    /// Starting vertical gravity, m/s² (`g_0 = +1`).
    pub initial_gravity_z_m_s2: f64,
    /// Final vertical gravity, m/s².
    pub final_gravity_z_m_s2: f64,
    /// Size of one step towards the final value, m/s² (`|Δg| = 0.5`).
    pub step_m_s2: f64,
    /// FIFO length `K`.
    pub window: usize,
    /// Evaluate every `L` iterations.
    pub eval_every: usize,
    /// Success-rate threshold `w̄`.
    pub success_threshold: f64,
    /// Iterations that must have passed since the last change, `ΔT_min`.
    pub min_iterations_between_changes: usize,
}

impl Default for GravityCurriculumConfig {
    fn default() -> Self {
        Self {
            initial_gravity_z_m_s2: 1.0,
            final_gravity_z_m_s2: -9.81,
            step_m_s2: 0.5,
            window: 3,
            eval_every: 20,
            success_threshold: 0.8,
            min_iterations_between_changes: 40,
        }
    }
}

impl GravityCurriculumConfig {
    /// Checks that the gravities are finite, the step positive, `window` and `eval_every` at
    /// least 1 and the success threshold in `[0, 1]`.
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad =
            |field: &'static str, reason: String| Err(TaskError::InvalidConfig { field, reason });
        if !(self.initial_gravity_z_m_s2.is_finite() && self.final_gravity_z_m_s2.is_finite()) {
            return bad("gravity_curriculum.gravity", "must be finite".into());
        }
        if !(self.step_m_s2.is_finite() && self.step_m_s2 > 0.0) {
            return bad(
                "gravity_curriculum.step_m_s2",
                format!("must be > 0, got {}", self.step_m_s2),
            );
        }
        if self.window == 0 || self.eval_every == 0 {
            return bad(
                "gravity_curriculum.window/eval_every",
                "must be at least 1".into(),
            );
        }
        if !(0.0..=1.0).contains(&self.success_threshold) {
            return bad(
                "gravity_curriculum.success_threshold",
                format!("must be in [0, 1], got {}", self.success_threshold),
            );
        }
        Ok(())
    }
}

/// What the trainer should do after an iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CurriculumStep {
    /// Nothing to do.
    Continue,
    /// Run an evaluation now and report it with [`GravityCurriculum::report_evaluation`].
    Evaluate,
}

/// State of Algorithm 1.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct GravityCurriculum {
    config: GravityCurriculumConfig,
    gravity_z_m_s2: f64,
    queue: VecDeque<f64>,
    iteration: usize,
    since_change: usize,
    changes: usize,
}

impl GravityCurriculum {
    /// A curriculum at `initial_gravity_z_m_s2` (validates `config`).
    pub fn new(config: GravityCurriculumConfig) -> Result<Self, TaskError> {
        config.validate()?;
        Ok(Self {
            gravity_z_m_s2: config.initial_gravity_z_m_s2,
            queue: VecDeque::with_capacity(config.window),
            iteration: 0,
            since_change: 0,
            changes: 0,
            config,
        })
    }

    /// Current vertical gravity, m/s² (give it to `HandVecEnv::set_gravity_z`).
    pub fn gravity_z_m_s2(&self) -> f64 {
        self.gravity_z_m_s2
    }

    /// Whether gravity has reached its final value.
    pub fn finished(&self) -> bool {
        self.gravity_z_m_s2 == self.config.final_gravity_z_m_s2
    }

    /// How many times gravity has changed.
    pub fn changes(&self) -> usize {
        self.changes
    }

    /// Training iterations (`end_iteration` calls) seen so far.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// Call after every policy update (lines 3–5 of Algorithm 1).
    pub fn end_iteration(&mut self) -> CurriculumStep {
        self.iteration += 1;
        self.since_change += 1;
        if self.iteration % self.config.eval_every == 0 {
            CurriculumStep::Evaluate
        } else {
            CurriculumStep::Continue
        }
    }

    /// Reports the evaluation success rate asked for by [`CurriculumStep::Evaluate`] (lines
    /// 7–11). Returns the new gravity when it changed. Non-finite rates are ignored.
    pub fn report_evaluation(&mut self, success_rate: f64) -> Option<f64> {
        if !success_rate.is_finite() {
            return None;
        }
        if self.queue.len() == self.config.window {
            self.queue.pop_front();
        }
        self.queue.push_back(success_rate);
        let mean = self.queue.iter().sum::<f64>() / self.queue.len() as f64;
        if mean > self.config.success_threshold
            && self.since_change > self.config.min_iterations_between_changes
            && !self.finished()
        {
            let (g, target) = (self.gravity_z_m_s2, self.config.final_gravity_z_m_s2);
            self.gravity_z_m_s2 = if g > target {
                (g - self.config.step_m_s2).max(target)
            } else {
                (g + self.config.step_m_s2).min(target)
            };
            self.since_change = 0;
            self.changes += 1;
            Some(self.gravity_z_m_s2)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `iterations` iterations, answering each evaluation with `rate(eval_index)`.
    fn run(
        iterations: usize,
        rate: impl Fn(usize) -> f64,
    ) -> (GravityCurriculum, Vec<(usize, f64)>) {
        let mut c = GravityCurriculum::new(GravityCurriculumConfig::default()).unwrap();
        let mut changes = Vec::new();
        let mut evals = 0;
        for _ in 0..iterations {
            if c.end_iteration() == CurriculumStep::Evaluate {
                if let Some(g) = c.report_evaluation(rate(evals)) {
                    changes.push((c.iteration(), g));
                }
                evals += 1;
            }
        }
        (c, changes)
    }

    #[test]
    fn always_successful_changes_every_sixty_iterations() {
        // Evaluations at 20, 40, 60, …; ΔT must exceed 40, so the first change is at 60, and
        // after each change the next is 60 iterations later.
        let (c, changes) = run(200, |_| 1.0);
        assert_eq!(changes, vec![(60, 0.5), (120, 0.0), (180, -0.5)]);
        assert_eq!(c.gravity_z_m_s2(), -0.5);
    }

    #[test]
    fn mean_of_the_last_three_must_exceed_threshold() {
        // 0.9, 0.9, 0.6 → mean 0.8, not > 0.8: no change at 60. Then 0.9 → (0.9+0.6+0.9)/3 =
        // 0.8 at 80: still no. Then 1.0 → (0.6+0.9+1.0)/3 = 0.833 at 100: change.
        let seq = [0.9, 0.9, 0.6, 0.9, 1.0, 0.0, 0.0];
        let (_, changes) = run(140, |i| seq[i]);
        assert_eq!(changes, vec![(100, 0.5)]);
    }

    #[test]
    fn never_successful_never_changes_and_nan_is_ignored() {
        let (c, changes) = run(400, |i| if i % 2 == 0 { 0.5 } else { f64::NAN });
        assert!(changes.is_empty());
        assert_eq!(c.gravity_z_m_s2(), 1.0);
    }

    #[test]
    fn reaches_and_stays_at_minus_981() {
        let (c, changes) = run(60 * 30, |_| 1.0);
        // 1.0 → −9.5 in 21 steps of 0.5, then one clamped step to −9.81.
        assert_eq!(changes.len(), 22);
        assert_eq!(changes.last().map(|c| c.1), Some(-9.81));
        assert!(c.finished());
        assert_eq!(c.changes(), 22);
    }
}
