//! The batched-environment interface learners consume (Gymnasium step semantics, vectorized).
//!
//! An environment holds `num_envs` instances and exposes contiguous row-major `f32` buffers
//! (`[num_envs × dim]`). Finished instances reset automatically inside `step`; the observation
//! an episode ended on is kept in `final_observations` so a learner can bootstrap the value of
//! truncated episodes. Nothing here knows about physics engines.

use thiserror::Error;

use crate::geometry::cloud::VoxelCloud;

/// One named observation space of an environment (e.g. the 134-d teacher state and the 31-d
/// student state are two spaces of the same environment).
#[derive(Clone, Debug, PartialEq)]
pub struct ObservationSpace {
    /// Space name, e.g. `"full"` or `"points"` (see `EnvSpec::space`).
    pub name: String,
    /// Values per instance (row length of the observation buffer).
    pub dim: usize,
}

/// Sizes and bounds of a batched environment.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvSpec {
    /// Instances stepped together (rows of every buffer).
    pub num_envs: usize,
    /// Values per action (row length of the action buffer).
    pub action_dim: usize,
    /// Per-dimension bounds that actions are clipped to by the environment.
    pub action_low: Vec<f32>,
    /// Upper bounds that actions are clipped to, per dimension.
    pub action_high: Vec<f32>,
    /// The observation spaces, indexed by [`EnvSpec::space`].
    pub observation_spaces: Vec<ObservationSpace>,
    /// Control steps after which an episode is truncated.
    pub max_episode_steps: usize,
}

impl EnvSpec {
    /// Index of an observation space by name.
    pub fn space(&self, name: &str) -> Result<usize, EnvError> {
        self.observation_spaces
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| EnvError::UnknownSpace {
                name: name.to_string(),
                known: self
                    .observation_spaces
                    .iter()
                    .map(|s| s.name.clone())
                    .collect(),
            })
    }
}

/// A finished episode, reported once.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    /// Instance (row) the episode ran in.
    pub env_index: usize,
    /// Sum of the episode's rewards.
    pub episode_return: f64,
    /// Control steps the episode lasted.
    pub length: usize,
    /// Whether the task counted the episode as a success.
    pub success: bool,
    /// The task's error measure when the episode ended (reorientation: rotation distance to
    /// the goal, rad; lifting: height gap, m), if the task has one.
    pub final_error: Option<f64>,
    /// Goals reached during the episode (more than one when a task resamples goals on
    /// success).
    pub goals_reached: u32,
}

/// Errors of a vectorized environment.
#[derive(Debug, Error)]
pub enum EnvError {
    #[error(
        "action buffer has {got} values, expected {expected} ({num_envs} envs × {action_dim})"
    )]
    /// The action buffer's length is not `num_envs × action_dim`.
    ActionSize {
        /// Values given.
        got: usize,
        /// Values expected.
        expected: usize,
        /// Instances of the environment.
        num_envs: usize,
        /// Values per action.
        action_dim: usize,
    },
    /// A reset mask's length is not `num_envs`.
    #[error("reset mask has {got} entries, expected one per env ({expected})")]
    MaskSize {
        /// Entries given.
        got: usize,
        /// Instances of the environment.
        expected: usize,
    },
    /// No observation space has this name.
    #[error("unknown observation space `{name}` (known: {known:?})")]
    UnknownSpace {
        /// The name looked up.
        name: String,
        /// Names of the environment's spaces.
        known: Vec<String>,
    },
    /// Building the environment failed (scene, factory or configuration).
    #[error("environment setup failed: {0}")]
    Setup(String),
    /// Rendering or voxelizing a point-cloud observation failed.
    #[error("vision observation: {0}")]
    Vision(String),
    /// A simulator call failed.
    #[error(transparent)]
    Sim(#[from] crate::error::SimError),
}

/// The check every [`VecEnv::reset_masked`] starts with: one entry per instance.
pub fn check_reset_mask(mask: &[bool], num_envs: usize) -> Result<(), EnvError> {
    if mask.len() == num_envs {
        Ok(())
    } else {
        Err(EnvError::MaskSize {
            got: mask.len(),
            expected: num_envs,
        })
    }
}

/// A vectorized environment with automatic resets.
pub trait VecEnv: Send {
    /// Sizes and bounds of the environment.
    fn spec(&self) -> &EnvSpec;

    /// Resets every instance with a base seed (instance `i` derives its own stream from it).
    fn reset(&mut self, seed: u64) -> Result<(), EnvError>;

    /// Resets only the instances whose `mask` entry is true, each from stream `i` of `seed` as
    /// [`reset`](Self::reset) would (so a masked row equals the same row after a full reset);
    /// the others keep their episodes. The reset instances' rewards and done flags are
    /// cleared; their episodes in progress are dropped, not reported as finished.
    fn reset_masked(&mut self, seed: u64, mask: &[bool]) -> Result<(), EnvError>;

