//! The vision student end to end: the `points` space of the hand tasks (cameras rendered from
//! the instances, the same clouds for the same seed), online DAgger into Sparse3D-IMPALA-Net
//! that really lowers KL(teacher ‖ student), and the CLI's `distill --set
//! student.space="points"`, `--resume` and `eval` on its checkpoints. Small cameras, coarse
//! voxels and a small network keep each test to seconds.

mod cli_support;
mod common;
mod vision_support;

use cli_support::{fails, ok, scratch, SMALL_VISION};
use inhand::core::env::VecEnv;
use inhand::tasks::points_env::POINTS_VECTOR_DIM;
use inhand_learners::checkpoint::load_agent;
use inhand_learners::runner::{run, RunOutput};
use inhand_learners::{Config, NetworkConfig, StudentConfig, UpdateConfig, VisionDagger};
use inhand_tasks::{POINTS_SPACE, REDUCED_SPACE};
use vision_support::{small_config, small_net, small_task, teacher_path};

/// `distill` of a small vision student from `teacher` on 2 instances for `total_steps`, into
/// `vs` (callers append their own `--set`s: the last one of a key wins).
fn vision_distill<'a>(teacher: &'a str, total_steps: &'a str) -> Vec<&'a str> {
    let mut args = vec![
        "distill",
        "--teacher",
        teacher,
        "--num-envs",
        "2",
        "--total-steps",
        total_steps,
        "--out",
        "vs",
        "--quiet",
        "--set",
        "student.space=\"points\"",
    ];
    args.extend_from_slice(SMALL_VISION);
    args
}

#[test]
fn points_space_renders_the_same_clouds_for_the_same_seed() {
    for backend in common::backends() {
        let build =
            || inhand::envs::make_points_env("up@cube", backend, 2, 3, small_task(), 1).unwrap();
        let mut env = build();
        let spec = env.spec().clone();
        let points = spec.space(POINTS_SPACE).unwrap();
        let reduced = spec.space(REDUCED_SPACE).unwrap();
        assert_eq!(spec.observation_spaces[points].dim, POINTS_VECTOR_DIM);
        // (q, a_{t-1}): the reduced space's first 24 and last 20 columns.
        let (v, r) = (env.observations(points), env.observations(reduced));
        let rd = spec.observation_spaces[reduced].dim;
        for i in 0..2 {
            assert_eq!(&v[i * 44..i * 44 + 24], &r[i * rd..i * rd + 24]);
            assert_eq!(
                &v[i * 44 + 24..(i + 1) * 44],
                &r[(i + 1) * rd - 20..(i + 1) * rd]
            );
        }
        let first = env.voxel_clouds().unwrap().expect("clouds").to_vec();
        assert_eq!(first.len(), 2);
        for cloud in &first {
            let goal = (0..cloud.len())
                .filter(|&i| cloud.feature_row(i)[4] > 0.5)
                .count();
            assert!(
                goal > 20 && cloud.len() > goal + 50,
                "{backend}: {} voxels, {goal} goal",
                cloud.len()
            );
        }
        // Cached until the next step; another env from the same seed sees the same.
        assert_eq!(env.voxel_clouds().unwrap().unwrap(), &first[..]);
        assert_eq!(build().voxel_clouds().unwrap().unwrap(), &first[..]);
        env.step(&vec![0.3; 2 * spec.action_dim]).unwrap();
        assert_ne!(
            env.voxel_clouds().unwrap().unwrap(),
            &first[..],
            "{backend}"
        );
        env.reset(3).unwrap();
        assert_eq!(
            env.voxel_clouds().unwrap().unwrap(),
            &first[..],
            "{backend}: reset"
        );
    }
}

#[test]
fn vision_dagger_lowers_the_kl_to_its_teacher() {
    lowers_the_kl(1, 14);
}

#[test]
fn vision_dagger_from_a_pool_of_rollouts_trains_through_the_ring() {
    // Three rollouts in the pool: the ring wraps after the third update, and every update
    // trains on sequences drawn from it. At this budget (14 updates of 32 samples) a pool of 3
    // does not pull its KL measurably below the no-learning control (measured: 129 against 126
    // over 28 updates, its KL swinging 40–131), so this checks that the pool path trains — its
    // KL leaves the control's — not that it learns faster; the one-rollout test above does that.
    let learned = kl_per_update(3, 14, 3e-3);
    let control = kl_per_update(3, 14, 1e-12);
    let apart = learned
        .iter()
        .zip(&control)
        .map(|(a, b)| (a - b).abs() / b)
        .fold(0.0f64, f64::max);
    assert!(
        apart > 0.05,
        "the pool's updates did not move the student: {learned:?} / {control:?}"
    );
}

