//! Fused GRU cell (PyTorch gate layout r, z, n): one pass forward, one pass backward, instead of
//! ~20 small candle ops per time step. The matrix products stay outside (`gi = x·W_ihᵀ + b_ih`
//! for the whole sequence at once, `gh = h·W_hhᵀ + b_hh` per step).
//!
//! `h' = (1 − z)·n + z·h`, `r = σ(gi_r + gh_r)`, `z = σ(gi_z + gh_z)`, `n = tanh(gi_n + r·gh_n)`.

use candle_core::{bail, CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use super::ops::contiguous_f32;

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

fn gates(gi: &[f32], gh: &[f32], k: usize, hw: usize) -> (f32, f32, f32) {
    let r = sigmoid(gi[k] + gh[k]);
    let z = sigmoid(gi[hw + k] + gh[hw + k]);
    let n = (gi[2 * hw + k] + r * gh[2 * hw + k]).tanh();
    (r, z, n)
}

struct GruForward;

impl CustomOp3 for GruForward {
    fn name(&self) -> &'static str {
        "fused-gru-cell"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (gi, gh, h) = (
            contiguous_f32(s1, l1)?,
            contiguous_f32(s2, l2)?,
            contiguous_f32(s3, l3)?,
        );
        let (rows, hw) = l3.shape().dims2()?;
        if gi.len() != rows * 3 * hw || gh.len() != gi.len() {
            bail!(
                "gru cell: shapes {:?} {:?} {:?}",
                l1.shape(),
                l2.shape(),
                l3.shape()
            );
        }
        let mut out = vec![0.0f32; rows * hw];
        out.par_chunks_mut(hw).enumerate().for_each(|(b, o)| {
            let (gi, gh, h) = (
                &gi[b * 3 * hw..(b + 1) * 3 * hw],
                &gh[b * 3 * hw..(b + 1) * 3 * hw],
                &h[b * hw..(b + 1) * hw],
            );
            for k in 0..hw {
                let (_, z, n) = gates(gi, gh, k, hw);
                o[k] = (1.0 - z) * n + z * h[k];
            }
        });
        Ok((CpuStorage::F32(out), l3.shape().clone()))
    }

    fn bwd(
        &self,
        gi: &Tensor,
        gh: &Tensor,
        h: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (rows, hw) = h.dims2()?;
        let packed =
            Tensor::cat(&[gi, gh], 1)?.apply_op3_no_bwd(h, &grad.contiguous()?, &GruBackward)?;
        Ok((
            Some(packed.narrow(1, 0, 3 * hw)?),
            Some(packed.narrow(1, 3 * hw, 3 * hw)?),
            Some(packed.narrow(1, 6 * hw, hw)?.reshape((rows, hw))?),
        ))
    }
}

/// Inputs: `[gi | gh]` (`[rows × 6H]`), `h`, `grad h'`; output `[dgi | dgh | dh]`.
struct GruBackward;

impl CustomOp3 for GruBackward {
    fn name(&self) -> &'static str {
        "fused-gru-cell-backward"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (gigh, h, grad) = (
            contiguous_f32(s1, l1)?,
            contiguous_f32(s2, l2)?,
            contiguous_f32(s3, l3)?,
        );
        let (rows, hw) = l2.shape().dims2()?;
        let width = 7 * hw;
        let mut out = vec![0.0f32; rows * width];
        out.par_chunks_mut(width).enumerate().for_each(|(b, o)| {
            let row = &gigh[b * 6 * hw..(b + 1) * 6 * hw];
            let (gi, gh) = row.split_at(3 * hw);
            let (h, g) = (&h[b * hw..(b + 1) * hw], &grad[b * hw..(b + 1) * hw]);
            for k in 0..hw {
                let (r, z, n) = gates(gi, gh, k, hw);
                let dz = g[k] * (h[k] - n);
                let dn_pre = g[k] * (1.0 - z) * (1.0 - n * n);
                let dr_pre = dn_pre * gh[2 * hw + k] * r * (1.0 - r);
                let dz_pre = dz * z * (1.0 - z);
                // dgi
                o[k] = dr_pre;
                o[hw + k] = dz_pre;
                o[2 * hw + k] = dn_pre;
                // dgh
                o[3 * hw + k] = dr_pre;
                o[4 * hw + k] = dz_pre;
                o[5 * hw + k] = dn_pre * r;
                // dh
                o[6 * hw + k] = g[k] * z;
            }
        });
        Ok((CpuStorage::F32(out), Shape::from((rows, width))))
    }
}

