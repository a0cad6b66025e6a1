//! Gymnasium Pendulum-v1 dynamics as a batched `VecEnv`: the quick proof that learners learn.
//!
//! The dynamics, reward, bounds, start distribution and 200-step truncation are exactly those of
//! Gymnasium's `Pendulum-v1` (g = 10, m = 1, l = 1, dt = 0.05 s, max speed 8 rad/s, max torque
//! 2 N·m, cost θ² + 0.1 θ̇² + 0.001 u², θ₀ ∈ [−π, π], θ̇₀ ∈ [−1, 1]); the state is integrated in
//! `f64` as numpy does. The pendulum never terminates, it is only truncated, so it exercises the
//! value bootstrap on truncation.
//!
//! Two observation spaces let DAgger be tested with a teacher and a student that see different
//! inputs:
//! - `"full"` = `[cos θ, sin θ, θ̇]`, Gymnasium's observation (the teacher's privileged state);
//! - `"noisy"` = the same three values with independent Gaussian sensor noise (std 0.05 on
//!   cos/sin, 0.2 rad/s on θ̇), drawn from each instance's own seeded stream: a partial,
//!   imperfect view, like the student's reduced state on the hand.

use inhand_core::env::{
    check_reset_mask, EnvError, EnvSpec, EpisodeRecord, ObservationSpace, VecEnv,
};
use inhand_core::rng::RngState;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

const MAX_SPEED_RAD_S: f64 = 8.0;
const MAX_TORQUE_NM: f64 = 2.0;
const DT_S: f64 = 0.05;
const GRAVITY_M_S2: f64 = 10.0;
const MASS_KG: f64 = 1.0;
const LENGTH_M: f64 = 1.0;
/// Gymnasium's `TimeLimit` for Pendulum-v1.
pub const MAX_EPISODE_STEPS: usize = 200;
const OBS_DIM: usize = 3;
const NOISE_STD_COS_SIN: f64 = 0.05;
const NOISE_STD_VEL_RAD_S: f64 = 0.2;

/// Index of the `"full"` observation space.
pub const FULL_SPACE: usize = 0;
/// Index of the `"noisy"` observation space.
pub const NOISY_SPACE: usize = 1;

/// Wraps an angle to [−π, π), as Gymnasium's `angle_normalize`.
fn angle_normalize(angle_rad: f64) -> f64 {
    (angle_rad + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

struct Instance {
    angle_rad: f64,
    velocity_rad_s: f64,
    steps: usize,
    episode_return: f64,
    rng: ChaCha8Rng,
}

impl Instance {
    fn new(seed: u64, index: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index as u64);
        let mut instance = Self {
            angle_rad: 0.0,
            velocity_rad_s: 0.0,
            steps: 0,
            episode_return: 0.0,
            rng,
        };
        instance.start_episode();
        instance
    }

    fn start_episode(&mut self) {
        self.angle_rad = self
            .rng
            .gen_range(-std::f64::consts::PI..=std::f64::consts::PI);
        self.velocity_rad_s = self.rng.gen_range(-1.0..=1.0);
        self.steps = 0;
        self.episode_return = 0.0;
    }

    /// Gymnasium's `Pendulum-v1.step`; returns the reward.
    fn advance(&mut self, torque_nm: f64) -> f64 {
        let u = torque_nm.clamp(-MAX_TORQUE_NM, MAX_TORQUE_NM);
        let (th, thdot) = (self.angle_rad, self.velocity_rad_s);
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot * thdot + 0.001 * u * u;
        let new_thdot = (thdot
            + (3.0 * GRAVITY_M_S2 / (2.0 * LENGTH_M) * th.sin()
                + 3.0 / (MASS_KG * LENGTH_M * LENGTH_M) * u)
                * DT_S)
            .clamp(-MAX_SPEED_RAD_S, MAX_SPEED_RAD_S);
        self.angle_rad = th + new_thdot * DT_S;
        self.velocity_rad_s = new_thdot;
        self.steps += 1;
        -cost
    }

    fn write_observation(&mut self, full: &mut [f32], noisy: &mut [f32], noise: &Normal<f64>) {
        let values = [
            self.angle_rad.cos(),
            self.angle_rad.sin(),
            self.velocity_rad_s,
        ];
        let stds = [NOISE_STD_COS_SIN, NOISE_STD_COS_SIN, NOISE_STD_VEL_RAD_S];
        for k in 0..OBS_DIM {
            full[k] = values[k] as f32;
            noisy[k] = (values[k] + stds[k] * noise.sample(&mut self.rng)) as f32;
        }
    }
}

/// One instance as [`PendulumVecEnv::run_state`] saves it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct SavedInstance {
    angle_rad: f64,
    velocity_rad_s: f64,
    steps: usize,
    episode_return: f64,
    rng: RngState,
}

