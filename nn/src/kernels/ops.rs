//! The fused kernels as candle custom ops with backward passes, so they sit inside candle's
//! autograd graph. On non-CPU devices the same functions fall back to candle's built-in ops.

use candle_core::{bail, CpuStorage, CustomOp1, CustomOp2, Layout, Result, Shape, Tensor};

/// The f32 data of a contiguous CPU tensor (the fused kernels take nothing else).
pub(crate) fn contiguous_f32<'a>(storage: &'a CpuStorage, layout: &Layout) -> Result<&'a [f32]> {
    let data = match storage {
        CpuStorage::F32(v) => v.as_slice(),
        _ => bail!("fused kernels take f32 tensors"),
    };
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&data[start..end]),
        None => bail!("fused kernels take contiguous tensors"),
    }
}

/// `act(z + bias)` with `z: [rows × cols]`, `bias: [cols]`.
struct BiasAct {
    elu: bool,
}

impl CustomOp2 for BiasAct {
    fn name(&self) -> &'static str {
        if self.elu {
            "fused-bias-elu"
        } else {
            "fused-bias"
        }
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let z = contiguous_f32(s1, l1)?;
        let bias = contiguous_f32(s2, l2)?;
        let dims = l1.shape().dims();
        if dims.len() != 2 || dims[1] != bias.len() {
            bail!(
                "bias_act: z {:?} and bias [{}] do not match",
                dims,
                bias.len()
            );
        }
        let mut out = vec![0.0f32; z.len()];
        super::bias_act(z, bias, &mut out, self.elu);
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }

    fn bwd(
        &self,
        _z: &Tensor,
        _bias: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let grad_res = grad_res.contiguous()?;
        let dz = if self.elu {
            res.apply_op2_no_bwd(&grad_res, &EluBackward)?
        } else {
            grad_res
        };
        let db = dz.apply_op1_no_bwd(&ColumnSum)?;
        Ok((Some(dz), Some(db)))
    }
}

/// `grad · ELU'` from the ELU output.
struct EluBackward;

impl CustomOp2 for EluBackward {
    fn name(&self) -> &'static str {
        "fused-elu-backward"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let y = contiguous_f32(s1, l1)?;
        let grad = contiguous_f32(s2, l2)?;
        if y.len() != grad.len() {
            bail!("elu_backward: sizes {} and {} differ", y.len(), grad.len());
        }
        let mut out = vec![0.0f32; y.len()];
        super::elu_backward(y, grad, &mut out);
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// Column sums of `[rows × cols]` → `[cols]`.
struct ColumnSum;

impl CustomOp1 for ColumnSum {
    fn name(&self) -> &'static str {
        "fused-column-sum"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = contiguous_f32(storage, layout)?;
        let dims = layout.shape().dims();
        if dims.len() != 2 {
            bail!("column_sum takes a matrix, got {:?}", dims);
        }
        Ok((
            CpuStorage::F32(super::column_sum(x, dims[1])),
            Shape::from(dims[1]),
        ))
    }
}

/// `act(z + bias)` (ELU with α = 1 when `elu`), broadcasting `bias: [cols]` over the rows of
/// `z: [rows × cols]`. Fused and multithreaded on CPU.
pub fn bias_act(z: &Tensor, bias: &Tensor, elu: bool) -> Result<Tensor> {
    if z.device().is_cpu() && z.dtype() == candle_core::DType::F32 && z.rank() == 2 {
        z.contiguous()?.apply_op2(bias, BiasAct { elu })
    } else {
        let s = z.broadcast_add(bias)?;
        if elu {
            s.elu(1.0)
        } else {
            Ok(s)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn fused_bias_elu_gradients_match_candle() {
        let dev = Device::Cpu;
        let z0: Vec<f32> = (0..24).map(|i| (i as f32 - 11.0) * 0.3).collect();
        let z = Var::from_vec(z0, (6, 4), &dev).unwrap();
        let b = Var::from_vec(vec![0.1f32, -0.2, 0.3, -0.4], 4, &dev).unwrap();
        let w = Tensor::arange(0f32, 24.0, &dev)
            .unwrap()
            .reshape((6, 4))
            .unwrap();
        for elu in [true, false] {
            let ours = bias_act(z.as_tensor(), b.as_tensor(), elu).unwrap();
            let s = z.as_tensor().broadcast_add(b.as_tensor()).unwrap();
            let theirs = if elu { s.elu(1.0).unwrap() } else { s };
            let diff = (&ours - &theirs).unwrap().abs().unwrap().max_all().unwrap();
            assert!(diff.to_scalar::<f32>().unwrap() < 1e-6);
            let g1 = (ours * &w).unwrap().sum_all().unwrap().backward().unwrap();
            let g2 = (theirs * &w)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            for v in [&z, &b] {
                let a = g1.get(v.as_tensor()).unwrap();
                let c = g2.get(v.as_tensor()).unwrap();
                let d = (a - c).unwrap().abs().unwrap().max_all().unwrap();
                assert!(d.to_scalar::<f32>().unwrap() < 1e-4);
            }
        }
    }
}
