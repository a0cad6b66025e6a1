//! The four tasks on real physics (every compiled backend): resets, observations, rewards,
//! termination, determinism and failure handling.

mod common;

use inhand_core::env::VecEnv;
use inhand_core::math::rotation_distance_rad;
use inhand_tasks::observation::{FULL_LAYOUT, REDUCED_LAYOUT};
use inhand_tasks::randomization::RandomizationConfig;
use inhand_tasks::state_bank::{BankState, StateBank};
use inhand_tasks::{HandVecEnv, TaskConfig, TaskError, TaskKind};

fn block<'a>(
    row: &'a [f32],
    layout: &[inhand_tasks::observation::ObsField],
    name: &str,
) -> &'a [f32] {
    let f = layout.iter().find(|f| f.name == name).expect("field");
    &row[f.offset..f.offset + f.dim]
}

fn zeros(env: &HandVecEnv) -> Vec<f32> {
    vec![0.0; env.spec().num_envs * env.spec().action_dim]
}

#[test]
fn up_task_object_lands_in_the_palm_with_eq1_rewards() {
    for (name, factory) in common::backends() {
        let mut env = HandVecEnv::new(
            TaskConfig::new(TaskKind::Up),
            factory,
            vec![common::cube(), common::ball()],
            2,
            1,
        )
        .unwrap();
        assert_eq!(env.spec().observation_spaces[0].dim, 154);
        assert_eq!(env.spec().observation_spaces[1].dim, 51);
        assert_eq!(env.spec().observation_spaces[2].dim, 159);
        let full = env.spec().space("full").unwrap();
        let reduced = env.spec().space("reduced").unwrap();
        // Starts 0.13 m above the hand base.
        for i in 0..2 {
            let row = &env.observations(full)[i * 154..(i + 1) * 154];
            assert!((block(row, &FULL_LAYOUT, "object_position")[2] - 0.13).abs() < 1e-4);
        }
        let actions = zeros(&env);
        for step in 0..45 {
            if step == 12 {
                // 0.2 s: free fall would be at z ≈ −0.07 m; the hand caught both objects
                // (palm surface ≈ 0.01 m, finger tops ≈ 0.02 m above the base).
                assert!(env.take_finished_episodes().is_empty(), "{name}");
                for i in 0..2 {
                    let row = &env.observations(full)[i * 154..(i + 1) * 154];
                    let z = block(row, &FULL_LAYOUT, "object_position")[2];
                    assert!(z > 0.01 && z < 0.07, "{name}: object {i} at z = {z}");
                }
            }
            env.step(&actions).unwrap();
            for (i, &r) in env.rewards().iter().enumerate() {
                let (_, q) = env.instances()[i].object_pose();
                let dtheta = rotation_distance_rad(q, env.instances()[i].goal());
                if !env.terminated()[i] && !env.truncated()[i] {
                    let want = 1.0 / (dtheta + 0.1) + if dtheta < 0.1 { 800.0 } else { 0.0 };
                    assert!((f64::from(r) - want).abs() < 1e-3, "{name}: {r} vs {want}");
                }
            }
        }
        assert_eq!(env.stats().instabilities, 0, "{name}");
        for i in 0..2 {
            let row = &env.observations(full)[i * 154..(i + 1) * 154];
            assert!(row.iter().all(|v| v.is_finite()));
            let r = &env.observations(reduced)[i * 51..(i + 1) * 51];
            assert_eq!(
                block(row, &FULL_LAYOUT, "quaternion_difference"),
                block(r, &REDUCED_LAYOUT, "quaternion_difference")
            );
        }
    }
}

#[test]
fn the_progress_term_pays_for_the_rotation_distance_each_step_closes() {
    let coef = 50.0;
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Up);
        config.reorient_reward.progress_coef = coef;
        let mut env =
            HandVecEnv::new(config, factory, vec![common::cube(), common::ball()], 2, 1).unwrap();
        let distance = |env: &HandVecEnv, i: usize| {
            let (_, q) = env.instances()[i].object_pose();
            rotation_distance_rad(q, env.instances()[i].goal())
        };
        let mut previous: Vec<f64> = (0..2).map(|i| distance(&env, i)).collect();
        let actions = zeros(&env);
        let mut moved = 0.0;
        for _ in 0..30 {
            env.step(&actions).unwrap();
            for (i, &r) in env.rewards().iter().enumerate() {
                let dtheta = distance(&env, i);
                if env.terminated()[i] || env.truncated()[i] {
                    // Reset already: the next step's progress starts from the new episode.
                    previous[i] = dtheta;
                    continue;
                }
                let eq1 = 1.0 / (dtheta + 0.1) + if dtheta < 0.1 { 800.0 } else { 0.0 };
                let want = eq1 + coef * (previous[i] - dtheta);
                assert!((f64::from(r) - want).abs() < 1e-3, "{name}: {r} vs {want}");
                moved += (previous[i] - dtheta).abs();
                previous[i] = dtheta;
            }
        }
        // The falling objects turn, so the term is really exercised.
        assert!(
            moved > 1e-3,
            "{name}: the objects did not turn ({moved} rad)"
        );
    }
}

