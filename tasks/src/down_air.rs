//! Reorientation with the palm facing down in the air, reset from a bank of grasps (paper
//! Fig. 2d): the task's settings.

use crate::config::{TaskConfig, TaskKind};
use crate::curriculum::GravityCurriculumConfig;

/// The paper's settings (initial states from `state_bank.path`, full gravity).
pub fn default_config() -> TaskConfig {
    TaskConfig::paper_base(TaskKind::DownAir)
}

/// The `default` preset: the shared recipe ([`TaskConfig::recommended`]) with goals drawn at
/// once (the banked grasp is already at rest), and the paper's gravity curriculum (Algorithm
/// 1), starting from its initial gravity.
pub fn recommended() -> TaskConfig {
    let mut c = TaskConfig::recipe_base(TaskKind::DownAir, 0);
    let gravity = GravityCurriculumConfig::default();
    c.gravity_z_m_s2 = gravity.initial_gravity_z_m_s2;
    c.gravity_curriculum = Some(gravity);
    c
}
