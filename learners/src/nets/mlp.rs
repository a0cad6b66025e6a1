//! Dense layers and ELU MLPs on the fused bias + ELU kernel.

use candle_core::{Result, Tensor};
use candle_nn::{Init, VarBuilder};

use crate::kernels::ops::bias_act;

/// `y = act(x · W + b)` with `W: [in × out]` (row-major activations, no transpose in either
/// pass).
#[derive(Clone, Debug)]
pub struct Linear {
    weight: Tensor,
    bias: Tensor,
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
}

/// A stack of ELU layers.
#[derive(Clone, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    out_dim: usize,
}

impl Mlp {
    pub fn new(in_dim: usize, widths: &[usize], vb: VarBuilder) -> Result<Self> {
        let mut layers = Vec::with_capacity(widths.len());
        let mut last = in_dim;
        for (i, &w) in widths.iter().enumerate() {
            layers.push(Linear::new(last, w, vb.pp(i.to_string()))?);
            last = w;
        }
        Ok(Self {
            layers,
            out_dim: last,
        })
    }

    pub fn out_dim(&self) -> usize {
        self.out_dim
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for layer in &self.layers {
            h = layer.forward(&h, true)?;
        }
        Ok(h)
    }
}
