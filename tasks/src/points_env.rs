//! The `points` observation space of the hand tasks (paper §3.3): what a deployable policy
//! sees. [`PointsEnv`] wraps a [`HandVecEnv`] and adds a third space next to `full` and
//! `reduced`:
//!
//! * its vector part, `[num_envs × 44]`: the 24 joint positions (normalized, as in the other
//!   spaces) and the 20 previous actions, the `(q, a_{t−1})` the paper's vision policy reads;
//! * its voxel part, through [`VecEnv::voxel_clouds`]: per instance, the paper's two RGBD
//!   cameras ray-cast at the bodies' poses, back-projected, cropped and sampled to the scene
//!   cloud, the goal cloud (the object's visual mesh at the goal orientation beside the hand),
//!   the paper's augmentations, then voxels ([`inhand_core::geometry::cloud::observation`]).
//!
//! Cameras render lazily: the first `voxel_clouds` call after a step or reset renders every
//! instance in parallel and later calls reuse the result, so a teacher reading `full` in the
//! same environment costs nothing extra. The cloud sampling and augmentations of instance `i`
//! draw from stream `i` of the last reset's seed: the same seed gives the same clouds.

use std::time::Instant;

use crate::error::TaskError;
use crate::observation::{NUM_ACTIONS, NUM_JOINTS, REDUCED_STATE_DIM};
use crate::vision_rig::VisionRig;
use crate::{HandVecEnv, POINTS_SPACE, REDUCED_SPACE};
use inhand_core::env::{EnvError, EnvSpec, EpisodeRecord, ObservationSpace, VecEnv};
use inhand_core::geometry::camera::RgbdImage;
use inhand_core::geometry::cloud::{observation, scene_cloud, CloudConfig, GoalCloud, VoxelCloud};
use inhand_core::glam::DQuat;
use inhand_core::kinematics::body_poses;
use inhand_core::rng::RngState;
use inhand_core::scene::BodyId;
use inhand_core::state::SimState;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Deserialize;

/// Width of the `points` space's vector part: joint positions, then the previous action.
pub const POINTS_VECTOR_DIM: usize = NUM_JOINTS + NUM_ACTIONS;

/// One object's cameras, visual model and goal cloud.
struct ObjectVision {
    rig: VisionRig,
    goal: GoalCloud,
}

/// The cameras and cloud pipeline of every object of a hand environment: renders the voxel
/// clouds of all instances of a [`HandVecEnv`] in parallel. [`PointsEnv`] uses it for
/// training; evaluation harnesses that hold the [`HandVecEnv`] themselves use it directly.
pub struct PointsRenderer {
    /// Indexed by object; `None` for objects no instance holds.
    vision: Vec<Option<ObjectVision>>,
    cloud: CloudConfig,
    rngs: Vec<ChaCha8Rng>,
    pool: rayon::ThreadPool,
    vision_s: f64,
    frames: u64,
    empty_scene_frames: u64,
}

/// A hand environment with the `points` space (see the module docs).
pub struct PointsEnv {
    inner: HandVecEnv,
    spec: EnvSpec,
    points_space: usize,
    reduced_space: usize,
    renderer: PointsRenderer,
    vectors: Vec<f32>,
    final_vectors: Vec<f32>,
    clouds: Vec<VoxelCloud>,
    fresh: bool,
    /// The sampling streams before the clouds of the current observations were rendered: a
    /// saved run state restores these and renders again, to the same clouds and streams.
    streams_before_render: Vec<RngState>,
}

/// What [`PointsEnv`] adds to its hand environment's run state.
#[derive(serde::Serialize, serde::Deserialize)]
struct SavedPointsEnv {
    inner: serde_json::Value,
    /// Cloud sampling streams, before the render of the current clouds when `rendered`.
    streams: Vec<RngState>,
    /// Whether the current observations' clouds had been rendered.
    rendered: bool,
}

