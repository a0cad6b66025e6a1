//! The batched hand environment: `N` instances (objects assigned round-robin), stepped in
//! parallel on a private `WorkerPool`, exposing contiguous `f32` buffers with Gymnasium
//! semantics (see `inhand_core::env::VecEnv`).
//!
//! Bad input and failures: a wrong-sized action buffer is an error; non-finite actions are
//! replaced by zero and counted; a physics blow-up (engine error or non-finite state) in one
//! instance ends that episode as *truncated* (its final observation is the last finite one),
//! resets that instance and is counted, while the others go on.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use inhand_assets::scenes::ObjectSpec;
use inhand_core::env::{EnvSpec, EpisodeRecord, ObservationSpace};
use inhand_core::simulator::SimulatorFactory;

use crate::config::{TaskConfig, TaskKind};
use crate::control::sanitize_actions;
use crate::curriculum::GravityCurriculum;
use crate::error::TaskError;
use crate::goal_curriculum::{GoalCurriculum, GoalCurriculumState};
use crate::instance::{
    Instance, ObjectInfo, ObsRows, SharedTask, StepOutcome, FULL_GOAL_ERROR_OBS_DIM, FULL_OBS_DIM,
    OBS_DIMS, REDUCED_OBS_DIM,
};
use crate::object_points::sample_shapes_surface;
use crate::observation::NUM_ACTIONS;
use crate::scene_setup::task_scene;
use crate::state_bank::{BankState, StateBank};
use crate::worker_pool::WorkerPool;

mod interface;
mod snapshot;
pub use snapshot::EnvSnapshot;

/// Name of the full (teacher) observation space.
pub const FULL_SPACE: &str = "full";
/// Name of the reduced (student) observation space.
pub const REDUCED_SPACE: &str = "reduced";
/// Name of the full space with the goal error appended (`inhand_tasks::observation`).
pub const FULL_GOAL_ERROR_SPACE: &str = "full_goal_error";
/// Name of the vision space ([`crate::points_env::PointsEnv`]): joint positions and the previous
/// action as a vector, the cameras' voxel cloud through [`inhand_core::env::VecEnv::voxel_clouds`].
pub const POINTS_SPACE: &str = "points";

/// Counters over the life of an environment.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct EnvStats {
    /// Control steps taken, summed over instances.
    pub steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Finished episodes that reached at least one goal.
    pub successes: u64,
    /// Failed episodes that ended with the object dropped.
    pub falls: u64,
    /// Failed episodes that ran to the step limit.
    pub timeouts: u64,
    /// Episodes cut by a physics blow-up (instance reset, others unaffected).
    pub instabilities: u64,
    /// Non-finite action values replaced by zero.
    pub nan_actions: u64,
}

/// What one instance's step works on: the instance, its action, its current observation rows
/// and its final ones.
type StepSlots<'a> = (((&'a mut Instance, &'a [f32]), ObsRows<'a>), ObsRows<'a>);

/// What the parallel part of a step returns per instance.
struct InstanceResult {
    outcome: StepOutcome,
    episode_return: f64,
    length: usize,
    goals_reached: u32,
    final_state: Option<BankState>,
    torques: Option<[f32; NUM_ACTIONS]>,
    reset_error: Option<TaskError>,
}

/// The batched environment of the four hand tasks.
pub struct HandVecEnv {
    spec: EnvSpec,
    shared: SharedTask,
    objects: Vec<ObjectInfo>,
    instances: Vec<Instance>,
    pool: WorkerPool,
    obs: [Vec<f32>; 3],
    final_obs: [Vec<f32>; 3],
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    outcomes: Vec<StepOutcome>,
    finished: Vec<EpisodeRecord>,
    stats: EnvStats,
    action_buf: Vec<f32>,
    record_torques: bool,
    torques: Vec<f32>,
    record_final_states: bool,
    final_states: Vec<(usize, BankState)>,
    goal_curriculum: Option<GoalCurriculum>,
    gravity_curriculum: Option<GravityCurriculum>,
    /// `(successful, all)` episodes since the gravity curriculum's last evaluation.
    gravity_window: (u64, u64),
    /// The curricula are led from outside ([`VecEnv::follow_curricula`]).
    curricula_followed: bool,
}