#[test]
fn down_table_object_falls_onto_the_table_and_lift_reward_is_eq2() {
    for (name, factory) in common::backends() {
        for kind in [TaskKind::DownTable, TaskKind::Lift] {
            let mut env = HandVecEnv::new(
                TaskConfig::new(kind),
                factory.clone(),
                vec![common::cube()],
                2,
                1,
            )
            .unwrap();
            let actions = zeros(&env);
            for _ in 0..40 {
                env.step(&actions).unwrap();
            }
            assert_eq!(env.stats().episodes, 0, "{name} {kind}: nothing should end");
            for i in 0..2 {
                let (com, _) = env.instances()[i].object_pose();
                // A 5 cm cube resting on the table top at −0.12 m: centre at ≈ −0.095 m.
                assert!(
                    (com.z + 0.095).abs() < 0.015,
                    "{name} {kind}: cube {i} at z = {}",
                    com.z
                );
                if kind == TaskKind::Lift {
                    let gap = -com.z; // hand base at z = 0 (wrist joints at rest)
                    let want = 0.05 / (gap + 0.02);
                    let got = f64::from(env.rewards()[i]);
                    assert!((got - want).abs() < 0.02, "{name}: {got} vs {want}");
                }
            }
        }
    }
}

/// A held lift ends the episode as a success and pays the bonus of the steps it leaves, so that
/// succeeding early never earns less than hovering below the threshold.
#[test]
fn a_held_lift_ends_the_episode_with_the_bonus_of_the_steps_left() {
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Lift);
        // Every height counts as lifted, so the resting cube is "held" from the first step.
        config.lift_reward.threshold_m = 1.0;
        config.termination.lift_hold_steps = 5;
        config.termination.max_episode_steps = 20;
        let c_h2 = config.lift_reward.c_h2;
        let mut env = HandVecEnv::new(config, factory.clone(), vec![common::cube()], 1, 1).unwrap();
        let actions = zeros(&env);
        for step in 1..=5 {
            env.step(&actions).unwrap();
            assert_eq!(env.terminated()[0], step == 5, "{name}: step {step}");
            let reward = f64::from(env.rewards()[0]);
            let bonus_steps = if step == 5 { 1 + 15 } else { 1 };
            assert!(
                reward > c_h2 * bonus_steps as f64 && reward < c_h2 * bonus_steps as f64 + 10.0,
                "{name}: step {step} reward {reward}"
            );
        }
        let episodes = env.take_finished_episodes();
        assert_eq!(episodes.len(), 1, "{name}");
        assert!(episodes[0].success, "{name}");
    }
}

#[test]
fn down_air_resets_from_the_bank_and_gravity_can_be_changed() {
    for (name, factory) in common::backends() {
        // A hand-made bank entry: straight fingers, cube just under the palm.
        let probe = HandVecEnv::new(
            TaskConfig::new(TaskKind::DownTable),
            factory.clone(),
            vec![common::cube()],
            1,
            1,
        )
        .unwrap();
        let joints = probe.instances()[0]
            .simulator()
            .layout()
            .joint_names
            .clone();
        let mut state = probe.instances()[0].bank_state();
        state.object_position_m = [0.09, 0.0, -0.045];
        let mut bank = StateBank::new(joints);
        bank.push("cube", state.clone()).unwrap();
        let mut env = HandVecEnv::with_bank(
            TaskConfig::new(TaskKind::DownAir),
            factory.clone(),
            vec![common::cube()],
            2,
            1,
            Some(bank),
        )
        .unwrap();
        for i in 0..2 {
            let (com, _) = env.instances()[i].object_pose();
            assert!(
                (com.x - 0.09).abs() < 1e-4 && (com.z + 0.045).abs() < 1e-4,
                "{name}"
            );
        }
        // With +1 m/s² (the curriculum's start) the cube is pushed into the palm and stays.
        env.set_gravity_z(1.0).unwrap();
        let actions = zeros(&env);
        for _ in 0..30 {
            env.step(&actions).unwrap();
        }
        assert_eq!(env.stats().falls, 0, "{name}: held against the palm by +g");
        // With full gravity and no grasp it falls and the episode ends as a fall.
        env.set_gravity_z(-9.81).unwrap();
        for _ in 0..40 {
            env.step(&actions).unwrap();
        }
        assert!(env.stats().falls >= 2, "{name}: {:?}", env.stats());

        // No bank entries for an object: a typed error at construction.
        let other = BankState::new(state.joint_positions_rad.clone(), state.object_pose());
        let mut wrong = StateBank::new(
            probe.instances()[0]
                .simulator()
                .layout()
                .joint_names
                .clone(),
        );
        wrong.push("mug", other).unwrap();
        let err = HandVecEnv::with_bank(
            TaskConfig::new(TaskKind::DownAir),
            factory,
            vec![common::cube()],
            1,
            1,
            Some(wrong),
        );
        assert!(matches!(err, Err(TaskError::EmptyBank { .. })), "{name}");
    }
}