/// Refuses camera and crop settings under which the object, where it starts, is in no camera's
/// image or outside the workspace box: the student would be trained blind.
fn check_cameras_see(
    rig: &VisionRig,
    object_m: inhand_core::glam::DVec3,
    cloud: &CloudConfig,
    label: &str,
) -> Result<(), TaskError> {
    let p = object_m.to_array();
    if (0..3).any(|k| p[k] < cloud.crop_min_m[k] || p[k] > cloud.crop_max_m[k]) {
        return Err(TaskError::Cameras(format!(
            "object `{label}` starts at {p:.3?} m, outside the workspace box task.points.cloud.crop_min_m {:?} .. crop_max_m {:?}: the cameras' points of it would all be cropped",
            cloud.crop_min_m,
            cloud.crop_max_m
        )));
    }
    let seen = rig.cameras.iter().any(|c| {
        c.project(object_m).is_some_and(|(u, v, _)| {
            (0.0..f64::from(c.width_px())).contains(&u)
                && (0.0..f64::from(c.height_px())).contains(&v)
        })
    });
    if !seen {
        return Err(TaskError::Cameras(format!(
            "no camera sees object `{label}` where it starts ({p:.3?} m): widen task.points.vertical_fov_rad or check the cameras' image size (task.points.width_px, height_px)"
        )));
    }
    Ok(())
}

/// Stream of instance `i`'s cloud sampling under a reset seed.
fn cloud_rng(seed: u64, instance: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7015_c10d);
    rng.set_stream(instance as u64);
    rng
}

fn vision_error(e: impl std::fmt::Display) -> EnvError {
    EnvError::Vision(e.to_string())
}

