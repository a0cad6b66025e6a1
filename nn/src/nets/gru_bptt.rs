//! Taped forward and hand-written backward through time for the GRU of a recurrent trunk, on
//! host memory (CPU, f32) — the recurrent counterpart of the taped MLP in [`super::mlp`].
//!
//! Forward, over `steps × batch` step-major rows:
//! - `gi = x · W_ihᵀ` for all steps in one matrix product (biases are added in the cell);
//! - per step `t`: `h̃ = keep_t ⊙ h_{t−1}` (0 at an episode start, so the state resets),
//!   `gh = h̃ · W_hhᵀ`, and the fused cell step, which saves r, z, n and `gh_n + b_hh_n`.
//!
//! Backward, from the gradient of every step's output:
//! - per step, last to first: the fused cell backward writes `dgi_t, dgh_t` (kept for all steps)
//!   and the direct part of `dh̃_t`, then `dh̃_t += dgh_t · W_hh`; the next (earlier) step adds
//!   `keep_t ⊙ dh̃_t` to its output gradient, so nothing flows through a reset;
//! - after the sweep, one matrix product each for `dW_ih = dGIᵀ · X`, `dW_hh = dGHᵀ · H̃` and
//!   `dX = dGI · W_ih`, and column sums for the biases.
//!
//! Candle's graph does the same arithmetic as ~20 nodes per step, each allocating and walking
//! on one thread, and sums `dW_hh` one step at a time.

use candle_core::{bail, Result, Tensor};

use super::gru::Gru;
use super::mlp::ParamGrads;
use crate::kernels::column_sum;
use crate::kernels::gru_cell::{backward_step, forward_step, SAVED_PER_UNIT};
use crate::kernels::matmul::{matmul, MatRef};

/// What `Gru::backward_host` needs from `Gru::forward_host` (besides the input, which the
/// trunk keeps on the pre-MLP's tape).
pub struct GruTape {
    steps: usize,
    batch: usize,
    /// `[steps·batch]` (1 where no keep mask was given).
    keep: Vec<f32>,
    /// The state entering each step after the reset mask, `[steps·batch × H]`.
    h_prev: Vec<f32>,
    /// Per row: r, z, n, `gh_n + b_hh_n` (`[steps·batch × 4H]`).
    saved: Vec<f32>,
    /// Host copies of the weights the pass used: `[3H × in]`, `[3H × H]`.
    w_ih: Vec<f32>,
    w_hh: Vec<f32>,
}

impl Gru {
    /// Runs the GRU over `x: [steps·batch × in]` (step-major) from `h0: [batch × H]` (zeros
    /// when `None`), zeroing the state before steps whose `keep` (`[steps·batch]`) is 0.
    /// Returns the tape and every step's output `[steps·batch × H]`.
    pub(crate) fn forward_host(
        &self,
        x: &[f32],
        steps: usize,
        batch: usize,
        keep: Option<&[f32]>,
        h0: Option<&[f32]>,
    ) -> Result<(GruTape, Vec<f32>)> {
        let (hw, in_dim) = (self.width, self.in_dim());
        let rows = steps * batch;
        if x.len() != rows * in_dim {
            bail!("gru: {} inputs for {rows} rows of {in_dim}", x.len());
        }
        if keep.is_some_and(|k| k.len() != rows) || h0.is_some_and(|h| h.len() != batch * hw) {
            bail!("gru: keep mask or initial state does not match {steps} × {batch} × {hw}");
        }
        let host = |t: &Tensor| t.flatten_all()?.to_vec1::<f32>();
        let (w_ih, w_hh) = (host(&self.w_ih)?, host(&self.w_hh)?);
        let (b_ih, b_hh) = (host(&self.b_ih)?, host(&self.b_hh)?);
        let keep = keep.map_or_else(|| vec![1.0; rows], <[f32]>::to_vec);

        let mut gi = vec![0.0f32; rows * 3 * hw];
        matmul(
            &mut gi,
            MatRef::new(x, rows, in_dim),
            MatRef::new(&w_ih, 3 * hw, in_dim).t(),
            false,
        );
        let mut outputs = vec![0.0f32; rows * hw];
        let mut h_prev = vec![0.0f32; rows * hw];
        let mut saved = vec![0.0f32; rows * SAVED_PER_UNIT * hw];
        let mut gh = vec![0.0f32; batch * 3 * hw];
        let zeros = vec![0.0f32; batch * hw];
        let (n_state, n_gates, n_saved) = (batch * hw, batch * 3 * hw, batch * SAVED_PER_UNIT * hw);
        for t in 0..steps {
            let (done, rest) = outputs.split_at_mut(t * n_state);
            let out = &mut rest[..n_state];
            let prev = if t == 0 {
                h0.unwrap_or(&zeros)
            } else {
                &done[(t - 1) * n_state..]
            };
            let h = &mut h_prev[t * n_state..(t + 1) * n_state];
            for ((hr, pr), &k) in h
                .chunks_exact_mut(hw)
                .zip(prev.chunks_exact(hw))
                .zip(&keep[t * batch..(t + 1) * batch])
            {
                hr.iter_mut().zip(pr).for_each(|(d, &p)| *d = k * p);
            }
            matmul(
                &mut gh,
                MatRef::new(h, batch, hw),
                MatRef::new(&w_hh, 3 * hw, hw).t(),
                false,
            );
            forward_step(
                &gi[t * n_gates..(t + 1) * n_gates],
                &gh,
                &b_ih,
                &b_hh,
                h,
                out,
                &mut saved[t * n_saved..(t + 1) * n_saved],
            );
        }
        let tape = GruTape {
            steps,
            batch,
            keep,
            h_prev,
            saved,
            w_ih,
            w_hh,
        };
        Ok((tape, outputs))
    }