/// One GRU step from the gate pre-activations: `gi, gh: [rows × 3H]`, `h: [rows × H]`.
pub fn gru_cell(gi: &Tensor, gh: &Tensor, h: &Tensor) -> Result<Tensor> {
    if h.device().is_cpu() {
        gi.contiguous()?
            .apply_op3(&gh.contiguous()?, &h.contiguous()?, GruForward)
    } else {
        let hw = h.dim(1)?;
        let r = candle_nn::ops::sigmoid(&(gi.narrow(1, 0, hw)? + gh.narrow(1, 0, hw)?)?)?;
        let z = candle_nn::ops::sigmoid(&(gi.narrow(1, hw, hw)? + gh.narrow(1, hw, hw)?)?)?;
        let n = (gi.narrow(1, 2 * hw, hw)? + (r * gh.narrow(1, 2 * hw, hw)?)?)?.tanh()?;
        (&z * h)? - ((&z - 1.0)? * n)?
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn fused_gru_cell_matches_candle_ops_with_gradients() {
        let dev = Device::Cpu;
        let (rows, hw) = (3, 4);
        let mk = |n: usize, s: f32| {
            (0..n)
                .map(|i| (i as f32 * 0.37 + s).sin())
                .collect::<Vec<f32>>()
        };
        let gi = Var::from_vec(mk(rows * 3 * hw, 0.1), (rows, 3 * hw), &dev).unwrap();
        let gh = Var::from_vec(mk(rows * 3 * hw, 1.3), (rows, 3 * hw), &dev).unwrap();
        let h = Var::from_vec(mk(rows * hw, 2.1), (rows, hw), &dev).unwrap();
        let w = Tensor::from_vec(mk(rows * hw, 0.7), (rows, hw), &dev).unwrap();
        let fused = gru_cell(gi.as_tensor(), gh.as_tensor(), h.as_tensor()).unwrap();
        // Reference through candle's own ops (the non-CPU branch, forced here).
        let r = candle_nn::ops::sigmoid(
            &(gi.narrow(1, 0, hw).unwrap() + gh.narrow(1, 0, hw).unwrap()).unwrap(),
        )
        .unwrap();
        let z = candle_nn::ops::sigmoid(
            &(gi.narrow(1, hw, hw).unwrap() + gh.narrow(1, hw, hw).unwrap()).unwrap(),
        )
        .unwrap();
        let n = (gi.narrow(1, 2 * hw, hw).unwrap()
            + (r * gh.narrow(1, 2 * hw, hw).unwrap()).unwrap())
        .unwrap()
        .tanh()
        .unwrap();
        let reference =
            ((&z * h.as_tensor()).unwrap() - ((&z - 1.0).unwrap() * n).unwrap()).unwrap();
        let d = (&fused - &reference)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(d < 1e-6);
        let g1 = (fused * &w).unwrap().sum_all().unwrap().backward().unwrap();
        let g2 = (reference * &w)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        for v in [&gi, &gh, &h] {
            let a = g1.get(v.as_tensor()).unwrap();
            let b = g2.get(v.as_tensor()).unwrap();
            let d = (a - b)
                .unwrap()
                .abs()
                .unwrap()
                .max_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap();
            assert!(d < 1e-5, "gradient differs by {d}");
        }
    }
}
