//! One environment instance: a simulator, its object, its random stream and its episode state.
//! The batched [`crate::vec_env::HandVecEnv`] owns many of these and steps them in parallel.

use std::sync::Arc;

use glam::{DQuat, DVec3};
use inhand_core::math::{rotation_distance_rad, Pose};
use inhand_core::simulator::point_twist;
use inhand_core::state::FreeBodyState;
use inhand_core::{DynamicsParams, SimError, SimState, Simulator, Twist};
use rand_chacha::ChaCha8Rng;

use crate::config::{TaskConfig, TaskKind};
use crate::control::{target_bounds, update_targets};
use crate::error::TaskError;
use crate::object_points::rotated_chamfer;
use crate::observation::{
    add_state_noise, ObservationPacker, RawState, FULL_STATE_DIM, GOAL_ERROR_DIM, NUM_ACTIONS,
    REDUCED_STATE_DIM,
};
use crate::randomization::RandomizationTargets;
use crate::reward::LiftReward;
use crate::scene_setup::SceneHandles;
use crate::spawn::{default_joint_positions, sample_goal, sample_object_start};
use crate::state_bank::{BankState, StateBank};

mod snapshot;
pub use snapshot::InstanceSnapshot;

/// Full observation length (state + previous action).
pub const FULL_OBS_DIM: usize = FULL_STATE_DIM + NUM_ACTIONS;
/// Reduced observation length (state + previous action).
pub const REDUCED_OBS_DIM: usize = REDUCED_STATE_DIM + NUM_ACTIONS;

/// Full-with-goal-error observation length (the full row, then the goal-error block).
pub const FULL_GOAL_ERROR_OBS_DIM: usize = FULL_OBS_DIM + GOAL_ERROR_DIM;
/// Row lengths of the hand tasks' observation spaces, in the order of `EnvSpec`'s spaces
/// (full, reduced, full with goal error).
pub const OBS_DIMS: [usize; 3] = [FULL_OBS_DIM, REDUCED_OBS_DIM, FULL_GOAL_ERROR_OBS_DIM];

/// One instance's row of every observation space (in the order of [`OBS_DIMS`]).
pub struct ObsRows<'a>(pub [&'a mut [f32]; 3]);

impl<'a> ObsRows<'a> {
    /// Splits batch buffers (one per space, `num_envs` rows each) into per-instance rows.
    pub fn split(buffers: &'a mut [Vec<f32>; 3]) -> impl Iterator<Item = ObsRows<'a>> {
        let [full, reduced, goal_error] = buffers;
        full.chunks_mut(OBS_DIMS[0])
            .zip(reduced.chunks_mut(OBS_DIMS[1]))
            .zip(goal_error.chunks_mut(OBS_DIMS[2]))
            .map(|((f, r), g)| ObsRows([f, r, g]))
    }

    /// Copies every row of `other` into these.
    pub fn copy_from(&mut self, other: &ObsRows<'_>) {
        for (to, from) in self.0.iter_mut().zip(&other.0) {
            to.copy_from_slice(from);
        }
    }
}

/// Read-only things every instance shares.
pub struct SharedTask {
    /// The task configuration.
    pub config: TaskConfig,
    /// Initial states to reset from, per object (`None`: reset to the scene's rest state).
    pub bank: Option<Arc<StateBank>>,
}

/// Per-object data shared by the instances that hold that object.
pub struct ObjectInfo {
    /// Object name, as in the object set and the state bank.
    pub label: String,
    /// Surface points in the object body frame, for the Chamfer check.
    pub chamfer_points: Vec<DVec3>,
}

/// How one control step ended for an instance.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOutcome {
    /// Reward of the step.
    pub reward: f64,
    /// The episode ended by task termination (fall or, where configured, success).
    pub terminated: bool,
    /// The episode hit the step limit (or the physics diverged).
    pub truncated: bool,
    /// The goal was reached this step.
    pub success: bool,
    /// The object ended farther than `fall_distance_m` from the palm.
    pub fell: bool,
    /// The physics diverged; the episode was cut (reported as truncated) and the instance reset.
    pub unstable: bool,
    /// Rotation distance to the goal at the end of the step, rad (lifting: height gap, m).
    pub error: f64,
}

