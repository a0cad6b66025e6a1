//! The goal curriculum: success first made reachable, then made hard, without changing what the
//! final evaluation measures.
//!
//! The task's [`GoalConfig`] and success threshold are the *target*. The curriculum starts from
//! goals about the palm normal within `start_max_angle_rad` and a loose threshold
//! (`start_threshold_rad`, the reward's bonus threshold follows it), and advances one level each
//! time the success rate of the last `window_episodes` training episodes reaches
//! `advance_success_rate`:
//!
//! 1. the largest angle about the palm normal grows by `angle_step_rad` up to the target's
//!    `max_angle_rad`;
//! 2. if the target is `tilted` or `uniform`: the axis tilt grows by `tilt_step_rad` up to the
//!    target's tilt (π/2 for uniform);
//! 3. if the target is `uniform`: uniform SO(3) goals;
//! 4. the threshold shrinks by `threshold_step_rad` down to the target's.
//!
//! The window is cleared at every advance, so each level is judged on its own episodes. The
//! state is serde so a resumed run continues at the same level.

use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

use crate::error::TaskError;
use crate::goals::{GoalConfig, GoalDistribution};

/// Settings of the goal curriculum.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalCurriculumConfig {
    /// Training episodes the rolling success rate is taken over.
    pub window_episodes: usize,
    /// Rolling success rate that advances one level.
    pub advance_success_rate: f64,
    /// Largest angle about the palm normal at the first level, rad.
    pub start_max_angle_rad: f64,
    /// Growth of the largest angle per level, rad.
    pub angle_step_rad: f64,
    /// Growth of the axis tilt per level, rad (`tilted` and `uniform` targets).
    pub tilt_step_rad: f64,
    /// Success (and bonus) threshold at the first level, rad.
    pub start_threshold_rad: f64,
    /// Shrinkage of the threshold per level, rad.
    pub threshold_step_rad: f64,
}

impl Default for GoalCurriculumConfig {
    fn default() -> Self {
        Self {
            window_episodes: 512,
            advance_success_rate: 0.45,
            start_max_angle_rad: 1.0,
            angle_step_rad: 0.25,
            tilt_step_rad: 0.25,
            start_threshold_rad: 0.4,
            threshold_step_rad: 0.1,
        }
    }
}

impl GoalCurriculumConfig {
    /// Checks that the angles and steps are finite and positive, the window non-empty and
    /// the advance rate in `(0, 1]`.
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad = |field: &'static str, v: f64| {
            Err(TaskError::InvalidConfig {
                field,
                reason: format!("must be finite and > 0, got {v}"),
            })
        };
        for (field, v) in [
            (
                "goal_curriculum.start_max_angle_rad",
                self.start_max_angle_rad,
            ),
            ("goal_curriculum.angle_step_rad", self.angle_step_rad),
            ("goal_curriculum.tilt_step_rad", self.tilt_step_rad),
            (
                "goal_curriculum.start_threshold_rad",
                self.start_threshold_rad,
            ),
            (
                "goal_curriculum.threshold_step_rad",
                self.threshold_step_rad,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v);
            }
        }
        if self.window_episodes == 0 {
            return Err(TaskError::InvalidConfig {
                field: "goal_curriculum.window_episodes",
                reason: "must be at least 1".into(),
            });
        }
        if !(self.advance_success_rate > 0.0 && self.advance_success_rate <= 1.0) {
            return Err(TaskError::InvalidConfig {
                field: "goal_curriculum.advance_success_rate",
                reason: format!("must be in (0, 1], got {}", self.advance_success_rate),
            });
        }
        Ok(())
    }
}

/// Where the curriculum stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalCurriculumState {
    /// Levels advanced so far (0 at the start).
    pub level: u32,
    /// Current goal distribution and its ranges.
    pub goals: GoalConfig,
    /// Current success (and bonus) threshold, rad.
    pub threshold_rad: f64,
    /// Outcomes of the training episodes since the last advance (newest last).
    pub window: Vec<bool>,
}