/// The whole environment as [`VecEnv::run_state`] saves it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct SavedEnv {
    instances: Vec<SavedInstance>,
    observations: [Vec<f32>; 2],
    final_observations: [Vec<f32>; 2],
    rewards: Vec<f32>,
    truncated: Vec<bool>,
    finished: Vec<EpisodeRecord>,
    non_finite_actions: u64,
}

/// `num_envs` Pendulum-v1 instances with automatic resets.
pub struct PendulumVecEnv {
    spec: EnvSpec,
    instances: Vec<Instance>,
    observations: [Vec<f32>; 2],
    final_observations: [Vec<f32>; 2],
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    finished: Vec<EpisodeRecord>,
    non_finite_actions: u64,
    noise: Normal<f64>,
}

impl PendulumVecEnv {
    /// Builds and resets `num_envs` instances from `seed`.
    pub fn new(num_envs: usize, seed: u64) -> Result<Self, EnvError> {
        if num_envs == 0 {
            return Err(EnvError::Setup("num_envs must be at least 1".into()));
        }
        let spec = EnvSpec {
            num_envs,
            action_dim: 1,
            action_low: vec![-MAX_TORQUE_NM as f32],
            action_high: vec![MAX_TORQUE_NM as f32],
            observation_spaces: vec![
                ObservationSpace {
                    name: "full".into(),
                    dim: OBS_DIM,
                },
                ObservationSpace {
                    name: "noisy".into(),
                    dim: OBS_DIM,
                },
            ],
            max_episode_steps: MAX_EPISODE_STEPS,
        };
        let buffer = || vec![0.0f32; num_envs * OBS_DIM];
        let mut env = Self {
            spec,
            instances: Vec::new(),
            observations: [buffer(), buffer()],
            final_observations: [buffer(), buffer()],
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            finished: Vec::new(),
            non_finite_actions: 0,
            noise: Normal::new(0.0, 1.0).map_err(|e| EnvError::Setup(e.to_string()))?,
        };
        env.reset(seed)?;
        Ok(env)
    }

    /// How many non-finite action values were replaced by zero so far.
    pub fn non_finite_actions(&self) -> u64 {
        self.non_finite_actions
    }

    fn write_observations(&mut self, index: usize, into_final: bool) {
        let rows = index * OBS_DIM..(index + 1) * OBS_DIM;
        let [full, noisy] = if into_final {
            &mut self.final_observations
        } else {
            &mut self.observations
        };
        self.instances[index].write_observation(
            &mut full[rows.clone()],
            &mut noisy[rows],
            &self.noise,
        );
    }
}

