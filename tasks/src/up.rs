//! Reorientation with the palm facing up (paper Fig. 2a): the task's settings. The task itself
//! runs in [`crate::HandVecEnv`] with `TaskKind::Up`.

use crate::config::{TaskConfig, TaskKind};

/// The paper's settings: 60 Hz control, uniform SO(3) goals drawn at the drop, θ̄ = 0.1.
pub fn default_config() -> TaskConfig {
    TaskConfig::paper_base(TaskKind::Up)
}

/// The `default` preset: the shared recipe ([`TaskConfig::recommended`]) with goals drawn after
/// the object settles for 20 control steps, at 30 Hz control with the policy acting while the
/// object settles.
pub fn recommended() -> TaskConfig {
    let mut c = TaskConfig::recipe_base(TaskKind::Up, 20);
    // Measured on the cube stage at equal wall time (docs/experiments/cube-stage.md, "Ablation
    // on the cube stage at equal wall time"): 30 Hz control with the policy acting while the
    // dropped object settles doubled the success at θ̄ = 0.4 of the 60 Hz recipe (0.51 vs
    // 0.26) and cut the drops from 54 % to 9 %. Episodes stay 5 s; each step may move a target
    // 0.5 rad at 15 rad/s.
    c.control.physics_substeps = Some(8);
    c.control.action_speed_rad_s = 15.0;
    c.control.max_target_change_rad = 0.5;
    c.termination.max_episode_steps = 150;
    c.goals.act_while_settling = true;
    c
}
