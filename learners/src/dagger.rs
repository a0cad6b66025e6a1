//! Online DAgger: the student acts, the frozen teacher labels every visited state from its own
//! (privileged) observation space, and the student minimizes KL(teacher ‖ student) on the latest
//! rollout only. The student's space can be any space of the environment.

use candle_core::{Device, Tensor};
use inhand_core::env::{EnvSpec, EpisodeRecord, VecEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::agent::{ActState, Agent, SavedActState};
use crate::config::Config;
use crate::distributions;
use crate::error::{LearnError, Result};
use crate::optim::{vars_with_prefix, Adam, ParamGroup};
use crate::ppo::Counters;
use crate::rollout::{gather, minibatches, sequence_inputs, to_env_actions, RolloutBuffer};
use inhand_nn::nets::{Hidden, NetSpec, StdKind};

/// The student's network spec from a config.
pub fn student_spec(cfg: &Config) -> NetSpec {
    NetSpec {
        input_dim: 0,
        action_dim: 0,
        kind: cfg.student.network,
        hidden: cfg.network.hidden.clone(),
        gru_hidden: cfg.network.gru_hidden,
        post_gru: cfg.network.post_gru.clone(),
        std: if cfg.student.state_dependent_std {
            StdKind::StateDependent
        } else {
            StdKind::StateIndependent
        },
        with_critic: false,
    }
}

/// One DAgger step's bookkeeping for `envs` rows of `action_dim` actions: the teacher's
/// `(mean, log_std)` become the targets (`[envs × 2·action_dim]`: means, then log-stds), and the
/// student's applied actions are its mean plus σ times standard-normal noise from `rng` (the
/// mean alone without `rng`), clamped to `[−1, 1]`. Shared by the vector and vision students.
pub(crate) fn label_and_act(
    targets: &mut [f32],
    (t_mean, t_log_std): (&[f32], &[f32]),
    (s_mean, s_log_std): (&[f32], &[f32]),
    action_dim: usize,
    mut rng: Option<&mut ChaCha8Rng>,
    applied: &mut [f32],
) {
    let a = action_dim;
    for (i, row) in targets.chunks_exact_mut(2 * a).enumerate() {
        for k in 0..a {
            let j = i * a + k;
            row[k] = t_mean[j];
            row[a + k] = t_log_std[j];
            let noise: f32 = match rng.as_deref_mut() {
                Some(rng) => StandardNormal.sample(rng),
                None => 0.0,
            };
            applied[j] = (s_mean[j] + s_log_std[j].exp() * noise).clamp(-1.0, 1.0);
        }
    }
}

/// The probability β that the teacher's action is applied instead of the student's after
/// `env_steps` env steps: `student.teacher_action_prob` at the start, falling linearly to 0 at
/// `student.teacher_action_decay_env_steps` (held constant when that is 0). DAgger's mixture
/// policy β π* + (1 − β) π̂ (Ross et al., 2011); 0 throughout is the paper's online DAgger.
pub fn teacher_action_prob(cfg: &Config, env_steps: u64) -> f64 {
    let start = cfg.student.teacher_action_prob;
    let decay = cfg.student.teacher_action_decay_env_steps;
    if start <= 0.0 || decay == 0 {
        return start.max(0.0);
    }
    start * (1.0 - env_steps as f64 / decay as f64).max(0.0)
}

/// With probability `teacher_prob` per environment row (independently, from `rng`), replaces
/// the row's applied action by the teacher's mean, clamped to `[−1, 1]`. Draws nothing when
/// `teacher_prob` is 0, so runs without mixing keep their random streams. Returns the rows
/// handed to the teacher.
pub(crate) fn hand_rows_to_teacher(
    applied: &mut [f32],
    t_mean: &[f32],
    action_dim: usize,
    teacher_prob: f64,
    rng: &mut ChaCha8Rng,
) -> usize {
    if teacher_prob <= 0.0 {
        return 0;
    }
    let mut handed = 0;
    for (row, teacher) in applied
        .chunks_exact_mut(action_dim)
        .zip(t_mean.chunks_exact(action_dim))
    {
        if rng.gen_bool(teacher_prob.min(1.0)) {
            for (a, t) in row.iter_mut().zip(teacher) {
                *a = t.clamp(-1.0, 1.0);
            }
            handed += 1;
        }
    }
    handed
}

/// Student, frozen teacher, optimizer and rollout storage.
pub struct Dagger {
    /// The run's hyperparameters.
    pub cfg: Config,
    /// The student being trained (no critic).
    pub student: Agent,
    /// The frozen teacher it imitates.
    pub teacher: Agent,
    /// Adam over the student's parameters.
    pub optim: Adam,
    /// Updates and environment steps so far.
    pub counters: Counters,
    rng: ChaCha8Rng,
    states: Option<(ActState, ActState)>,
    buffer: RolloutBuffer,
    h0: Option<Hidden>,
    low: Vec<f32>,
    high: Vec<f32>,
    /// The teacher's checkpoint (recorded in the student's checkpoints).
    pub teacher_path: Option<std::path::PathBuf>,
}

impl Dagger {
    /// `teacher` must read a space of `spec` (it was trained on this task).
    pub fn new(cfg: Config, spec: &EnvSpec, teacher: Agent, device: &Device) -> Result<Self> {
        cfg.validate()?;
        inhand_nn::threads::configure(cfg.threads);
        if teacher.action_dim() != spec.action_dim {
            return Err(LearnError::Mismatch(format!(
                "teacher has {} actions, environment {}",
                teacher.action_dim(),
                spec.action_dim
            )));
        }
        let student_space = cfg
            .student
            .space
            .as_deref()
            .unwrap_or(&teacher.space_name)
            .to_string();
        let mut student = Agent::new(
            spec,
            Some(&student_space),
            student_spec(&cfg),
            cfg.network.prev_action_input,
            cfg.seed.wrapping_add(1),
            cfg.network.init_log_std,
            device,
        )?;
        if cfg.network.normalize_observations {
            student.enable_obs_norm(cfg.network.observation_clip);
        }
        let optim = Adam::new(
            vec![ParamGroup::new(
                cfg.student.lr,
                vars_with_prefix(&student.varmap, "actor.")?,
            )?],
            cfg.update.adam_beta1,
            cfg.update.adam_beta2,
            cfg.update.adam_eps,
            cfg.update.max_grad_norm,
        );
        let steps = cfg.rollout_steps_for(cfg.student.network);
        let a = spec.action_dim;
        let buffer = RolloutBuffer::new(steps, spec.num_envs, student.input_dim(), a, 2 * a)?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(2);
        Ok(Self {
            cfg,
            student,
            teacher,
            optim,
            counters: Counters::default(),
            rng,
            states: None,
            buffer,
            h0: None,
            low: spec.action_low.clone(),
            high: spec.action_high.clone(),
            teacher_path: None,
        })
    }

    /// The sampling stream (saved in checkpoints).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Replaces the sampling stream (a resumed run restores the saved one).
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// The student's and the teacher's acting states of the episodes in flight (`None` before
    /// the first rollout).
    pub fn acting_state(&self) -> Result<Option<[SavedActState; 2]>> {
        self.states
            .as_ref()
            .map(|(student, teacher)| Ok([student.to_saved()?, teacher.to_saved()?]))
            .transpose()
    }

    /// Continues the episodes in flight from saved acting states (a resumed run).
    pub fn restore_acting_state(&mut self, saved: &[SavedActState; 2], envs: usize) -> Result<()> {
        self.states = Some((
            self.student.restore_state(&saved[0], envs)?,
            self.teacher.restore_state(&saved[1], envs)?,
        ));
        Ok(())
    }

    /// The last rollout (teacher labels in `targets`) and the student hidden state it began
    /// from (what a cluster worker sends).
    pub fn last_rollout(&self) -> (&RolloutBuffer, Option<&Hidden>) {
        (&self.buffer, self.h0.as_ref())
    }

    /// Makes `buffer`, collected elsewhere (a cluster's workers, merged), the rollout the next
    /// [`update`](Self::update) learns from, counting its steps as
    /// [`collect`](Self::collect) does.
    pub fn install_rollout(&mut self, buffer: RolloutBuffer, h0: Option<Hidden>) -> Result<()> {
        self.buffer
            .check_replacement(&buffer, self.student.net.is_recurrent(), h0.is_some())?;
        self.counters.env_steps += (buffer.steps * buffer.envs) as u64;
        self.buffer = buffer;
        self.h0 = h0;
        Ok(())
    }

    /// Forgets the acting states (call after resetting the environment).
    pub fn restart_episodes(&mut self) {
        self.states = None;
    }

    /// The student acts for one rollout; the teacher labels every visited state.
    pub fn collect(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        let n = env.spec().num_envs;
        let a_dim = self.student.action_dim();
        let d = self.student.input_dim();
        let (mut s_state, mut t_state) = match self.states.take() {
            Some(s) => s,
            None => (self.student.start(n)?, self.teacher.start(n)?),
        };
        self.h0 = Some(s_state.hidden.clone());
        let mut finished = Vec::new();
        let (mut s_in, mut t_in) = (Vec::new(), Vec::new());
        let mut applied = vec![0.0f32; n * a_dim];
        let mut env_actions = Vec::new();
        for t in 0..self.buffer.steps {
            let base = t * n;
            // The teacher's statistics stay frozen; the student learns its own.
            self.student.observe(env.observations(self.student.space));
            self.student.env_inputs(env, &s_state, &mut s_in);
            self.teacher.env_inputs(env, &t_state, &mut t_in);
            self.buffer.keep[base..base + n].copy_from_slice(&s_state.keep);
            let s_out = self.student.act(&s_in, &mut s_state)?;
            let t_out = self.teacher.act(&t_in, &mut t_state)?;
            label_and_act(
                &mut self.buffer.targets[base * 2 * a_dim..(base + n) * 2 * a_dim],
                (&t_out.mean, &t_out.log_std),
                (&s_out.mean, &s_out.log_std),
                a_dim,
                (!self.cfg.student.deterministic).then_some(&mut self.rng),
                &mut applied,
            );
            hand_rows_to_teacher(
                &mut applied,
                &t_out.mean,
                a_dim,
                teacher_action_prob(&self.cfg, self.counters.env_steps),
                &mut self.rng,
            );
            self.buffer.inputs[base * d..(base + n) * d].copy_from_slice(&s_in);
            to_env_actions(&applied, &self.low, &self.high, &mut env_actions);
            env.step(&env_actions)?;
            let dones = env.dones();
            s_state.advance(&applied, &dones);
            t_state.advance(&applied, &dones);
            finished.extend(env.take_finished_episodes());
        }
        self.states = Some((s_state, t_state));
        self.counters.env_steps += (self.buffer.steps * n) as u64;
        Ok(finished)
    }

    /// Epochs of KL(teacher ‖ student) over the latest rollout; returns the mean KL.
    pub fn update(&mut self) -> Result<f32> {
        let _flush = inhand_nn::threads::FlushSubnormals::enter();
        let dev = self.student.device.clone();
        let recurrent = self.student.net.is_recurrent();
        let a = self.student.action_dim();
        let (mut total, mut count) = (0.0f32, 0usize);
        self.optim.groups[0].lr =
            self.cfg.student.lr * crate::ppo::lr_fraction(&self.cfg, self.counters.env_steps);
        for _ in 0..self.cfg.update.epochs {
            for mb in minibatches(
                self.buffer.steps,
                self.buffer.envs,
                self.cfg.update.minibatches,
                recurrent,
                &mut self.rng,
            ) {
                let b = &self.buffer;
                let rows = mb.rows.len();
                let x = Tensor::from_vec(
                    gather(&b.inputs, b.input_dim, &mb.rows),
                    (rows, b.input_dim),
                    &dev,
                )?;
                let targets =
                    Tensor::from_vec(gather(&b.targets, 2 * a, &mb.rows), (rows, 2 * a), &dev)?;
                let (t_mean, t_log_std) = (targets.narrow(1, 0, a)?, targets.narrow(1, a, a)?);
                let (steps, batch, keep, h0) =
                    sequence_inputs(&mb, &b.keep, self.h0.as_ref(), &dev)?;
                let pass = self
                    .student
                    .net
                    .forward_train(&x, steps, batch, keep.as_ref(), &h0)?;
                let out = &pass.out;
                let kl =
                    distributions::kl(&t_mean, &t_log_std, &out.mean, &out.log_std)?.mean_all()?;
                let grads = pass.backward(&kl)?;
                self.optim.step(&grads)?;
                let v = kl.to_scalar::<f32>()?;
                if !v.is_finite() {
                    return Err(LearnError::NonFinite(format!("KL {v}")));
                }
                total += v;
                count += 1;
            }
        }
        self.counters.updates += 1;
        Ok(total / count.max(1) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_teacher_share_falls_to_zero_and_hands_over_that_share_of_rows() {
        let mut cfg = Config::default();
        assert_eq!(teacher_action_prob(&cfg, 0), 0.0);
        cfg.student.teacher_action_prob = 0.8;
        assert_eq!(
            teacher_action_prob(&cfg, 1_000_000),
            0.8,
            "constant without a decay"
        );
        cfg.student.teacher_action_decay_env_steps = 1000;
        assert!((teacher_action_prob(&cfg, 250) - 0.6).abs() < 1e-12);
        assert_eq!(teacher_action_prob(&cfg, 1000), 0.0);
        assert_eq!(teacher_action_prob(&cfg, 5000), 0.0);

        let (rows, a) = (4000, 2);
        let teacher: Vec<f32> = (0..rows * a)
            .map(|i| if i % 2 == 0 { 3.0 } else { -0.5 })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let before = rng.clone();
        let mut applied = vec![0.1f32; rows * a];
        assert_eq!(
            hand_rows_to_teacher(&mut applied, &teacher, a, 0.0, &mut rng),
            0
        );
        assert!(applied.iter().all(|&x| x == 0.1));
        assert_eq!(rng, before, "no mixing draws nothing");
        let handed = hand_rows_to_teacher(&mut applied, &teacher, a, 0.25, &mut rng);
        assert!(
            (900..1100).contains(&handed),
            "{handed} of {rows} rows at 0.25"
        );
        let teacher_rows = applied
            .chunks_exact(a)
            .filter(|r| r == &[1.0, -0.5])
            .count();
        let student_rows = applied.chunks_exact(a).filter(|r| r == &[0.1, 0.1]).count();
        assert_eq!(
            (teacher_rows, student_rows),
            (handed, rows - handed),
            "clamped teacher rows"
        );
    }
}