/// Names of [`HandVecEnv`]'s per-iteration values (metrics columns): the curricula, then running
/// totals of falls, physics blow-ups and non-finite action values.
pub const ITERATION_METRICS: [&str; 9] = [
    "goal_level",
    "goal_max_angle_rad",
    "goal_axis_tilt_rad",
    "success_threshold_rad",
    "curriculum_success",
    "gravity_z_m_s2",
    // Running totals since the environment was built: what a long run survived.
    "falls_total",
    "instabilities_total",
    "nan_actions_total",
];

/// Puts a goal-curriculum level into a task configuration (the reward's bonus threshold
/// follows the success threshold).
fn apply_goal_level(config: &mut TaskConfig, state: &GoalCurriculumState) {
    config.goals = state.goals.clone();
    config.termination.success_threshold_rad = state.threshold_rad;
    config.reorient_reward.bonus_threshold_rad = state.threshold_rad;
}

impl HandVecEnv {
    /// Builds `num_envs` instances of a task; instance `i` holds object `i % objects.len()`.
    /// The `DownAir` task reads its state bank from `config.state_bank.path`.
    pub fn new(
        config: TaskConfig,
        factory: SimulatorFactory,
        objects: Vec<ObjectSpec>,
        num_envs: usize,
        threads: usize,
    ) -> Result<Self, TaskError> {
        let bank = match (config.kind, &config.state_bank.path) {
            (TaskKind::DownAir, Some(path)) => Some(StateBank::load(path)?),
            (TaskKind::DownAir, None) => {
                return Err(TaskError::InvalidConfig {
                    field: "state_bank.path",
                    reason: "the down-air task needs a state bank file".into(),
                })
            }
            _ => None,
        };
        Self::with_bank(config, factory, objects, num_envs, threads, bank)
    }

