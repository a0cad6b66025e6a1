//! Rewards of the paper (appendix, "Training details").
//!
//! Reorientation, Eq. 1: `r = c_θ1 / (|Δθ| + ε_θ) + c_θ2·𝟙(|Δθ| < θ̄) + c_3·‖a‖²`.
//! Lifting, Eq. 2: `r = c_h1 / (|Δh| + ε_h) + c_h2·𝟙(|Δh| < h̄) + c_3·‖a‖²` with
//! `Δh = max(z_base − z_object, 0)`.
//!
//! The hyperparameter table prints `c_3 = 0.1` while the text requires `c_3 < 0`; we use
//! `c_3 = −0.1` (a penalty). `a` is the normalized policy action in `[−1, 1]^20`.
//!
//! Beyond the paper, Eq. 1 may carry a progress term `c_p·(|Δθ_{t−1}| − |Δθ_t|)` (off by
//! default): the rotation towards the goal made by this step, which pays for speed directly
//! rather than through the slower discounted sum of the distance term.

use crate::error::TaskError;

/// Coefficients of Eq. 1.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReorientReward {
    /// Distance coefficient `c_θ1` (paper: 1), reward·rad.
    pub c_theta1: f64,
    /// Success bonus `c_θ2` (paper: 800).
    pub c_theta2: f64,
    /// Distance offset `ε_θ`, rad (paper: 0.1).
    pub epsilon_theta_rad: f64,
    /// Bonus threshold θ̄ of the indicator, rad (paper: 0.1, the success threshold).
    pub bonus_threshold_rad: f64,
    /// Action penalty coefficient `c_3` (negative).
    pub action_coef: f64,
    /// Progress coefficient `c_p` per rad of rotation distance closed in one step (0: the
    /// paper's Eq. 1).
    pub progress_coef: f64,
}

impl Default for ReorientReward {
    fn default() -> Self {
        Self {
            c_theta1: 1.0,
            c_theta2: 800.0,
            epsilon_theta_rad: 0.1,
            bonus_threshold_rad: 0.1,
            action_coef: -0.1,
            progress_coef: 0.0,
        }
    }
}

impl ReorientReward {
    /// Eq. 1 for a rotation distance and an action.
    pub fn reward(&self, delta_theta_rad: f64, action: &[f32]) -> f64 {
        let dt = delta_theta_rad.abs();
        let bonus = if dt < self.bonus_threshold_rad {
            self.c_theta2
        } else {
            0.0
        };
        self.c_theta1 / (dt + self.epsilon_theta_rad) + bonus + self.action_coef * sq_norm(action)
    }

    /// The progress term for a step from `previous_rad` to `delta_theta_rad` towards the same
    /// goal; zero when there is no previous distance (the step that drew the goal).
    pub fn progress(&self, previous_rad: Option<f64>, delta_theta_rad: f64) -> f64 {
        previous_rad.map_or(0.0, |previous| {
            self.progress_coef * (previous.abs() - delta_theta_rad.abs())
        })
    }

    /// Checks the coefficients: all finite, `c_θ1, c_θ2 ≥ 0`, `ε_θ, θ̄ > 0`, `c_3 ≤ 0`,
    /// `c_p ≥ 0`.
    pub fn validate(&self) -> Result<(), TaskError> {
        if !(self.progress_coef.is_finite() && self.progress_coef >= 0.0) {
            return Err(TaskError::InvalidConfig {
                field: "reorient_reward.progress_coef",
                reason: format!("need a finite value >= 0; got {}", self.progress_coef),
            });
        }
        check_coefficients(
            "reorient_reward",
            self.c_theta1,
            self.c_theta2,
            self.epsilon_theta_rad,
            self.bonus_threshold_rad,
            self.action_coef,
        )
    }
}

/// Coefficients of Eq. 2.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiftReward {
    /// Height coefficient `c_h1` (default 0.05), reward·m.
    pub c_h1: f64,
    /// Success bonus `c_h2` (default 800).
    pub c_h2: f64,
    /// Height offset `ε_h`, m (default 0.02).
    pub epsilon_h_m: f64,
    /// Height-difference threshold h̄, m.
    pub threshold_m: f64,
    /// Action penalty coefficient `c_3` (negative).
    pub action_coef: f64,
}

impl Default for LiftReward {
    fn default() -> Self {
        Self {
            c_h1: 0.05,
            c_h2: 800.0,
            epsilon_h_m: 0.02,
            threshold_m: 0.04,
            action_coef: -0.1,
        }
    }
}

