//! Goal orientations: the paper's uniform SO(3) goals, and goals drawn relative to the object's
//! settled pose (rotations about the palm normal, or about axes tilted from it) that make
//! reorientation learnable in stages on a small budget.
//!
//! The palm normal is the world z axis in every mount (palm up: +z, palm down: −z); a relative
//! goal is `R(axis, ±angle) · q_settled`, so its rotation distance from the settled pose is
//! exactly `angle`. Axes tilted by up to `max_axis_tilt_rad` are uniform on the spherical cap
//! about +z; with the random sign of the angle a tilt of π/2 covers every axis.

use std::f64::consts::{FRAC_PI_2, PI};

use glam::{DQuat, DVec3};
use inhand_core::math::{random_rotation, rotation_distance_rad};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::TaskError;

/// Where goal orientations come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalDistribution {
    /// Uniform over SO(3), independent of the start (the paper's protocol).
    Uniform,
    /// The settled orientation rotated about the palm normal by `|angle| ∈ [min, max]`.
    PalmNormal,
    /// As `PalmNormal`, about an axis tilted from the palm normal by up to
    /// `max_axis_tilt_rad`.
    Tilted,
}

impl GoalDistribution {
    /// Config names of the variants, in declaration order.
    pub const NAMES: [&'static str; 3] = ["uniform", "palm_normal", "tilted"];
}

/// How goals are drawn (defaults: the paper, uniform goals drawn at the reset).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalConfig {
    /// How goal orientations are drawn.
    pub distribution: GoalDistribution,
    /// Smallest rotation from the settled pose of a relative goal, rad.
    pub min_angle_rad: f64,
    /// Largest rotation from the settled pose of a relative goal, rad (≤ π).
    pub max_angle_rad: f64,
    /// Largest tilt of the rotation axis from the palm normal (`tilted`), rad (≤ π/2).
    pub max_axis_tilt_rad: f64,
    /// Control steps the object settles (hand holding its start targets) before the goal is
    /// drawn and the episode starts; 0 draws the goal at the spawn pose (the paper).
    pub settle_steps: usize,
    /// The policy acts during the settle steps (the hand may catch an object that would roll
    /// off) instead of holding its start targets; those steps earn no reward, cannot succeed,
    /// count towards the episode length, and the goal is drawn from the pose they end in.
    /// Without it about 43 % of the cube's drops onto the palm-up hand roll off before the
    /// policy acts (zero actions, 100 episodes).
    pub act_while_settling: bool,
    /// Draw a new goal when one is reached instead of ending the episode (training only:
    /// consecutive goals as in Isaac Gym's Shadow tasks; evaluation ends on success).
    pub resample_on_success: bool,
    /// Redraw goals (up to 16 times) that start within the success threshold, so that no
    /// episode is won by doing nothing.
    pub exclude_start_within_threshold: bool,
}

impl Default for GoalConfig {
    fn default() -> Self {
        Self {
            distribution: GoalDistribution::Uniform,
            min_angle_rad: 0.0,
            max_angle_rad: PI,
            max_axis_tilt_rad: FRAC_PI_2,
            settle_steps: 0,
            act_while_settling: false,
            resample_on_success: false,
            exclude_start_within_threshold: false,
        }
    }
}