/// The curriculum: its settings, the target it walks to, and its state.
#[derive(Clone, Debug)]
pub struct GoalCurriculum {
    config: GoalCurriculumConfig,
    target_goals: GoalConfig,
    target_threshold_rad: f64,
    state: GoalCurriculumState,
}

impl GoalCurriculum {
    /// Starts at the first level for a target distribution and threshold.
    pub fn new(
        config: GoalCurriculumConfig,
        target_goals: &GoalConfig,
        target_threshold_rad: f64,
    ) -> Result<Self, TaskError> {
        config.validate()?;
        let start_max = config
            .start_max_angle_rad
            .max(target_goals.min_angle_rad)
            .min(target_goals.max_angle_rad.max(target_goals.min_angle_rad));
        let goals = GoalConfig {
            distribution: GoalDistribution::PalmNormal,
            max_angle_rad: start_max,
            max_axis_tilt_rad: 0.0,
            ..target_goals.clone()
        };
        let threshold_rad = config.start_threshold_rad.max(target_threshold_rad);
        Ok(Self {
            state: GoalCurriculumState {
                level: 0,
                goals,
                threshold_rad,
                window: Vec::new(),
            },
            config,
            target_goals: target_goals.clone(),
            target_threshold_rad,
        })
    }

    /// Where the curriculum stands.
    pub fn state(&self) -> &GoalCurriculumState {
        &self.state
    }

    /// Continues from a saved state (its goals are checked like a config's).
    pub fn restore(&mut self, state: GoalCurriculumState) -> Result<(), TaskError> {
        state.goals.validate()?;
        if !(state.threshold_rad.is_finite() && state.threshold_rad > 0.0) {
            return Err(TaskError::InvalidConfig {
                field: "goal_curriculum state threshold_rad",
                reason: format!("must be > 0, got {}", state.threshold_rad),
            });
        }
        self.state = state;
        Ok(())
    }

    /// Whether every level has been passed (the target distribution and threshold are on).
    pub fn finished(&self) -> bool {
        self.next_level().is_none()
    }

    /// Rolling success rate of the current level's window (NaN when empty).
    pub fn rolling_success(&self) -> f64 {
        let w = &self.state.window;
        if w.is_empty() {
            return f64::NAN;
        }
        w.iter().filter(|&&s| s).count() as f64 / w.len() as f64
    }

    /// Records finished training episodes; returns true when the level advanced.
    pub fn record(&mut self, successes: impl IntoIterator<Item = bool>) -> bool {
        let cap = self.config.window_episodes;
        for s in successes {
            self.state.window.push(s);
        }
        let excess = self.state.window.len().saturating_sub(cap);
        self.state.window.drain(..excess);
        if self.state.window.len() < cap
            || self.rolling_success() < self.config.advance_success_rate
        {
            return false;
        }
        match self.next_level() {
            Some((goals, threshold_rad)) => {
                self.state.goals = goals;
                self.state.threshold_rad = threshold_rad;
                self.state.level += 1;
                self.state.window.clear();
                true
            }
            None => false,
        }
    }

