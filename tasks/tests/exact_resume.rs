//! An environment restored from its saved run state continues bit for bit as the one it was
//! saved from (every compiled backend, with the paper's randomization, resets inside the
//! window, two worker threads), and a state that does not fit is refused.

mod common;

use inhand_core::env::VecEnv;
use inhand_tasks::randomization::RandomizationConfig;
use inhand_tasks::{HandVecEnv, TaskConfig, TaskKind};

fn config() -> TaskConfig {
    let mut config = TaskConfig::new(TaskKind::Up);
    config.randomization = Some(RandomizationConfig::default());
    // Short episodes: resets (with fresh randomization samples) fall inside the compared steps.
    config.termination.max_episode_steps = 12;
    config.goals.settle_steps = 4;
    config
}

/// A deterministic action sequence that moves every finger.
fn actions(step: usize, num_envs: usize) -> Vec<f32> {
    (0..num_envs * 20)
        .map(|k| (((step * 31 + k * 7) % 17) as f32 / 8.0 - 1.0) * 0.8)
        .collect()
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn a_restored_environment_continues_bit_for_bit() {
    const ENVS: usize = 3;
    for (name, factory) in common::backends() {
        let objects = vec![common::cube(), common::ball()];
        let build = |seed| {
            let mut env =
                HandVecEnv::new(config(), factory.clone(), objects.clone(), ENVS, 2).unwrap();
            env.reset(seed).unwrap();
            env
        };
        let mut original = build(3);
        for t in 0..17 {
            original.step(&actions(t, ENVS)).unwrap();
        }
        let saved = original
            .run_state()
            .unwrap()
            .expect("the hand env saves its state");
        let json = serde_json::to_string(&saved).unwrap();
        let mut restored = build(11);
        restored
            .restore_run_state(&serde_json::from_str(&json).unwrap())
            .unwrap();
        for space in 0..3 {
            assert_eq!(
                bits(original.observations(space)),
                bits(restored.observations(space)),
                "{name}: observations of space {space} right after the restore"
            );
        }
        for t in 17..45 {
            original.step(&actions(t, ENVS)).unwrap();
            restored.step(&actions(t, ENVS)).unwrap();
            for space in 0..3 {
                assert_eq!(
                    bits(original.observations(space)),
                    bits(restored.observations(space)),
                    "{name}: observations of space {space} after step {t}"
                );
            }
            assert_eq!(
                bits(original.rewards()),
                bits(restored.rewards()),
                "{name}: t={t}"
            );
            assert_eq!(original.dones(), restored.dones(), "{name}: t={t}");
        }
        let (a, b) = (
            original.take_finished_episodes(),
            restored.take_finished_episodes(),
        );
        assert!(a.len() >= ENVS, "{name}: {} episodes ended", a.len());
        assert_eq!(a, b, "{name}: finished episodes");
        assert_eq!(original.stats(), restored.stats(), "{name}");

        // A state of another instance count or object list is refused, naming the run state.
        let mut fewer =
            HandVecEnv::new(config(), factory.clone(), objects.clone(), ENVS - 1, 1).unwrap();
        let err = fewer.restore_run_state(&saved).unwrap_err().to_string();
        assert!(err.contains("run_state"), "{name}: {err}");
        let mut other_objects =
            HandVecEnv::new(config(), factory.clone(), vec![common::cube()], ENVS, 1).unwrap();
        let err = other_objects
            .restore_run_state(&saved)
            .unwrap_err()
            .to_string();
        assert!(err.contains("object"), "{name}: {err}");
    }
}