impl LiftReward {
    /// `Δh = max(z_base − z_object, 0)`, m.
    pub fn height_gap_m(base_z_m: f64, object_z_m: f64) -> f64 {
        (base_z_m - object_z_m).max(0.0)
    }

    /// Eq. 2 for a height gap `Δh` and an action.
    pub fn reward(&self, height_gap_m: f64, action: &[f32]) -> f64 {
        let dh = height_gap_m.abs();
        let bonus = if dh < self.threshold_m {
            self.c_h2
        } else {
            0.0
        };
        self.c_h1 / (dh + self.epsilon_h_m) + bonus + self.action_coef * sq_norm(action)
    }

    /// Checks the coefficients: all finite, `c_h1, c_h2 ≥ 0`, `ε_h, h̄ > 0`, `c_3 ≤ 0`.
    pub fn validate(&self) -> Result<(), TaskError> {
        check_coefficients(
            "lift_reward",
            self.c_h1,
            self.c_h2,
            self.epsilon_h_m,
            self.threshold_m,
            self.action_coef,
        )
    }
}

fn sq_norm(action: &[f32]) -> f64 {
    action.iter().map(|&a| f64::from(a) * f64::from(a)).sum()
}

fn check_coefficients(
    field: &'static str,
    c1: f64,
    c2: f64,
    eps: f64,
    threshold: f64,
    action_coef: f64,
) -> Result<(), TaskError> {
    let ok = [c1, c2, eps, threshold, action_coef]
        .iter()
        .all(|v| v.is_finite())
        && c1 >= 0.0
        && c2 >= 0.0
        && eps > 0.0
        && threshold > 0.0
        && action_coef <= 0.0;
    if ok {
        Ok(())
    } else {
        Err(TaskError::InvalidConfig {
            field,
            reason: format!(
                "need finite c1 >= 0, c2 >= 0, epsilon > 0, threshold > 0, action coefficient <= 0; got {c1}, {c2}, {eps}, {threshold}, {action_coef}"
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq1_values() {
        let r = ReorientReward::default();
        let zero = [0.0f32; 20];
        // Far from the goal: only the shaping term.
        assert!((r.reward(0.9, &zero) - 1.0 / 1.0).abs() < 1e-12);
        // Inside θ̄: shaping + 800.
        assert!((r.reward(0.05, &zero) - (1.0 / 0.15 + 800.0)).abs() < 1e-9);
        // Exactly at θ̄ the strict indicator is off.
        assert!((r.reward(0.1, &zero) - 5.0).abs() < 1e-9);
        // Sign of Δθ does not matter.
        assert_eq!(r.reward(-0.3, &zero), r.reward(0.3, &zero));
        // Action penalty −0.1·‖a‖²: twenty actions of 0.5 → −0.1·5.
        let a = [0.5f32; 20];
        assert!((r.reward(0.9, &a) - (1.0 - 0.5)).abs() < 1e-9);
    }

    #[test]
    fn eq2_values() {
        let r = LiftReward::default();
        let zero = [0.0f32; 20];
        assert_eq!(LiftReward::height_gap_m(0.0, -0.1), 0.1);
        assert_eq!(LiftReward::height_gap_m(0.0, 0.05), 0.0);
        assert!((r.reward(0.1, &zero) - 0.05 / 0.12).abs() < 1e-12);
        assert!((r.reward(0.03, &zero) - (0.05 / 0.05 + 800.0)).abs() < 1e-9);
        let a = [1.0f32; 20];
        assert!((r.reward(0.1, &a) - (0.05 / 0.12 - 2.0)).abs() < 1e-9);
    }

    #[test]
    fn progress_pays_for_distance_closed_and_is_off_by_default() {
        let off = ReorientReward::default();
        assert_eq!(off.progress(Some(1.0), 0.5), 0.0);
        let on = ReorientReward {
            progress_coef: 200.0,
            ..Default::default()
        };
        assert!((on.progress(Some(1.0), 0.9) - 20.0).abs() < 1e-9);
        // Moving away costs as much as moving closer pays.
        assert!((on.progress(Some(0.9), 1.0) + 20.0).abs() < 1e-9);
        // No previous distance: the step that drew the goal earns nothing.
        assert_eq!(on.progress(None, 0.2), 0.0);
        let bad = ReorientReward {
            progress_coef: -1.0,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        assert!(on.validate().is_ok());
    }

    #[test]
    fn positive_action_coefficient_is_rejected() {
        let r = ReorientReward {
            action_coef: 0.1,
            ..Default::default()
        };
        assert!(r.validate().is_err());
        assert!(ReorientReward::default().validate().is_ok());
        assert!(LiftReward::default().validate().is_ok());
    }
}
