//! `HandVecEnv` through the [`VecEnv`] interface: Gymnasium step semantics, the curricula run
//! once per update, and their saved training state.

use serde::Deserialize;

use inhand_core::env::{check_reset_mask, EnvError, EnvSpec, EpisodeRecord, VecEnv};

use super::{apply_goal_level, EnvSnapshot, HandVecEnv, ITERATION_METRICS};
use crate::curriculum::{CurriculumStep, GravityCurriculum};
use crate::goal_curriculum::GoalCurriculumState;
use crate::goals::GoalDistribution;
use crate::observation::NUM_ACTIONS;

impl VecEnv for HandVecEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.reset_with_seed(seed).map_err(EnvError::from)
    }

    fn reset_masked(&mut self, seed: u64, mask: &[bool]) -> Result<(), EnvError> {
        check_reset_mask(mask, self.instances.len())?;
        self.reset_masked_with_seed(seed, mask)
            .map_err(EnvError::from)
    }

    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        let n = self.instances.len();
        if actions.len() != n * NUM_ACTIONS {
            return Err(EnvError::ActionSize {
                got: actions.len(),
                expected: n * NUM_ACTIONS,
                num_envs: n,
                action_dim: NUM_ACTIONS,
            });
        }
        self.step_actions(actions).map_err(EnvError::from)
    }

    fn observations(&self, space: usize) -> &[f32] {
        self.obs.get(space).map_or(&[], Vec::as_slice)
    }

    fn final_observations(&self, space: usize) -> &[f32] {
        self.final_obs.get(space).map_or(&[], Vec::as_slice)
    }

    fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    fn take_finished_episodes(&mut self) -> Vec<EpisodeRecord> {
        std::mem::take(&mut self.finished)
    }

    fn iteration_metric_names(&self) -> Vec<String> {
        ITERATION_METRICS.iter().map(|s| s.to_string()).collect()
    }

    /// Runs the gravity curriculum (Algorithm 1) once per update. Its evaluation success `w`
    /// is the success rate of the training episodes that ended since its last evaluation (the
    /// paper runs a separate evaluation; the training episodes are the same policy with
    /// exploration noise, so `w` is a slight underestimate).
    fn end_iteration(&mut self) -> Result<Vec<f64>, EnvError> {
        let mut new_gravity = None;
        let led_here = !self.curricula_followed;
        if let Some(g) = self.gravity_curriculum.as_mut().filter(|_| led_here) {
            if g.end_iteration() == CurriculumStep::Evaluate {
                let (wins, all) = std::mem::take(&mut self.gravity_window);
                let rate = if all == 0 {
                    f64::NAN
                } else {
                    wins as f64 / all as f64
                };
                new_gravity = g.report_evaluation(rate);
            }
        }
        if let Some(gz) = new_gravity {
            log::info!("gravity curriculum: g_z = {gz} m/s²");
            self.set_gravity_z(gz).map_err(EnvError::from)?;
        }
        let c = &self.shared.config;
        let (level, rolling) = match &self.goal_curriculum {
            Some(gc) => (f64::from(gc.state().level), gc.rolling_success()),
            None => (f64::NAN, f64::NAN),
        };
        let relative = c.goals.distribution != GoalDistribution::Uniform;
        Ok(vec![
            level,
            if relative {
                c.goals.max_angle_rad
            } else {
                f64::NAN
            },
            match c.goals.distribution {
                GoalDistribution::PalmNormal => 0.0,
                GoalDistribution::Tilted => c.goals.max_axis_tilt_rad,
                GoalDistribution::Uniform => f64::NAN,
            },
            c.termination.success_threshold_rad,
            rolling,
            c.gravity_z_m_s2,
            self.stats.falls as f64,
            self.stats.instabilities as f64,
            self.stats.nan_actions as f64,
        ])
    }

    fn iteration_metric_totals(&self) -> Vec<bool> {
        ITERATION_METRICS
            .iter()
            .map(|name| name.ends_with("_total"))
            .collect()
    }

    fn follow_curricula(&mut self, followed: bool) {
        self.curricula_followed = followed;
    }

    fn record_outcomes(&mut self, successes: &[bool]) -> Result<(), EnvError> {
        for &success in successes {
            self.record_outcome(success);
        }
        Ok(())
    }

    fn training_state(&self) -> serde_json::Value {
        serde_json::json!({
            "goal_curriculum": self.goal_curriculum.as_ref().map(|c| c.state()),
            "gravity_curriculum": self.gravity_curriculum,
        })
    }

    fn restore_training_state(&mut self, state: &serde_json::Value) -> Result<(), EnvError> {
        let bad = |what: &str, e: String| EnvError::Setup(format!("saved {what} state: {e}"));
        if let (Some(c), Some(saved)) = (
            self.goal_curriculum.as_mut(),
            state.get("goal_curriculum").filter(|v| !v.is_null()),
        ) {
            let saved: GoalCurriculumState = serde_json::from_value(saved.clone())
                .map_err(|e| bad("goal curriculum", e.to_string()))?;
            c.restore(saved)
                .map_err(|e| bad("goal curriculum", e.to_string()))?;
            let s = c.state().clone();
            apply_goal_level(&mut self.shared.config, &s);
        }
        if let Some(saved) = state.get("gravity_curriculum").filter(|v| !v.is_null()) {
            if self.gravity_curriculum.is_some() {
                let g: GravityCurriculum = serde_json::from_value(saved.clone())
                    .map_err(|e| bad("gravity curriculum", e.to_string()))?;
                let gz = g.gravity_z_m_s2();
                self.gravity_curriculum = Some(g);
                self.set_gravity_z(gz).map_err(EnvError::from)?;
            }
        }
        Ok(())
    }

    fn run_state(&self) -> Result<Option<serde_json::Value>, EnvError> {
        serde_json::to_value(self.snapshot())
            .map(Some)
            .map_err(|e| EnvError::Setup(format!("cannot save the run state: {e}")))
    }

    fn restore_run_state(&mut self, state: &serde_json::Value) -> Result<(), EnvError> {
        let snapshot = EnvSnapshot::deserialize(state)
            .map_err(|e| EnvError::Setup(format!("saved run state: {e}")))?;
        self.restore_snapshot(&snapshot).map_err(EnvError::from)
    }
}
