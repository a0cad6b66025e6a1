//! `inhand distill`: a DAgger student (vector or vision) from a teacher checkpoint, on the
//! run machinery of `train` (`cli/learn.rs`).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use inhand_learners::checkpoint::{self, load_agent, load_optimizer, load_weights, read_meta};
use inhand_learners::runner::run;
use inhand_learners::{Config, Dagger, VisionDagger};
use inhand_tasks::TaskConfig;

use super::cluster::{print_cluster_stats, run_env, set_cluster_envs, ClusterLaunch, RunEnv};
use super::learn::{open_run, prepare_run, reads_points, run_output, Resumed, RunArgs, RunTarget};
use super::resume::{continue_episodes, Continuation};

#[derive(Args, Clone, Debug)]
pub struct DistillArgs {
    /// Teacher checkpoint (a checkpoint directory or a run directory).
    #[arg(long)]
    pub teacher: PathBuf,
    #[command(flatten)]
    pub run: RunArgs,
}

/// Refuses a run directory that holds the teacher (its checkpoints would be overwritten).
fn check_not_teacher_dir(out: &Path, teacher: &Path) -> anyhow::Result<()> {
    let (Ok(out), Ok(teacher)) = (out.canonicalize(), teacher.canonicalize()) else {
        return Ok(());
    };
    if teacher.starts_with(&out) {
        anyhow::bail!(
            "--out {} holds the teacher {}: the student's checkpoints would replace it; choose another --out",
            out.display(),
            teacher.display()
        );
    }
    Ok(())
}

/// `inhand distill`: DAgger student from a teacher checkpoint.
pub fn distill(args: DistillArgs) -> anyhow::Result<()> {
    distill_with(args, None)
}

/// `inhand distill` on this process's environment, or on a cluster's workers (vector and
/// vision students; every node loads the teacher from the same path).
pub fn distill_with(mut args: DistillArgs, cluster: Option<ClusterLaunch>) -> anyhow::Result<()> {
    set_cluster_envs(&mut args.run, cluster.as_ref())?;
    let teacher_path = checkpoint::resolve(&args.teacher)?;
    let teacher_meta = read_meta(&teacher_path)?;
    if args.run.task.is_none() && !args.run.resume {
        // Without --task a new student learns its teacher's task (objects included), not
        // the CLI's default one.
        args.run.task = Some(teacher_meta.task.clone());
    }
    let a = &args.run;
    if let Some(out) = &a.out {
        check_not_teacher_dir(out, &teacher_path)?;
    }
    let (target, _lock, resumed) = open_run(a, "distill")?;
    let meta = resumed.as_ref().map(|r| &r.meta);
    // A student learns its teacher's task unless told otherwise: start from its settings, on
    // the curriculum's target directly (a teacher that finished its curriculum shows the way).
    let mut teacher_task = teacher_meta.task_config.clone();
    if let Some(map) = teacher_task.as_object_mut() {
        map.insert("goal_curriculum".into(), serde_json::Value::Null);
    }
    let instances = cluster.as_ref().map(|_| 1);
    let (cfg, task_config, device, env) =
        prepare_run(a, &target, meta, Some(&teacher_task), instances)?;
    let (teacher, _) = load_agent(&teacher_path, env.spec(), &device)?;
    let mut env = run_env(
        env,
        cluster,
        &target,
        &task_config,
        &cfg,
        Some(teacher_path.clone()),
    )?;
    if reads_points(&cfg) {
        return distill_vision(
            a,
            &target,
            resumed,
            cfg,
            &task_config,
            env,
            teacher,
            teacher_path,
        );
    }
    let exact_resume_refused = env.exact_resume_refused();
    let mut dagger = Dagger::new(cfg.clone(), env.as_mut().spec(), teacher, &device)?;
    dagger.teacher_path = Some(teacher_path);
    if let Some(resumed_run @ Resumed { ckpt, meta }) = &resumed {
        load_weights(ckpt, &mut dagger.student)?;
        load_optimizer(ckpt, &mut dagger.optim, meta.optimizer_steps)?;
        dagger.counters = meta.counters;
        dagger.set_rng(meta.rng.restore());
        env.as_mut().restore_training_state(&meta.env_state)?;
        if let Continuation::Exact(acting) =
            continue_episodes(env.as_mut(), resumed_run, &cfg, exact_resume_refused)?
        {
            if let Some(saved) = serde_json::from_value(acting)
                .context("--resume: the checkpoint's acting states")?
            {
                dagger.restore_acting_state(&saved, cfg.num_envs)?;
            }
        }
    }
    let out = run_output(a, &target, &task_config)?;
    let summary = match &mut env {
        RunEnv::Local(env) => run(&mut dagger, env.as_mut(), &out)?,
        RunEnv::Cluster(cluster) => {
            let mut learner = cluster.learner(dagger);
            let summary = run(&mut learner, cluster, &out)?;
            print_cluster_stats(cluster)?;
            summary
        }
    };
    println!(
        "distilled {} updates, {} env steps in {:.1} s; checkpoint {}",
        summary.counters.updates,
        summary.counters.env_steps,
        summary.wall_s,
        summary
            .last_checkpoint
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    );
    Ok(())
}

