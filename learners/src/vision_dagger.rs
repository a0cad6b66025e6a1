//! Online DAgger for the vision student (paper §3.3): the student acts from voxel clouds and
//! `(q, a_{t−1})`, the frozen teacher labels every visited state from its privileged space of
//! the same environment, and the student minimizes KL(teacher ‖ student) on the latest rollout
//! by backpropagation through time over whole rollout sequences (the GRU starts each sequence
//! from the hidden state its environment had when the rollout began, zeroed at episode
//! starts), exactly as [`crate::dagger::Dagger`] does for vector students.
//!
//! With `student.aux_coef > 0` the student also learns to predict, from its GRU output, the
//! teacher's normalized observation of each visited state (a linear head of
//! `aux_outputs = teacher's observation width`): a dense, direct signal for what the clouds
//! must be read for (object pose, velocities), beside the KL that reaches the encoder only
//! through the action head. `aux_mse` in `metrics.csv` is that error (≈ 1 for a head that has
//! learned nothing, since the teacher's observations are normalized to unit variance).
//!
//! With `student.replay_rollouts = R > 1` the latest R rollouts form a pool (DAgger's
//! aggregation, bounded): each update draws one rollout's worth of sequences from it, so a
//! minibatch mixes R times as many episodes at the same cost. Older sequences start from the
//! hidden state their rollout began with (computed by the student of then); the teacher's labels
//! never go stale. The pool is not checkpointed: a resumed run refills it.
//!
//! The pool keeps every visited cloud (`R × rollout_steps × num_envs` of them; ≈ 7 000 voxels
//! of 36 bytes each at the paper's settings), so memory grows with all three.

use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use inhand_core::env::{EnvSpec, EpisodeRecord, VecEnv};
use inhand_core::geometry::cloud::VoxelCloud;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::agent::{ActState, Agent, SavedActState};
use crate::checkpoint::{self, CheckpointMeta, Role};
use crate::cluster::RolloutParts;
use crate::config::Config;
use crate::dagger::{hand_rows_to_teacher, label_and_act, teacher_action_prob};
use crate::distributions;
use crate::error::{LearnError, Result};
use crate::optim::{vars_with_prefix, Adam, ParamGroup};
use crate::ppo::Counters;
use crate::rollout::{gather, minibatches, to_env_actions, RolloutBuffer};
use crate::runner::{acting_json, Learner, SaveContext};
use crate::vision_student::{VisionActState, VisionStudent};
use inhand_nn::nets::Hidden;

/// Wall time of the parts of a run, s (reported by the CLI next to env steps/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VisionTiming {
    /// Environment steps and rendering (inside `collect`).
    pub env_s: f64,
    /// Student and teacher forward passes while acting.
    pub act_s: f64,
    /// KL updates (forward + backward + Adam).
    pub update_s: f64,
}

/// Vision student, frozen teacher, optimizer and the latest rollout.
pub struct VisionDagger {
    /// The run's hyperparameters.
    pub cfg: Config,
    /// The point-cloud student being trained.
    pub student: VisionStudent,
    /// The frozen state-based teacher it imitates.
    pub teacher: Agent,
    /// Adam over the student's parameters.
    pub optim: Adam,
    /// Updates and environment steps so far.
    pub counters: Counters,
    /// Where this run's time went.
    pub timing: VisionTiming,
    /// The teacher's checkpoint (recorded in the student's checkpoints).
    pub teacher_path: Option<PathBuf>,
    rng: ChaCha8Rng,
    steps: usize,
    envs: usize,
    states: Option<(VisionActState, ActState)>,
    /// Rollouts the pool holds (`student.replay_rollouts`); every array below is laid out
    /// `[step][slot][env]`, so the filled slots read as one rollout of `filled × envs` columns.
    slots: usize,
    /// Rollouts collected since this learner was built (the next one goes to slot
    /// `collected % slots`).
    collected: usize,
    clouds: Vec<VoxelCloud>,
    vectors: Vec<f32>,
    keep: Vec<f32>,
    targets: Vec<f32>,
    /// The teacher's normalized observations, `[rows × aux width]` (empty when off).
    aux_targets: Vec<f32>,
    /// Each slot's hidden state at the start of its rollout, `[envs × gru_width]`.
    h0: Vec<Option<Tensor>>,
    low: Vec<f32>,
    high: Vec<f32>,
}

