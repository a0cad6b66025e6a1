//! Seeding the in-air state bank with a scripted grasp, so `DownAir` is usable before a lifting
//! policy exists (the paper collects the bank from successful lifting episodes; that path is
//! `HandVecEnv::set_record_final_states` on the `Lift` task).
//!
//! One attempt, on the palm-down scene without a table, engine-agnostic (only the `Simulator`
//! trait):
//! 1. straight fingers; the object just under the palm centre, random orientation, at rest;
//!    gravity `+approach_gravity` (up, into the palm, as at the start of the gravity
//!    curriculum) so the object is pressed against the palm while the hand closes;
//! 2. the actuator targets ramp linearly to a power-grasp posture (plus per-attempt noise)
//!    over `close_steps`;
//! 3. gravity switches to `−9.81` and the posture is held for `hold_steps`;
//! 4. the attempt is kept if the object stayed within `max_palm_distance_m` of the palm centre
//!    and ends slower than `max_object_speed_m_s`; the bank stores the joint positions and the
//!    object pose (velocities are dropped, as in the paper) and the targets that held it.

use glam::DVec3;
use inhand_assets::scenes::ObjectSpec;
use inhand_core::math::random_rotation;
use inhand_core::simulator::SimulatorFactory;
use inhand_core::state::FreeBodyState;
use inhand_core::{Simulator, Twist};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::config::TaskKind;
use crate::error::TaskError;
use crate::scene_setup::{task_scene, SceneHandles};
use crate::spawn::{default_joint_positions, ObjectStart};
use crate::state_bank::{BankState, StateBank};
use crate::vec_env::unique_labels;

/// Settings of the scripted grasp.
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptedGraspConfig {
    /// States wanted per object (paper: about 250).
    pub states_per_object: usize,
    /// Give up on an object after this many attempts.
    pub max_attempts_per_object: usize,
    /// Upward gravity while closing, m/s².
    pub approach_gravity_z_m_s2: f64,
    /// Control steps over which the targets ramp to the posture.
    pub close_steps: usize,
    /// Control steps the posture is held under normal gravity.
    pub hold_steps: usize,
    /// Joint-target posture of the closed hand, by joint name (unnamed actuated joints keep 0).
    pub posture_rad: Vec<(String, f64)>,
    /// Uniform noise added to every posture target per attempt, rad.
    pub posture_noise_rad: f64,
    /// Offset of the object's start from the palm-centre site along world x, m.
    pub object_offset_x_m: f64,
    /// Uniform jitter of the start in x and y, m.
    pub position_jitter_m: f64,
    /// Keep an attempt only if the object stayed this close to the palm centre, m.
    pub max_palm_distance_m: f64,
    /// Keep an attempt only if the object ends slower than this, m/s.
    pub max_object_speed_m_s: f64,
    /// Seed of the attempts' random streams.
    pub seed: u64,
}

impl Default for ScriptedGraspConfig {
    fn default() -> Self {
        let p = |n: &str, v: f64| (n.to_string(), v);
        Self {
            states_per_object: crate::state_bank::DEFAULT_STATES_PER_OBJECT,
            max_attempts_per_object: 1000,
            approach_gravity_z_m_s2: 1.0,
            close_steps: 40,
            hold_steps: 60,
            posture_rad: vec![
                p("FFJ2", 1.4),
                p("FFJ1", 1.2),
                p("MFJ2", 1.4),
                p("MFJ1", 1.2),
                p("RFJ2", 1.4),
                p("RFJ1", 1.2),
                p("LFJ2", 1.4),
                p("LFJ1", 1.2),
                p("THJ4", 0.6),
                p("THJ3", 1.1),
                p("THJ1", 0.3),
                p("THJ0", -0.6),
            ],
            posture_noise_rad: 0.1,
            object_offset_x_m: 0.03,
            position_jitter_m: 0.01,
            max_palm_distance_m: 0.12,
            max_object_speed_m_s: 0.05,
            seed: 0,
        }
    }
}

/// Attempts and successes per object.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspSeedingReport {
    /// `(object label, attempts, states kept)` per object.
    pub per_object: Vec<(String, usize, usize)>,
}

