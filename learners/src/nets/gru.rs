//! The recurrent trunk: MLP → GRU → MLP, run one step (acting) or over stored sequences
//! (training, backpropagation through time) with the hidden state reset at episode starts.

use candle_core::{Result, Tensor};
use candle_nn::{Init, VarBuilder};

use super::mlp::Mlp;
use crate::kernels::gru_cell::gru_cell;
use crate::kernels::ops::bias_act;

/// GRU weights in PyTorch's layout and names (`weight_ih_l0: [3H × in]`, …, gates r, z, n).
#[derive(Clone, Debug)]
pub struct Gru {
    w_ih_t: Tensor,
    w_hh_t: Tensor,
    b_ih: Tensor,
    b_hh: Tensor,
    width: usize,
}

impl Gru {
    pub fn new(in_dim: usize, width: usize, vb: VarBuilder) -> Result<Self> {
        let zero = Init::Const(0.0);
        Ok(Self {
            w_ih_t: vb
                .get_with_hints((3 * width, in_dim), "weight_ih_l0", zero)?
                .t()?,
            w_hh_t: vb
                .get_with_hints((3 * width, width), "weight_hh_l0", zero)?
                .t()?,
            b_ih: vb.get_with_hints(3 * width, "bias_ih_l0", zero)?,
            b_hh: vb.get_with_hints(3 * width, "bias_hh_l0", zero)?,
            width,
        })
    }
}

/// Feed-forward or recurrent feature extractor.
#[derive(Clone, Debug)]
pub struct Trunk {
    pre: Mlp,
    recurrent: Option<(Gru, Mlp)>,
    gru_width: usize,
}

impl Trunk {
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
        // Input projections of all steps in one matrix product.
        let gi = bias_act(&features.matmul(&cell.w_ih_t)?, &cell.b_ih, false)?;
        let seq = gi.reshape((steps, batch, 3 * cell.width))?;
        let mut h = match h0 {
            Some(h) => h.clone(),
            None => Tensor::zeros((batch, cell.width), x.dtype(), x.device())?,
        };
        let mut outs = Vec::with_capacity(steps);
        for t in 0..steps {
            if let Some(keep) = keep {
                h = h.broadcast_mul(&keep.get(t)?)?;
            }
            let gh = bias_act(&h.matmul(&cell.w_hh_t)?, &cell.b_hh, false)?;
            h = gru_cell(&seq.get(t)?, &gh, &h)?;
            outs.push(h.clone());
        }
        let stacked = Tensor::stack(&outs, 0)?.reshape((steps * batch, ()))?;
        Ok((post.forward(&stacked)?, Some(h)))
    }
}
