//! Goals drawn from the settled pose, resampled on success, and the goal curriculum driven by
//! real episodes (every compiled backend); the curriculum's state survives a save and restore.

mod common;

use inhand_core::env::VecEnv;
use inhand_core::math::rotation_distance_rad;
use inhand_tasks::goal_curriculum::GoalCurriculumConfig;
use inhand_tasks::goals::{GoalConfig, GoalDistribution};
use inhand_tasks::vec_env::ITERATION_METRICS;
use inhand_tasks::{HandVecEnv, TaskConfig, TaskKind};

fn yaw_goals(min: f64, max: f64) -> GoalConfig {
    GoalConfig {
        distribution: GoalDistribution::PalmNormal,
        min_angle_rad: min,
        max_angle_rad: max,
        settle_steps: 20,
        resample_on_success: true,
        exclude_start_within_threshold: true,
        ..GoalConfig::default()
    }
}

#[test]
fn goals_are_drawn_from_the_settled_pose() {
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Up);
        config.goals = yaw_goals(0.6, 1.5);
        let env = HandVecEnv::new(config, factory, vec![common::cube()], 3, 1).unwrap();
        for inst in env.instances() {
            let (position, orientation) = inst.object_pose();
            // After 20 control steps (1/3 s) the cube lies in the palm, not at the 0.13 m spawn.
            assert!(position.z < 0.07, "{name}: cube at z = {}", position.z);
            let d = rotation_distance_rad(orientation, inst.goal());
            assert!(
                (0.6 - 1e-6..=1.5 + 1e-6).contains(&d),
                "{name}: goal {d} rad away"
            );
            // A rotation about the palm normal keeps the cube's "up" axis where it is.
            let delta = inst.goal() * orientation.inverse();
            let (axis, _) = delta.to_axis_angle();
            assert!(axis.z.abs() > 1.0 - 1e-6, "{name}: axis {axis:?}");
        }
    }
}

#[test]
fn reached_goals_are_replaced_and_the_curriculum_advances_on_real_episodes() {
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Up);
        // A threshold of π succeeds at once: every step reaches its goal, so the episode goes
        // on with new goals and each timeout counts as a success for the curriculum.
        config.termination.success_threshold_rad = 3.0;
        config.termination.max_episode_steps = 5;
        config.goals = yaw_goals(0.2, 0.5);
        config.goals.exclude_start_within_threshold = false;
        config.goal_curriculum = Some(GoalCurriculumConfig {
            window_episodes: 4,
            advance_success_rate: 0.5,
            start_max_angle_rad: 0.3,
            angle_step_rad: 0.1,
            start_threshold_rad: 3.1,
            threshold_step_rad: 0.05,
            ..GoalCurriculumConfig::default()
        });
        let mut env = HandVecEnv::new(config, factory, vec![common::cube()], 2, 1).unwrap();
        let names = env.iteration_metric_names();
        assert_eq!(names, ITERATION_METRICS);
        let first = env.end_iteration().unwrap();
        assert_eq!(first[0], 0.0, "{name}: level");
        assert!((first[1] - 0.3).abs() < 1e-12 && (first[3] - 3.1).abs() < 1e-12);
        let actions = vec![0.0; 2 * 20];
        let mut episodes = Vec::new();
        for _ in 0..25 {
            env.step(&actions).unwrap();
            for o in env.outcomes() {
                // Only a fall ends an episode here (the zero-action hand may drop the cube).
                assert_eq!(
                    o.terminated, o.fell,
                    "{name}: success ended an episode: {o:?}"
                );
            }
            episodes.extend(env.take_finished_episodes());
        }
        assert!(episodes.len() >= 8, "{name}: {} episodes", episodes.len());
        let timeouts: Vec<_> = episodes.iter().filter(|e| e.length == 5).collect();
        assert!(timeouts.len() >= 4, "{name}: {episodes:?}");
        for e in &episodes {
            // Every step reaches its goal: as many goals as steps.
            assert!(
                e.success && e.goals_reached as usize == e.length,
                "{name}: {e:?}"
            );
            assert!(e.final_error.is_some_and(|d| d.is_finite()));
        }
        let now = env.end_iteration().unwrap();
        // 0.3 → 0.4 → 0.5 (the target), then θ̄ 3.1 → 3.05 → 3.0.
        assert!(now[0] >= 2.0, "{name}: level {}", now[0]);
        assert!((now[1] - 0.5).abs() < 1e-12, "{name}: angle {}", now[1]);
        // The curriculum's level survives a checkpoint: a fresh env restored from it agrees.
        let saved = env.training_state();
        let mut config = env.config().clone();
        config.goal_curriculum = Some(GoalCurriculumConfig {
            window_episodes: 4,
            ..GoalCurriculumConfig::default()
        });
        let mut other = HandVecEnv::new(
            config,
            common::backends().remove(0).1,
            vec![common::cube()],
            1,
            1,
        )
        .unwrap();
        other.restore_training_state(&saved).unwrap();
        let restored = other.end_iteration().unwrap();
        assert_eq!(restored[..4], now[..4], "{name}");
    }
}

