//! A vision student as a policy of the task's evaluation harness: it renders the paper's two
//! cameras from the harness's own environment at every step ([`PointsRenderer`]), reads
//! `(q, a_{t−1})` from the reduced space's rows, and acts with its mean.

use std::path::Path;

use anyhow::Context;
use inhand::core::env::VecEnv as _;
use inhand::core::geometry::cloud::VoxelCloud;
use inhand::tasks::points_env::{points_vectors, PointsRenderer, POINTS_VECTOR_DIM};
use inhand_learners::checkpoint::CheckpointMeta;
use inhand_learners::rollout::to_env_actions;
use inhand_learners::vision_student::{VisionActState, VisionStudent};
use inhand_tasks::evaluation::EvalPolicy;
use inhand_tasks::{HandVecEnv, POINTS_SPACE, REDUCED_SPACE};

/// The harness policy of a vision checkpoint; the first error is kept in `failure` and zero
/// actions are sent from then on (the harness's callback cannot fail).
pub struct VisionPolicy<'a> {
    student: VisionStudent,
    renderer: PointsRenderer,
    state: VisionActState,
    clouds: Vec<VoxelCloud>,
    vectors: Vec<f32>,
    env_actions: Vec<f32>,
    reduced_dim: usize,
    failure: &'a mut Option<anyhow::Error>,
}

/// Whether a checkpoint holds a vision student.
pub fn is_vision(meta: &CheckpointMeta) -> bool {
    meta.vision.is_some()
}

impl<'a> VisionPolicy<'a> {
    /// Loads the student of `checkpoint` for `env` and builds its cameras (`meshes`: the
    /// objects' visual meshes; cloud sampling from `seed`). The harness must read the reduced
    /// space (`EvalConfig::space`).
    pub fn new(
        checkpoint: &Path,
        env: &HandVecEnv,
        meshes: &[inhand::core::geometry::TriMesh],
        seed: u64,
        failure: &'a mut Option<anyhow::Error>,
    ) -> anyhow::Result<Self> {
        // The student was built on an environment with the points space: describe one.
        let mut spec = env.spec().clone();
        spec.observation_spaces
            .push(inhand::core::env::ObservationSpace {
                name: POINTS_SPACE.into(),
                dim: POINTS_VECTOR_DIM,
            });
        let (student, _) = VisionStudent::load(checkpoint, &spec)
            .with_context(|| format!("loading the vision student {}", checkpoint.display()))?;
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let renderer = PointsRenderer::new(env, meshes, threads, seed)?;
        let n = spec.num_envs;
        let reduced_dim = spec.observation_spaces[spec.space(REDUCED_SPACE)?].dim;
        Ok(Self {
            state: student.start(n)?,
            student,
            renderer,
            clouds: Vec::with_capacity(n),
            vectors: vec![0.0; n * POINTS_VECTOR_DIM],
            env_actions: Vec::new(),
            reduced_dim,
            failure,
        })
    }

    fn try_act(
        &mut self,
        env: &HandVecEnv,
        reduced: &[f32],
        starts: &[bool],
        actions: &mut [f32],
    ) -> anyhow::Result<()> {
        for (k, &start) in self.state.keep.iter_mut().zip(starts) {
            *k = if start { 0.0 } else { 1.0 };
        }
        points_vectors(reduced, self.reduced_dim, &mut self.vectors);
        self.renderer.render(env, &mut self.clouds)?;
        let out = self
            .student
            .act_on(&self.vectors, &self.clouds, &mut self.state)?;
        let applied: Vec<f32> = out.mean.iter().map(|m| m.clamp(-1.0, 1.0)).collect();
        let spec = env.spec();
        to_env_actions(
            &applied,
            &spec.action_low,
            &spec.action_high,
            &mut self.env_actions,
        );
        actions.copy_from_slice(&self.env_actions);
        Ok(())
    }
}

impl EvalPolicy for VisionPolicy<'_> {
    fn act(&mut self, _observations: &[f32], _starts: &[bool], actions: &mut [f32]) {
        if self.failure.is_none() {
            *self.failure = Some(anyhow::anyhow!(
                "a vision policy needs the environment to render its cameras"
            ));
        }
        actions.fill(0.0);
    }

    fn act_in(&mut self, env: &HandVecEnv, reduced: &[f32], starts: &[bool], actions: &mut [f32]) {
        if self.failure.is_some() {
            actions.fill(0.0);
            return;
        }
        if let Err(e) = self.try_act(env, reduced, starts, actions) {
            *self.failure = Some(e);
            actions.fill(0.0);
        }
    }
}