/// One environment instance.
pub struct Instance {
    /// Position in the batch.
    pub index: usize,
    /// Index of the instance's object in the environment's object list.
    pub object_index: usize,
    sim: Box<dyn Simulator>,
    handles: SceneHandles,
    packer: ObservationPacker,
    nominal: DynamicsParams,
    dr_targets: RandomizationTargets,
    /// The simulator's state at construction, the template every reset edits.
    template: SimState,
    /// The instance's random stream (resets, goals, randomization).
    pub rng: ChaCha8Rng,
    bounds_rad: Vec<[f64; 2]>,
    targets_rad: Vec<f64>,
    /// The last action applied, normalized to `[-1, 1]`.
    pub prev_action: [f32; NUM_ACTIONS],
    goal: DQuat,
    /// Control steps into the current episode.
    pub steps: usize,
    /// Sum of the current episode's rewards.
    pub episode_return: f64,
    /// Goals reached in this episode (several when goals are resampled on success).
    pub goals_reached: u32,
    resets: usize,
    lift_hold: usize,
    /// Control steps of policy-driven settling left before the goal is drawn.
    settle_left: usize,
    /// Rotation distance to the current goal after the previous step, rad (`None` until a
    /// goal is drawn): the reward's progress term.
    previous_error_rad: Option<f64>,
    raw: RawState,
    joint_buf: Vec<f64>,
    gravity_z_m_s2: f64,
    /// Wall time spent inside `Simulator::step` since construction, s: what the task costs
    /// beyond physics is measured on the very states it steps (`throughput.rs`).
    physics_s: f64,
}

impl Instance {
    /// Wraps a simulator of a task scene (its sites and bodies are looked up by name), with stream
    /// `rng` and vertical gravity `gravity_z_m_s2` (m/s²).
    pub fn new(
        sim: Box<dyn Simulator>,
        index: usize,
        object_index: usize,
        rng: ChaCha8Rng,
        gravity_z_m_s2: f64,
    ) -> Result<Self, TaskError> {
        let layout = sim.layout().clone();
        let handles = SceneHandles::find(sim.scene(), &layout)?;
        let nominal = sim.dynamics();
        let dr_targets = RandomizationTargets::from_layout(&layout, handles.object_body);
        let bounds_rad = target_bounds(
            &layout.actuator_target_ranges_rad,
            &layout.actuator_joints,
            &nominal.joint_range_rad,
        );
        let template = sim.state();
        Ok(Self {
            index,
            object_index,
            packer: ObservationPacker::new(layout.joint_ranges_rad.clone()),
            handles,
            nominal,
            dr_targets,
            template,
            rng,
            bounds_rad,
            targets_rad: vec![0.0; layout.num_actuators()],
            prev_action: [0.0; NUM_ACTIONS],
            goal: DQuat::IDENTITY,
            steps: 0,
            episode_return: 0.0,
            goals_reached: 0,
            resets: 0,
            physics_s: 0.0,
            lift_hold: 0,
            settle_left: 0,
            previous_error_rad: None,
            raw: RawState::default(),
            joint_buf: vec![0.0; layout.num_joints()],
            gravity_z_m_s2,
            sim,
        })
    }

    /// The instance's simulator.
    pub fn simulator(&self) -> &dyn Simulator {
        self.sim.as_ref()
    }

    /// The current goal orientation of the object.
    pub fn goal(&self) -> DQuat {
        self.goal
    }

    /// The object's centre of mass and orientation after the last step or reset.
    pub fn object_pose(&self) -> (DVec3, DQuat) {
        (self.raw.object_position_m, self.raw.object_orientation)
    }

    /// The unpacked state after the last step or reset (before observation packing).
    pub fn raw_state(&self) -> &RawState {
        &self.raw
    }

    /// Sets vertical gravity (effective from the next step).
    pub fn set_gravity_z(&mut self, gravity_z_m_s2: f64) -> Result<(), SimError> {
        self.gravity_z_m_s2 = gravity_z_m_s2;
        self.sim.set_gravity(DVec3::new(0.0, 0.0, gravity_z_m_s2))
    }

    /// Starts a new episode (a few attempts with fresh samples if the simulator rejects one).
    pub fn reset(&mut self, shared: &SharedTask, objects: &[ObjectInfo]) -> Result<(), TaskError> {
        const ATTEMPTS: usize = 3;
        let mut last = None;
        for _ in 0..ATTEMPTS {
            match self.try_reset(shared, objects) {
                Ok(()) => return Ok(()),
                Err(TaskError::Sim(e)) => last = Some(e),
                Err(other) => return Err(other),
            }
        }
        Err(TaskError::ResetFailed {
            instance: self.index,
            attempts: ATTEMPTS,
            source: last.unwrap_or(SimError::Unstable {
                time_s: 0.0,
                reason: "reset failed".into(),
            }),
        })
    }

