//! The recurrent trunk: MLP → GRU → MLP, run one step (acting) or over stored sequences
//! (training, backpropagation through time) with the hidden state reset at episode starts.

use candle_core::{Result, Tensor};
use candle_nn::rnn::{GRUConfig, GRUState, RNN};
use candle_nn::VarBuilder;

use super::mlp::Mlp;

/// Feed-forward or recurrent feature extractor.
#[derive(Clone, Debug)]
pub struct Trunk {
    pre: Mlp,
    recurrent: Option<(candle_nn::GRU, Mlp)>,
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
                let cell = candle_nn::rnn::gru(pre.out_dim(), width, GRUConfig::default(), vb.pp("gru"))?;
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
        let width = features.dim(1)?;
        let seq = features.reshape((steps, batch, width))?;
        let mut h = match h0 {
            Some(h) => h.clone(),
            None => cell.zero_state(batch)?.h,
        };
        let mut outs = Vec::with_capacity(steps);
        for t in 0..steps {
            if let Some(keep) = keep {
                h = h.broadcast_mul(&keep.get(t)?)?;
            }
            h = cell.step(&seq.get(t)?, &GRUState { h })?.h;
            outs.push(h.clone());
        }
        let stacked = Tensor::stack(&outs, 0)?.reshape((steps * batch, ()))?;
        Ok((post.forward(&stacked)?, Some(h)))
    }
}