impl PointsRenderer {
    /// Cameras for every object of `env` (`meshes[k]`: object `k`'s visual mesh, object frame,
    /// m, which the cameras see and the goal cloud is sampled from) with its task's
    /// `points` settings; `threads` render in parallel; instance `i` samples from stream `i`
    /// of `seed`.
    pub fn new(
        env: &HandVecEnv,
        meshes: &[inhand_core::geometry::TriMesh],
        threads: usize,
        seed: u64,
    ) -> Result<Self, TaskError> {
        let config = env.config().points.clone();
        config.validate()?;
        if meshes.len() != env.num_objects() {
            return Err(TaskError::WrongLength {
                what: "the visual meshes",
                expected: env.num_objects(),
                got: meshes.len(),
            });
        }
        let template = config.camera_template();
        let mut vision: Vec<Option<ObjectVision>> = (0..env.num_objects()).map(|_| None).collect();
        for (i, inst) in env.instances().iter().enumerate() {
            let object = env.object_of(i);
            if vision[object].is_some() {
                continue;
            }
            let sim = inst.simulator();
            let body: BodyId =
                *sim.layout().free_bodies.first().ok_or_else(|| {
                    TaskError::Cameras("the task scene has no free object".into())
                })?;
            let mesh = &meshes[object];
            let mut rig = VisionRig::paper(sim.scene(), Some((body, mesh)), &template)
                .map_err(|e| TaskError::Cameras(e.to_string()))?;
            rig.model
                .set_body_paint(body, config.object_paint)
                .map_err(|e| TaskError::Cameras(e.to_string()))?;
            check_cameras_see(
                &rig,
                inst.object_pose().0,
                &config.cloud,
                env.object_label(object),
            )?;
            let colour = rig.model.body_colour(body).unwrap_or([0.8, 0.2, 0.2]);
            // A fixed stream per object: the goal cloud is part of the task definition.
            let mut rng = ChaCha8Rng::seed_from_u64(0x60A1_C10D ^ object as u64);
            let goal = GoalCloud::sample(mesh, config.cloud.goal_points, colour, &mut rng)
                .map_err(|e| TaskError::Cameras(format!("the goal cloud: {e}")))?
                .with_paint(config.object_paint);
            vision[object] = Some(ObjectVision { rig, goal });
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .thread_name(|i| format!("inhand-vision-{i}"))
            .build()
            .map_err(|e| TaskError::ThreadPool(e.to_string()))?;
        let n = env.spec().num_envs;
        Ok(Self {
            vision,
            cloud: config.cloud,
            rngs: (0..n).map(|i| cloud_rng(seed, i)).collect(),
            pool,
            vision_s: 0.0,
            frames: 0,
            empty_scene_frames: 0,
        })
    }

    /// Restarts the sampling streams of the instances `mask` picks (all with `None`) from
    /// `seed`, as a reset of the environment does.
    pub fn reseed(&mut self, seed: u64, mask: Option<&[bool]>) {
        for (i, rng) in self.rngs.iter_mut().enumerate() {
            if mask.is_none_or(|m| m[i]) {
                *rng = cloud_rng(seed, i);
            }
        }
    }

    /// Wall time spent rendering, sampling and voxelizing, s, and the instance frames made.
    pub fn vision_time(&self) -> (f64, u64) {
        (self.vision_s, self.frames)
    }

    /// Instance frames whose scene cloud was empty (no camera point inside the workspace box);
    /// they carry the goal cloud alone.
    pub fn empty_scene_frames(&self) -> u64 {
        self.empty_scene_frames
    }

    /// Where every instance's sampling stream stands.
    pub fn streams(&self) -> Vec<RngState> {
        self.rngs.iter().map(RngState::of).collect()
    }

    /// Puts every instance's sampling stream where `streams` says (one per instance).
    pub fn set_streams(&mut self, streams: &[RngState]) -> Result<(), EnvError> {
        if streams.len() != self.rngs.len() {
            return Err(vision_error(format!(
                "saved run state: {} cloud streams for {} instances",
                streams.len(),
                self.rngs.len()
            )));
        }
        self.rngs = streams.iter().map(RngState::restore).collect();
        Ok(())
    }

    /// The voxel cloud every instance of `env` sees now, into `clouds` (one per instance).
    pub fn render(
        &mut self,
        env: &HandVecEnv,
        clouds: &mut Vec<VoxelCloud>,
    ) -> Result<(), EnvError> {
        let start = Instant::now();
        if self.rngs.len() != env.instances().len() {
            return Err(vision_error(format!(
                "cameras built for {} instances, the environment has {}",
                self.rngs.len(),
                env.instances().len()
            )));
        }
        // Engines need not be `Sync`: read the states here, render in parallel from copies.
        let work: Vec<(usize, SimState, DQuat, &inhand_core::Scene)> = env
            .instances()
            .iter()
            .enumerate()
            .map(|(i, inst)| {
                let sim = inst.simulator();
                (env.object_of(i), sim.state(), inst.goal(), sim.scene())
            })
            .collect();
        let vision = &self.vision;
        let cloud = &self.cloud;
        let rngs = &mut self.rngs;
        let results: Vec<Result<(VoxelCloud, bool), EnvError>> = self.pool.install(|| {
            work.par_iter()
                .zip(rngs.par_iter_mut())
                .map(|((object, state, goal, scene), rng)| {
                    let v = vision
                        .get(*object)
                        .and_then(Option::as_ref)
                        .ok_or_else(|| vision_error("an instance's object has no cameras"))?;
                    let poses = body_poses(scene, state).map_err(vision_error)?;
                    let images: Vec<RgbdImage> = v.rig.render(&poses).map_err(vision_error)?;
                    let points =
                        scene_cloud(&v.rig.cameras, &images, cloud, rng).map_err(vision_error)?;
                    let blind = points.is_empty();
                    let obs =
                        observation(points, &v.goal, *goal, cloud, rng).map_err(vision_error)?;
                    Ok((obs.voxels, blind))
                })
                .collect()
        });
        clouds.clear();
        for result in results {
            let (voxels, blind) = result?;
            if blind {
                // The workspace box holds no camera point (the hand turned away, say): the
                // student sees the goal cloud alone this step.
                if self.empty_scene_frames == 0 {
                    log::warn!("a camera frame had no scene points inside the workspace box (counted in empty_scene_frames)");
                }
                self.empty_scene_frames += 1;
            }
            clouds.push(voxels);
        }
        self.vision_s += start.elapsed().as_secs_f64();
        self.frames += clouds.len() as u64;
        Ok(())
    }
}

/// `(q, a_{t−1})` rows of the `points` space from rows of the reduced space.
pub fn points_vectors(reduced: &[f32], reduced_dim: usize, out: &mut [f32]) {
    for (row, dst) in reduced
        .chunks_exact(reduced_dim)
        .zip(out.chunks_exact_mut(POINTS_VECTOR_DIM))
    {
        dst[..NUM_JOINTS].copy_from_slice(&row[..NUM_JOINTS]);
        dst[NUM_JOINTS..].copy_from_slice(&row[REDUCED_STATE_DIM..]);
    }
}

impl PointsEnv {
    /// Wraps `inner` with the cameras of [`PointsRenderer::new`].
    pub fn new(
        inner: HandVecEnv,
        meshes: &[inhand_core::geometry::TriMesh],
        threads: usize,
        seed: u64,
    ) -> Result<Self, TaskError> {
        let renderer = PointsRenderer::new(&inner, meshes, threads, seed)?;
        let mut spec = inner.spec().clone();
        let reduced_space = spec.space(REDUCED_SPACE).map_err(|e| {
            TaskError::Cameras(format!(
                "the `points` space is built on `{REDUCED_SPACE}`: {e}"
            ))
        })?;
        spec.observation_spaces.push(ObservationSpace {
            name: POINTS_SPACE.into(),
            dim: POINTS_VECTOR_DIM,
        });
        let points_space = spec.observation_spaces.len() - 1;
        let n = spec.num_envs;
        let mut env = Self {
            inner,
            spec,
            points_space,
            reduced_space,
            renderer,
            vectors: vec![0.0; n * POINTS_VECTOR_DIM],
            final_vectors: vec![0.0; n * POINTS_VECTOR_DIM],
            clouds: Vec::with_capacity(n),
            fresh: false,
            streams_before_render: Vec::new(),
        };
        env.refresh_vectors();
        Ok(env)
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &HandVecEnv {
        &self.inner
    }

    /// Wall time spent rendering, sampling and voxelizing, s, and the instance frames made.
    pub fn vision_time(&self) -> (f64, u64) {
        self.renderer.vision_time()
    }

    fn refresh_vectors(&mut self) {
        let reduced_dim = self.spec.observation_spaces[self.reduced_space].dim;
        points_vectors(
            self.inner.observations(self.reduced_space),
            reduced_dim,
            &mut self.vectors,
        );
        points_vectors(
            self.inner.final_observations(self.reduced_space),
            reduced_dim,
            &mut self.final_vectors,
        );
        self.fresh = false;
    }
}

impl VecEnv for PointsEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.inner.reset(seed)?;
        self.renderer.reseed(seed, None);
        self.refresh_vectors();
        Ok(())
    }