    /// Backward pass of [`Self::forward_host`]: from the input `x` it ran on and the loss
    /// gradient of its outputs (`[steps·batch × H]`), the parameter gradients as (parameter,
    /// gradient) and the gradient of `x`. The initial state gets none (it is rollout data).
    pub(crate) fn backward_host(
        &self,
        tape: GruTape,
        x: &[f32],
        d_outputs: &[f32],
    ) -> Result<(ParamGrads, Vec<f32>)> {
        let (hw, in_dim) = (self.width, self.in_dim());
        let (steps, batch) = (tape.steps, tape.batch);
        let rows = steps * batch;
        if d_outputs.len() != rows * hw || x.len() != rows * in_dim {
            bail!("gru backward: gradient or input does not match the tape");
        }
        let mut dgi = vec![0.0f32; rows * 3 * hw];
        let mut dgh = vec![0.0f32; rows * 3 * hw];
        let mut carry = vec![0.0f32; batch * hw];
        let (n_state, n_gates, n_saved) = (batch * hw, batch * 3 * hw, batch * SAVED_PER_UNIT * hw);
        for t in (0..steps).rev() {
            let keep_next = (t + 1 < steps).then(|| &tape.keep[(t + 1) * batch..(t + 2) * batch]);
            let dgh_t = &mut dgh[t * n_gates..(t + 1) * n_gates];
            backward_step(
                hw,
                &d_outputs[t * n_state..(t + 1) * n_state],
                &mut carry,
                keep_next,
                &tape.saved[t * n_saved..(t + 1) * n_saved],
                &tape.h_prev[t * n_state..(t + 1) * n_state],
                &mut dgi[t * n_gates..(t + 1) * n_gates],
                dgh_t,
            );
            if t > 0 {
                // The recurrent path into the previous step's state.
                matmul(
                    &mut carry,
                    MatRef::new(dgh_t, batch, 3 * hw),
                    MatRef::new(&tape.w_hh, 3 * hw, hw),
                    true,
                );
            }
        }
        let mut d_w_ih = vec![0.0f32; 3 * hw * in_dim];
        matmul(
            &mut d_w_ih,
            MatRef::new(&dgi, rows, 3 * hw).t(),
            MatRef::new(x, rows, in_dim),
            false,
        );
        let mut d_w_hh = vec![0.0f32; 3 * hw * hw];
        matmul(
            &mut d_w_hh,
            MatRef::new(&dgh, rows, 3 * hw).t(),
            MatRef::new(&tape.h_prev, rows, hw),
            false,
        );
        let mut d_x = vec![0.0f32; rows * in_dim];
        matmul(
            &mut d_x,
            MatRef::new(&dgi, rows, 3 * hw),
            MatRef::new(&tape.w_ih, 3 * hw, in_dim),
            false,
        );
        let (d_b_ih, d_b_hh) = (column_sum(&dgi, 3 * hw), column_sum(&dgh, 3 * hw));
        let device = self.w_ih.device();
        let grads = vec![
            (
                self.w_ih.clone(),
                Tensor::from_vec(d_w_ih, (3 * hw, in_dim), device)?,
            ),
            (
                self.w_hh.clone(),
                Tensor::from_vec(d_w_hh, (3 * hw, hw), device)?,
            ),
            (self.b_ih.clone(), Tensor::from_vec(d_b_ih, 3 * hw, device)?),
            (self.b_hh.clone(), Tensor::from_vec(d_b_hh, 3 * hw, device)?),
        ];
        Ok((grads, d_x))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{DType, Device, Tensor};
    use candle_nn::{VarBuilder, VarMap};

    use crate::nets::gru::Trunk;

    /// Max |a − b| / max(|b|, floor) over two tensors.
    fn rel_diff(a: &Tensor, b: &Tensor) -> f32 {
        let a = a.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let b = b.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(a.len(), b.len());
        let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-6);
        a.iter()
            .zip(&b)
            .fold(0.0f32, |m, (x, y)| m.max((x - y).abs() / scale))
    }