#[test]
fn same_seed_same_numbers_on_one_and_two_threads() {
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Up);
        config.randomization = Some(RandomizationConfig::default());
        let run = |threads| {
            let mut env = HandVecEnv::new(
                config.clone(),
                factory.clone(),
                vec![common::cube(), common::ball()],
                3,
                threads,
            )
            .unwrap();
            env.reset(11).unwrap();
            let mut actions = zeros(&env);
            for s in 0..15 {
                inhand_tasks::throughput::wave_actions(s, 3, &mut actions);
                env.step(&actions).unwrap();
            }
            (env.observations(0).to_vec(), env.rewards().to_vec())
        };
        let (a, ra) = run(1);
        let (b, rb) = run(2);
        assert_eq!(a, b, "{name}: observations differ between 1 and 2 threads");
        assert_eq!(ra, rb);
        // A different seed gives different starts.
        let mut env =
            HandVecEnv::new(config.clone(), factory.clone(), vec![common::cube()], 3, 1).unwrap();
        env.reset(12).unwrap();
        assert_ne!(env.observations(0)[..154], a[..154]);
    }
}

#[test]
fn truncation_keeps_the_final_observation_and_resets() {
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Up);
        config.termination.max_episode_steps = 5;
        let mut env = HandVecEnv::new(config, factory, vec![common::cube()], 2, 1).unwrap();
        let actions = zeros(&env);
        let mut before = Vec::new();
        for step in 1..=5 {
            before = env.observations(0).to_vec();
            env.step(&actions).unwrap();
            if step < 5 {
                assert!(env.truncated().iter().all(|t| !t), "{name}");
            }
        }
        assert!(env.truncated().iter().all(|&t| t), "{name}");
        assert!(env.terminated().iter().all(|&t| !t));
        let final_obs = env.final_observations(0);
        let fresh = env.observations(0);
        for i in 0..2 {
            let f = &final_obs[i * 154..(i + 1) * 154];
            let n = &fresh[i * 154..(i + 1) * 154];
            let b = &before[i * 154..(i + 1) * 154];
            // The final row continues the episode (the object fell a little since the step
            // before); the fresh row is a new start at 0.13 m with a zero previous action.
            let fz = block(f, &FULL_LAYOUT, "object_position")[2];
            let bz = block(b, &FULL_LAYOUT, "object_position")[2];
            assert!(fz < bz, "{name}: {fz} vs {bz}");
            assert!((block(n, &FULL_LAYOUT, "object_position")[2] - 0.13).abs() < 1e-4);
        }
        // `full_goal_error` rows, current and final, are the full rows followed by the error.
        let wide = env.spec().space("full_goal_error").unwrap();
        for (rows, full_rows) in [
            (env.observations(wide), env.observations(0)),
            (env.final_observations(wide), env.final_observations(0)),
        ] {
            for i in 0..2 {
                assert_eq!(
                    rows[i * 159..i * 159 + 154],
                    full_rows[i * 154..(i + 1) * 154]
                );
                let beta = block(&full_rows[i * 154..], &FULL_LAYOUT, "quaternion_difference");
                let angle_over_pi = rows[i * 159 + 157];
                let want = 2.0 * f64::from(beta[0]).clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
                assert!((f64::from(angle_over_pi) - want).abs() < 1e-4, "{name}");
            }
        }
        let eps = env.take_finished_episodes();
        assert_eq!(eps.len(), 2);
        assert!(eps.iter().all(|e| e.length == 5 && !e.success));
        assert_eq!(env.stats().timeouts, 2);
    }
}

