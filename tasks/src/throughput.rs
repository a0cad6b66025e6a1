//! Throughput measurement: full environment steps per second (physics, observations, rewards
//! and resets) against the physics inside them. Used by `benches/env_step.rs` and `inhand
//! bench-env`.
//!
//! The raw rate is measured on the very steps the env takes: every instance clocks its own
//! `Simulator::step` calls, so physics and env time come from the same states, contacts and
//! resets (a separate block of bare steps with fixed targets is a different workload: with
//! still fingers the engine has fewer contacts and ran up to 1.5× faster than it does under a
//! moving hand). With one thread, env/raw is the share of the time spent in physics; with more,
//! it also counts workers waiting on each other. The fastest of `rounds` blocks after the same
//! reset is kept, so load from other processes distorts the figures as little as possible.

use std::time::Instant;

use inhand_assets::scenes::ObjectSpec;
use inhand_core::simulator::SimulatorFactory;

use crate::config::TaskConfig;
use crate::error::TaskError;
use crate::observation::NUM_ACTIONS;
use crate::state_bank::StateBank;
use crate::vec_env::HandVecEnv;

/// One measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct ThroughputReport {
    /// Physics backend name.
    pub backend: String,
    /// Task name.
    pub task: String,
    /// Instances stepped.
    pub num_envs: usize,
    /// Worker threads.
    pub threads: usize,
    /// Control steps per instance in each timed block.
    pub steps: usize,
    /// Instance-steps per second through `HandVecEnv::step_actions`.
    pub env_steps_per_s: f64,
    /// Instance control steps per second the env would reach if its workers did nothing but
    /// the physics it ran (`min(threads, envs) × steps ÷ time inside Simulator::step`).
    pub raw_steps_per_s: f64,
    /// Simulated time per control step, s (rates at different control rates compare through
    /// [`ThroughputReport::simulated_s_per_s`]).
    pub control_period_s: f64,
}

impl ThroughputReport {
    /// Environment rate as a fraction of the raw physics rate.
    pub fn ratio(&self) -> f64 {
        self.env_steps_per_s / self.raw_steps_per_s
    }

    /// Simulated seconds per wall second, summed over instances.
    pub fn simulated_s_per_s(&self) -> f64 {
        self.env_steps_per_s * self.control_period_s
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

/// Measures env and raw rates: `rounds` × (seeded reset, `warmup` untimed env steps, a timed
/// block of `steps` env steps with the physics inside it clocked). `bank` holds the initial
/// states of the `DownAir` task (ignored by the others).
#[allow(clippy::too_many_arguments)] // one measurement's settings, all of them needed
pub fn measure_throughput(
    config: &TaskConfig,
    factory: SimulatorFactory,
    objects: &[ObjectSpec],
    bank: Option<StateBank>,
    num_envs: usize,
    threads: usize,
    steps: usize,
    warmup: usize,
) -> Result<ThroughputReport, TaskError> {
    let rounds = 3;
    let mut env = HandVecEnv::with_bank(
        config.clone(),
        factory,
        objects.to_vec(),
        num_envs,
        threads,
        bank,
    )?;
    let control_period_s = env.instances()[0]
        .simulator()
        .scene()
        .options
        .control_period_s();
    let backend = env.instances()[0].simulator().backend_name().to_string();
    let mut actions = vec![0.0f32; num_envs * NUM_ACTIONS];
    let (mut best_env_s, mut best_raw_s) = (f64::INFINITY, f64::INFINITY);
    for round in 0..rounds {
        env.reset_with_seed(round as u64)?;
        for s in 0..warmup {
            wave_actions(s, num_envs, &mut actions);
            env.step_actions(&actions)?;
        }
        let physics_before_s = env.physics_s();
        let t0 = Instant::now();
        for s in 0..steps {
            wave_actions(warmup + s, num_envs, &mut actions);
            env.step_actions(&actions)?;
        }
        let env_s = t0.elapsed().as_secs_f64();
        if env_s < best_env_s {
            best_env_s = env_s;
            best_raw_s = (env.physics_s() - physics_before_s) / threads.min(num_envs) as f64;
        }
    }
    let total = (num_envs * steps) as f64;
    Ok(ThroughputReport {
        backend,
        task: config.kind.to_string(),
        num_envs,
        threads,
        steps,
        env_steps_per_s: total / best_env_s,
        raw_steps_per_s: total / best_raw_s,
        control_period_s,
    })
}