impl GoalConfig {
    /// Checks the angle ranges.
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad =
            |field: &'static str, reason: String| Err(TaskError::InvalidConfig { field, reason });
        if !(self.min_angle_rad.is_finite() && self.min_angle_rad >= 0.0) {
            return bad(
                "goals.min_angle_rad",
                format!("must be in [0, π], got {}", self.min_angle_rad),
            );
        }
        if !(self.max_angle_rad >= self.min_angle_rad && self.max_angle_rad <= PI + 1e-9) {
            return bad(
                "goals.max_angle_rad",
                format!(
                    "must be in [min_angle_rad = {}, π], got {}",
                    self.min_angle_rad, self.max_angle_rad
                ),
            );
        }
        if !(0.0..=FRAC_PI_2 + 1e-9).contains(&self.max_axis_tilt_rad) {
            return bad(
                "goals.max_axis_tilt_rad",
                format!("must be in [0, π/2], got {}", self.max_axis_tilt_rad),
            );
        }
        if self.settle_steps > 10_000 {
            return bad(
                "goals.settle_steps",
                format!("must be at most 10000, got {}", self.settle_steps),
            );
        }
        Ok(())
    }

    /// Draws a goal for an object whose orientation is `current`; goals within
    /// `threshold_rad` of it are redrawn when `exclude_start_within_threshold` is set.
    pub fn sample<R: Rng + ?Sized>(
        &self,
        current: DQuat,
        threshold_rad: f64,
        rng: &mut R,
    ) -> DQuat {
        const ATTEMPTS: usize = 16;
        let mut goal = self.sample_once(current, rng);
        if self.exclude_start_within_threshold {
            for _ in 1..ATTEMPTS {
                if rotation_distance_rad(current, goal) > threshold_rad {
                    break;
                }
                goal = self.sample_once(current, rng);
            }
        }
        goal
    }

    fn sample_once<R: Rng + ?Sized>(&self, current: DQuat, rng: &mut R) -> DQuat {
        let axis = match self.distribution {
            GoalDistribution::Uniform => return random_rotation(rng),
            GoalDistribution::PalmNormal => DVec3::Z,
            GoalDistribution::Tilted => {
                let cos_tilt = rng.gen_range(self.max_axis_tilt_rad.cos()..=1.0);
                let sin_tilt = (1.0 - cos_tilt * cos_tilt).max(0.0).sqrt();
                let azimuth = rng.gen_range(0.0..2.0 * PI);
                DVec3::new(sin_tilt * azimuth.cos(), sin_tilt * azimuth.sin(), cos_tilt)
            }
        };
        let magnitude = if self.max_angle_rad > self.min_angle_rad {
            rng.gen_range(self.min_angle_rad..=self.max_angle_rad)
        } else {
            self.min_angle_rad
        };
        let angle = if rng.gen_bool(0.5) {
            magnitude
        } else {
            -magnitude
        };
        (DQuat::from_axis_angle(axis, angle) * current).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn relative_goals_are_the_asked_angle_from_the_settled_pose() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let current = DQuat::from_rotation_x(0.7) * DQuat::from_rotation_y(-0.3);
        for distribution in [GoalDistribution::PalmNormal, GoalDistribution::Tilted] {
            let goals = GoalConfig {
                distribution,
                min_angle_rad: 0.6,
                max_angle_rad: 1.5,
                max_axis_tilt_rad: 0.5,
                ..GoalConfig::default()
            };
            for _ in 0..200 {
                let g = goals.sample(current, 0.1, &mut rng);
                let d = rotation_distance_rad(current, g);
                assert!(
                    (0.6 - 1e-9..=1.5 + 1e-9).contains(&d),
                    "{distribution:?}: {d}"
                );
                let delta = g * current.inverse();
                let (axis, _) = delta.to_axis_angle();
                let tilt = axis.z.abs().min(1.0).acos();
                match distribution {
                    GoalDistribution::PalmNormal => assert!(tilt < 1e-6, "tilt {tilt}"),
                    _ => assert!(tilt <= 0.5 + 1e-6, "tilt {tilt}"),
                }
            }
        }
    }

    #[test]
    fn uniform_goals_cover_so3_and_exclusion_keeps_them_away_from_the_start() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let goals = GoalConfig {
            exclude_start_within_threshold: true,
            ..GoalConfig::default()
        };
        let current = DQuat::IDENTITY;
        let n = 4000;
        let mean: f64 = (0..n)
            .map(|_| rotation_distance_rad(current, goals.sample(current, 1.0, &mut rng)))
            .inspect(|&d| assert!(d > 1.0, "excluded goal drawn: {d}"))
            .sum::<f64>()
            / n as f64;
        // Uniform SO(3): mean distance π/2 + 2/π ≈ 2.21 rad; without angles below 1 rad it is
        // a little larger.
        assert!((2.2..2.45).contains(&mean), "mean {mean}");
    }

    #[test]
    fn bad_ranges_are_rejected_by_name() {
        let bad = GoalConfig {
            min_angle_rad: 2.0,
            max_angle_rad: 1.0,
            ..GoalConfig::default()
        };
        match bad.validate() {
            Err(TaskError::InvalidConfig { field, .. }) => assert_eq!(field, "goals.max_angle_rad"),
            other => panic!("{other:?}"),
        }
        assert!(GoalConfig::default().validate().is_ok());
    }
}