    fn try_reset(&mut self, shared: &SharedTask, objects: &[ObjectInfo]) -> Result<(), TaskError> {
        let config = &shared.config;
        if let Some(dr) = &config.randomization {
            if self.resets % dr.resample_every == 0 {
                let params = dr.sample(&self.nominal, &self.dr_targets, &mut self.rng);
                self.sim.set_dynamics(&params)?;
                let layout = self.sim.layout();
                self.bounds_rad = target_bounds(
                    &layout.actuator_target_ranges_rad,
                    &layout.actuator_joints,
                    &params.joint_range_rad,
                );
            }
        }
        self.resets += 1;
        let (joints, object_pose, bank_targets) = match config.kind {
            TaskKind::DownAir => {
                let label = &objects[self.object_index].label;
                let bank = shared.bank.as_ref().ok_or_else(|| TaskError::EmptyBank {
                    object: label.clone(),
                })?;
                let s: &BankState =
                    bank.sample(label, &mut self.rng)
                        .ok_or_else(|| TaskError::EmptyBank {
                            object: label.clone(),
                        })?;
                (
                    s.joint_positions_rad.clone(),
                    s.object_pose(),
                    s.actuator_targets_rad.clone(),
                )
            }
            _ => {
                let start = sample_object_start(config, &self.handles, &mut self.rng);
                let joints = default_joint_positions(&self.sim.layout().joint_ranges_rad);
                (
                    joints,
                    start.body_pose(self.handles.object_com_local_m),
                    None,
                )
            }
        };
        let layout = self.sim.layout();
        let bank_targets = bank_targets.filter(|t| t.len() == self.targets_rad.len());
        for (a, (t, (&j, &[lo, hi]))) in self
            .targets_rad
            .iter_mut()
            .zip(layout.actuator_joints.iter().zip(&self.bounds_rad))
            .enumerate()
        {
            let want = match &bank_targets {
                Some(b) => b[a],
                None => joints.get(j).copied().unwrap_or(0.0),
            };
            *t = want.clamp(lo, hi);
        }
        let mut state = self.template.clone();
        state.time_s = 0.0;
        state
            .joint_velocities_rad_s
            .iter_mut()
            .for_each(|v| *v = 0.0);
        state.joint_positions_rad = joints;
        state.actuator_targets_rad = self.targets_rad.clone();
        state.engine_cache.clear();
        let object_slot = layout
            .free_bodies
            .iter()
            .position(|&b| b == self.handles.object_body)
            .unwrap_or(0);
        if let Some(fb) = state.free_bodies.get_mut(object_slot) {
            *fb = FreeBodyState {
                pose: object_pose,
                twist: Twist::default(),
            };
        }
        self.sim.set_state(&state)?;
        self.sim
            .set_gravity(DVec3::new(0.0, 0.0, self.gravity_z_m_s2))?;
        self.prev_action = [0.0; NUM_ACTIONS];
        self.steps = 0;
        self.episode_return = 0.0;
        self.goals_reached = 0;
        self.lift_hold = 0;
        // The object settles before the goal is drawn, so that goals relative to its pose are
        // relative to where it lies, not where it was dropped: under the hand's start targets,
        // or under the policy's actions (then the first steps of the episode, see `step`).
        self.settle_left = 0;
        if config.goals.act_while_settling {
            self.settle_left = config.goals.settle_steps;
        } else {
            for _ in 0..config.goals.settle_steps {
                self.timed_physics_step()?;
            }
        }
        self.read_raw();
        if !self.raw_is_finite() {
            return Err(TaskError::Sim(SimError::Unstable {
                time_s: 0.0,
                reason: "non-finite state right after reset".into(),
            }));
        }
        if self.settle_left > 0 {
            self.hide_goal();
        } else {
            self.draw_goal(config);
        }
        Ok(())
    }

    /// Draws a goal from the object's current pose and returns its distance, rad (the
    /// progress term's starting point).
    fn draw_goal(&mut self, config: &TaskConfig) -> f64 {
        self.goal = sample_goal(config, self.raw.object_orientation, &mut self.rng);
        self.raw.goal_orientation = self.goal;
        let distance_rad = rotation_distance_rad(self.raw.object_orientation, self.goal);
        self.previous_error_rad = Some(distance_rad);
        distance_rad
    }

