//! Task selection and every tunable number of the four task settings, with the paper's values
//! as defaults (CoRL 2021, method section, setup section and appendix tables).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::curriculum::GravityCurriculumConfig;
use crate::error::TaskError;
use crate::goal_curriculum::GoalCurriculumConfig;
use crate::goals::{GoalConfig, GoalDistribution};
use crate::randomization::RandomizationConfig;
use crate::reward::{LiftReward, ReorientReward};

mod kind;
mod sections;

pub use kind::TaskKind;
pub use sections::{
    ChamferConfig, ControlConfig, PointsConfig, StateBankSource, TerminationConfig,
    MIN_POINTS_IMAGE_PX,
};

/// Everything that defines one task setting (serde: the `[task]` table of a config file and
/// `--set task.KEY=VALUE`; see [`TaskConfig::with_overrides`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// Which task: hand orientation, table, reward.
    pub kind: TaskKind,
    /// How actions become actuator targets.
    pub control: ControlConfig,
    /// How goal orientations are drawn (paper: uniform SO(3) at the reset).
    pub goals: GoalConfig,
    /// Training curriculum from easy goals and a loose threshold to `goals` and
    /// `termination.success_threshold_rad`; `None` (the paper) trains on the target directly.
    pub goal_curriculum: Option<GoalCurriculumConfig>,
    /// Coefficients of the reorientation reward (Eq. 1).
    pub reorient_reward: ReorientReward,
    /// Coefficients of the lifting reward (Eq. 2).
    pub lift_reward: LiftReward,
    /// Episode length, success and fall conditions.
    pub termination: TerminationConfig,
    /// Domain randomization (paper Table 5); `None` turns it off.
    pub randomization: Option<RandomizationConfig>,
    /// Vertical gravity component at start, m/s² (−9.81; the curriculum starts at +1).
    pub gravity_z_m_s2: f64,
    /// Gravity curriculum settings for the trainer (Algorithm 1); the env does not run it.
    pub gravity_curriculum: Option<GravityCurriculumConfig>,
    /// Side of the square the object's centre-of-mass xy is drawn from, m (paper: 0.09).
    pub spawn_square_m: f64,
    /// Height of the object's centre of mass above the hand base in the palm-up task, m
    /// (paper: 0.13).
    pub spawn_height_up_m: f64,
    /// Initial states for `DownAir`.
    pub state_bank: StateBankSource,
    /// Cameras and point clouds of the `points` observation space.
    #[serde(default)]
    pub points: PointsConfig,
}

impl TaskConfig {
    /// The paper's settings for a task, randomization off: the task module's
    /// `default_config()` ([`crate::up`], [`crate::down_table`], [`crate::down_air`],
    /// [`crate::lift`]).
    pub fn new(kind: TaskKind) -> Self {
        match kind {
            TaskKind::Up => crate::up::default_config(),
            TaskKind::DownTable => crate::down_table::default_config(),
            TaskKind::DownAir => crate::down_air::default_config(),
            TaskKind::Lift => crate::lift::default_config(),
        }
    }

    /// What the paper's four settings share; each task module starts from it.
    pub(crate) fn paper_base(kind: TaskKind) -> Self {
        Self {
            kind,
            control: ControlConfig::default(),
            goals: GoalConfig::default(),
            goal_curriculum: None,
            reorient_reward: ReorientReward::default(),
            lift_reward: LiftReward::default(),
            termination: TerminationConfig::default(),
            randomization: None,
            gravity_z_m_s2: -9.81,
            gravity_curriculum: None,
            spawn_square_m: 0.09,
            spawn_height_up_m: 0.13,
            state_bank: StateBankSource::default(),
            points: PointsConfig::default(),
        }
    }