    fn reset_masked(&mut self, seed: u64, mask: &[bool]) -> Result<(), EnvError> {
        self.inner.reset_masked(seed, mask)?;
        self.renderer.reseed(seed, Some(mask));
        self.refresh_vectors();
        Ok(())
    }

    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        self.inner.step(actions)?;
        self.refresh_vectors();
        Ok(())
    }

    fn observations(&self, space: usize) -> &[f32] {
        if space == self.points_space {
            &self.vectors
        } else {
            self.inner.observations(space)
        }
    }

    fn final_observations(&self, space: usize) -> &[f32] {
        if space == self.points_space {
            &self.final_vectors
        } else {
            self.inner.final_observations(space)
        }
    }

    fn rewards(&self) -> &[f32] {
        self.inner.rewards()
    }
    fn terminated(&self) -> &[bool] {
        self.inner.terminated()
    }
    fn truncated(&self) -> &[bool] {
        self.inner.truncated()
    }
    fn take_finished_episodes(&mut self) -> Vec<EpisodeRecord> {
        self.inner.take_finished_episodes()
    }
    fn iteration_metric_names(&self) -> Vec<String> {
        self.inner.iteration_metric_names()
    }
    fn end_iteration(&mut self) -> Result<Vec<f64>, EnvError> {
        self.inner.end_iteration()
    }
    fn training_state(&self) -> serde_json::Value {
        self.inner.training_state()
    }
    fn restore_training_state(&mut self, state: &serde_json::Value) -> Result<(), EnvError> {
        self.inner.restore_training_state(state)
    }

    fn voxel_clouds(&mut self) -> Result<Option<&[VoxelCloud]>, EnvError> {
        if !self.fresh {
            self.streams_before_render = self.renderer.streams();
            self.renderer.render(&self.inner, &mut self.clouds)?;
            self.fresh = true;
        }
        Ok(Some(&self.clouds))
    }

    fn run_state(&self) -> Result<Option<serde_json::Value>, EnvError> {
        let Some(inner) = self.inner.run_state()? else {
            return Ok(None);
        };
        let saved = SavedPointsEnv {
            inner,
            streams: if self.fresh {
                self.streams_before_render.clone()
            } else {
                self.renderer.streams()
            },
            rendered: self.fresh,
        };
        serde_json::to_value(saved)
            .map(Some)
            .map_err(|e| EnvError::Setup(format!("cannot save the run state: {e}")))
    }

    fn restore_run_state(&mut self, state: &serde_json::Value) -> Result<(), EnvError> {
        let saved = SavedPointsEnv::deserialize(state)
            .map_err(|e| EnvError::Setup(format!("saved run state: {e}")))?;
        self.inner.restore_run_state(&saved.inner)?;
        self.refresh_vectors();
        self.renderer.set_streams(&saved.streams)?;
        if saved.rendered {
            // Rendering again from the same states and streams gives the same clouds and
            // leaves the streams where the saved run had them.
            self.voxel_clouds()?;
        }
        Ok(())
    }
}
