//! The dense layer: `y = act(x · W + b)` on the fused bias + ELU kernel.

use candle_core::{Result, Tensor};
use candle_nn::{Init, VarBuilder};

use crate::kernels::ops::bias_act;

/// `y = act(x · W + b)` with `W: [in × out]` (row-major activations, no transpose in either
/// pass).
#[derive(Clone, Debug)]
pub struct Linear {
    pub(super) weight: Tensor,
    pub(super) bias: Tensor,
}

impl Linear {
    /// Creates `weight` and `bias` under `vb` (values are set by [`super::init`]).
    pub fn new(in_dim: usize, out_dim: usize, vb: VarBuilder) -> Result<Self> {
        let weight = vb.get_with_hints((in_dim, out_dim), "weight", Init::Const(0.0))?;
        let bias = vb.get_with_hints(out_dim, "bias", Init::Const(0.0))?;
        Ok(Self { weight, bias })
    }

    /// `x: [rows × in]` → `[rows × out]`.
    pub fn forward(&self, x: &Tensor, elu: bool) -> Result<Tensor> {
        bias_act(&x.matmul(&self.weight)?, &self.bias, elu)
    }

    pub(super) fn in_dim(&self) -> usize {
        self.weight.dims()[0]
    }

    pub(super) fn out_dim(&self) -> usize {
        self.weight.dims()[1]
    }
}
