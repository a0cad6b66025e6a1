//! Gaussian actor-critic: separate actor and critic trunks (separate learning rates), a mean
//! head, a state-independent log-std (teacher) or a log-std head (student), and a value head.

use candle_core::backprop::GradStore;
use candle_core::{DType, Device, Result, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::gru::{Trunk, TrunkTape};
use super::linear::Linear;
use crate::kernels::matmul::serial_products;
use crate::nets::NetworkKind;

/// How the policy's standard deviation is parameterized.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StdKind {
    /// One free log-std per action dimension.
    StateIndependent,
    /// A linear head on the actor features (clamped to [−5, 2]).
    StateDependent,
}

/// Everything needed to rebuild a network (stored in checkpoints).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetSpec {
    /// Input width (observation, plus the previous action when appended).
    pub input_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// MLP or GRU.
    pub kind: NetworkKind,
    /// Hidden widths of the MLP trunk (ELU).
    pub hidden: Vec<usize>,
    /// GRU width (recurrent networks only).
    pub gru_hidden: usize,
    /// Widths of the layers after the GRU (ELU).
    pub post_gru: Vec<usize>,
    /// How the action log-std is produced.
    pub std: StdKind,
    /// Whether the network has a critic (a PPO teacher does, a DAgger student does not).
    pub with_critic: bool,
}

/// Recurrent state of a batch (`None` for feed-forward parts), rows = environments.
#[derive(Clone, Debug)]
pub struct Hidden {
    /// Actor GRU state, `[envs × gru_hidden]`.
    pub actor: Option<Tensor>,
    /// Critic GRU state, `[envs × gru_hidden]`.
    pub critic: Option<Tensor>,
}

/// Network outputs for `rows` inputs.
#[derive(Clone, Debug)]
pub struct PolicyOut {
    /// `[rows × action_dim]`.
    pub mean: Tensor,
    /// `[1 × action_dim]` (state-independent, broadcast) or `[rows × action_dim]`.
    pub log_std: Tensor,
    /// `[rows]` (absent without critic).
    pub value: Option<Tensor>,
}

const LOG_STD_MIN: f64 = -5.0;
const LOG_STD_MAX: f64 = 2.0;

/// The actor-critic network; its parameters live in the `VarMap` it was built with, named
/// `actor.*` and `critic.*`.
pub struct ActorCritic {
    /// The architecture the network was built from.
    pub spec: NetSpec,
    actor: Trunk,
    mu: Linear,
    log_std: Option<Tensor>,
    log_std_head: Option<Linear>,
    critic: Option<(Trunk, Linear)>,
}

impl ActorCritic {
    /// Builds the network into `varmap` and initializes it from `seed`.
    pub fn new(
        spec: NetSpec,
        varmap: &VarMap,
        device: &Device,
        seed: u64,
        init_log_std: f32,
    ) -> Result<Self> {
        let vb = VarBuilder::from_varmap(varmap, DType::F32, device);
        let net = Self::build(spec, vb)?;
        super::init::initialize(varmap, seed, init_log_std)?;
        Ok(net)
    }

    fn build(spec: NetSpec, vb: VarBuilder) -> Result<Self> {
        let gru = match spec.kind {
            NetworkKind::Mlp => None,
            NetworkKind::Gru => Some((spec.gru_hidden, spec.post_gru.as_slice())),
        };
        let avb = vb.pp("actor");
        let actor = Trunk::new(spec.input_dim, &spec.hidden, gru, avb.clone())?;
        let features = actor.out_dim();
        let mu = Linear::new(features, spec.action_dim, avb.pp("mu"))?;
        let (log_std, log_std_head) = std_parameters(spec.std, features, spec.action_dim, &avb)?;
        let critic = if spec.with_critic {
            let cvb = vb.pp("critic");
            let trunk = Trunk::new(spec.input_dim, &spec.hidden, gru, cvb.clone())?;
            let head = Linear::new(trunk.out_dim(), 1, cvb.pp("value"))?;
            Some((trunk, head))
        } else {
            None
        };
        Ok(Self {
            spec,
            actor,
            mu,
            log_std,
            log_std_head,
            critic,
        })
    }

