//! Fault injection through a real training loop: a short PPO `run` (no files) on the hand
//! task whose simulators misbehave on purpose — one instance reports a divergence
//! (`SimError::Unstable`) at a chosen step, another silently returns NaN joint positions (a
//! backend that does not notice its own blow-up), and the learner's actions are poisoned with
//! NaN/∞ on some steps. Training must go on, the faulty instances must be reset, and every
//! fault must be counted in `HandVecEnv::stats()`.
//!
//! The environment-level version of these checks (one blow-up spares the others, NaN actions
//! zeroed) is `tasks/tests/env_tasks.rs`; this test drives them through `learners::runner::run`.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use inhand::core::conformance::{Fault, FaultySimulator};
use inhand::core::env::{EnvError, EnvSpec, EpisodeRecord, VecEnv};
use inhand::core::math::Pose;
use inhand::core::{Scene, Simulator};
use inhand_assets::scenes::ObjectSpec;
use inhand_learners::runner::{run, RunOutput};
use inhand_learners::{Config, Device, Ppo};
use inhand_tasks::{HandVecEnv, SimulatorFactory, TaskConfig, TaskKind};

/// Rapier simulators; the `i`-th created gets `faults[i]` (if any).
fn faulty_factory(
    faults: Vec<Option<Fault>>,
    injected: Arc<Mutex<Vec<&'static str>>>,
) -> SimulatorFactory {
    let created = Arc::new(AtomicUsize::new(0));
    Arc::new(move |scene: &Scene| {
        let inner = Box::new(inhand::rapier::RapierSimulator::new(scene)?) as Box<dyn Simulator>;
        let i = created.fetch_add(1, Ordering::SeqCst);
        Ok(match faults.get(i).copied().flatten() {
            Some(fault) => Box::new(FaultySimulator::with_log(inner, fault, injected.clone()))
                as Box<dyn Simulator>,
            None => inner,
        })
    })
}

/// Forwards to the hand environment, replacing some action values with NaN/∞ (a learner
/// whose outputs went bad) on every `every`-th step.
struct PoisonActions {
    env: HandVecEnv,
    every: usize,
    steps: usize,
    poisoned: u64,
    buf: Vec<f32>,
}

impl VecEnv for PoisonActions {
    fn spec(&self) -> &EnvSpec {
        self.env.spec()
    }
    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.env.reset(seed)
    }
    fn reset_masked(&mut self, seed: u64, mask: &[bool]) -> Result<(), EnvError> {
        self.env.reset_masked(seed, mask)
    }
    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        self.steps += 1;
        self.buf.clear();
        self.buf.extend_from_slice(actions);
        if self.steps % self.every == 0 && self.buf.len() > 3 {
            self.buf[0] = f32::NAN;
            self.buf[3] = f32::INFINITY;
            self.poisoned += 2;
        }
        self.env.step(&self.buf)
    }
    fn observations(&self, space: usize) -> &[f32] {
        self.env.observations(space)
    }
    fn final_observations(&self, space: usize) -> &[f32] {
        self.env.final_observations(space)
    }
    fn rewards(&self) -> &[f32] {
        self.env.rewards()
    }
    fn terminated(&self) -> &[bool] {
        self.env.terminated()
    }
    fn truncated(&self) -> &[bool] {
        self.env.truncated()
    }
    fn take_finished_episodes(&mut self) -> Vec<EpisodeRecord> {
        self.env.take_finished_episodes()
    }
    fn iteration_metric_names(&self) -> Vec<String> {
        self.env.iteration_metric_names()
    }
    fn end_iteration(&mut self) -> Result<Vec<f64>, EnvError> {
        self.env.end_iteration()
    }
    fn training_state(&self) -> serde_json::Value {
        self.env.training_state()
    }
    fn restore_training_state(&mut self, state: &serde_json::Value) -> Result<(), EnvError> {
        self.env.restore_training_state(state)
    }
}

#[test]
fn training_survives_injected_blow_ups_and_bad_actions_and_counts_them() {
    const ENVS: usize = 3;
    const ROLLOUT: usize = 4;
    const UPDATES: usize = 3;
    let injected = Arc::new(Mutex::new(Vec::new()));
    // 12 control steps per instance: instance 1 diverges on its 4th, instance 2 reads NaN
    // from its 8th.
    let factory = faulty_factory(
        vec![
            None,
            Some(Fault::Unstable { at: 4 }),
            Some(Fault::SilentNan { at: 8 }),
        ],
        injected.clone(),
    );
    let mut cube = ObjectSpec::cube(0.05, 0.1, Pose::IDENTITY);
    cube.name = "cube".into();
    let env = HandVecEnv::new(TaskConfig::new(TaskKind::Up), factory, vec![cube], ENVS, 1).unwrap();
    let mut env = PoisonActions {
        env,
        every: 3,
        steps: 0,
        poisoned: 0,
        buf: Vec::new(),
    };
    env.reset(7).unwrap();
    let cfg = Config::default()
        .with_overrides(&[
            format!("num_envs={ENVS}"),
            "network.hidden=[16]".into(),
            format!("update.rollout_steps={ROLLOUT}"),
            format!("total_env_steps={}", ENVS * ROLLOUT * UPDATES),
            "update.epochs=1".into(),
            "update.minibatches=1".into(),
            "threads=1".into(),
        ])
        .unwrap();
    let mut ppo = Ppo::new(cfg, env.spec(), &Device::Cpu).unwrap();
    let summary = run(&mut ppo, &mut env, &RunOutput::default()).unwrap();

    // Training went on to the end, with finite losses.
    assert_eq!(summary.counters.updates as usize, UPDATES);
    assert_eq!(
        summary.counters.env_steps as usize,
        ENVS * ROLLOUT * UPDATES
    );
    assert!(summary
        .rows
        .iter()
        .all(|r| r.extra.iter().take(2).all(|v| v.is_finite())));
    let injected = injected.lock().unwrap().clone();
    assert!(
        injected.contains(&"unstable") && injected.contains(&"nan"),
        "{injected:?}"
    );

    // Every fault was counted: both blow-ups as instabilities (the silent NaN caught by the
    // environment's own finiteness check), every poisoned action value as a NaN action.
    let stats = env.env.stats();
    assert_eq!(stats.instabilities, 2, "{stats:?}");
    assert_eq!(stats.nan_actions, env.poisoned, "{stats:?}");
    assert!(env.poisoned >= 2);
    assert_eq!(stats.steps as usize, ENVS * ROLLOUT * UPDATES);

    // The faulty instances were reset and step on with finite observations.
    let mut actions = vec![0.0f32; ENVS * env.spec().action_dim];
    for _ in 0..2 {
        env.env.step(&actions).unwrap();
    }
    assert!(env.env.observations(0).iter().all(|v| v.is_finite()));
    actions.fill(0.0);
}
