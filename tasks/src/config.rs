//! Task selection and every tunable number of the four task settings, with the paper's values
//! as defaults (CoRL 2021, method section, setup section and appendix tables).

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use inhand_core::geometry::camera::CameraConfig;
use inhand_core::geometry::cloud::CloudConfig;
use serde::{Deserialize, Serialize};

use crate::curriculum::GravityCurriculumConfig;
use crate::error::TaskError;
use crate::goal_curriculum::GoalCurriculumConfig;
use crate::goals::{GoalConfig, GoalDistribution};
use crate::randomization::RandomizationConfig;
use crate::reward::{LiftReward, ReorientReward};

/// The four task settings of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// Reorientation with the palm facing up (paper Fig. 2a).
    Up,
    /// Reorientation with the palm facing down over a table 0.12 m below the hand base (Fig. 2c).
    DownTable,
    /// Reorientation with the palm facing down, no table, reset from a bank of grasps (Fig. 2d).
    DownAir,
    /// Lifting an object from the table with the palm facing down (reward Eq. 2).
    Lift,
}

impl TaskKind {
    /// Every task with its command-line name.
    pub const ALL: [(TaskKind, &'static str); 4] = [
        (TaskKind::Up, "up"),
        (TaskKind::DownTable, "down-table"),
        (TaskKind::DownAir, "down-air"),
        (TaskKind::Lift, "lift"),
    ];

    /// The command-line name (`"up"`, `"down-table"`, `"down-air"`, `"lift"`).
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Up => "up",
            TaskKind::DownTable => "down-table",
            TaskKind::DownAir => "down-air",
            TaskKind::Lift => "lift",
        }
    }

    /// Whether the hand faces down (every task but `Up`).
    pub fn palm_down(self) -> bool {
        !matches!(self, TaskKind::Up)
    }

    /// Whether the scene has a table (`DownTable` and `Lift`).
    pub fn has_table(self) -> bool {
        matches!(self, TaskKind::DownTable | TaskKind::Lift)
    }

    /// Whether the task rewards reorientation (Eq. 1) rather than lifting (Eq. 2).
    pub fn is_reorientation(self) -> bool {
        !matches!(self, TaskKind::Lift)
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TaskKind {
    type Err = TaskError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        TaskKind::ALL
            .iter()
            .find(|(_, name)| *name == s)
            .map(|(kind, _)| *kind)
            .ok_or_else(|| TaskError::UnknownTask {
                name: s.to_string(),
                known: TaskKind::ALL.iter().map(|(_, n)| *n).collect(),
            })
    }
}

/// The relative joint-target control law (paper §2.1): `q_target += clamp(a·v_max·Δt, ±Δq_max)`.
///
/// Choice: the policy's action is normalized to `[−1, 1]` per actuator and scaled by
/// `action_speed_rad_s` (20 rad/s, the Isaac Gym Shadow-hand "dof speed scale") so that a full
/// action moves a target by `20/60 ≈ 0.333` rad per 60 Hz step, which the paper's 0.33 rad clamp
/// then bounds. With raw rad/s actions the action penalty `−0.1‖a‖²` would dwarf every other
/// reward term, so the normalized action is the one penalized and fed back to the policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    /// Joint-target speed commanded by a unit action, rad/s.
    pub action_speed_rad_s: f64,
    /// Largest change of any joint target in one control step, rad (paper: 0.33).
    pub max_target_change_rad: f64,
    /// Physics steps (240 Hz) per control step; `None` keeps the scene's 4 (60 Hz control).
    /// 8 gives 30 Hz, 12 gives 20 Hz (MuJoCo Playground's rate).
    pub physics_substeps: Option<u32>,
}