/// One difficulty at a time: while a gravity curriculum has not reached its final gravity, the
/// goal curriculum holds its level however many goals are reached.
#[test]
fn goals_wait_for_the_gravity_curriculum() {
    use inhand_tasks::curriculum::GravityCurriculumConfig;
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Up);
        config.termination.success_threshold_rad = 3.0;
        config.termination.max_episode_steps = 5;
        config.goals = yaw_goals(0.2, 0.5);
        config.goals.exclude_start_within_threshold = false;
        config.goal_curriculum = Some(GoalCurriculumConfig {
            window_episodes: 4,
            advance_success_rate: 0.5,
            start_max_angle_rad: 0.3,
            angle_step_rad: 0.1,
            ..GoalCurriculumConfig::default()
        });
        config.gravity_curriculum = Some(GravityCurriculumConfig {
            eval_every: 1000,
            ..GravityCurriculumConfig::default()
        });
        let mut env = HandVecEnv::new(config, factory, vec![common::cube()], 2, 1).unwrap();
        let actions = vec![0.0; 2 * 20];
        let mut episodes = 0;
        for _ in 0..25 {
            env.step(&actions).unwrap();
            episodes += env.take_finished_episodes().len();
        }
        assert!(episodes >= 8, "{name}: {episodes} episodes");
        let now = env.end_iteration().unwrap();
        assert_eq!(
            now[0], 0.0,
            "{name}: goal level moved before gravity was final"
        );
    }
}

#[test]
fn the_policy_acts_while_the_object_settles_and_the_goal_comes_after() {
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Up);
        config.goals = yaw_goals(0.6, 1.5);
        config.goals.settle_steps = 5;
        config.goals.act_while_settling = true;
        let mut env = HandVecEnv::new(config, factory, vec![common::cube()], 2, 1).unwrap();
        let spawn_z: Vec<f64> = env
            .instances()
            .iter()
            .map(|i| i.object_pose().0.z)
            .collect();
        for (inst, z) in env.instances().iter().zip(&spawn_z) {
            // No settling has happened yet: the cube is still at its spawn height, and the goal
            // is a placeholder at the object's own orientation.
            assert!(*z > 0.1, "{name}: cube at z = {z}");
            let d = rotation_distance_rad(inst.object_pose().1, inst.goal());
            assert!(d < 1e-9, "{name}: placeholder goal {d} rad away");
        }
        // Full flexion on every actuator: the fingers move during the settle steps.
        let actions = vec![1.0; 2 * 20];
        let q0 = env.instances()[0].raw_state().joint_positions_rad;
        for step in 1..=5 {
            env.step(&actions).unwrap();
            for (o, inst) in env.outcomes().iter().zip(env.instances()) {
                assert_eq!(
                    o.reward, 0.0,
                    "{name}: settle step {step} paid {}",
                    o.reward
                );
                assert!(!o.success, "{name}: success while settling");
                let d = rotation_distance_rad(inst.object_pose().1, inst.goal());
                if step < 5 {
                    assert!(
                        o.error.is_nan() && d < 1e-9,
                        "{name}: goal before settling ended"
                    );
                } else {
                    assert!(
                        (0.6 - 1e-6..=1.5 + 1e-6).contains(&d),
                        "{name}: goal {d} rad away after settling"
                    );
                }
            }
        }
        let q5 = &env.instances()[0].raw_state().joint_positions_rad;
        let moved = q0
            .iter()
            .zip(q5)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            moved > 0.1,
            "{name}: the hand held still while settling ({moved} rad)"
        );
        // The next step is an ordinary one: the reward of Eq. 1 is positive.
        env.step(&[0.0; 2 * 20]).unwrap();
        assert!(
            env.outcomes().iter().all(|o| o.fell || o.reward > 0.0),
            "{name}"
        );
    }
}
