//! Task selection and every tunable number of the four task settings, with the paper's values
//! as defaults (CoRL 2021, method section, setup section and appendix tables).

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use crate::curriculum::GravityCurriculumConfig;
use crate::error::TaskError;
use crate::randomization::RandomizationConfig;
use crate::reward::{LiftReward, ReorientReward};

/// The four task settings of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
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

    pub fn palm_down(self) -> bool {
        !matches!(self, TaskKind::Up)
    }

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
#[derive(Clone, Debug, PartialEq)]
pub struct ControlConfig {
    /// Joint-target speed commanded by a unit action, rad/s.
    pub action_speed_rad_s: f64,
    /// Largest change of any joint target in one control step, rad (paper: 0.33).
    pub max_target_change_rad: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            action_speed_rad_s: 20.0,
            max_target_change_rad: 0.33,
        }
    }
}

/// Optional Chamfer-distance success check (paper §2.2.2, vision experiments).
#[derive(Clone, Debug, PartialEq)]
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
#[derive(Clone, Debug, PartialEq)]
pub struct TerminationConfig {
    /// Success threshold θ̄ on the rotation distance, rad (paper: 0.1; vision: 0.2).
    pub success_threshold_rad: f64,
    /// Also succeed when the Chamfer distance is small enough.
    pub chamfer: Option<ChamferConfig>,
    /// Fall distance from the palm centre, m.
    pub fall_distance_m: f64,
    /// Control steps after which an episode is truncated (paper: 300).
    pub max_episode_steps: usize,
    /// Lifting: consecutive steps with `Δh < h̄` that count as a successful lift (our choice,
    /// so the episode ends on a held grasp that is worth storing in the state bank).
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
#[derive(Clone, Debug, PartialEq, Default)]
pub struct StateBankSource {
    /// A bank file written by [`crate::state_bank::StateBank::save`].
    pub path: Option<PathBuf>,
}

/// Everything that defines one task setting.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskConfig {
    pub kind: TaskKind,
    pub control: ControlConfig,
    pub reorient_reward: ReorientReward,
    pub lift_reward: LiftReward,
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
}

impl TaskConfig {
    /// The paper's settings for a task, randomization off.
    pub fn new(kind: TaskKind) -> Self {
        Self {
            kind,
            control: ControlConfig::default(),
            reorient_reward: ReorientReward::default(),
            lift_reward: LiftReward::default(),
            termination: TerminationConfig::for_task(kind),
            randomization: None,
            gravity_z_m_s2: -9.81,
            gravity_curriculum: None,
            spawn_square_m: 0.09,
            spawn_height_up_m: 0.13,
            state_bank: StateBankSource::default(),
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
        Ok(())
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
}