impl VisionDagger {
    /// `teacher` must read a space of `spec`; the student reads `cfg.student.space` (a space
    /// whose clouds [`VecEnv::voxel_clouds`] renders) with the network `cfg.vision`.
    pub fn new(cfg: Config, spec: &EnvSpec, teacher: Agent) -> Result<Self> {
        cfg.validate()?;
        inhand_nn::threads::configure(cfg.threads);
        if teacher.action_dim() != spec.action_dim {
            return Err(LearnError::Mismatch(format!(
                "teacher has {} actions, environment {}",
                teacher.action_dim(),
                spec.action_dim
            )));
        }
        let space = cfg.student.space.clone().ok_or_else(|| {
            LearnError::Config("a vision student needs `student.space` (e.g. \"points\")".into())
        })?;
        let mut vision = cfg.vision.clone();
        vision.aux_outputs = if cfg.student.aux_coef > 0.0 {
            teacher.obs_dim
        } else {
            0
        };
        let student = VisionStudent::new(
            spec,
            &space,
            vision,
            cfg.seed.wrapping_add(1),
            cfg.network.init_log_std,
        )?;
        let optim = Adam::new(
            vec![ParamGroup::new(
                cfg.student.lr,
                vars_with_prefix(&student.varmap, "")?,
            )?],
            cfg.update.adam_beta1,
            cfg.update.adam_beta2,
            cfg.update.adam_eps,
            cfg.update.max_grad_norm,
        );
        let steps = cfg.rollout_steps_for(inhand_nn::NetworkKind::Gru);
        let envs = spec.num_envs;
        let slots = cfg.student.replay_rollouts;
        let rows = steps * envs * slots;
        let (a, v) = (spec.action_dim, student.config().vector_dim);
        let aux = student.config().aux_outputs;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(3);
        Ok(Self {
            cfg,
            student,
            teacher,
            optim,
            counters: Counters::default(),
            timing: VisionTiming::default(),
            teacher_path: None,
            rng,
            steps,
            envs,
            states: None,
            slots,
            collected: 0,
            clouds: vec![VoxelCloud::default(); rows],
            vectors: vec![0.0; rows * v],
            keep: vec![0.0; rows],
            targets: vec![0.0; rows * 2 * a],
            aux_targets: vec![0.0; rows * aux],
            h0: vec![None; slots],
            low: spec.action_low.clone(),
            high: spec.action_high.clone(),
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

    /// Forgets the acting states (call after resetting the environment).
    pub fn restart_episodes(&mut self) {
        self.states = None;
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

    /// Restores the student's weights and optimizer moments from one of its checkpoints.
    pub fn resume_from(&mut self, ckpt: &Path, meta: &CheckpointMeta) -> Result<()> {
        self.student.load_weights(ckpt, meta)?;
        checkpoint::load_optimizer(ckpt, &mut self.optim, meta.optimizer_steps)?;
        self.counters = meta.counters;
        self.rng = meta.rng.restore();
        self.states = None;
        Ok(())
    }

    /// The student acts for one rollout from its clouds; the teacher labels every state.
    pub fn collect(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        let n = self.envs;
        if env.spec().num_envs != n {
            return Err(LearnError::Mismatch(format!(
                "built for {n} environments, got {}",
                env.spec().num_envs
            )));
        }
        let a = self.student.action_dim();
        let v = self.student.config().vector_dim;
        let (mut s_state, mut t_state) = match self.states.take() {
            Some(s) => s,
            None => (self.student.start(n)?, self.teacher.start(n)?),
        };
        let slot = self.collected % self.slots;
        self.h0[slot] = Some(s_state.hidden.clone());
        let mut finished = Vec::new();
        let mut t_in = Vec::new();
        let mut applied = vec![0.0f32; n * a];
        let mut env_actions = Vec::new();
        let aux = self.student.config().aux_outputs;
        for t in 0..self.steps {
            if inhand_core::stop::stop_requested() {
                // A vision rollout takes minutes, longer than a scheduler's grace period. Its
                // environment has no run state (a resume starts new episodes), so abandoning
                // the rollout loses only its samples; weights and counters stay those of the
                // last update.
                return Err(LearnError::Stopped {
                    what: "the vision rollout",
                });
            }
            let base = (t * self.slots + slot) * n;
            let clock = std::time::Instant::now();
            // Rendering happens in the first `voxel_clouds` call of the step.
            let clouds = env.voxel_clouds()?.ok_or_else(|| {
                LearnError::Mismatch("the environment renders no point clouds".into())
            })?;
            self.clouds[base..base + n].clone_from_slice(clouds);
            self.timing.env_s += clock.elapsed().as_secs_f64();
            let clock = std::time::Instant::now();
            self.vectors[base * v..(base + n) * v]
                .copy_from_slice(env.observations(self.student.space));
            self.keep[base..base + n].copy_from_slice(&s_state.keep);
            let s_out = self.student.act(env, &mut s_state)?;
            self.teacher.env_inputs(env, &t_state, &mut t_in);
            let t_out = self.teacher.act(&t_in, &mut t_state)?;
            if aux > 0 {
                // The first `aux` values of each teacher input row are its normalized observation.
                let stride = self.teacher.input_dim();
                for (i, row) in t_in.chunks_exact(stride).enumerate() {
                    let at = (base + i) * aux;
                    self.aux_targets[at..at + aux].copy_from_slice(&row[..aux]);
                }
            }
            label_and_act(
                &mut self.targets[base * 2 * a..(base + n) * 2 * a],
                (&t_out.mean, &t_out.log_std),
                (&s_out.mean, &s_out.log_std),
                a,
                (!self.cfg.student.deterministic).then_some(&mut self.rng),
                &mut applied,
            );
            hand_rows_to_teacher(
                &mut applied,
                &t_out.mean,
                a,
                teacher_action_prob(&self.cfg, self.counters.env_steps),
                &mut self.rng,
            );
            self.timing.act_s += clock.elapsed().as_secs_f64();
            let clock = std::time::Instant::now();
            to_env_actions(&applied, &self.low, &self.high, &mut env_actions);
            env.step(&env_actions)?;
            let dones = env.dones();
            s_state.advance(&dones);
            t_state.advance(&applied, &dones);
            finished.extend(env.take_finished_episodes());
            self.timing.env_s += clock.elapsed().as_secs_f64();
        }
        self.states = Some((s_state, t_state));
        self.collected += 1;
        self.counters.env_steps += (self.steps * n) as u64;
        Ok(finished)
    }

    /// The latest rollout as a cluster worker sends it: vector inputs, episode-start masks and
    /// teacher labels in a [`RolloutBuffer`] (its other arrays unused), the clouds and
    /// auxiliary targets beside it, and the student's hidden state it began from.
    pub fn last_rollout(&self) -> Result<RolloutParts> {
        if self.collected == 0 {
            return Err(LearnError::Mismatch("no rollout collected yet".into()));
        }
        let slot = (self.collected - 1) % self.slots;
        let (n, a) = (self.envs, self.student.action_dim());
        let (v, aux) = (
            self.student.config().vector_dim,
            self.student.config().aux_outputs,
        );
        let mut buffer = RolloutBuffer::new(self.steps, n, v, a, 2 * a)?;
        let mut clouds = Vec::with_capacity(self.steps * n);
        let mut aux_targets = Vec::with_capacity(self.steps * n * aux);
        for t in 0..self.steps {
            let (pool, row) = ((t * self.slots + slot) * n, t * n);
            buffer.inputs[row * v..(row + n) * v]
                .copy_from_slice(&self.vectors[pool * v..(pool + n) * v]);
            buffer.keep[row..row + n].copy_from_slice(&self.keep[pool..pool + n]);
            buffer.targets[row * 2 * a..(row + n) * 2 * a]
                .copy_from_slice(&self.targets[pool * 2 * a..(pool + n) * 2 * a]);
            clouds.extend_from_slice(&self.clouds[pool..pool + n]);
            aux_targets.extend_from_slice(&self.aux_targets[pool * aux..(pool + n) * aux]);
        }
        Ok(RolloutParts {
            buffer,
            h0: Some(Hidden {
                actor: self.h0[slot].clone(),
                critic: None,
            }),
            clouds,
            aux_targets,
        })
    }

    /// Makes a rollout collected elsewhere (a cluster's workers, merged as rows of one
    /// environment) the next in the pool, counting its steps as [`collect`](Self::collect)
    /// does. Every part must have the shape this learner's own rollout has.
    pub fn install_rollout(&mut self, parts: RolloutParts) -> Result<()> {
        let (n, a) = (self.envs, self.student.action_dim());
        let (v, aux) = (
            self.student.config().vector_dim,
            self.student.config().aux_outputs,
        );
        let rows = self.steps * n;
        let b = &parts.buffer;
        if b.steps != self.steps
            || b.envs != n
            || b.input_dim != v
            || b.target_dim != 2 * a
            || parts.clouds.len() != rows
            || parts.aux_targets.len() != rows * aux
        {
            return Err(LearnError::Mismatch(format!(
                "a vision rollout of {} steps × {} envs ({}-wide vectors, {}-wide labels, {} clouds, {} auxiliary targets); this student takes {} × {n} ({v}, {}, {rows}, {})",
                b.steps,
                b.envs,
                b.input_dim,
                b.target_dim,
                parts.clouds.len(),
                parts.aux_targets.len(),
                self.steps,
                2 * a,
                rows * aux
            )));
        }
        let start = self.student.start(n)?.hidden;
        let h0 = match parts.h0.and_then(|h| h.actor) {
            Some(h) if h.elem_count() == start.elem_count() => h.reshape(start.shape())?,
            _ => {
                return Err(LearnError::Mismatch(format!(
                    "a vision rollout needs the {:?} hidden state it began from",
                    start.dims()
                )))
            }
        };
        let slot = self.collected % self.slots;
        for t in 0..self.steps {
            let (pool, row) = ((t * self.slots + slot) * n, t * n);
            self.vectors[pool * v..(pool + n) * v]
                .copy_from_slice(&b.inputs[row * v..(row + n) * v]);
            self.keep[pool..pool + n].copy_from_slice(&b.keep[row..row + n]);
            self.targets[pool * 2 * a..(pool + n) * 2 * a]
                .copy_from_slice(&b.targets[row * 2 * a..(row + n) * 2 * a]);
            self.clouds[pool..pool + n].clone_from_slice(&parts.clouds[row..row + n]);
            self.aux_targets[pool * aux..(pool + n) * aux]
                .copy_from_slice(&parts.aux_targets[row * aux..(row + n) * aux]);
        }
        self.h0[slot] = Some(h0);
        self.collected += 1;
        self.counters.env_steps += rows as u64;
        Ok(())
    }

    /// Writes a checkpoint whose run state keeps `acting` (the acting state of the episodes
    /// in flight: this learner's own, or a one-worker cluster's).
    pub fn save_acting(
        &self,
        dir: &Path,
        ctx: &SaveContext,
        acting: serde_json::Value,
    ) -> Result<PathBuf> {
        // With more than one replayed rollout the update also reads earlier rollouts, which
        // the checkpoint does not keep: no run state, and a resume restarts its episodes.
        let run_state = match self.slots {
            1 => ctx.run_state(acting),
            _ => None,
        };
        checkpoint::save_vars(
            dir,
            &self.student.varmap,
            &self.optim,
            &self.meta(ctx),
            run_state.as_ref(),
        )
    }

    /// Epochs of KL(teacher ‖ student) (+ the auxiliary loss) over one rollout's worth of
    /// sequences from the pool (the latest rollout alone with one slot); the mean KL and the
    /// mean auxiliary error (NaN when off).
    pub fn update(&mut self) -> Result<(f32, f32)> {
        let clock = std::time::Instant::now();
        let _flush = inhand_nn::threads::FlushSubnormals::enter();
        let dev = Device::Cpu;
        let a = self.student.action_dim();
        let v = self.student.config().vector_dim;
        if self.collected == 0 {
            return Err(LearnError::Mismatch("update before collect".into()));
        }
        // The filled slots are a prefix (filled in order, then overwritten in a ring).
        let filled = self.collected.min(self.slots);
        let h0: Vec<Tensor> = self.h0[..filled].iter().flatten().cloned().collect();
        let h0 = Tensor::cat(&h0, 0)?;
        let columns = filled * self.envs;
        let stride = self.slots * self.envs;
        let aux = self.student.config().aux_outputs;
        let (mut total, mut aux_total, mut count) = (0.0f32, 0.0f32, 0usize);
        self.optim.groups[0].lr =
            self.cfg.student.lr * crate::ppo::lr_fraction(&self.cfg, self.counters.env_steps);
        let trained = self.trained_minibatches();
        for _ in 0..self.cfg.update.epochs {
            // One rollout's worth of sequences from the pool: its columns split into
            // `filled × minibatches` groups of about `envs / minibatches`, the first
            // `update.minibatches` of them used (with one slot, exactly the latest rollout's
            // split), or the first `trained` with `student.update_fraction` below 1.
            for mut mb in minibatches(
                self.steps,
                columns,
                self.cfg.update.minibatches * filled,
                true,
                &mut self.rng,
            )
            .into_iter()
            .take(trained)
            {
                for row in &mut mb.rows {
                    *row = (*row / columns) * stride + *row % columns;
                }
                let Some((steps, batch, group)) = &mb.sequence else {
                    continue;
                };
                let rows = mb.rows.len();
                let cloud = self.minibatch_embeddings(&mb.rows)?;
                let vector = Tensor::from_vec(gather(&self.vectors, v, &mb.rows), (rows, v), &dev)?;
                let keep =
                    Tensor::from_vec(gather(&self.keep, 1, &mb.rows), (*steps, *batch, 1), &dev)?;
                let idx = Tensor::from_vec(
                    group.iter().map(|&e| e as u32).collect::<Vec<_>>(),
                    group.len(),
                    &dev,
                )?;
                let start = h0.index_select(&idx, 0)?;
                let targets =
                    Tensor::from_vec(gather(&self.targets, 2 * a, &mb.rows), (rows, 2 * a), &dev)?;
                let (t_mean, t_log_std) = (targets.narrow(1, 0, a)?, targets.narrow(1, a, a)?);
                let (out, _, predicted) = self.student.net.forward_embedded(
                    &cloud,
                    Some(&vector),
                    *steps,
                    *batch,
                    Some(&keep),
                    Some(&start),
                )?;
                let kl =
                    distributions::kl(&t_mean, &t_log_std, &out.mean, &out.log_std)?.mean_all()?;
                let (loss, aux_error) = match predicted {
                    Some(predicted) => {
                        let target = Tensor::from_vec(
                            gather(&self.aux_targets, aux, &mb.rows),
                            (rows, aux),
                            &dev,
                        )?;
                        let mse = (predicted - target)?.sqr()?.mean_all()?;
                        let loss = (&kl + (&mse * f64::from(self.cfg.student.aux_coef))?)?;
                        (loss, Some(mse.to_scalar::<f32>()?))
                    }
                    None => (kl.clone(), None),
                };
                let grads = loss.backward()?;
                self.optim.step(&grads)?;
                let value = kl.to_scalar::<f32>()?;
                if !value.is_finite() {
                    return Err(LearnError::NonFinite(format!("KL {value}")));
                }
                total += value;
                aux_total += aux_error.unwrap_or(f32::NAN);
                count += 1;
            }
        }
        self.counters.updates += 1;
        self.timing.update_s += clock.elapsed().as_secs_f64();
        let n = count.max(1) as f32;
        Ok((total / n, aux_total / n))
    }

    /// The cloud embeddings of a minibatch's `rows` (pool rows), `[rows × cloud_embedding]`,
    /// all through the encoder with gradients, or with `student.encoder_grad_fraction` below 1
    /// that fraction of them (at random) and the rest by a forward pass without gradient.
    fn minibatch_embeddings(&mut self, rows: &[usize]) -> Result<Tensor> {
        let net = &self.student.net;
        let embed = |rows: &[usize]| -> Result<Tensor> {
            let refs: Vec<&VoxelCloud> = rows.iter().map(|&r| &self.clouds[r]).collect();
            Ok(net.embed(&net.input_from_clouds(&refs)?)?)
        };
        let fraction = self.cfg.student.encoder_grad_fraction;
        if fraction >= 1.0 {
            return embed(rows);
        }
        let with_grad = ((fraction * rows.len() as f64).ceil() as usize).clamp(1, rows.len());
        let mut backprop = vec![false; rows.len()];
        for at in rand::seq::index::sample(&mut self.rng, rows.len(), with_grad) {
            backprop[at] = true;
        }
        let (mut backprop_rows, mut fixed_rows) = (Vec::new(), Vec::new());
        for (&row, &b) in rows.iter().zip(&backprop) {
            if b {
                backprop_rows.push(row);
            } else {
                fixed_rows.push(row);
            }
        }
        let mut parts = vec![embed(&backprop_rows)?];
        if !fixed_rows.is_empty() {
            parts.push(embed(&fixed_rows)?.detach());
        }
        // Row `i` of the minibatch is row `order[i]` of [backprop; fixed].
        let (mut next_backprop, mut next_fixed) = (0u32, with_grad as u32);
        let order: Vec<u32> = backprop
            .iter()
            .map(|&b| {
                let next = if b {
                    &mut next_backprop
                } else {
                    &mut next_fixed
                };
                *next += 1;
                *next - 1
            })
            .collect();
        let order = Tensor::from_vec(order, rows.len(), &Device::Cpu)?;
        Ok(Tensor::cat(&parts, 0)?.index_select(&order, 0)?)
    }

    /// Minibatches an update trains on per epoch: `ceil(student.update_fraction ×
    /// update.minibatches)`, at least one.
    fn trained_minibatches(&self) -> usize {
        let all = self.cfg.update.minibatches;
        ((self.cfg.student.update_fraction * all as f64).ceil() as usize).clamp(1, all)
    }

    fn meta(&self, ctx: &SaveContext) -> CheckpointMeta {
        CheckpointMeta {
            space_name: self.student.space_name.clone(),
            optimizer_steps: self.optim.step_count,
            teacher: self.teacher_path.clone(),
            vision: Some(self.student.config().clone()),
            ..ctx.meta(
                Role::Student,
                &self.cfg,
                self.counters,
                &self.rng,
                self.student.dense_spec(),
            )
        }
    }
}

impl Learner for VisionDagger {
    fn collect(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        VisionDagger::collect(self, env)
    }
    fn update(&mut self) -> Result<Vec<f64>> {
        let (kl, aux_error) = VisionDagger::update(self)?;
        let t = self.timing;
        let mut extra = vec![kl as f64, t.env_s, t.act_s, t.update_s];
        if self.student.config().aux_outputs > 0 {
            extra.push(aux_error as f64);
        }
        Ok(extra)
    }
    fn extra_names(&self) -> &'static [&'static str] {
        // The auxiliary column only when the loss is on, so runs without it keep their layout.
        const NAMES: [&str; 5] = [
            "kl_teacher_student",
            "env_s_total",
            "act_s_total",
            "update_s_total",
            "aux_mse",
        ];
        if self.student.config().aux_outputs > 0 {
            &NAMES
        } else {
            &NAMES[..4]
        }
    }
    fn config(&self) -> &Config {
        &self.cfg
    }
    fn counters(&self) -> Counters {
        self.counters
    }
    fn save(&self, dir: &Path, ctx: &SaveContext) -> Result<PathBuf> {
        self.save_acting(dir, ctx, acting_json(self.acting_state()?)?)
    }
}