    /// Checks that every number is usable.
    pub fn validate(&self) -> Result<(), TaskError> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(TaskError::InvalidConfig {
                    field,
                    reason: format!("must be finite and > 0, got {v}"),
                })
            }
        };
        positive(
            "control.action_speed_rad_s",
            self.control.action_speed_rad_s,
        )?;
        positive(
            "control.max_target_change_rad",
            self.control.max_target_change_rad,
        )?;
        positive(
            "termination.success_threshold_rad",
            self.termination.success_threshold_rad,
        )?;
        positive(
            "termination.fall_distance_m",
            self.termination.fall_distance_m,
        )?;
        positive("spawn_square_m", self.spawn_square_m)?;
        positive("spawn_height_up_m", self.spawn_height_up_m)?;
        if let Some(ch) = &self.termination.chamfer {
            positive("termination.chamfer.threshold", ch.threshold)?;
            if ch.num_points == 0 {
                return Err(TaskError::InvalidConfig {
                    field: "termination.chamfer.num_points",
                    reason: "must be at least 1".into(),
                });
            }
        }
        if self.termination.max_episode_steps == 0 {
            return Err(TaskError::InvalidConfig {
                field: "termination.max_episode_steps",
                reason: "must be at least 1".into(),
            });
        }
        if !self.gravity_z_m_s2.is_finite() {
            return Err(TaskError::InvalidConfig {
                field: "gravity_z_m_s2",
                reason: "must be finite".into(),
            });
        }
        self.reorient_reward.validate()?;
        self.lift_reward.validate()?;
        if let Some(dr) = &self.randomization {
            dr.validate()?;
        }
        if let Some(c) = &self.gravity_curriculum {
            c.validate()?;
        }
        self.goals.validate()?;
        if let Some(c) = &self.goal_curriculum {
            c.validate()?;
        }
        self.control.validate()?;
        self.points.validate()
    }

    /// The paper's settings (the same as [`TaskConfig::new`]).
    pub fn paper(kind: TaskKind) -> Self {
        Self::new(kind)
    }

    /// The recipe that learns on a small CPU budget (docs/training.md, "The PPO recipe"): the
    /// task module's `recommended()`. Evaluation with `--protocol paper` still measures the
    /// paper's task.
    pub fn recommended(kind: TaskKind) -> Self {
        match kind {
            TaskKind::Up => crate::up::recommended(),
            TaskKind::DownTable => crate::down_table::recommended(),
            TaskKind::DownAir => crate::down_air::recommended(),
            TaskKind::Lift => crate::lift::recommended(),
        }
    }

    /// What the four recipes share, on the task's paper settings: an action penalty of −0.01
    /// (the paper's −0.1 over 20 actions outweighs the rotation reward far from the goal, so
    /// holding still wins), and for the reorientation tasks goals drawn after the object
    /// settles (`settle_steps` control steps), resampled on success, and a curriculum from yaw
    /// goals within 1 rad at θ̄ = 0.4 to the paper's uniform SO(3) goals at θ̄ = 0.1.
    pub(crate) fn recipe_base(kind: TaskKind, settle_steps: usize) -> Self {
        let mut c = Self::new(kind);
        c.reorient_reward.action_coef = -0.01;
        c.lift_reward.action_coef = -0.01;
        if kind.is_reorientation() {
            c.goals = GoalConfig {
                distribution: GoalDistribution::Uniform,
                settle_steps,
                resample_on_success: true,
                exclude_start_within_threshold: true,
                ..GoalConfig::default()
            };
            c.goal_curriculum = Some(GoalCurriculumConfig::default());
        }
        c
    }

    /// The configuration as JSON with every optional section filled with its defaults: the
    /// set of valid keys for [`with_overrides`](Self::with_overrides).
    pub fn schema(kind: TaskKind) -> serde_json::Value {
        let mut full = Self::new(kind);
        full.randomization = Some(RandomizationConfig::default());
        full.gravity_curriculum = Some(GravityCurriculumConfig::default());
        full.goal_curriculum = Some(GoalCurriculumConfig::default());
        full.termination.chamfer = Some(ChamferConfig::default());
        full.control.physics_substeps = Some(4);
        full.state_bank.path = Some(PathBuf::new());
        serde_json::to_value(full).unwrap_or(serde_json::Value::Null)
    }

    /// Applies a config file's `[task]` table, then `KEY=VALUE` overrides (dotted keys, values
    /// parsed as JSON), and validates. An optional section set to `null` is off; setting one of
    /// its keys turns it on with defaults for the rest. The task kind comes from `--task` and
    /// cannot be changed here.
    pub fn with_overrides<S: AsRef<str>>(
        &self,
        table: Option<&serde_json::Value>,
        overrides: &[S],
    ) -> Result<Self, TaskError> {
        use inhand_core::overrides::{merge_table, set_path, split_key_value};
        let invalid = |reason: String| TaskError::InvalidConfig {
            field: "task",
            reason,
        };
        let schema = Self::schema(self.kind);
        let mut value = serde_json::to_value(self).map_err(|e| invalid(e.to_string()))?;
        if let Some(table) = table {
            merge_table(&mut value, &schema, table).map_err(|e| invalid(e.to_string()))?;
        }
        for item in overrides {
            let (key, v) = split_key_value(item.as_ref()).map_err(|e| invalid(e.to_string()))?;
            set_path(&mut value, &schema, key, v).map_err(|e| invalid(e.to_string()))?;
        }
        let cfg: Self = serde_json::from_value(value).map_err(|e| invalid(e.to_string()))?;
        if cfg.kind != self.kind {
            return Err(invalid(format!(
                "`kind` is {} from --task and cannot be changed to {} by the config",
                self.kind, cfg.kind
            )));
        }
        cfg.validate()?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_names_round_trip_and_unknown_is_typed() {
        for (kind, name) in TaskKind::ALL {
            assert_eq!(name.parse::<TaskKind>().unwrap(), kind);
            assert_eq!(kind.to_string(), name);
        }
        match "sideways".parse::<TaskKind>() {
            Err(TaskError::UnknownTask { name, known }) => {
                assert_eq!(name, "sideways");
                assert_eq!(known.len(), 4);
            }
            other => panic!("expected UnknownTask, got {other:?}"),
        }
    }

    #[test]
    fn defaults_are_the_papers_and_validate() {
        for (kind, _) in TaskKind::ALL {
            let c = TaskConfig::new(kind);
            c.validate().unwrap();
            assert_eq!(c.termination.max_episode_steps, 300);
            assert_eq!(c.termination.success_threshold_rad, 0.1);
            assert_eq!(c.control.max_target_change_rad, 0.33);
        }
        let mut bad = TaskConfig::new(TaskKind::Up);
        bad.termination.fall_distance_m = f64::NAN;
        assert!(matches!(
            bad.validate(),
            Err(TaskError::InvalidConfig { .. })
        ));
    }

    #[test]
    fn every_knob_is_reachable_by_key_and_bad_keys_are_named() {
        let base = TaskConfig::recommended(TaskKind::Up);
        let table = serde_json::json!({
            "goals": {"distribution": "palm_normal", "min_angle_rad": 0.6},
            "termination": {"max_episode_steps": 200},
        });
        let c = base
            .with_overrides(
                Some(&table),
                &[
                    "reorient_reward.action_coef=-0.02",
                    "randomization.observation_noise=0.002",
                    "control.physics_substeps=8",
                    "goal_curriculum.window_episodes=64",
                ],
            )
            .unwrap();
        assert_eq!(c.goals.distribution, GoalDistribution::PalmNormal);
        assert_eq!(c.goals.min_angle_rad, 0.6);
        assert_eq!(c.termination.max_episode_steps, 200);
        assert_eq!(c.reorient_reward.action_coef, -0.02);
        // Setting one key of an off section turns it on with the paper's other values.
        let dr = c.randomization.as_ref().expect("randomization on");
        assert_eq!(dr.observation_noise, 0.002);
        assert_eq!(dr.object_mass_scale, [0.5, 1.5]);
        assert_eq!(c.control.physics_substeps, Some(8));
        assert_eq!(
            c.goal_curriculum.as_ref().map(|g| g.window_episodes),
            Some(64)
        );
        let off = c.with_overrides(None, &["goal_curriculum=null"]).unwrap();
        assert!(off.goal_curriculum.is_none());
        // Round trip through JSON (checkpoints record it).
        let back: TaskConfig = serde_json::from_value(serde_json::to_value(&c).unwrap()).unwrap();
        assert_eq!(back, c);

        let err = base
            .with_overrides(None, &["termination.sucess_threshold_rad=0.2"])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("termination.sucess_threshold_rad")
                && err.contains("success_threshold_rad")
                && err.contains("max_episode_steps"),
            "{err}"
        );
        let err = base
            .with_overrides(None, &["goals.distribution=sideways"])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("sideways") && err.contains("palm_normal"),
            "{err}"
        );
        let err = base
            .with_overrides(None, &["goals.max_angle_rad=4"])
            .unwrap_err()
            .to_string();
        assert!(err.contains("goals.max_angle_rad"), "{err}");
        assert!(base.with_overrides(None, &["kind=\"lift\""]).is_err());
        assert!(base.with_overrides(None, &["control=3"]).is_err());
    }

    #[test]
    fn paper_preset_has_no_curriculum_and_uniform_goals() {
        for (kind, _) in TaskKind::ALL {
            let p = TaskConfig::paper(kind);
            assert_eq!(p, TaskConfig::new(kind));
            assert!(p.goal_curriculum.is_none() && p.gravity_curriculum.is_none());
            assert_eq!(p.goals, GoalConfig::default());
            let r = TaskConfig::recommended(kind);
            r.validate().unwrap();
            assert_eq!(r.goal_curriculum.is_some(), kind.is_reorientation());
        }
        assert!(TaskConfig::recommended(TaskKind::DownAir)
            .gravity_curriculum
            .is_some());
    }

    #[test]
    fn a_coarser_physics_step_sets_the_control_period_and_bad_steps_are_refused() {
        let base = TaskConfig::recommended(TaskKind::Up);
        let coarse = base
            .with_overrides(
                None,
                &[
                    "control.physics_timestep_s=0.008333333333333333",
                    "control.physics_substeps=4",
                ],
            )
            .unwrap();
        // Half the physics steps of the 30 Hz default, the same control period.
        assert!(
            (coarse.control.control_period_s() - base.control.control_period_s()).abs() < 1e-12
        );
        let mut physics = inhand_assets::shadow_hand::default_physics();
        coarse.control.apply(&mut physics);
        assert_eq!((physics.substeps, physics.timestep_s), (4, 1.0 / 120.0));
        for bad in ["0.0", "-0.001", "0.05"] {
            let err = base
                .with_overrides(None, &[&format!("control.physics_timestep_s={bad}")])
                .and_then(|c| c.validate().map(|()| c))
                .unwrap_err()
                .to_string();
            assert!(err.contains("control.physics_timestep_s"), "{bad}: {err}");
        }
    }
}