    /// No goal yet (settling): the observation shows the object at its goal.
    fn hide_goal(&mut self) {
        self.goal = self.raw.object_orientation;
        self.raw.goal_orientation = self.goal;
        self.previous_error_rad = None;
    }

    /// Applies one (sanitized, clipped) action and advances one control step.
    pub fn step(
        &mut self,
        action: &[f32],
        shared: &SharedTask,
        objects: &[ObjectInfo],
    ) -> StepOutcome {
        let config = &shared.config;
        let mut applied = [0.0f32; NUM_ACTIONS];
        applied.copy_from_slice(&action[..NUM_ACTIONS]);
        if let Some(dr) = &config.randomization {
            dr.add_action_noise(&mut applied, &mut self.rng);
        }
        let period = self.sim.scene().options.control_period_s();
        update_targets(
            &mut self.targets_rad,
            &applied,
            &self.bounds_rad,
            &config.control,
            period,
        );
        let result = self
            .sim
            .set_actuator_targets(&self.targets_rad)
            .and_then(|()| self.timed_physics_step());
        self.prev_action.copy_from_slice(&action[..NUM_ACTIONS]);
        self.steps += 1;
        if result.is_ok() {
            self.read_raw();
        }
        if result.is_err() || !self.raw_is_finite() {
            return StepOutcome {
                truncated: true,
                unstable: true,
                ..Default::default()
            };
        }

        let palm = self.sim.site_pose(self.handles.palm_site).position_m;
        let fell =
            (self.raw.object_position_m - palm).length() > config.termination.fall_distance_m;
        if self.settle_left > 0 {
            return self.settling_step(config, fell);
        }
        let raw = &self.raw;
        let (reward, success, error) = if config.kind.is_reorientation() {
            let dtheta = rotation_distance_rad(raw.object_orientation, raw.goal_orientation);
            let mut success = dtheta <= config.termination.success_threshold_rad;
            if let Some(ch) = &config.termination.chamfer {
                let pts = &objects[self.object_index].chamfer_points;
                if !success && !pts.is_empty() {
                    let body_rot = self.sim.body_pose(self.handles.object_body).rotation;
                    success = rotated_chamfer(pts, body_rot, self.goal) <= ch.threshold;
                }
            }
            let progress = config
                .reorient_reward
                .progress(self.previous_error_rad, dtheta);
            self.previous_error_rad = Some(dtheta);
            (
                config.reorient_reward.reward(dtheta, action) + progress,
                success,
                dtheta,
            )
        } else {
            let base_z = self.sim.body_pose(self.handles.hand_base_body).position_m.z;
            let gap = LiftReward::height_gap_m(base_z, raw.object_position_m.z);
            let mut r = config.lift_reward.reward(gap, action);
            if gap < config.lift_reward.threshold_m {
                self.lift_hold += 1;
            } else {
                self.lift_hold = 0;
            }
            let lifted = self.lift_hold >= config.termination.lift_hold_steps.max(1) && !fell;
            if lifted {
                // A held lift ends the episode (the state worth storing in the bank) and pays the
                // bonus its remaining steps would have earned held: without it, ending early
                // cuts Eq. 2's per-step bonus short and the policy learns to avoid succeeding
                // (measured: return 6 k → 100 k while success fell 0.78 → 0.25).
                let remaining = config
                    .termination
                    .max_episode_steps
                    .saturating_sub(self.steps);
                r += config.lift_reward.c_h2 * remaining as f64;
            }
            (r, lifted, gap)
        };
        if success {
            self.goals_reached += 1;
        }
        // Consecutive goals (training): a reached goal is replaced by a new one drawn from the
        // current pose, and the episode goes on.
        let resampled =
            success && config.kind.is_reorientation() && config.goals.resample_on_success;
        if resampled {
            self.draw_goal(config);
        }
        let terminated = (success && !resampled) || fell;
        let truncated = !terminated && self.steps >= config.termination.max_episode_steps;
        self.episode_return += reward;
        StepOutcome {
            reward,
            terminated,
            truncated,
            success,
            fell,
            unstable: false,
            error,
        }
    }

