//! The small vision settings the vision tests share: a cube-stage teacher, a task with small
//! cameras and coarse voxels, and a small Sparse3D-IMPALA-Net, so each test takes seconds.

#![allow(dead_code)] // each test binary uses its own part

use inhand::envs::{preset_task_config, Preset};
use inhand_learners::{Config, NetworkConfig, StudentConfig, UpdateConfig};
use inhand_nn::nets::sparse_impala::SparseImpalaConfig;
use inhand_tasks::{TaskConfig, POINTS_SPACE};

/// The shipped cube-stage teacher.
pub fn teacher_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/up-cube")
}

/// The teacher's task with 80×60 cameras, 2 000 + 500 points and 6 mm voxels.
pub fn small_task() -> TaskConfig {
    let mut config = preset_task_config("up@cube", Preset::Default).expect("preset");
    config.points.width_px = 80;
    config.points.height_px = 60;
    config.points.cloud.scene_points = 2000;
    config.points.cloud.goal_points = 500;
    config.points.cloud.voxel_m = 0.006;
    config
}

/// A small Sparse3D-IMPALA-Net (two stages of 8 and 16 channels, a 32-wide GRU).
pub fn small_net() -> SparseImpalaConfig {
    SparseImpalaConfig {
        stem_channels: 8,
        stage_channels: vec![8, 16],
        cloud_embedding: 32,
        gru_width: 32,
        vector_hidden: vec![32],
        ..SparseImpalaConfig::default()
    }
}

/// Learner settings of a small vision student on `num_envs` instances for `updates` updates of
/// 16-step rollouts (2 epochs of one minibatch).
pub fn small_config(
    num_envs: usize,
    updates: usize,
    replay_rollouts: usize,
    student_lr: f64,
) -> Config {
    Config {
        num_envs,
        total_env_steps: (16 * num_envs * updates) as u64,
        vision: small_net(),
        threads: 2,
        update: UpdateConfig {
            rollout_steps: Some(16),
            epochs: 2,
            minibatches: 1,
            ..Default::default()
        },
        student: StudentConfig {
            space: Some(POINTS_SPACE.into()),
            lr: student_lr,
            replay_rollouts,
            ..Default::default()
        },
        network: NetworkConfig {
            init_log_std: -1.0,
            ..Default::default()
        },
        ..Config::default()
    }
}