impl VecEnv for PendulumVecEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.instances = (0..self.spec.num_envs)
            .map(|i| Instance::new(seed, i))
            .collect();
        for i in 0..self.spec.num_envs {
            self.write_observations(i, false);
        }
        self.rewards.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.finished.clear();
        Ok(())
    }

    fn reset_masked(&mut self, seed: u64, mask: &[bool]) -> Result<(), EnvError> {
        check_reset_mask(mask, self.spec.num_envs)?;
        for i in (0..self.spec.num_envs).filter(|&i| mask[i]) {
            self.instances[i] = Instance::new(seed, i);
            self.write_observations(i, false);
            self.rewards[i] = 0.0;
            self.terminated[i] = false;
            self.truncated[i] = false;
        }
        Ok(())
    }

    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        let expected = self.spec.num_envs * self.spec.action_dim;
        if actions.len() != expected {
            return Err(EnvError::ActionSize {
                got: actions.len(),
                expected,
                num_envs: self.spec.num_envs,
                action_dim: self.spec.action_dim,
            });
        }
        for (i, &action) in actions.iter().enumerate() {
            let torque = if action.is_finite() {
                action as f64
            } else {
                self.non_finite_actions += 1;
                0.0
            };
            let reward = self.instances[i].advance(torque);
            let instance = &mut self.instances[i];
            instance.episode_return += reward;
            self.rewards[i] = reward as f32;
            self.terminated[i] = false;
            self.truncated[i] = instance.steps >= MAX_EPISODE_STEPS;
            if self.truncated[i] {
                self.finished.push(EpisodeRecord {
                    env_index: i,
                    episode_return: instance.episode_return,
                    length: instance.steps,
                    success: false,
                    final_error: None,
                    goals_reached: 0,
                });
                self.write_observations(i, true);
                self.instances[i].start_episode();
            }
            self.write_observations(i, false);
        }
        Ok(())
    }

    fn observations(&self, space: usize) -> &[f32] {
        &self.observations[space.min(1)]
    }

    fn final_observations(&self, space: usize) -> &[f32] {
        &self.final_observations[space.min(1)]
    }

    fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    fn take_finished_episodes(&mut self) -> Vec<EpisodeRecord> {
        std::mem::take(&mut self.finished)
    }

    fn run_state(&self) -> Result<Option<serde_json::Value>, EnvError> {
        let saved = SavedEnv {
            instances: self
                .instances
                .iter()
                .map(|i| SavedInstance {
                    angle_rad: i.angle_rad,
                    velocity_rad_s: i.velocity_rad_s,
                    steps: i.steps,
                    episode_return: i.episode_return,
                    rng: RngState::of(&i.rng),
                })
                .collect(),
            observations: self.observations.clone(),
            final_observations: self.final_observations.clone(),
            rewards: self.rewards.clone(),
            truncated: self.truncated.clone(),
            finished: self.finished.clone(),
            non_finite_actions: self.non_finite_actions,
        };
        serde_json::to_value(saved)
            .map(Some)
            .map_err(|e| EnvError::Setup(format!("cannot save the run state: {e}")))
    }

    fn restore_run_state(&mut self, state: &serde_json::Value) -> Result<(), EnvError> {
        let saved = SavedEnv::deserialize(state)
            .map_err(|e| EnvError::Setup(format!("saved run state: {e}")))?;
        let n = self.spec.num_envs;
        let fits = saved.instances.len() == n
            && saved.rewards.len() == n
            && saved.truncated.len() == n
            && saved
                .observations
                .iter()
                .chain(&saved.final_observations)
                .all(|b| b.len() == n * OBS_DIM);
        if !fits {
            return Err(EnvError::Setup(format!(
                "saved run state: it does not hold {n} pendulums"
            )));
        }
        self.instances = saved
            .instances
            .iter()
            .map(|s| Instance {
                angle_rad: s.angle_rad,
                velocity_rad_s: s.velocity_rad_s,
                steps: s.steps,
                episode_return: s.episode_return,
                rng: s.rng.restore(),
            })
            .collect();
        self.observations = saved.observations;
        self.final_observations = saved.final_observations;
        self.rewards = saved.rewards;
        self.terminated.fill(false);
        self.truncated = saved.truncated;
        self.finished = saved.finished;
        self.non_finite_actions = saved.non_finite_actions;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamics_match_gymnasium_formula() {
        // One step from θ = 1 rad, θ̇ = 0.5 rad/s with u = 1.5 N·m, by hand.
        let mut instance = Instance::new(0, 0);
        instance.angle_rad = 1.0;
        instance.velocity_rad_s = 0.5;
        let reward = instance.advance(1.5);
        let expected_cost = 1.0 + 0.1 * 0.25 + 0.001 * 2.25;
        assert!((reward + expected_cost).abs() < 1e-12);
        let thdot = 0.5 + (15.0 * 1.0f64.sin() + 3.0 * 1.5) * 0.05;
        assert!((instance.velocity_rad_s - thdot).abs() < 1e-12);
        assert!((instance.angle_rad - (1.0 + thdot * 0.05)).abs() < 1e-12);
        // Torque and speed are clipped.
        instance.velocity_rad_s = 7.9;
        instance.advance(100.0);
        assert_eq!(instance.velocity_rad_s, 8.0);
    }

    #[test]
    fn truncates_after_200_steps_and_keeps_final_observation() {
        let mut env = PendulumVecEnv::new(3, 7).unwrap();
        for step in 1..=MAX_EPISODE_STEPS {
            env.step(&[0.0, 1.0, -1.0]).unwrap();
            assert_eq!(env.truncated()[0], step == MAX_EPISODE_STEPS);
            assert!(env.terminated().iter().all(|t| !t));
        }
        let episodes = env.take_finished_episodes();
        assert_eq!(episodes.len(), 3);
        assert!(episodes.iter().all(|e| e.length == MAX_EPISODE_STEPS));
        // The final observation is a unit-circle point that differs from the fresh start.
        let fin = &env.final_observations(FULL_SPACE)[0..3];
        assert!((fin[0].powi(2) + fin[1].powi(2) - 1.0).abs() < 1e-5);
        assert_ne!(fin, &env.observations(FULL_SPACE)[0..3]);
    }

    #[test]
    fn a_restored_run_state_continues_bit_for_bit() {
        let mut a = PendulumVecEnv::new(3, 5).unwrap();
        for _ in 0..150 {
            a.step(&[0.5, -1.0, 1.5]).unwrap();
        }
        let saved = a.run_state().unwrap().unwrap();
        let json = serde_json::to_string(&saved).unwrap();
        let mut b = PendulumVecEnv::new(3, 99).unwrap();
        b.restore_run_state(&serde_json::from_str(&json).unwrap())
            .unwrap();
        for _ in 0..100 {
            a.step(&[0.5, -1.0, 1.5]).unwrap();
            b.step(&[0.5, -1.0, 1.5]).unwrap();
            assert_eq!(a.observations(NOISY_SPACE), b.observations(NOISY_SPACE));
            assert_eq!(a.rewards(), b.rewards());
        }
        assert_eq!(a.take_finished_episodes(), b.take_finished_episodes());
        let mut c = PendulumVecEnv::new(2, 5).unwrap();
        assert!(c.restore_run_state(&saved).is_err());
    }

    #[test]
    fn same_seed_same_numbers_and_bad_action_size_is_an_error() {
        let mut a = PendulumVecEnv::new(4, 11).unwrap();
        let mut b = PendulumVecEnv::new(4, 11).unwrap();
        for _ in 0..50 {
            a.step(&[0.3, -0.2, 2.0, f32::NAN]).unwrap();
            b.step(&[0.3, -0.2, 2.0, f32::NAN]).unwrap();
        }
        assert_eq!(a.observations(NOISY_SPACE), b.observations(NOISY_SPACE));
        assert_eq!(a.non_finite_actions(), 50);
        assert!(matches!(
            a.step(&[0.0; 3]),
            Err(EnvError::ActionSize { got: 3, .. })
        ));
        assert!(PendulumVecEnv::new(0, 1).is_err());
    }
}
