//! The recurrent trunk: MLP → GRU → MLP, run one step (acting) or over stored sequences
//! (training, backpropagation through time) with the hidden state reset at episode starts.
//!
//! Training on the CPU runs taped, with a hand-written backward pass through time
//! ([`Trunk::forward_taped`], [`Trunk::backward`]; the GRU part is in [`super::gru_bptt`]);
//! [`Trunk::forward`] is the candle graph, for acting, other devices and as the reference.

use candle_core::{Result, Tensor, Var};
use candle_nn::{Init, VarBuilder};

use super::gru_bptt::GruTape;
use super::mlp::{Mlp, MlpTape, ParamGrads};
use crate::kernels::gru_cell::gru_cell;
use crate::kernels::ops::bias_act;

/// GRU weights in PyTorch's layout and names (`weight_ih_l0: [3H × in]`, …, gates r, z, n).
#[derive(Clone, Debug)]
pub struct Gru {
    /// `[3H × in]`, the variable itself (gradients are keyed by it).
    pub(super) w_ih: Tensor,
    /// `[3H × H]`.
    pub(super) w_hh: Tensor,
    pub(super) b_ih: Tensor,
    pub(super) b_hh: Tensor,
    pub(super) width: usize,
}

impl Gru {
    /// Creates the four parameters under `vb` (values are set by [`super::init`]).
    pub fn new(in_dim: usize, width: usize, vb: VarBuilder) -> Result<Self> {
        let zero = Init::Const(0.0);
        Ok(Self {
            w_ih: vb.get_with_hints((3 * width, in_dim), "weight_ih_l0", zero)?,
            w_hh: vb.get_with_hints((3 * width, width), "weight_hh_l0", zero)?,
            b_ih: vb.get_with_hints(3 * width, "bias_ih_l0", zero)?,
            b_hh: vb.get_with_hints(3 * width, "bias_hh_l0", zero)?,
            width,
        })
    }

    /// Width of the input (the pre-MLP's output).
    pub(super) fn in_dim(&self) -> usize {
        self.w_ih.dims()[1]
    }

    /// Runs the cell over `x: [steps·batch × in]` (step-major) from `h`; `keep: [steps × batch
    /// × 1]` zeroes the hidden state before the steps that start an episode. Returns every
    /// step's hidden state `[steps·batch × H]` and the last one `[batch × H]`.
    pub(super) fn unroll(
        &self,
        x: &Tensor,
        steps: usize,
        batch: usize,
        keep: Option<&Tensor>,
        mut h: Tensor,
    ) -> Result<(Tensor, Tensor)> {
        let (w_ih_t, w_hh_t) = (self.w_ih.t()?, self.w_hh.t()?);
        // Input projections of all steps in one matrix product.
        let gi = bias_act(&x.matmul(&w_ih_t)?, &self.b_ih, false)?;
        let seq = gi.reshape((steps, batch, 3 * self.width))?;
        let mut outs = Vec::with_capacity(steps);
        for t in 0..steps {
            if let Some(keep) = keep {
                h = h.broadcast_mul(&keep.get(t)?)?;
            }
            let gh = bias_act(&h.matmul(&w_hh_t)?, &self.b_hh, false)?;
            h = gru_cell(&seq.get(t)?, &gh, &h)?;
            outs.push(h.clone());
        }
        let stacked = Tensor::stack(&outs, 0)?.reshape((steps * batch, self.width))?;
        Ok((stacked, h))
    }
}

/// What [`Trunk::backward`] needs from [`Trunk::forward_taped`].
pub enum TrunkTape {
    /// The tape of a feed-forward trunk's MLP.
    FeedForward(MlpTape),
    /// The tapes of pre-MLP, GRU and post-MLP (boxed: the enum stays small).
    Recurrent(Box<RecurrentTape>),
}

/// Tapes of the three parts of a recurrent trunk.
pub struct RecurrentTape {
    pre: MlpTape,
    gru: GruTape,
    post: MlpTape,
}

/// Feed-forward or recurrent feature extractor.
#[derive(Clone, Debug)]
pub struct Trunk {
    pre: Mlp,
    recurrent: Option<(Gru, Mlp)>,
    gru_width: usize,
}

impl Trunk {
    /// A feed-forward trunk (`gru: None`) or MLP → GRU (width) → MLP (widths).
    pub fn new(
        in_dim: usize,
        hidden: &[usize],
        gru: Option<(usize, &[usize])>,
        vb: VarBuilder,
    ) -> Result<Self> {
        let pre = Mlp::new(in_dim, hidden, vb.pp("mlp"))?;
        let gru_width = gru.map_or(0, |(w, _)| w);
        let recurrent = match gru {
            Some((width, post)) => {
                let cell = Gru::new(pre.out_dim(), width, vb.pp("gru"))?;
                let post = Mlp::new(width, post, vb.pp("post"))?;
                Some((cell, post))
            }
            None => None,
        };
        Ok(Self {
            pre,
            recurrent,
            gru_width,
        })
    }