/// Runs scripted grasps for every object (objects in parallel on `threads` threads) and returns
/// a bank keyed by the same labels `HandVecEnv` uses.
pub fn seed_bank_scripted(
    factory: SimulatorFactory,
    objects: &[ObjectSpec],
    config: &ScriptedGraspConfig,
    threads: usize,
) -> Result<(StateBank, GraspSeedingReport), TaskError> {
    if objects.is_empty() {
        return Err(TaskError::Empty { what: "object" });
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| TaskError::ThreadPool(e.to_string()))?;
    let labels = unique_labels(objects);
    let results: Vec<Result<(Vec<BankState>, usize), TaskError>> = pool.install(|| {
        objects
            .par_iter()
            .enumerate()
            .map(|(i, object)| {
                let mut sim = factory(&task_scene(TaskKind::DownAir, object))?;
                let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
                rng.set_stream(i as u64);
                let mut states = Vec::new();
                let mut attempts = 0;
                while states.len() < config.states_per_object
                    && attempts < config.max_attempts_per_object
                {
                    attempts += 1;
                    if let Some(s) = attempt(sim.as_mut(), config, &mut rng)? {
                        states.push(s);
                    }
                }
                Ok((states, attempts))
            })
            .collect()
    });
    let joint_names = factory(&task_scene(TaskKind::DownAir, &objects[0]))?
        .layout()
        .joint_names
        .clone();
    let mut bank = StateBank::new(joint_names);
    let mut report = GraspSeedingReport {
        per_object: Vec::new(),
    };
    for (label, result) in labels.into_iter().zip(results) {
        let (states, attempts) = result?;
        report
            .per_object
            .push((label.clone(), attempts, states.len()));
        for s in states {
            bank.push(&label, s)?;
        }
    }
    Ok((bank, report))
}

/// One scripted grasp; `Ok(None)` when the object was not held.
pub fn attempt(
    sim: &mut dyn Simulator,
    config: &ScriptedGraspConfig,
    rng: &mut ChaCha8Rng,
) -> Result<Option<BankState>, TaskError> {
    let layout = sim.layout().clone();
    let handles = SceneHandles::find(sim.scene(), &layout)?;
    let joints = default_joint_positions(&layout.joint_ranges_rad);
    let start_targets: Vec<f64> = layout
        .actuator_joints
        .iter()
        .zip(&layout.actuator_target_ranges_rad)
        .map(|(&j, &[lo, hi])| joints.get(j).copied().unwrap_or(0.0).clamp(lo, hi))
        .collect();
    let mut grasp_targets = start_targets.clone();
    for (a, &j) in layout.actuator_joints.iter().enumerate() {
        let [lo, hi] = layout.actuator_target_ranges_rad[a];
        let want = config
            .posture_rad
            .iter()
            .find(|(n, _)| *n == layout.joint_names[j])
            .map_or(start_targets[a], |(_, v)| *v);
        let noise = if config.posture_noise_rad > 0.0 {
            rng.gen_range(-config.posture_noise_rad..=config.posture_noise_rad)
        } else {
            0.0
        };
        grasp_targets[a] = (want + noise).clamp(lo, hi);
    }

    let palm = sim.site_pose(handles.palm_site).position_m;
    let jitter = config.position_jitter_m;
    let mut j = || {
        if jitter > 0.0 {
            rng.gen_range(-jitter..=jitter)
        } else {
            0.0
        }
    };
    let com = DVec3::new(
        palm.x + config.object_offset_x_m + j(),
        palm.y + j(),
        palm.z - crate::scene_setup::PALM_CLEARANCE_M - handles.object_radius_m * 0.8,
    );
    let start = ObjectStart {
        com_position_m: com,
        orientation: random_rotation(rng),
    };
    let mut state = sim.state();
    state.time_s = 0.0;
    state.joint_positions_rad = joints;
    state
        .joint_velocities_rad_s
        .iter_mut()
        .for_each(|v| *v = 0.0);
    state.actuator_targets_rad = start_targets.clone();
    state.engine_cache.clear();
    let slot = layout
        .free_bodies
        .iter()
        .position(|&b| b == handles.object_body)
        .unwrap_or(0);
    if let Some(fb) = state.free_bodies.get_mut(slot) {
        *fb = FreeBodyState {
            pose: start.body_pose(handles.object_com_local_m),
            twist: Twist::default(),
        };
    }
    sim.set_state(&state)?;
    sim.set_gravity(DVec3::new(0.0, 0.0, config.approach_gravity_z_m_s2))?;

    let mut targets = start_targets.clone();
    let total = config.close_steps.max(1);
    for s in 1..=config.close_steps + config.hold_steps {
        if s == config.close_steps + 1 {
            sim.set_gravity(DVec3::new(0.0, 0.0, -9.81))?;
        }
        let f = (s as f64 / total as f64).min(1.0);
        for ((t, a), b) in targets.iter_mut().zip(&start_targets).zip(&grasp_targets) {
            *t = a + f * (b - a);
        }
        sim.set_actuator_targets(&targets)?;
        if sim.step().is_err() {
            return Ok(None);
        }
    }
    let pose = sim.body_pose(handles.object_body);
    let com = pose.transform_point(handles.object_com_local_m);
    let palm = sim.site_pose(handles.palm_site).position_m;
    let speed = sim.body_twist(handles.object_body).linear_m_s.length();
    if !com.is_finite()
        || (com - palm).length() > config.max_palm_distance_m
        || speed > config.max_object_speed_m_s
    {
        return Ok(None);
    }
    let mut q = vec![0.0; layout.num_joints()];
    sim.joint_positions(&mut q);
    Ok(Some(BankState::new(q, pose).with_targets(targets)))
}