#[test]
fn a_restored_points_env_renders_the_same_clouds_on_every_backend() {
    for backend in common::backends() {
        let build = |seed| {
            inhand::envs::make_points_env("up@cube", backend, 2, seed, small_task(), 1).unwrap()
        };
        let actions = |t: usize| -> Vec<f32> {
            (0..40)
                .map(|k| (((t * 13 + k * 5) % 11) as f32 / 5.0 - 1.0) * 0.5)
                .collect()
        };
        let mut original = build(3);
        for t in 0..6 {
            original.voxel_clouds().unwrap();
            original.step(&actions(t)).unwrap();
        }
        // Saved once with the current clouds rendered, once before they are.
        let unrendered = original.run_state().unwrap().expect("a run state");
        original.voxel_clouds().unwrap();
        let rendered = original.run_state().unwrap().expect("a run state");
        for (what, saved) in [("rendered", &rendered), ("unrendered", &unrendered)] {
            let mut reference = build(3);
            reference.restore_run_state(&rendered).unwrap();
            let mut restored = build(9);
            restored.restore_run_state(saved).unwrap();
            for t in 6..10 {
                let a = reference.voxel_clouds().unwrap().unwrap().to_vec();
                let b = restored.voxel_clouds().unwrap().unwrap().to_vec();
                assert_eq!(a, b, "{backend}, saved {what}: clouds at step {t}");
                reference.step(&actions(t)).unwrap();
                restored.step(&actions(t)).unwrap();
                let points = reference.spec().space(POINTS_SPACE).unwrap();
                assert_eq!(
                    reference.observations(points),
                    restored.observations(points),
                    "{backend}, saved {what}: vectors after step {t}"
                );
            }
        }
    }
}

/// The KL to the teacher per update of a small vision DAgger run on Rapier.
fn kl_per_update(replay_rollouts: usize, updates: usize, student_lr: f64) -> Vec<f64> {
    let mut env =
        inhand::envs::make_points_env("up@cube", "rapier", 2, 0, small_task(), 2).unwrap();
    let device = inhand_learners::device::default_device().unwrap();
    let (teacher, _) = load_agent(&teacher_path(), env.spec(), &device).unwrap();
    let cfg = small_config(2, updates, replay_rollouts, student_lr);
    let mut dagger = VisionDagger::new(cfg, env.spec(), teacher).unwrap();
    let summary = run(&mut dagger, &mut env, &RunOutput::default()).unwrap();
    let kl: Vec<f64> = summary.rows.iter().map(|r| r.extra[0]).collect();
    assert_eq!(kl.len(), updates);
    assert!(kl.iter().all(|k| k.is_finite()), "{kl:?}");
    kl
}

/// Each update's KL is measured on its own 32 rollout samples, which the student steers and
/// whose states drift over an episode (the cube settles, the goal appears), so the KL moves even
/// for a student that does not learn. The learning student is therefore compared with a control
/// of the same seed whose learning rate is 1e-12: the second half's median KL (robust to the
/// spike of one dropped cube) must be clearly below the control's.
fn lowers_the_kl(replay_rollouts: usize, updates: usize) {
    let median_of_second_half = |kl: &[f64]| {
        let mut half = kl[kl.len() / 2..].to_vec();
        half.sort_by(f64::total_cmp);
        half[half.len() / 2]
    };
    let learned = kl_per_update(replay_rollouts, updates, 3e-3);
    let control = kl_per_update(replay_rollouts, updates, 1e-12);
    let (learned_kl, control_kl) = (
        median_of_second_half(&learned),
        median_of_second_half(&control),
    );
    println!(
        "pool of {replay_rollouts}: KL {learned_kl:.2} against {control_kl:.2} without learning"
    );
    assert!(
        learned_kl < 0.8 * control_kl,
        "pool of {replay_rollouts}: KL {learned_kl:.2} against {control_kl:.2} without learning: {learned:?} / {control:?}"
    );
}

#[test]
fn a_fractional_update_takes_that_share_of_the_rollouts_minibatches() {
    // 4 sequences split into 4 minibatches, 2 epochs: all of them give 8 Adam steps an update,
    // half of them 4, and 0.1 still one each epoch (an update always trains on at least one).
    let steps_per_update = |fraction: f64| {
        let mut env =
            inhand::envs::make_points_env("up@cube", "rapier", 4, 0, small_task(), 2).unwrap();
        let device = inhand_learners::device::default_device().unwrap();
        let (teacher, _) = load_agent(&teacher_path(), env.spec(), &device).unwrap();
        let mut cfg = small_config(4, 1, 1, 1e-3);
        cfg.update.minibatches = 4;
        cfg.update.rollout_steps = Some(4);
        cfg.student.update_fraction = fraction;
        let mut dagger = VisionDagger::new(cfg, env.spec(), teacher).unwrap();
        dagger.collect(&mut env).unwrap();
        let (kl, _) = dagger.update().unwrap();
        assert!(kl.is_finite(), "KL {kl} at fraction {fraction}");
        dagger.optim.step_count
    };
    assert_eq!(steps_per_update(1.0), 8);
    assert_eq!(steps_per_update(0.5), 4);
    assert_eq!(steps_per_update(0.1), 2);
}