    /// Like [`new`](Self::new) with an explicit state bank (required for `DownAir`).
    pub fn with_bank(
        config: TaskConfig,
        factory: SimulatorFactory,
        objects: Vec<ObjectSpec>,
        num_envs: usize,
        threads: usize,
        bank: Option<StateBank>,
    ) -> Result<Self, TaskError> {
        config.validate()?;
        if objects.is_empty() {
            return Err(TaskError::Empty { what: "object" });
        }
        if num_envs == 0 {
            return Err(TaskError::Empty {
                what: "environment instance",
            });
        }
        let mut pool = WorkerPool::new(threads)?;

        let labels = unique_labels(&objects);
        let scenes: Vec<_> = objects
            .iter()
            .map(|o| {
                let mut scene = task_scene(config.kind, o);
                config.control.apply(&mut scene.options);
                scene
            })
            .collect();
        for scene in &scenes {
            scene.validate()?;
        }
        let infos: Vec<ObjectInfo> = objects
            .iter()
            .zip(labels)
            .enumerate()
            .map(|(i, (o, label))| {
                let chamfer_points = match &config.termination.chamfer {
                    Some(ch) => {
                        // A fixed stream per object: the cloud is part of the task definition.
                        let mut rng = ChaCha8Rng::seed_from_u64(0xC4A3_F000 + i as u64);
                        sample_shapes_surface(&o.shapes, ch.num_points, &mut rng)
                    }
                    None => Vec::new(),
                };
                ObjectInfo {
                    label,
                    chamfer_points,
                }
            })
            .collect();

        let mut config = config;
        let goal_curriculum = match (&config.goal_curriculum, config.kind.is_reorientation()) {
            (Some(c), true) => Some(GoalCurriculum::new(
                c.clone(),
                &config.goals,
                config.termination.success_threshold_rad,
            )?),
            _ => None,
        };
        if let Some(c) = &goal_curriculum {
            apply_goal_level(&mut config, c.state());
        }
        let gravity_curriculum = config
            .gravity_curriculum
            .clone()
            .map(GravityCurriculum::new)
            .transpose()?;
        if let Some(g) = &gravity_curriculum {
            config.gravity_z_m_s2 = g.gravity_z_m_s2();
        }
        let gravity = config.gravity_z_m_s2;
        let sims = pool
            .map((0..num_envs).collect(), |i| {
                factory(&scenes[i % scenes.len()])
            })
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        let instances = sims
            .into_iter()
            .enumerate()
            .map(|(i, sim)| Instance::new(sim, i, i % infos.len(), instance_rng(0, i), gravity))
            .collect::<Result<Vec<_>, _>>()?;

        if config.kind == TaskKind::DownAir {
            let bank = bank.as_ref().ok_or(TaskError::InvalidConfig {
                field: "state_bank",
                reason: "the down-air task needs a state bank".into(),
            })?;
            bank.check_scene(instances[0].simulator().layout())?;
            for info in &infos {
                if bank.states(&info.label).is_empty() {
                    return Err(TaskError::EmptyBank {
                        object: info.label.clone(),
                    });
                }
            }
        }

        let spec = EnvSpec {
            num_envs,
            action_dim: NUM_ACTIONS,
            action_low: vec![-1.0; NUM_ACTIONS],
            action_high: vec![1.0; NUM_ACTIONS],
            observation_spaces: vec![
                ObservationSpace {
                    name: FULL_SPACE.into(),
                    dim: FULL_OBS_DIM,
                },
                ObservationSpace {
                    name: REDUCED_SPACE.into(),
                    dim: REDUCED_OBS_DIM,
                },
                ObservationSpace {
                    name: FULL_GOAL_ERROR_SPACE.into(),
                    dim: FULL_GOAL_ERROR_OBS_DIM,
                },
            ],
            max_episode_steps: config.termination.max_episode_steps,
        };
        let mut env = Self {
            spec,
            shared: SharedTask {
                config,
                bank: bank.map(std::sync::Arc::new),
            },
            objects: infos,
            instances,
            pool,
            obs: OBS_DIMS.map(|dim| vec![0.0; num_envs * dim]),
            final_obs: OBS_DIMS.map(|dim| vec![0.0; num_envs * dim]),
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            outcomes: vec![StepOutcome::default(); num_envs],
            finished: Vec::new(),
            stats: EnvStats::default(),
            action_buf: vec![0.0; num_envs * NUM_ACTIONS],
            record_torques: false,
            torques: vec![0.0; num_envs * NUM_ACTIONS],
            record_final_states: false,
            final_states: Vec::new(),
            goal_curriculum,
            gravity_curriculum,
            gravity_window: (0, 0),
            curricula_followed: false,
        };
        env.reset_with_seed(0)?;
        Ok(env)
    }

    /// The task configuration.
    pub fn config(&self) -> &TaskConfig {
        &self.shared.config
    }

    /// Counters since construction.
    pub fn stats(&self) -> EnvStats {
        self.stats
    }

    /// Number of distinct objects (instance `i` holds object `i % num_objects`).
    pub fn num_objects(&self) -> usize {
        self.objects.len()
    }

    /// Label of an object (its spec name, made unique with `#index` when names repeat).
    pub fn object_label(&self, object: usize) -> &str {
        &self.objects[object].label
    }

    /// The object an instance holds.
    pub fn object_of(&self, env_index: usize) -> usize {
        self.instances[env_index].object_index
    }

    /// Per-instance outcome flags of the last step (success, fell, unstable, error).
    pub fn outcomes(&self) -> &[StepOutcome] {
        &self.outcomes
    }

    /// The environment's instances, in batch order.
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    /// Sets the vertical gravity of every instance (the gravity curriculum's output).
    pub fn set_gravity_z(&mut self, gravity_z_m_s2: f64) -> Result<(), TaskError> {
        if !gravity_z_m_s2.is_finite() {
            return Err(TaskError::InvalidConfig {
                field: "gravity_z_m_s2",
                reason: format!("must be finite, got {gravity_z_m_s2}"),
            });
        }
        self.shared.config.gravity_z_m_s2 = gravity_z_m_s2;
        for inst in &mut self.instances {
            inst.set_gravity_z(gravity_z_m_s2)?;
        }
        Ok(())
    }

    /// Wall time all instances together spent inside `Simulator::step` (episode steps and
    /// settling), s: with `threads` workers, `physics_s / (threads × wall)` is the share of the
    /// workers' time that went to physics.
    pub fn physics_s(&self) -> f64 {
        self.instances.iter().map(Instance::physics_s).sum()
    }