impl ControlConfig {
    /// Duration of one control step, s: the built-in scenes' 240 Hz physics step times
    /// `physics_substeps` (or the scenes' own 4).
    pub fn control_period_s(&self) -> f64 {
        let mut physics = inhand_assets::shadow_hand::default_physics();
        if let Some(substeps) = self.physics_substeps {
            physics.substeps = substeps;
        }
        physics.control_period_s()
    }
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            action_speed_rad_s: 20.0,
            max_target_change_rad: 0.33,
            physics_substeps: None,
        }
    }
}

/// Optional Chamfer-distance success check (paper §2.2.2, vision experiments).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChamferConfig {
    /// Success when `d_C ≤ threshold` (paper: 0.01, on clouds scaled into the unit sphere; see
    /// [`crate::object_points::rotated_chamfer`] for the per-point mean we use).
    pub threshold: f64,
    /// Surface points sampled per object for the check.
    pub num_points: usize,
}

impl Default for ChamferConfig {
    fn default() -> Self {
        Self {
            threshold: 0.01,
            num_points: 1024,
        }
    }
}

/// When an episode ends.
///
/// Fall rule (the paper only says "the object falls"; our choice): the object has fallen when
/// its centre of mass is farther than `fall_distance_m` from the palm-centre site. The object
/// starts at most ≈0.15 m from that site in every task, a held or resting object stays well
/// inside, and a dropped one crosses the limit within a few control steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerminationConfig {
    /// Success threshold θ̄ on the rotation distance, rad (paper: 0.1; vision: 0.2).
    pub success_threshold_rad: f64,
    /// Also succeed when the Chamfer distance is small enough.
    pub chamfer: Option<ChamferConfig>,
    /// Fall distance from the palm centre, m.
    pub fall_distance_m: f64,
    /// Control steps after which an episode is truncated (paper: 300).
    pub max_episode_steps: usize,
    /// Lifting: consecutive steps with `Δh < h̄` that count as a successful lift. Success ends
    /// the episode on a held grasp (worth storing in the state bank) and pays `c_h2` for each
    /// step left to `max_episode_steps`, what holding on would have earned, so that ending
    /// early never pays less than avoiding success.
    pub lift_hold_steps: usize,
}

impl TerminationConfig {
    /// Defaults of a task.
    pub fn for_task(kind: TaskKind) -> Self {
        Self {
            success_threshold_rad: 0.1,
            chamfer: None,
            fall_distance_m: if kind.has_table() { 0.25 } else { 0.2 },
            max_episode_steps: 300,
            lift_hold_steps: 10,
        }
    }
}

/// Where the palm-down in-air task draws its initial states from.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StateBankSource {
    /// A bank file written by [`crate::state_bank::StateBank::save`].
    pub path: Option<PathBuf>,
}

/// What the `points` observation space sees (paper §3.3 and appendix "Camera setup"): the
/// paper's two RGBD cameras around the hand with these intrinsics, and the cloud pipeline
/// (crop, 15 000 + 5 000 points, augmentations, 3 mm voxels). Only a learner that reads the
/// `points` space makes the cameras render.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointsConfig {
    /// Image width of both cameras, pixels.
    pub width_px: u32,
    /// Image height of both cameras, pixels.
    pub height_px: u32,
    /// Vertical field of view of both cameras, rad.
    pub vertical_fov_rad: f64,
    /// Cloud sampling, goal cloud, augmentations and voxel size.
    pub cloud: CloudConfig,
}

/// Smallest width and height of the `points` space's camera images, pixels.
pub const MIN_POINTS_IMAGE_PX: u32 = 24;

impl Default for PointsConfig {
    fn default() -> Self {
        let camera = CameraConfig::default();
        Self {
            width_px: camera.width_px,
            height_px: camera.height_px,
            vertical_fov_rad: camera.vertical_fov_rad,
            cloud: CloudConfig::default(),
        }
    }
}

impl PointsConfig {
    /// The camera intrinsics as a template for `Camera::paper_pair` (its pose is replaced).
    pub fn camera_template(&self) -> CameraConfig {
        CameraConfig {
            width_px: self.width_px,
            height_px: self.height_px,
            vertical_fov_rad: self.vertical_fov_rad,
            ..CameraConfig::default()
        }
    }

