//! ELU MLPs of [`Linear`] layers on the fused bias + ELU kernel.
//!
//! Two ways to train an [`Mlp`]: inside candle's autograd graph ([`Mlp::forward`], also used
//! for acting, on GPUs and as the reference in tests), or — on the CPU — with a taped forward
//! pass and a hand-written backward pass ([`Mlp::forward_taped`], [`Mlp::backward`]; the
//! recurrent trunk chains their host-level forms around its GRU). The second skips candle's
//! per-node bookkeeping (a zero tensor plus an add for every gradient, one thread for the graph
//! walk), which was a third of a PPO minibatch update.

use candle_core::{Result, Tensor, Var};
use candle_nn::VarBuilder;

use crate::kernels::matmul::{matmul, MatRef};
use crate::kernels::{self, column_sum, elu_backward};

use super::linear::Linear;

/// Parameter gradients of a hand-written backward pass, as (parameter, gradient) pairs.
pub type ParamGrads = Vec<(Tensor, Tensor)>;

/// What [`Mlp::backward`] needs from a taped forward pass: the input and every layer's ELU
/// output, plus host copies of the weights the pass used.
pub struct MlpTape {
    rows: usize,
    input: Vec<f32>,
    outputs: Vec<Vec<f32>>,
    weights: Vec<Vec<f32>>,
}

impl MlpTape {
    /// The MLP's output `[rows × out]` (its input when it has no layers).
    pub(crate) fn output(&self) -> &[f32] {
        self.outputs.last().unwrap_or(&self.input)
    }
}

/// A stack of ELU layers.
#[derive(Clone, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    out_dim: usize,
}

impl Mlp {
    /// ELU layers of `widths` on `in_dim` inputs (no layers: the identity), under `vb`.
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

    /// Width of the output.
    pub fn out_dim(&self) -> usize {
        self.out_dim
    }