#[test]
fn a_masked_reset_restarts_only_the_chosen_instances_as_a_full_reset_would() {
    for (name, factory) in common::backends() {
        let make = || {
            HandVecEnv::new(
                TaskConfig::new(TaskKind::Up),
                factory.clone(),
                vec![common::cube()],
                3,
                1,
            )
            .unwrap()
        };
        let mut env = make();
        let actions = zeros(&env);
        for _ in 0..10 {
            env.step(&actions).unwrap();
        }
        let spaces = env.spec().observation_spaces.len();
        let before: Vec<Vec<f32>> = (0..spaces).map(|s| env.observations(s).to_vec()).collect();
        env.reset_masked(7, &[false, true, false]).unwrap();
        let mut reference = make();
        reference.reset(7).unwrap();
        for (space, kept) in before.iter().enumerate() {
            let dim = env.spec().observation_spaces[space].dim;
            let rows = |v: &[f32], i: usize| v[i * dim..(i + 1) * dim].to_vec();
            let now = env.observations(space);
            assert_eq!(
                rows(now, 1),
                rows(reference.observations(space), 1),
                "{name}"
            );
            for i in [0, 2] {
                assert_eq!(rows(now, i), rows(kept, i), "{name}: row {i} kept");
            }
        }
        // The kept instances continue their episodes; the reset one starts over, and nothing
        // is reported as finished.
        for _ in 0..5 {
            env.step(&actions).unwrap();
            reference.step(&actions).unwrap();
        }
        let full = env.spec().space("full").unwrap();
        let dim = env.spec().observation_spaces[full].dim;
        assert_eq!(
            env.observations(full)[dim..2 * dim],
            reference.observations(full)[dim..2 * dim],
            "{name}"
        );
        assert!(env.take_finished_episodes().is_empty(), "{name}");
        let err = env.reset_masked(7, &[true, false]).unwrap_err();
        assert!(err.to_string().contains("reset mask"), "{name}: {err}");
    }
}

#[test]
fn bad_input_is_an_error_or_counted_and_one_blow_up_spares_the_others() {
    for (name, factory) in common::backends() {
        let mut env = HandVecEnv::new(
            TaskConfig::new(TaskKind::Up),
            common::diverging(factory.clone(), 1, 3),
            vec![common::cube()],
            3,
            2,
        )
        .unwrap();
        // Wrong size: typed error, nothing stepped.
        assert!(env.step(&[0.0; 7]).is_err(), "{name}");
        assert_eq!(env.stats().steps, 0);
        // NaN actions: zeroed and counted.
        let mut actions = zeros(&env);
        actions[0] = f32::NAN;
        actions[45] = f32::INFINITY;
        env.step(&actions).unwrap();
        assert_eq!(env.stats().nan_actions, 2, "{name}");
        let actions = zeros(&env);
        env.step(&actions).unwrap();
        env.step(&actions).unwrap(); // the victim's third step diverges
        assert_eq!(env.stats().instabilities, 1, "{name}: {:?}", env.stats());
        let victim = env
            .outcomes()
            .iter()
            .position(|o| o.unstable)
            .expect("victim");
        assert!(env.truncated()[victim] && !env.terminated()[victim]);
        assert!(env.final_observations(0).iter().all(|v| v.is_finite()));
        for (i, o) in env.outcomes().iter().enumerate() {
            if i != victim {
                assert!(
                    !o.truncated && !o.terminated,
                    "{name}: instance {i} must go on"
                );
            }
        }
        // The victim was reset (fresh start at 0.13 m) and keeps stepping.
        let row = &env.observations(0)[victim * 154..(victim + 1) * 154];
        assert!((block(row, &FULL_LAYOUT, "object_position")[2] - 0.13).abs() < 1e-4);
        for _ in 0..3 {
            env.step(&actions).unwrap();
        }
        assert_eq!(env.stats().instabilities, 1);
    }
    // Unknown names and empty inputs.
    assert!(matches!(
        "upside-down".parse::<TaskKind>(),
        Err(TaskError::UnknownTask { .. })
    ));
    assert!(matches!(
        HandVecEnv::new(
            TaskConfig::new(TaskKind::Up),
            common::rapier(),
            vec![],
            2,
            1
        ),
        Err(TaskError::Empty { .. })
    ));
    assert!(matches!(
        HandVecEnv::new(
            TaskConfig::new(TaskKind::DownAir),
            common::rapier(),
            vec![common::cube()],
            1,
            1
        ),
        Err(TaskError::InvalidConfig { .. })
    ));
}

#[test]
fn randomization_changes_each_instances_dynamics() {
    for (name, factory) in common::backends() {
        let mut config = TaskConfig::new(TaskKind::Up);
        config.randomization = Some(RandomizationConfig::default());
        let env = HandVecEnv::new(config, factory, vec![common::cube()], 2, 1).unwrap();
        let a = env.instances()[0].simulator().dynamics();
        let b = env.instances()[1].simulator().dynamics();
        let nominal = inhand_core::DynamicsParams::nominal(env.instances()[0].simulator().scene());
        assert_ne!(a, nominal, "{name}");
        assert_ne!(a.joint_damping, b.joint_damping, "{name}");
        let obj = env.instances()[0].simulator().layout().free_bodies[0];
        let ratio = a.body_mass_kg[obj] / nominal.body_mass_kg[obj];
        assert!((0.5..=1.5).contains(&ratio), "{name}: mass ×{ratio}");
    }
}
