//! Throughput measurement: full environment steps per second (physics, observations, rewards
//! and resets) against the backend's raw physics rate on the same scenes, same instance count
//! and same thread count. Used by `benches/env_step.rs` and `inhand bench-env`.

use std::time::Instant;

use inhand_assets::scenes::ObjectSpec;
use inhand_core::simulator::SimulatorFactory;
use rayon::prelude::*;

use crate::config::TaskConfig;
use crate::error::TaskError;
use crate::observation::NUM_ACTIONS;
use crate::scene_setup::task_scene;
use crate::vec_env::HandVecEnv;

/// One measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct ThroughputReport {
    pub backend: String,
    pub task: String,
    pub num_envs: usize,
    pub threads: usize,
    /// Control steps per instance that were timed.
    pub steps: usize,
    /// Instance-steps per second through `HandVecEnv::step_actions`.
    pub env_steps_per_s: f64,
    /// Instance control steps per second of bare `Simulator::step` on the same scenes.
    pub raw_steps_per_s: f64,
}

impl ThroughputReport {
    /// Environment rate as a fraction of the raw physics rate.
    pub fn ratio(&self) -> f64 {
        self.env_steps_per_s / self.raw_steps_per_s
    }
}

/// A deterministic action pattern that keeps the fingers moving (slow sinusoids per actuator).
pub fn wave_actions(step: usize, num_envs: usize, out: &mut [f32]) {
    for e in 0..num_envs {
        for a in 0..NUM_ACTIONS {
            let phase = 0.37 * a as f32 + 0.11 * e as f32;
            out[e * NUM_ACTIONS + a] = (0.05 * step as f32 + phase).sin() * 0.5;
        }
    }
}

/// Measures env and raw rates (after `warmup` untimed steps each).
pub fn measure_throughput(
    config: &TaskConfig,
    factory: SimulatorFactory,
    objects: &[ObjectSpec],
    num_envs: usize,
    threads: usize,
    steps: usize,
    warmup: usize,
) -> Result<ThroughputReport, TaskError> {
    let mut env = HandVecEnv::with_bank(
        config.clone(),
        factory.clone(),
        objects.to_vec(),
        num_envs,
        threads,
        None,
    )?;
    let backend = env.instances()[0].simulator().backend_name().to_string();
    let mut actions = vec![0.0f32; num_envs * NUM_ACTIONS];
    for s in 0..warmup {
        wave_actions(s, num_envs, &mut actions);
        env.step_actions(&actions)?;
    }
    let t0 = Instant::now();
    for s in 0..steps {
        wave_actions(warmup + s, num_envs, &mut actions);
        env.step_actions(&actions)?;
    }
    let env_s = t0.elapsed().as_secs_f64();
    drop(env);

    // Raw: the same scenes, bare simulators, targets held at their initial values; a diverged
    // simulator is put back to its initial state (counted in the time, as a reset would be).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| TaskError::ThreadPool(e.to_string()))?;
    let scenes: Vec<_> = objects.iter().map(|o| task_scene(config.kind, o)).collect();
    let mut sims = pool.install(|| {
        (0..num_envs)
            .into_par_iter()
            .map(|i| factory(&scenes[i % scenes.len()]))
            .collect::<Result<Vec<_>, _>>()
    })?;
    let initial: Vec<_> = sims.iter().map(|s| s.state()).collect();
    let run = |sims: &mut Vec<Box<dyn inhand_core::Simulator>>, n: usize| {
        pool.install(|| {
            sims.par_iter_mut().zip(&initial).for_each(|(sim, init)| {
                for _ in 0..n {
                    if sim.step().is_err() {
                        let _ = sim.set_state(init);
                    }
                }
            })
        })
    };
    run(&mut sims, warmup);
    let t0 = Instant::now();
    run(&mut sims, steps);
    let raw_s = t0.elapsed().as_secs_f64();
    let total = (num_envs * steps) as f64;
    Ok(ThroughputReport {
        backend,
        task: config.kind.to_string(),
        num_envs,
        threads,
        steps,
        env_steps_per_s: total / env_s,
        raw_steps_per_s: total / raw_s,
    })
}