#[test]
fn an_encoder_gradient_on_some_frames_measures_the_same_kl_and_still_trains_the_encoder() {
    // One minibatch, one epoch: the KL an update reports is measured before its Adam step, so
    // embedding a quarter of the frames with gradient and the rest without must give the same
    // KL as embedding all of them (the rows are put back in order), and the step must still
    // move the encoder's weights.
    let update_with = |fraction: f64| {
        let mut env =
            inhand::envs::make_points_env("up@cube", "rapier", 2, 0, small_task(), 2).unwrap();
        let device = inhand_learners::device::default_device().unwrap();
        let (teacher, _) = load_agent(&teacher_path(), env.spec(), &device).unwrap();
        let mut cfg = small_config(2, 1, 1, 1e-3);
        cfg.update.epochs = 1;
        cfg.student.encoder_grad_fraction = fraction;
        let mut dagger = VisionDagger::new(cfg, env.spec(), teacher).unwrap();
        dagger.collect(&mut env).unwrap();
        let stem = |d: &VisionDagger| {
            let vars = d.student.varmap.data().lock().unwrap();
            vars["stem.weight"]
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        let before = stem(&dagger);
        let (kl, _) = dagger.update().unwrap();
        let moved = before
            .iter()
            .zip(stem(&dagger))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        (kl, moved)
    };
    let (kl_all, moved_all) = update_with(1.0);
    let (kl_quarter, moved_quarter) = update_with(0.25);
    assert!(
        (kl_all - kl_quarter).abs() <= 1e-4 * kl_all.abs(),
        "KL {kl_all} with every frame, {kl_quarter} with a quarter"
    );
    assert!(
        moved_all > 0.0 && moved_quarter > 0.0,
        "{moved_all} {moved_quarter}"
    );
}

#[test]
fn the_auxiliary_head_learns_the_teachers_observation() {
    let mut env =
        inhand::envs::make_points_env("up@cube", "rapier", 2, 0, small_task(), 2).unwrap();
    let device = inhand_learners::device::default_device().unwrap();
    let (teacher, _) = load_agent(&teacher_path(), env.spec(), &device).unwrap();
    let cfg = Config {
        num_envs: 2,
        vision: small_net(),
        threads: 2,
        update: UpdateConfig {
            rollout_steps: Some(16),
            epochs: 1,
            minibatches: 1,
            ..Default::default()
        },
        student: StudentConfig {
            space: Some(POINTS_SPACE.into()),
            lr: 3e-3,
            aux_coef: 1.0,
            ..Default::default()
        },
        network: NetworkConfig {
            init_log_std: -1.0,
            ..Default::default()
        },
        ..Config::default()
    };
    let mut dagger = VisionDagger::new(cfg, env.spec(), teacher).unwrap();
    assert_eq!(dagger.student.config().aux_outputs, 154);
    // Fitting one rollout: every update revisits the same 32 states, so both losses must fall
    // (each update's errors are measured before its own step).
    dagger.collect(&mut env).unwrap();
    let losses: Vec<(f32, f32)> = (0..12).map(|_| dagger.update().unwrap()).collect();
    let (kl0, aux0) = losses[0];
    let (kl1, aux1) = losses[losses.len() - 1];
    assert!(aux0.is_finite() && aux0 > 0.0, "{losses:?}");
    assert!(
        aux1 < 0.8 * aux0,
        "aux error {aux0:.3} -> {aux1:.3}: {losses:?}"
    );
    assert!(kl1 < kl0, "KL {kl0:.3} -> {kl1:.3}: {losses:?}");
}

#[test]
fn distill_points_writes_resumable_checkpoints_that_eval_runs() {
    let dir = scratch("vision-student");
    let teacher = teacher_path();
    let teacher = teacher.to_str().unwrap();
    let mut args = vision_distill(teacher, "64");
    args.extend_from_slice(&["--set", "student.aux_coef=1.0"]);
    let text = ok(&dir, &args);
    assert!(
        text.contains("env steps/s: environment and cameras"),
        "{text}"
    );
    let config: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("vs/checkpoints/update_00000002/config.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        config["vision"]["stage_channels"],
        serde_json::json!([8, 16])
    );
    assert_eq!(config["space_name"], "points");
    // The auxiliary head predicts the teacher's 154-float observation.
    assert_eq!(config["vision"]["aux_outputs"], 154);
    assert_eq!(config["task_config"]["points"]["width_px"], 80);

    ok(
        &dir,
        &[
            "distill",
            "--teacher",
            teacher,
            "--out",
            "vs",
            "--resume",
            "--total-steps",
            "128",
            "--quiet",
        ],
    );
    let metrics = std::fs::read_to_string(dir.join("vs/metrics.csv")).unwrap();
    let updates: Vec<&str> = metrics
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(updates, ["1", "2", "3", "4"], "{metrics}");
    let column = metrics
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|name| name == "aux_mse")
        .unwrap_or_else(|| panic!("no aux_mse column: {metrics}"));
    let aux_errors: Vec<f64> = metrics
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(column).unwrap().parse().unwrap())
        .collect();
    assert!(
        aux_errors.iter().all(|e| e.is_finite() && *e > 0.0),
        "{metrics}"
    );

    let text = ok(
        &dir,
        &[
            "eval",
            "vs",
            "--episodes-per-object",
            "2",
            "--seeds",
            "0",
            "--num-envs",
            "2",
            "--success-threshold-rad",
            "0.4",
        ],
    );
    assert!(
        text.contains("(student) on up@cube") && text.contains("success"),
        "{text}"
    );

    // A vision checkpoint is not a vector policy; PPO does not train on clouds.
    let err = fails(
        &dir,
        &[
            "render",
            "--policy",
            "vs",
            "--episodes",
            "1",
            "--out",
            "gif",
        ],
    );
    assert!(err.contains("vision student"), "{err}");
    let err = fails(
        &dir,
        &[
            "train",
            "--task",
            "up@cube",
            "--num-envs",
            "2",
            "--total-steps",
            "64",
            "--out",
            "t",
            "--set",
            "update.rollout_steps=16",
            "--set",
            "observation_space=\"points\"",
        ],
    );
    assert!(err.contains("distill a vision student"), "{err}");
}

