//! Curricula led from outside (a cluster's learner): a following environment's own episodes
//! move nothing, outcomes recorded on the leading one advance it exactly as its own episodes
//! would, and the follower takes the leader's state.

mod common;

use inhand_core::env::VecEnv;
use inhand_tasks::goal_curriculum::GoalCurriculumConfig;
use inhand_tasks::{HandVecEnv, TaskConfig, TaskKind};

fn env(config: &TaskConfig) -> HandVecEnv {
    HandVecEnv::new(config.clone(), common::rapier(), vec![common::cube()], 2, 1).unwrap()
}

fn level(env: &HandVecEnv) -> u64 {
    env.training_state()["goal_curriculum"]["level"]
        .as_u64()
        .unwrap()
}

#[test]
fn a_follower_moves_nothing_and_takes_the_leaders_state() {
    let mut config = TaskConfig::new(TaskKind::Up);
    config.termination.max_episode_steps = 3;
    config.goal_curriculum = Some(GoalCurriculumConfig {
        window_episodes: 2,
        advance_success_rate: 0.5,
        ..GoalCurriculumConfig::default()
    });
    let mut leader = env(&config);
    let mut follower = env(&config);
    follower.follow_curricula(true);
    // The follower's episodes (timeouts) would fill the window; they are not recorded.
    let actions = vec![0.0; 2 * follower.spec().action_dim];
    for _ in 0..8 {
        follower.step(&actions).unwrap();
    }
    assert!(!follower.take_finished_episodes().is_empty());
    follower.end_iteration().unwrap();
    let window = &follower.training_state()["goal_curriculum"]["window"];
    assert_eq!(window.as_array().map(Vec::len), Some(0), "{window}");
    // Two successes recorded on the leader fill its window of two at rate 1: it advances.
    leader.record_outcomes(&[true]).unwrap();
    assert_eq!(level(&leader), 0);
    leader.record_outcomes(&[true]).unwrap();
    assert_eq!(level(&leader), 1);
    follower
        .restore_training_state(&leader.training_state())
        .unwrap();
    assert_eq!(level(&follower), 1);
    // The running totals are the last three metrics.
    let totals = leader.iteration_metric_totals();
    let names = leader.iteration_metric_names();
    let summed: Vec<&String> = names
        .iter()
        .zip(&totals)
        .filter(|(_, t)| **t)
        .map(|(n, _)| n)
        .collect();
    assert_eq!(
        summed,
        ["falls_total", "instabilities_total", "nan_actions_total"]
    );
}