    /// Applies `actions` (`[num_envs × action_dim]`; non-finite values are replaced by zero and
    /// counted) and advances one control step. Finished instances are reset automatically.
    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError>;

    /// Current observations of a space (after auto-reset: the first observation of the new
    /// episode).
    fn observations(&self, space: usize) -> &[f32];

    /// For instances with `terminated || truncated` after the last step: the observation the
    /// episode ended on. Other rows are unspecified.
    fn final_observations(&self, space: usize) -> &[f32];

    /// Reward of each instance for the last step.
    fn rewards(&self) -> &[f32];
    /// Per instance: the last step ended the episode by task termination (no bootstrap).
    fn terminated(&self) -> &[bool];
    /// Per instance: the last step ended the episode by the step limit (bootstrap the value).
    fn truncated(&self) -> &[bool];

    /// `terminated || truncated` per instance: which episodes the last step ended.
    fn dones(&self) -> Vec<bool> {
        self.terminated()
            .iter()
            .zip(self.truncated())
            .map(|(a, b)| *a || *b)
            .collect()
    }

    /// Episodes that finished since the last call.
    fn take_finished_episodes(&mut self) -> Vec<EpisodeRecord>;

    /// Names of the values [`end_iteration`](Self::end_iteration) returns, in order (fixed for
    /// the life of the environment: they become metrics columns).
    fn iteration_metric_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Called by a trainer once per policy update, after the rollout: curricula (goal range,
    /// success threshold, gravity) advance here. Returns the current curriculum values.
    fn end_iteration(&mut self) -> Result<Vec<f64>, EnvError> {
        Ok(Vec::new())
    }

    /// Which of the [`end_iteration`](Self::end_iteration) values are running totals of this
    /// environment's own episodes (e.g. falls so far), one flag per name: a trainer that runs
    /// several environments as one (a cluster) sums those and takes the others from the
    /// environment that decides the curricula. Default: none.
    fn iteration_metric_totals(&self) -> Vec<bool> {
        vec![false; self.iteration_metric_names().len()]
    }

    /// Hands this environment's curricula to someone else (`true`): its finished episodes no
    /// longer feed them and [`end_iteration`](Self::end_iteration) decides nothing; their state
    /// arrives through [`restore_training_state`](Self::restore_training_state). The
    /// environments of a cluster's workers follow the one its learner leads with
    /// [`record_outcomes`](Self::record_outcomes).
    fn follow_curricula(&mut self, followed: bool) {
        let _ = followed;
    }

    /// Feeds the success flags of episodes that ran elsewhere (a cluster's workers, in worker
    /// order) to the curricula, exactly as this environment's own finished episodes would;
    /// [`end_iteration`](Self::end_iteration) then decides on them.
    fn record_outcomes(&mut self, successes: &[bool]) -> Result<(), EnvError> {
        let _ = successes;
        Ok(())
    }

    /// Training-time state of the environment that a checkpoint must keep (curricula), as
    /// JSON; `null` when there is none.
    fn training_state(&self) -> serde_json::Value {
        serde_json::Value::Null
    }

    /// Restores what [`training_state`](Self::training_state) returned (a resumed run).
    fn restore_training_state(&mut self, state: &serde_json::Value) -> Result<(), EnvError> {
        let _ = state;
        Ok(())
    }

    /// Everything the environment needs to continue exactly where it stands (every
    /// instance's simulator state, episode counters, random streams, sampled physics, the
    /// observation buffers), as JSON with exact floats: a checkpoint stores it and a resumed
    /// run restores it, so that it continues as if it had never stopped. `None` for
    /// environments that cannot (a resumed run then restarts them from a derived seed).
    /// Curricula stay in [`training_state`](Self::training_state).
    fn run_state(&self) -> Result<Option<serde_json::Value>, EnvError> {
        Ok(None)
    }

    /// Restores what [`run_state`](Self::run_state) returned, on an environment built with the
    /// same task, instance count and thread count, after
    /// [`restore_training_state`](Self::restore_training_state). A state that does not fit is
    /// an error and leaves the environment as it was.
    fn restore_run_state(&mut self, state: &serde_json::Value) -> Result<(), EnvError> {
        let _ = state;
        Err(EnvError::Setup(
            "this environment cannot restore a saved run state".into(),
        ))
    }

    /// The voxel clouds the current observations see, one per instance, for environments
    /// with a point-cloud space (`None` for the others). Cameras render on the first call
    /// after a step or reset, so learners that never ask pay nothing.
    fn voxel_clouds(&mut self) -> Result<Option<&[VoxelCloud]>, EnvError> {
        Ok(None)
    }
}