/// `inhand distill --set student.space="points"`: the vision student (Sparse3D-IMPALA-Net).
#[allow(clippy::too_many_arguments)] // the pieces `distill` already built
fn distill_vision(
    args: &RunArgs,
    target: &RunTarget,
    resumed: Option<Resumed>,
    cfg: Config,
    task_config: &Option<TaskConfig>,
    mut env: RunEnv,
    teacher: inhand_learners::agent::Agent,
    teacher_path: PathBuf,
) -> anyhow::Result<()> {
    let exact_resume_refused = env.exact_resume_refused();
    let mut dagger = VisionDagger::new(cfg.clone(), env.as_mut().spec(), teacher)?;
    dagger.teacher_path = Some(teacher_path);
    if let Some(resumed_run @ Resumed { ckpt, meta }) = &resumed {
        dagger
            .resume_from(ckpt, meta)
            .with_context(|| format!("--resume from {}", ckpt.display()))?;
        env.as_mut().restore_training_state(&meta.env_state)?;
        if let Continuation::Exact(acting) =
            continue_episodes(env.as_mut(), resumed_run, &cfg, exact_resume_refused)?
        {
            if let Some(saved) = serde_json::from_value(acting)
                .context("--resume: the checkpoint's acting states")?
            {
                dagger.restore_acting_state(&saved, cfg.num_envs)?;
            }
        }
    }
    log::info!(
        "distilling a vision student ({} parameters) on `{}` ({}), {} envs",
        dagger.student.config().parameter_count(),
        target.task,
        target.backend,
        cfg.num_envs
    );
    let out = run_output(args, target, task_config)?;
    let (summary, t) = match &mut env {
        RunEnv::Local(env) => {
            let summary = run(&mut dagger, env.as_mut(), &out)?;
            (summary, dagger.timing)
        }
        RunEnv::Cluster(cluster) => {
            let mut learner = cluster.learner(dagger);
            let summary = run(&mut learner, cluster, &out)?;
            print_cluster_stats(cluster)?;
            // The workers render and act; this process only updates.
            (summary, learner.learner.timing)
        }
    };
    let steps = summary.counters.env_steps - summary.start_env_steps;
    println!(
        "distilled {} updates, {} env steps in {:.1} s ({:.1} env steps/s: environment and cameras {:.1} s, acting {:.1} s, updates {:.1} s); checkpoint {}",
        summary.counters.updates,
        summary.counters.env_steps,
        summary.wall_s,
        steps as f64 / summary.wall_s.max(1e-9),
        t.env_s,
        t.act_s,
        t.update_s,
        summary
            .last_checkpoint
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    );
    Ok(())
}