    /// A policy-driven settle step: no reward and no success; the goal is drawn when the last
    /// one ends (its error is unknown before, reported as NaN).
    fn settling_step(&mut self, config: &TaskConfig, fell: bool) -> StepOutcome {
        self.settle_left -= 1;
        let error = if self.settle_left == 0 {
            self.draw_goal(config)
        } else {
            self.hide_goal();
            f64::NAN
        };
        StepOutcome {
            reward: 0.0,
            terminated: fell,
            truncated: !fell && self.steps >= config.termination.max_episode_steps,
            success: false,
            fell,
            unstable: false,
            error,
        }
    }

    /// Writes every observation row (with state noise when randomization is on).
    pub fn write_observations(&mut self, shared: &SharedTask, rows: &mut ObsRows<'_>) {
        let [full, reduced, goal_error] = &mut rows.0;
        self.packer.pack_full(&self.raw, &self.prev_action, full);
        self.packer
            .pack_reduced(&self.raw, &self.prev_action, reduced);
        if let Some(dr) = &shared.config.randomization {
            add_state_noise(full, FULL_STATE_DIM, dr.observation_noise, &mut self.rng);
            add_state_noise(
                reduced,
                REDUCED_STATE_DIM,
                dr.observation_noise,
                &mut self.rng,
            );
        }
        // The same (noisy) full row, so that a policy widened from `full` sees what it saw.
        goal_error[..FULL_OBS_DIM].copy_from_slice(full);
        self.packer
            .pack_goal_error(&self.raw, &mut goal_error[FULL_OBS_DIM..]);
    }

    /// The current configuration as a state-bank entry (velocities are dropped).
    pub fn bank_state(&self) -> BankState {
        let mut q = vec![0.0; self.sim.layout().num_joints()];
        self.sim.joint_positions(&mut q);
        BankState::new(q, self.sim.body_pose(self.handles.object_body))
            .with_targets(self.targets_rad.clone())
    }

    /// One `Simulator::step`, its wall time added to [`Instance::physics_s`].
    fn timed_physics_step(&mut self) -> Result<(), SimError> {
        let start = std::time::Instant::now();
        let result = self.sim.step().map(|_| ());
        self.physics_s += start.elapsed().as_secs_f64();
        result
    }

    /// Wall time spent inside `Simulator::step` (episode steps and settling) since
    /// construction, s.
    pub fn physics_s(&self) -> f64 {
        self.physics_s
    }

    /// Actuator torques of the last physics step, N·m.
    pub fn actuator_torques(&self, out_nm: &mut [f64]) {
        self.sim.actuator_torques(out_nm);
    }

    fn read_raw(&mut self) {
        let sim = self.sim.as_ref();
        sim.joint_positions(&mut self.joint_buf);
        self.raw
            .joint_positions_rad
            .copy_from_slice(&self.joint_buf);
        sim.joint_velocities(&mut self.joint_buf);
        self.raw
            .joint_velocities_rad_s
            .copy_from_slice(&self.joint_buf);
        for (k, &site) in self.handles.fingertip_sites.iter().enumerate() {
            let pose = sim.site_pose(site);
            let twist = sim.site_twist(site);
            self.raw.fingertip_positions_m[k] = pose.position_m;
            self.raw.fingertip_orientations[k] = pose.rotation;
            self.raw.fingertip_linear_m_s[k] = twist.linear_m_s;
            self.raw.fingertip_angular_rad_s[k] = twist.angular_rad_s;
        }
        let pose: Pose = sim.body_pose(self.handles.object_body);
        let twist = sim.body_twist(self.handles.object_body);
        let com = pose.transform_point(self.handles.object_com_local_m);
        let com_twist = point_twist(&pose, &twist, com);
        self.raw.object_position_m = com;
        self.raw.object_orientation = pose.rotation;
        self.raw.object_linear_m_s = com_twist.linear_m_s;
        self.raw.object_angular_rad_s = com_twist.angular_rad_s;
        self.raw.goal_orientation = self.goal;
    }

    fn raw_is_finite(&self) -> bool {
        let r = &self.raw;
        let v = |v: DVec3| v.is_finite();
        r.joint_positions_rad.iter().all(|x| x.is_finite())
            && r.joint_velocities_rad_s.iter().all(|x| x.is_finite())
            && r.fingertip_positions_m.iter().all(|&p| v(p))
            && r.fingertip_linear_m_s.iter().all(|&p| v(p))
            && r.fingertip_angular_rad_s.iter().all(|&p| v(p))
            && v(r.object_position_m)
            && v(r.object_linear_m_s)
            && v(r.object_angular_rad_s)
            && r.object_orientation.is_finite()
    }
}