    /// Record actuator torques (N·m, `[num_envs × 20]`) after every step.
    pub fn set_record_torques(&mut self, on: bool) {
        self.record_torques = on;
    }

    /// Actuator torques of the last physics step of the last control step (when recording).
    pub fn torques(&self) -> &[f32] {
        &self.torques
    }

    /// Keep the final configuration of every successful episode (for the state bank).
    pub fn set_record_final_states(&mut self, on: bool) {
        self.record_final_states = on;
    }

    /// `(object index, state)` of successful episodes since the last call.
    pub fn take_final_states(&mut self) -> Vec<(usize, BankState)> {
        std::mem::take(&mut self.final_states)
    }

    /// Resets every instance; instance `i` draws from stream `i` of the base seed.
    pub fn reset_with_seed(&mut self, seed: u64) -> Result<(), TaskError> {
        self.reset_instances(seed, |_| true)?;
        self.rewards.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.outcomes.fill(StepOutcome::default());
        self.finished.clear();
        self.final_states.clear();
        Ok(())
    }

    /// Resets the instances whose `mask` entry is true as [`reset_with_seed`](Self::reset_with_seed)
    /// would (stream `i` of the base seed); the others keep their episodes.
    pub fn reset_masked_with_seed(&mut self, seed: u64, mask: &[bool]) -> Result<(), TaskError> {
        if mask.len() != self.instances.len() {
            return Err(TaskError::WrongLength {
                what: "reset mask",
                expected: self.instances.len(),
                got: mask.len(),
            });
        }
        self.reset_instances(seed, |i| mask[i])?;
        for (i, _) in mask.iter().enumerate().filter(|(_, &m)| m) {
            self.rewards[i] = 0.0;
            self.terminated[i] = false;
            self.truncated[i] = false;
            self.outcomes[i] = StepOutcome::default();
        }
        Ok(())
    }

    /// New episodes for the instances `chosen` picks (by index), instance `i` from stream `i`
    /// of `seed`, with their observations rewritten.
    fn reset_instances(
        &mut self,
        seed: u64,
        chosen: impl Fn(usize) -> bool + Sync,
    ) -> Result<(), TaskError> {
        let shared = &self.shared;
        let objects = &self.objects;
        let slots: Vec<_> = self
            .instances
            .iter_mut()
            .zip(ObsRows::split(&mut self.obs))
            .filter(|(inst, _)| chosen(inst.index))
            .collect();
        self.pool
            .map(slots, |(inst, mut rows)| {
                inst.rng = instance_rng(seed, inst.index);
                inst.reset(shared, objects)?;
                inst.write_observations(shared, &mut rows);
                Ok::<(), TaskError>(())
            })
            .into_iter()
            .collect()
    }

    /// One control step of every instance (see the module docs for the failure rules).
    pub fn step_actions(&mut self, actions: &[f32]) -> Result<(), TaskError> {
        let n = self.instances.len();
        if actions.len() != n * NUM_ACTIONS {
            return Err(TaskError::WrongLength {
                what: "action buffer",
                expected: n * NUM_ACTIONS,
                got: actions.len(),
            });
        }
        self.action_buf.copy_from_slice(actions);
        self.stats.nan_actions += sanitize_actions(&mut self.action_buf) as u64;

        let shared = &self.shared;
        let objects = &self.objects;
        let (record_torques, record_states) = (self.record_torques, self.record_final_states);
        let step_one = |(((inst, a), mut rows), mut final_rows): StepSlots<'_>| -> InstanceResult {
            let outcome = inst.step(a, shared, objects);
            let torques = record_torques.then(|| {
                let mut t = [0.0f64; NUM_ACTIONS];
                inst.actuator_torques(&mut t);
                t.map(|v| v as f32)
            });
            let done = outcome.terminated || outcome.truncated;
            let mut result = InstanceResult {
                outcome,
                episode_return: inst.episode_return,
                length: inst.steps,
                goals_reached: inst.goals_reached,
                final_state: None,
                torques,
                reset_error: None,
            };
            if !done {
                inst.write_observations(shared, &mut rows);
                return result;
            }
            if outcome.unstable {
                // The state after the step is not usable: the last finite observation
                // (still in the current rows) is the final one.
                final_rows.copy_from(&rows);
            } else {
                inst.write_observations(shared, &mut final_rows);
                if record_states && outcome.success {
                    result.final_state = Some(inst.bank_state());
                }
            }
            match inst.reset(shared, objects) {
                Ok(()) => inst.write_observations(shared, &mut rows),
                Err(e) => result.reset_error = Some(e),
            }
            result
        };
        // With one thread the pool steps on the calling thread: no hand-off at all.
        let slots: Vec<StepSlots<'_>> = self
            .instances
            .iter_mut()
            .zip(self.action_buf.chunks(NUM_ACTIONS))
            .zip(ObsRows::split(&mut self.obs))
            .zip(ObsRows::split(&mut self.final_obs))
            .collect();
        let results: Vec<InstanceResult> = self.pool.map(slots, step_one);