    /// Width of the output features.
    pub fn out_dim(&self) -> usize {
        match &self.recurrent {
            Some((_, post)) => post.out_dim(),
            None => self.pre.out_dim(),
        }
    }

    /// The MLP of a feed-forward trunk (`None` when recurrent).
    pub fn feed_forward(&self) -> Option<&Mlp> {
        match self.recurrent {
            None => Some(&self.pre),
            Some(_) => None,
        }
    }

    /// Width of the hidden state (`None` for a feed-forward trunk).
    pub fn hidden_width(&self) -> Option<usize> {
        self.recurrent.as_ref().map(|_| self.gru_width)
    }

    /// `x: [steps·batch × in]` in step-major order. `keep: [steps × batch × 1]` is 0 where a
    /// step starts an episode (the hidden state is zeroed before that step), 1 elsewhere.
    /// Returns the features `[steps·batch × out]` and the hidden state after the last step.
    pub fn forward(
        &self,
        x: &Tensor,
        steps: usize,
        batch: usize,
        keep: Option<&Tensor>,
        h0: Option<&Tensor>,
    ) -> Result<(Tensor, Option<Tensor>)> {
        let features = self.pre.forward(x)?;
        let Some((cell, post)) = &self.recurrent else {
            return Ok((features, None));
        };
        let h = match h0 {
            Some(h) => h.clone(),
            None => Tensor::zeros((batch, cell.width), x.dtype(), x.device())?,
        };
        let (stacked, h) = cell.unroll(&features, steps, batch, keep, h)?;
        Ok((post.forward(&stacked)?, Some(h)))
    }

    /// [`Self::forward`] on host memory (CPU, f32) for [`Self::backward`]: the features as a
    /// leaf variable (the loss's gradient with respect to it is what [`Self::backward`]
    /// takes) and the tape. Same arguments and semantics as [`Self::forward`]; the final
    /// hidden state is not returned (training does not use it).
    pub fn forward_taped(
        &self,
        x: &Tensor,
        steps: usize,
        batch: usize,
        keep: Option<&Tensor>,
        h0: Option<&Tensor>,
    ) -> Result<(Var, TrunkTape)> {
        let Some((cell, post)) = &self.recurrent else {
            let (out, tape) = self.pre.forward_taped(x)?;
            return Ok((out, TrunkTape::FeedForward(tape)));
        };
        let (rows, _) = x.dims2()?;
        if rows != steps * batch {
            candle_core::bail!("trunk: {rows} rows for {steps} steps × {batch} sequences");
        }
        let host = |t: Option<&Tensor>| t.map(|t| t.flatten_all()?.to_vec1::<f32>()).transpose();
        let (keep, h0) = (host(keep)?, host(h0)?);
        let pre = self
            .pre
            .forward_host(x.flatten_all()?.to_vec1::<f32>()?, rows)?;
        let (gru, outputs) =
            cell.forward_host(pre.output(), steps, batch, keep.as_deref(), h0.as_deref())?;
        let post_tape = post.forward_host(outputs, rows)?;
        let out = Var::from_vec(
            post_tape.output().to_vec(),
            (rows, post.out_dim()),
            x.device(),
        )?;
        let tape = RecurrentTape {
            pre,
            gru,
            post: post_tape,
        };
        Ok((out, TrunkTape::Recurrent(Box::new(tape))))
    }

    /// Backward pass of [`Self::forward_taped`] from `d_out` (the loss gradient of the
    /// features, `[rows × out]` on the host): every parameter's gradient as (parameter,
    /// gradient).
    pub fn backward(&self, tape: TrunkTape, d_out: Vec<f32>) -> Result<ParamGrads> {
        match (tape, &self.recurrent) {
            (TrunkTape::FeedForward(tape), None) => self.pre.backward(tape, d_out),
            (TrunkTape::Recurrent(tape), Some((cell, post))) => {
                let RecurrentTape {
                    pre,
                    gru,
                    post: post_tape,
                } = *tape;
                let (mut grads, d_outputs) = post.backward_host(post_tape, d_out, true)?;
                let d_outputs = d_outputs.expect("asked for the input gradient");
                let (gru_grads, d_features) = cell.backward_host(gru, pre.output(), &d_outputs)?;
                grads.extend(gru_grads);
                grads.extend(self.pre.backward(pre, d_features)?);
                Ok(grads)
            }
            _ => candle_core::bail!("trunk backward: the tape is of another kind of trunk"),
        }
    }
}
