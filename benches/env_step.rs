//! Full environment steps per second (physics + observations + rewards + resets) for every
//! compiled backend, 1 and 2 threads, as a ratio to the backend's raw `Simulator::step` rate on
//! the same scenes with the same instance and thread counts.
//!
//! `cargo bench --bench env_step` (Rapier) or `cargo bench --features mujoco --bench env_step`.
//! Environment variables: `INHAND_BENCH_ENVS` (default 8), `INHAND_BENCH_STEPS` (default 200),
//! `INHAND_BENCH_TASK` (default `up`).

use inhand::assets::scenes::ObjectSpec;
use inhand::core::math::Pose;
use inhand_tasks::throughput::measure_throughput;
use inhand_tasks::{TaskConfig, TaskKind};

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() -> anyhow::Result<()> {
    let num_envs = env_usize("INHAND_BENCH_ENVS", 8);
    let steps = env_usize("INHAND_BENCH_STEPS", 200);
    let task: TaskKind = std::env::var("INHAND_BENCH_TASK")
        .unwrap_or_else(|_| "up".into())
        .parse()?;
    let mut cube = ObjectSpec::cube(0.05, 0.1, Pose::IDENTITY);
    cube.name = "cube".into();
    let config = TaskConfig::new(task);
    println!("backend  task  envs threads  env_steps/s  raw_steps/s  env/raw");
    for backend in inhand::backends::compiled_backends() {
        let factory = inhand::backends::factory(backend)?;
        for threads in [1, 2] {
            let r = measure_throughput(
                &config,
                factory.clone(),
                std::slice::from_ref(&cube),
                None,
                num_envs,
                threads,
                steps,
                20,
            )?;
            println!(
                "{:<8} {:<5} {:>4} {:>7} {:>12.0} {:>12.0} {:>8.3}",
                r.backend,
                r.task,
                r.num_envs,
                r.threads,
                r.env_steps_per_s,
                r.raw_steps_per_s,
                r.ratio()
            );
        }
    }
    Ok(())
}