/// A vision rollout takes minutes at the paper's settings, longer than a scheduler's grace
/// period: SIGTERM abandons it (its samples only; the environment has no run state to keep)
/// and the run saves its final checkpoint and exits 75 without finishing the rollout.
#[cfg(target_os = "linux")]
#[test]
fn sigterm_abandons_a_vision_rollout_and_saves() {
    let dir = scratch("vision-signal");
    let teacher = teacher_path();
    let mut args = vision_distill(teacher.to_str().unwrap(), "100000");
    // One rollout is 2 × 3 000 camera steps (after SMALL_VISION: the last `--set` of a key wins), far
    // longer than the test waits.
    args.extend_from_slice(&["--set", "update.rollout_steps=3000"]);
    let child = cli_support::command(&dir, &args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(2500));
    // SAFETY: plain kill(2) of our own child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let t = std::time::Instant::now();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(75), "{err}");
    assert!(
        t.elapsed() < std::time::Duration::from_secs(20),
        "slow stop: {:?}",
        t.elapsed()
    );
    assert!(err.contains("the vision rollout abandoned"), "{err}");
    assert!(
        dir.join("vs/checkpoints/latest").is_file(),
        "no final checkpoint: {err}"
    );
}

/// Vision settings under which the student would see nothing are refused before any step,
/// naming the key: no scene or goal points, voxels too small for the sparse index, a
/// workspace box without the object, cameras that do not see it.
#[test]
fn vision_settings_that_see_nothing_are_refused_before_any_step() {
    let dir = scratch("vision-blind");
    let teacher = teacher_path();
    let cases = [
        (
            "task.points.cloud.scene_points=0",
            "scene_points must be at least 1",
        ),
        (
            "task.points.cloud.goal_points=0",
            "goal_points must be at least 1",
        ),
        (
            "task.points.cloud.voxel_m=0.00001",
            "beyond the sparse index",
        ),
        (
            "task.points.cloud.crop_max_m=[0.26, 0.14, -0.05]",
            "outside the workspace box",
        ),
        ("task.points.vertical_fov_rad=0.005", "no camera sees"),
    ];
    for (set, want) in cases {
        let mut args = vision_distill(teacher.to_str().unwrap(), "64");
        args.extend_from_slice(&["--set", set]);
        let err = fails(&dir, &args);
        assert!(err.contains(want), "{set}: {err}");
        assert!(
            !dir.join("vs/metrics.csv").exists(),
            "{set}: a step was taken"
        );
        let _ = std::fs::remove_dir_all(dir.join("vs"));
    }
}