    /// Whether the network has a GRU (its `kind` is `Gru`).
    pub fn is_recurrent(&self) -> bool {
        self.spec.kind == NetworkKind::Gru
    }

    /// Zero recurrent state for `batch` environments.
    pub fn zero_hidden(&self, batch: usize, device: &Device) -> Result<Hidden> {
        let zeros = |w: Option<usize>| -> Result<Option<Tensor>> {
            w.map(|w| Tensor::zeros((batch, w), DType::F32, device))
                .transpose()
        };
        Ok(Hidden {
            actor: zeros(self.actor.hidden_width())?,
            critic: zeros(self.critic.as_ref().and_then(|(t, _)| t.hidden_width()))?,
        })
    }

    /// Runs `steps × batch` inputs (step-major rows of `x: [steps·batch × input_dim]`).
    /// `keep: [steps × batch × 1]` zeroes the hidden state before steps that start an episode.
    /// Returns the outputs and the hidden state after the last step.
    pub fn forward(
        &self,
        x: &Tensor,
        steps: usize,
        batch: usize,
        keep: Option<&Tensor>,
        h0: &Hidden,
    ) -> Result<(PolicyOut, Hidden)> {
        let (features, actor_h) = self
            .actor
            .forward(x, steps, batch, keep, h0.actor.as_ref())?;
        let (mean, log_std) = self.heads(&features)?;
        let (value, critic_h) = match &self.critic {
            Some((trunk, head)) => {
                let (f, h) = trunk.forward(x, steps, batch, keep, h0.critic.as_ref())?;
                (Some(head.forward(&f, false)?.squeeze(1)?), h)
            }
            None => (None, None),
        };
        Ok((
            PolicyOut {
                mean,
                log_std,
                value,
            },
            Hidden {
                actor: actor_h,
                critic: critic_h,
            },
        ))
    }

    /// A forward pass for training: the outputs, and [`TrainPass::backward`] to get the
    /// parameter gradients of a loss built on them. On the CPU both trunks run taped, with
    /// hand-written backward passes (through time for recurrent trunks: see [`super::mlp`],
    /// [`super::gru_bptt`]); elsewhere this is [`Self::forward_train_graph`].
    pub fn forward_train(
        &self,
        x: &Tensor,
        steps: usize,
        batch: usize,
        keep: Option<&Tensor>,
        h0: &Hidden,
    ) -> Result<TrainPass<'_>> {
        if !x.device().is_cpu() || x.dtype() != DType::F32 {
            return self.forward_train_graph(x, steps, batch, keep, h0);
        }
        // Actor and critic are independent until the loss: run them side by side, each on
        // its own core (their products not split further).
        let critic = self.critic.as_ref().map(|(trunk, _)| trunk);
        let actor_pass = || {
            self.actor
                .forward_taped(x, steps, batch, keep, h0.actor.as_ref())
        };
        let (actor_run, critic_run) = match critic {
            Some(t) => rayon::join(
                || serial_products(actor_pass),
                || {
                    serial_products(|| {
                        t.forward_taped(x, steps, batch, keep, h0.critic.as_ref())
                            .map(Some)
                    })
                },
            ),
            None => (actor_pass(), Ok(None)),
        };
        let (features, actor_tape) = actor_run?;
        let mut tapes = vec![(actor_tape, features.clone())];
        let critic_features = match critic_run? {
            Some((f, tape)) => {
                tapes.push((tape, f.clone()));
                Some(f)
            }
            None => None,
        };
        let (mean, log_std) = self.heads(features.as_tensor())?;
        let value = match (&self.critic, critic_features) {
            (Some((_, head)), Some(f)) => Some(head.forward(f.as_tensor(), false)?.squeeze(1)?),
            _ => None,
        };
        Ok(TrainPass {
            out: PolicyOut {
                mean,
                log_std,
                value,
            },
            net: self,
            tapes,
        })
    }

    /// [`Self::forward_train`] through candle's autograd graph on any device (the reference
    /// the taped passes are tested against).
    pub fn forward_train_graph(
        &self,
        x: &Tensor,
        steps: usize,
        batch: usize,
        keep: Option<&Tensor>,
        h0: &Hidden,
    ) -> Result<TrainPass<'_>> {
        let (out, _) = self.forward(x, steps, batch, keep, h0)?;
        Ok(TrainPass {
            out,
            net: self,
            tapes: Vec::new(),
        })
    }

    /// Mean and log-std heads on the actor features.
    fn heads(&self, features: &Tensor) -> Result<(Tensor, Tensor)> {
        let mean = self.mu.forward(features, false)?;
        let log_std = match (&self.log_std, &self.log_std_head) {
            (Some(p), _) => p.clone(),
            (None, Some(head)) => head
                .forward(features, false)?
                .clamp(LOG_STD_MIN, LOG_STD_MAX)?,
            (None, None) => unreachable!("one std parameterization is always built"),
        };
        Ok((mean, log_std))
    }

    /// The critic alone (for value bootstrap on truncation).
    pub fn value(&self, x: &Tensor, batch: usize, h: Option<&Tensor>) -> Result<Option<Tensor>> {
        match &self.critic {
            Some((trunk, head)) => {
                let (f, _) = trunk.forward(x, 1, batch, None, h)?;
                Ok(Some(head.forward(&f, false)?.squeeze(1)?))
            }
            None => Ok(None),
        }
    }
}