    /// Hand-written BPTT against candle's autograd over the same trunk: 3 sequences × 7 steps,
    /// resets in the middle (and one at the first step), a non-zero initial state.
    fn check(pre: &[usize], post: &[usize], with_h0: bool) {
        let dev = Device::Cpu;
        let (steps, batch, in_dim, width) = (7, 3, 5, 6);
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
        let trunk = Trunk::new(in_dim, pre, Some((width, post)), vb).unwrap();
        crate::nets::init::initialize(&varmap, 5, 0.0).unwrap();
        // The initializer zeroes biases: give them values so their gradients are exercised.
        for (name, var) in varmap.data().lock().unwrap().iter() {
            if name.contains("bias") {
                let n = var.elem_count();
                let v: Vec<f32> = (0..n).map(|i| (i as f32 * 0.91).sin() * 0.3).collect();
                var.set(&Tensor::from_vec(v, var.shape(), &dev).unwrap())
                    .unwrap();
            }
        }
        let rows = steps * batch;
        let x: Vec<f32> = (0..rows * in_dim)
            .map(|i| (i as f32 * 0.37).sin() * 1.5)
            .collect();
        let x = Tensor::from_vec(x, (rows, in_dim), &dev).unwrap();
        let mut keep = vec![1.0f32; rows];
        for (t, b) in [(3, 0), (4, 1), (0, 2), (5, 2)] {
            keep[t * batch + b] = 0.0;
        }
        let keep = Tensor::from_vec(keep, (steps, batch, 1), &dev).unwrap();
        let h0 = with_h0.then(|| {
            let v = (0..batch * width).map(|i| (i as f32 * 0.53).cos() * 0.8);
            Tensor::from_vec(v.collect(), (batch, width), &dev).unwrap()
        });
        let out_dim = trunk.out_dim();
        let w = Tensor::from_vec(
            (0..rows * out_dim)
                .map(|i| (i as f32 * 0.71).cos())
                .collect(),
            (rows, out_dim),
            &dev,
        )
        .unwrap();

        let (graph_out, _) = trunk
            .forward(&x, steps, batch, Some(&keep), h0.as_ref())
            .unwrap();
        let want = (&graph_out * &w)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();

        let (out, tape) = trunk
            .forward_taped(&x, steps, batch, Some(&keep), h0.as_ref())
            .unwrap();
        let d = rel_diff(out.as_tensor(), &graph_out);
        assert!(d < 1e-5, "forward differs by {d} (relative)");
        // d(Σ out·w)/d out = w.
        let d_out = w.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let got = trunk.backward(tape, d_out).unwrap();
        let params = varmap.all_vars().len();
        assert_eq!(got.len(), params, "one gradient per parameter");
        for (param, grad) in &got {
            let reference = want.get(param).expect("autograd has every gradient");
            let d = rel_diff(grad, reference);
            assert!(d < 1e-4, "gradient of a {:?} differs by {d}", param.dims());
        }
    }

    #[test]
    fn bptt_matches_candle_autograd() {
        check(&[8], &[4], true);
    }

    #[test]
    fn bptt_matches_candle_autograd_from_zero_state_with_deeper_mlps() {
        check(&[8, 7], &[4, 3], false);
    }

    #[test]
    fn bptt_matches_candle_autograd_without_mlps() {
        check(&[], &[], true);
    }
}