        self.stats.steps += n as u64;
        let mut first_error = None;
        for (i, res) in results.into_iter().enumerate() {
            let o = res.outcome;
            self.rewards[i] = o.reward as f32;
            self.terminated[i] = o.terminated;
            self.truncated[i] = o.truncated;
            self.outcomes[i] = o;
            if let Some(t) = res.torques {
                self.torques[i * NUM_ACTIONS..(i + 1) * NUM_ACTIONS].copy_from_slice(&t);
            }
            if o.terminated || o.truncated {
                self.stats.episodes += 1;
                let success = res.goals_reached > 0;
                if success {
                    self.stats.successes += 1;
                } else if o.unstable {
                    self.stats.instabilities += 1;
                } else if o.fell {
                    self.stats.falls += 1;
                } else {
                    self.stats.timeouts += 1;
                }
                self.finished.push(EpisodeRecord {
                    env_index: i,
                    episode_return: res.episode_return,
                    length: res.length,
                    success,
                    final_error: (!o.unstable && o.error.is_finite()).then_some(o.error),
                    goals_reached: res.goals_reached,
                });
                if !self.curricula_followed {
                    self.record_outcome(success);
                }
            }
            if let Some(s) = res.final_state {
                self.final_states.push((self.instances[i].object_index, s));
            }
            if first_error.is_none() {
                first_error = res.reset_error;
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Feeds one finished episode's outcome to the curricula: the gravity curriculum's
    /// window, and the goal curriculum once gravity is final.
    pub(crate) fn record_outcome(&mut self, success: bool) {
        self.gravity_window.0 += u64::from(success);
        self.gravity_window.1 += 1;
        // One difficulty at a time: goals harden only once gravity is final. With both
        // running, each goal level kept the success rate near the goal curriculum's
        // bar, below the gravity curriculum's, and gravity never moved (measured:
        // down-air@cube stayed at g = +1 for 1.5 M steps while goals reached level 5).
        let gravity_final = self
            .gravity_curriculum
            .as_ref()
            .is_none_or(|g| g.finished());
        if let Some(c) = self.goal_curriculum.as_mut().filter(|_| gravity_final) {
            if c.record([success]) {
                let state = c.state().clone();
                apply_goal_level(&mut self.shared.config, &state);
                log::info!(
                    "goal curriculum: level {} ({:?}, angle ≤ {:.2} rad, tilt ≤ {:.2} rad, θ̄ = {:.2} rad)",
                    state.level,
                    state.goals.distribution,
                    state.goals.max_angle_rad,
                    state.goals.max_axis_tilt_rad,
                    state.threshold_rad
                );
            }
        }
    }
}

/// Instance `i`'s random stream for a base seed (independent ChaCha streams).
fn instance_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    rng
}

/// Object labels: spec names, with `#index` appended where a name repeats.
pub(crate) fn unique_labels(objects: &[ObjectSpec]) -> Vec<String> {
    objects
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let repeated = objects.iter().filter(|p| p.name == o.name).count() > 1;
            if repeated {
                format!("{}#{i}", o.name)
            } else {
                o.name.clone()
            }
        })
        .collect()
}
