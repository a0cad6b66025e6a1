//! The in-air state-bank pipeline (scripted grasp → file → `DownAir` resets) and the
//! evaluation harness, on every compiled backend.

mod common;

use inhand_core::env::VecEnv;
use inhand_tasks::evaluation::{evaluate, EvalConfig};
use inhand_tasks::grasp::{seed_bank_scripted, ScriptedGraspConfig};
use inhand_tasks::state_bank::StateBank;
use inhand_tasks::{HandVecEnv, TaskConfig, TaskKind};

#[test]
fn scripted_grasps_seed_a_bank_that_down_air_resets_from() {
    for (name, factory) in common::backends() {
        let config = ScriptedGraspConfig {
            states_per_object: 3,
            max_attempts_per_object: 8,
            ..ScriptedGraspConfig::default()
        };
        let (bank, report) =
            seed_bank_scripted(factory.clone(), &[common::cube()], &config, 1).unwrap();
        let (label, attempts, kept) = report.per_object[0].clone();
        assert_eq!(label, "cube");
        assert_eq!(
            kept, 3,
            "{name}: only {kept} grasps held in {attempts} attempts"
        );

        let dir = std::env::temp_dir().join(format!("inhand_bank_{name}_{}", std::process::id()));
        let path = dir.join("bank.json");
        bank.save(&path).unwrap();
        assert_eq!(StateBank::load(&path).unwrap(), bank);

        let mut task = TaskConfig::new(TaskKind::DownAir);
        task.state_bank.path = Some(path.clone());
        let mut env = HandVecEnv::new(task, factory, vec![common::cube()], 3, 1).unwrap();
        let actions = vec![0.0f32; 3 * 20];
        for _ in 0..30 {
            env.step(&actions).unwrap();
        }
        // The stored targets keep squeezing: the grasps survive half a second of full gravity.
        assert_eq!(env.stats().falls, 0, "{name}: {:?}", env.stats());
        assert_eq!(env.stats().instabilities, 0, "{name}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn evaluation_counts_each_object_per_seed_and_records_torques() {
    for (name, factory) in common::backends() {
        let mut task = TaskConfig::new(TaskKind::Up);
        task.termination.max_episode_steps = 12;
        let mut env =
            HandVecEnv::new(task, factory, vec![common::cube(), common::ball()], 4, 2).unwrap();
        let mut policy = |obs: &[f32], starts: &[bool], actions: &mut [f32]| {
            assert_eq!(obs.len(), 4 * 154);
            assert_eq!(starts.len(), 4);
            for (i, a) in actions.iter_mut().enumerate() {
                *a = ((i % 20) as f32 * 0.3).sin() * 0.5;
            }
        };
        let config = EvalConfig {
            episodes_per_object: 3,
            seeds: vec![1, 2],
            record_torques: true,
            ..EvalConfig::default()
        };
        let report = evaluate(&mut env, &mut policy, &config).unwrap();
        assert_eq!(report.object_labels, vec!["cube", "ball"]);
        for seed in &report.seeds {
            for &(succ, eps) in &seed.per_object {
                assert_eq!(eps, 3, "{name}");
                assert!(succ <= eps);
            }
        }
        // 2 seeds × 2 objects × 3 episodes of at most 12 steps each.
        let n = report.max_abs_torque_nm.len();
        assert!(n > 0 && n <= 2 * 2 * 3 * 12, "{name}: {n}");
        assert!(report
            .max_abs_torque_nm
            .iter()
            .all(|t| t.is_finite() && *t >= 0.0));
        assert!(
            report.torque_quantile(0.99).unwrap() > 0.0,
            "the fingers move"
        );
        let csv = report.to_csv();
        assert_eq!(csv.lines().count(), 4, "{csv}");
        assert!(csv.lines().nth(3).unwrap().starts_with("overall,2,6,"));
        // Same seeds, same report.
        let again = evaluate(&mut env, &mut policy, &config).unwrap();
        assert_eq!(again, report, "{name}");
    }
}