    /// `x: [rows × in]` → `[rows × out]` in candle's graph.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for layer in &self.layers {
            h = layer.forward(&h, true)?;
        }
        Ok(h)
    }

    /// Forward pass on host memory for [`Self::backward`]: `x: [rows × in]` (CPU, f32) →
    /// `[rows × out]` as a leaf variable (the loss's gradient with respect to it is what
    /// [`Self::backward`] takes) and the tape.
    pub fn forward_taped(&self, x: &Tensor) -> Result<(Var, MlpTape)> {
        let (rows, _) = x.dims2()?;
        let tape = self.forward_host(x.flatten_all()?.to_vec1::<f32>()?, rows)?;
        let out = Var::from_vec(tape.output().to_vec(), (rows, self.out_dim), x.device())?;
        Ok((out, tape))
    }

    /// [`Self::forward_taped`] on a host matrix `input: [rows × in]` (row-major), for trunks
    /// that chain an MLP with other taped layers; the output is [`MlpTape::output`].
    pub(crate) fn forward_host(&self, input: Vec<f32>, rows: usize) -> Result<MlpTape> {
        let in_dim = self.layers.first().map_or(self.out_dim, Linear::in_dim);
        if input.len() != rows * in_dim {
            candle_core::bail!("mlp: {} inputs for {rows} rows of {in_dim}", input.len());
        }
        let mut tape = MlpTape {
            rows,
            input,
            outputs: Vec::with_capacity(self.layers.len()),
            weights: Vec::with_capacity(self.layers.len()),
        };
        let mut width = in_dim;
        for layer in &self.layers {
            if layer.in_dim() != width {
                candle_core::bail!("mlp: input width {width}, layer takes {}", layer.in_dim());
            }
            let weight = layer.weight.flatten_all()?.to_vec1::<f32>()?;
            let bias = layer.bias.to_vec1::<f32>()?;
            let out = layer.out_dim();
            let input = tape.outputs.last().unwrap_or(&tape.input);
            let mut y = vec![0.0f32; rows * out];
            matmul(
                &mut y,
                MatRef::new(input, rows, width),
                MatRef::new(&weight, width, out),
                false,
            );
            kernels::bias_elu_in_place(&mut y, &bias);
            tape.outputs.push(y);
            tape.weights.push(weight);
            width = out;
        }
        Ok(tape)
    }

    /// Backward pass of a taped forward pass: from `d_out` (the loss gradient of its output,
    /// `[rows × out]` on the host), the weight and bias gradients as (parameter, gradient).
    pub fn backward(&self, tape: MlpTape, d_out: Vec<f32>) -> Result<ParamGrads> {
        Ok(self.backward_host(tape, d_out, false)?.0)
    }

    /// [`Self::backward`], plus the gradient of the input (`[rows × in]`) when `input_grad`:
    /// a trunk that feeds this MLP from another taped layer continues the backward pass with
    /// it. Without layers, the input gradient is `d_out` itself.
    pub(crate) fn backward_host(
        &self,
        tape: MlpTape,
        d_out: Vec<f32>,
        input_grad: bool,
    ) -> Result<(ParamGrads, Option<Vec<f32>>)> {
        let rows = tape.rows;
        let mut grads = Vec::with_capacity(2 * self.layers.len());
        let mut d_y = d_out;
        if d_y.len() != rows * self.out_dim {
            candle_core::bail!("mlp backward: gradient has {} values", d_y.len());
        }
        let mut d_z = vec![0.0f32; d_y.len()];
        for (l, layer) in self.layers.iter().enumerate().rev() {
            let (in_dim, out) = (layer.in_dim(), layer.out_dim());
            d_z.resize(rows * out, 0.0);
            elu_backward(&tape.outputs[l], &d_y, &mut d_z);
            let input = if l == 0 {
                &tape.input
            } else {
                &tape.outputs[l - 1]
            };
            let mut d_weight = vec![0.0f32; in_dim * out];
            matmul(
                &mut d_weight,
                MatRef::new(input, rows, in_dim).t(),
                MatRef::new(&d_z, rows, out),
                false,
            );
            let d_bias = column_sum(&d_z, out);
            if l > 0 || input_grad {
                d_y.resize(rows * in_dim, 0.0);
                matmul(
                    &mut d_y,
                    MatRef::new(&d_z, rows, out),
                    MatRef::new(&tape.weights[l], in_dim, out).t(),
                    false,
                );
            }
            let device = layer.weight.device();
            grads.push((
                layer.weight.clone(),
                Tensor::from_vec(d_weight, (in_dim, out), device)?,
            ));
            grads.push((layer.bias.clone(), Tensor::from_vec(d_bias, out, device)?));
        }
        Ok((grads, input_grad.then_some(d_y)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    #[test]
    fn taped_backward_matches_candle_autograd() {
        let dev = Device::Cpu;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
        let mlp = Mlp::new(5, &[7, 3], vb).unwrap();
        crate::nets::init::initialize(&varmap, 3, 0.0).unwrap();
        let x0: Vec<f32> = (0..45)
            .map(|i| ((i * 13) % 17) as f32 / 8.0 - 1.0)
            .collect();
        let x = Tensor::from_vec(x0, (9, 5), &dev).unwrap();
        let w = Tensor::from_vec(
            (0..27).map(|i| i as f32 / 27.0 - 0.4).collect(),
            (9, 3),
            &dev,
        )
        .unwrap();

        let graph = (mlp.forward(&x).unwrap() * &w).unwrap().sum_all().unwrap();
        let want = graph.backward().unwrap();

        let (out, tape) = mlp.forward_taped(&x).unwrap();
        let loss = (out.as_tensor() * &w).unwrap().sum_all().unwrap();
        let diff = (loss - &graph)
            .unwrap()
            .abs()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(diff < 1e-5, "forward differs by {diff}");
        let d_out = (out.as_tensor() * &w)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        let d_out = d_out.get(out.as_tensor()).unwrap();
        let d_out = d_out.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let got = mlp.backward(tape, d_out).unwrap();
        assert_eq!(got.len(), 2 * mlp.layers.len());
        for (param, grad) in &got {
            let d = (want.get(param).unwrap() - grad).unwrap().abs().unwrap();
            assert!(d.max_all().unwrap().to_scalar::<f32>().unwrap() < 1e-5);
        }
    }
}