    /// Checks the image size (at least [`MIN_POINTS_IMAGE_PX`] on each side), the field of
    /// view and the cloud settings.
    pub fn validate(&self) -> Result<(), TaskError> {
        let invalid =
            |field: &'static str, reason: String| TaskError::InvalidConfig { field, reason };
        if self.width_px.min(self.height_px) < MIN_POINTS_IMAGE_PX {
            return Err(invalid(
                "points",
                format!(
                    "width_px × height_px = {} × {} is too small to see the object (at least {MIN_POINTS_IMAGE_PX} pixels on each side; the paper's cameras are 320 × 240)",
                    self.width_px, self.height_px
                ),
            ));
        }
        inhand_core::geometry::camera::Camera::new(self.camera_template())
            .map_err(|e| invalid("points (camera)", e.to_string()))?;
        self.cloud
            .validate()
            .map_err(|e| invalid("points.cloud", e.to_string()))
    }
}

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
    /// The paper's settings for a task, randomization off.
    pub fn new(kind: TaskKind) -> Self {
        Self {
            kind,
            control: ControlConfig::default(),
            goals: GoalConfig::default(),
            goal_curriculum: None,
            reorient_reward: ReorientReward::default(),
            lift_reward: LiftReward::default(),
            termination: TerminationConfig::for_task(kind),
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
        if self.control.physics_substeps == Some(0) {
            return Err(TaskError::InvalidConfig {
                field: "control.physics_substeps",
                reason: "must be at least 1".into(),
            });
        }
        self.points.validate()
    }

    /// The paper's settings (the same as [`TaskConfig::new`]).
    pub fn paper(kind: TaskKind) -> Self {
        Self::new(kind)
    }

    /// The recipe that learns on a small CPU budget (docs/training.md, "The PPO recipe"): goals drawn
    /// after the object settles, resampled on success, a curriculum from yaw goals within
    /// 1 rad at θ̄ = 0.4 to the paper's uniform SO(3) goals at θ̄ = 0.1, and an action
    /// penalty of −0.01 (the paper's −0.1 over 20 actions outweighs the rotation reward far
    /// from the goal, so holding still wins); for the palm-up task also 30 Hz control and the
    /// policy acting while the object settles. Evaluation with `--protocol paper` still
    /// measures the paper's task.
    pub fn recommended(kind: TaskKind) -> Self {
        let mut c = Self::new(kind);
        c.reorient_reward.action_coef = -0.01;
        c.lift_reward.action_coef = -0.01;
        if kind.is_reorientation() {
            c.goals = GoalConfig {
                distribution: GoalDistribution::Uniform,
                settle_steps: if kind == TaskKind::DownAir { 0 } else { 20 },
                resample_on_success: true,
                exclude_start_within_threshold: true,
                ..GoalConfig::default()
            };
            c.goal_curriculum = Some(GoalCurriculumConfig::default());
        }
        if kind == TaskKind::Up {
            // Measured on the cube stage at equal wall time (docs/experiments/cube-stage.md, "Ablation on the cube stage at equal wall time"): 30 Hz control
            // with the policy acting while the dropped object settles doubled the success at
            // θ̄ = 0.4 of the 60 Hz recipe (0.51 vs 0.26) and cut the drops from 54 % to 9 %.
            // Episodes stay 5 s; each step may move a target 0.5 rad at 15 rad/s.
            c.control.physics_substeps = Some(8);
            c.control.action_speed_rad_s = 15.0;
            c.control.max_target_change_rad = 0.5;
            c.termination.max_episode_steps = 150;
            c.goals.act_while_settling = true;
        }
        if kind == TaskKind::DownAir {
            c.gravity_curriculum = Some(GravityCurriculumConfig::default());
            c.gravity_z_m_s2 = GravityCurriculumConfig::default().initial_gravity_z_m_s2;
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
}