/// The result of [`ActorCritic::forward_train`].
pub struct TrainPass<'a> {
    /// The network outputs of the pass.
    pub out: PolicyOut,
    net: &'a ActorCritic,
    /// Taped trunks (actor first) with the leaf variable standing for their output features;
    /// empty for a pass through candle's graph.
    tapes: Vec<(TrunkTape, Var)>,
}

impl TrainPass<'_> {
    /// Gradients of `loss` (built on [`Self::out`]) for every parameter of the network.
    pub fn backward(self, loss: &Tensor) -> Result<GradStore> {
        let mut grads = loss.backward()?;
        let mut trunks = Vec::with_capacity(2);
        let nets = [
            Some(&self.net.actor),
            self.net.critic.as_ref().map(|(trunk, _)| trunk),
        ];
        for ((tape, features), trunk) in self.tapes.into_iter().zip(nets) {
            let trunk = trunk.expect("a tape per trunk");
            // A loss that does not use a trunk gives it no gradient (Adam reads that as zero).
            if let Some(d_features) = grads.remove(features.as_tensor()) {
                trunks.push((trunk, tape, d_features.flatten_all()?.to_vec1::<f32>()?));
            }
        }
        let mut results = Vec::with_capacity(2);
        if trunks.len() > 1 {
            trunks
                .into_par_iter()
                .map(|(trunk, tape, d)| serial_products(|| trunk.backward(tape, d)))
                .collect_into_vec(&mut results);
        } else {
            results.extend(
                trunks
                    .into_iter()
                    .map(|(trunk, tape, d)| trunk.backward(tape, d)),
            );
        }
        for result in results {
            for (param, grad) in result? {
                grads.insert(&param, grad);
            }
        }
        Ok(grads)
    }
}
/// The policy's log-std: one free parameter per action (`VB/log_std`, starting at 0) or a
/// linear head on the features (`VB/log_std_head`), as `std` says.
pub(crate) fn std_parameters(
    std: StdKind,
    features: usize,
    action_dim: usize,
    vb: &VarBuilder,
) -> Result<(Option<Tensor>, Option<Linear>)> {
    Ok(match std {
        StdKind::StateIndependent => (
            Some(vb.get_with_hints((1, action_dim), "log_std", candle_nn::Init::Const(0.0))?),
            None,
        ),
        StdKind::StateDependent => (
            None,
            Some(Linear::new(features, action_dim, vb.pp("log_std_head"))?),
        ),
    })
}