    /// The level after the current one.
    fn next_level(&self) -> Option<(GoalConfig, f64)> {
        let target = &self.target_goals;
        let now = &self.state.goals;
        let eps = 1e-9;
        let target_tilt = match target.distribution {
            GoalDistribution::PalmNormal => 0.0,
            GoalDistribution::Tilted => target.max_axis_tilt_rad,
            GoalDistribution::Uniform => FRAC_PI_2,
        };
        if now.distribution != GoalDistribution::Uniform {
            if now.max_angle_rad + eps < target.max_angle_rad {
                let goals = GoalConfig {
                    max_angle_rad: (now.max_angle_rad + self.config.angle_step_rad)
                        .min(target.max_angle_rad),
                    ..now.clone()
                };
                return Some((goals, self.state.threshold_rad));
            }
            if now.max_axis_tilt_rad + eps < target_tilt {
                let goals = GoalConfig {
                    distribution: GoalDistribution::Tilted,
                    max_axis_tilt_rad: (now.max_axis_tilt_rad + self.config.tilt_step_rad)
                        .min(target_tilt),
                    ..now.clone()
                };
                return Some((goals, self.state.threshold_rad));
            }
            if target.distribution != now.distribution
                && target.distribution != GoalDistribution::PalmNormal
            {
                return Some((target.clone(), self.state.threshold_rad));
            }
        }
        if self.state.threshold_rad > self.target_threshold_rad + eps {
            let t = (self.state.threshold_rad - self.config.threshold_step_rad)
                .max(self.target_threshold_rad);
            return Some((now.clone(), t));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn walk(target: GoalConfig, threshold: f64) -> Vec<(GoalDistribution, f64, f64, f64)> {
        let cfg = GoalCurriculumConfig {
            window_episodes: 4,
            advance_success_rate: 0.5,
            start_max_angle_rad: 1.0,
            angle_step_rad: 1.0,
            tilt_step_rad: 1.0,
            start_threshold_rad: 0.4,
            threshold_step_rad: 0.15,
        };
        let mut c = GoalCurriculum::new(cfg, &target, threshold).unwrap();
        let mut levels = Vec::new();
        let snap = |c: &GoalCurriculum| {
            let s = c.state();
            (
                s.goals.distribution,
                s.goals.max_angle_rad,
                s.goals.max_axis_tilt_rad,
                s.threshold_rad,
            )
        };
        levels.push(snap(&c));
        for _ in 0..20 {
            // Three episodes are not a full window; a failing window does not advance.
            assert!(!c.record([true, true, true]));
            assert!(!c.record([false, false, false, false]));
            if c.record([true, true, false, true]) {
                levels.push(snap(&c));
            }
        }
        assert!(c.finished());
        levels
    }

    #[test]
    fn palm_normal_target_grows_the_angle_then_tightens_the_threshold() {
        let target = GoalConfig {
            distribution: GoalDistribution::PalmNormal,
            min_angle_rad: 0.6,
            max_angle_rad: PI,
            ..GoalConfig::default()
        };
        let levels = walk(target, 0.1);
        let angles: Vec<f64> = levels.iter().map(|l| l.1).collect();
        assert_eq!(&angles[..4], &[1.0, 2.0, 3.0, PI]);
        let thresholds: Vec<f64> = levels.iter().map(|l| l.3).collect();
        assert_eq!(thresholds.last().copied(), Some(0.1));
        assert!(thresholds[..4].iter().all(|&t| t == 0.4));
        assert!((thresholds[4] - 0.25).abs() < 1e-12);
        assert!(levels.iter().all(|l| l.0 == GoalDistribution::PalmNormal));
    }

    #[test]
    fn uniform_target_passes_through_tilts() {
        let levels = walk(GoalConfig::default(), 0.4);
        let kinds: Vec<GoalDistribution> = levels.iter().map(|l| l.0).collect();
        assert_eq!(kinds[0], GoalDistribution::PalmNormal);
        assert!(kinds.contains(&GoalDistribution::Tilted));
        assert_eq!(kinds.last().copied(), Some(GoalDistribution::Uniform));
        let tilts: Vec<f64> = levels.iter().map(|l| l.2).collect();
        assert!(tilts.contains(&FRAC_PI_2));
        // Threshold already at the target: no threshold levels.
        assert!(levels.iter().all(|l| l.3 == 0.4));
    }

    #[test]
    fn state_round_trips_through_json() {
        let mut c =
            GoalCurriculum::new(GoalCurriculumConfig::default(), &GoalConfig::default(), 0.1)
                .unwrap();
        c.record([true; 10]);
        let json = serde_json::to_value(c.state()).unwrap();
        let state: GoalCurriculumState = serde_json::from_value(json).unwrap();
        let mut d =
            GoalCurriculum::new(GoalCurriculumConfig::default(), &GoalConfig::default(), 0.1)
                .unwrap();
        d.restore(state).unwrap();
        assert_eq!(d.state(), c.state());
    }
}
