//! Fused GRU cell (PyTorch gate layout r, z, n): one pass forward, one pass backward, instead of
//! ~20 small candle ops per time step. The matrix products stay outside (`gi = x·W_ihᵀ + b_ih`
//! for the whole sequence at once, `gh = h·W_hhᵀ + b_hh` per step).
//!
//! `h' = (1 − z)·n + z·h`, `r = σ(gi_r + gh_r)`, `z = σ(gi_z + gh_z)`, `n = tanh(gi_n + r·gh_n)`.
//!
//! Two front ends share the row kernels: candle custom ops (acting, and the autograd graph used
//! off the CPU and as the reference in tests) and host-slice steps for the taped
//! backpropagation through time of [`crate::nets::gru_bptt`], where the forward step saves the
//! gates so that the backward step does not recompute them.

use candle_core::{bail, CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use super::ops::contiguous_f32;
use super::simd::{dispatch, sigmoid, tanh};

/// Floats the taped forward step saves per hidden unit: r, z, n and `gh_n + b_hh_n`.
pub const SAVED_PER_UNIT: usize = 4;

/// Elements (rows × hidden units) per parallel task: a time step of a small batch is only a few
/// tens of microseconds of work, so tasks must stay coarse.
const UNITS_PER_TASK: usize = 4096;

fn gates(gi: &[f32], gh: &[f32], k: usize, hw: usize) -> (f32, f32, f32) {
    let r = sigmoid(gi[k] + gh[k]);
    let z = sigmoid(gi[hw + k] + gh[hw + k]);
    let n = tanh(gi[2 * hw + k] + r * gh[2 * hw + k]);
    (r, z, n)
}

/// One row of the forward step (`gi, gh, b_ih, b_hh`: 3H, `h, out`: H, `saved`: 4H or empty).
#[inline(always)]
fn forward_row<const SAVE: bool>(
    gi: &[f32],
    gh: &[f32],
    b_ih: &[f32],
    b_hh: &[f32],
    h: &[f32],
    out: &mut [f32],
    saved: &mut [f32],
) {
    let hw = h.len();
    // Equal-length slices let the compiler drop the bounds checks and vectorize the loop.
    let (gi_r, gi_z, gi_n) = (&gi[..hw], &gi[hw..2 * hw], &gi[2 * hw..3 * hw]);
    let (gh_r, gh_z, gh_n) = (&gh[..hw], &gh[hw..2 * hw], &gh[2 * hw..3 * hw]);
    let (bi_r, bi_z, bi_n) = (&b_ih[..hw], &b_ih[hw..2 * hw], &b_ih[2 * hw..3 * hw]);
    let (bh_r, bh_z, bh_n) = (&b_hh[..hw], &b_hh[hw..2 * hw], &b_hh[2 * hw..3 * hw]);
    let out = &mut out[..hw];
    for k in 0..hw {
        // Bias sums in this order, so that zero biases (the candle op, whose inputs already
        // hold them) give bit-identical results.
        let r = sigmoid((gi_r[k] + bi_r[k]) + (gh_r[k] + bh_r[k]));
        let z = sigmoid((gi_z[k] + bi_z[k]) + (gh_z[k] + bh_z[k]));
        let ghn = gh_n[k] + bh_n[k];
        let n = tanh((gi_n[k] + bi_n[k]) + r * ghn);
        out[k] = (1.0 - z) * n + z * h[k];
        if SAVE {
            saved[k] = r;
            saved[hw + k] = z;
            saved[2 * hw + k] = n;
            saved[3 * hw + k] = ghn;
        }
    }
}

/// Rows of the forward step; `saved` empty when nothing is saved (acting).
#[inline(always)]
fn forward_rows_body(
    gi: &[f32],
    gh: &[f32],
    b_ih: &[f32],
    b_hh: &[f32],
    h: &[f32],
    out: &mut [f32],
    saved: &mut [f32],
) {
    let hw = b_ih.len() / 3;
    let save = !saved.is_empty();
    for (b, o) in out.chunks_exact_mut(hw).enumerate() {
        let (gi, gh) = (&gi[b * 3 * hw..][..3 * hw], &gh[b * 3 * hw..][..3 * hw]);
        let h = &h[b * hw..][..hw];
        if save {
            let s = &mut saved[b * SAVED_PER_UNIT * hw..][..SAVED_PER_UNIT * hw];
            forward_row::<true>(gi, gh, b_ih, b_hh, h, o, s);
        } else {
            forward_row::<false>(gi, gh, b_ih, b_hh, h, o, &mut []);
        }
    }
}

dispatch!(
    /// The forward step over consecutive rows (see [`forward_step`]).
    forward_rows, forward_rows_body,
    (gi: &[f32], gh: &[f32], b_ih: &[f32], b_hh: &[f32], h: &[f32], out: &mut [f32],
     saved: &mut [f32])
);

/// Rows per parallel task for hidden width `hw`.
fn rows_per_task(hw: usize) -> usize {
    (UNITS_PER_TASK / hw.max(1)).max(1)
}

/// One GRU step on host rows, multithreaded: `gi = x·W_ihᵀ` and `gh = h·W_hhᵀ` (`[rows × 3H]`,
/// without biases), the biases `b_ih, b_hh: [3H]`, the state `h: [rows × H]` → `out: [rows ×
/// H]`; `saved` (`[rows × 4H]`, see [`SAVED_PER_UNIT`]) receives what [`backward_step`] needs.
///
/// # Panics
/// If the slice lengths do not match (a programming error).
pub fn forward_step(
    gi: &[f32],
    gh: &[f32],
    b_ih: &[f32],
    b_hh: &[f32],
    h: &[f32],
    out: &mut [f32],
    saved: &mut [f32],
) {
    let hw = b_ih.len() / 3;
    let rows = h.len() / hw.max(1);
    assert!(
        b_ih.len() == 3 * hw && b_hh.len() == 3 * hw && h.len() == rows * hw,
        "gru step: bias or state length"
    );
    assert!(
        gi.len() == rows * 3 * hw && gh.len() == gi.len(),
        "gru step: gate lengths"
    );
    assert!(
        out.len() == h.len() && saved.len() == rows * SAVED_PER_UNIT * hw,
        "gru step: output lengths"
    );
    if out.is_empty() {
        return;
    }
    let per = rows_per_task(hw);
    out.par_chunks_mut(per * hw)
        .zip(saved.par_chunks_mut(per * SAVED_PER_UNIT * hw))
        .enumerate()
        .for_each(|(c, (o, s))| {
            let (r0, n) = (c * per, o.len() / hw);
            forward_rows(
                &gi[r0 * 3 * hw..(r0 + n) * 3 * hw],
                &gh[r0 * 3 * hw..(r0 + n) * 3 * hw],
                b_ih,
                b_hh,
                &h[r0 * hw..(r0 + n) * hw],
                o,
                s,
            );
        });
}

/// Rows of the backward step (`keep_next` has one entry per row).
#[inline(always)]
fn backward_rows_body(
    d_out: &[f32],
    carry: &mut [f32],
    keep_next: &[f32],
    saved: &[f32],
    h: &[f32],
    dgi: &mut [f32],
    dgh: &mut [f32],
) {
    let hw = h.len() / keep_next.len().max(1);
    for (b, c) in carry.chunks_exact_mut(hw).enumerate() {
        let keep = keep_next[b];
        let d_out = &d_out[b * hw..][..hw];
        let h = &h[b * hw..][..hw];
        let s = &saved[b * SAVED_PER_UNIT * hw..][..SAVED_PER_UNIT * hw];
        let (r, z, n, ghn) = (&s[..hw], &s[hw..2 * hw], &s[2 * hw..3 * hw], &s[3 * hw..]);
        let (gi_r, rest) = dgi[b * 3 * hw..][..3 * hw].split_at_mut(hw);
        let (gi_z, gi_n) = rest.split_at_mut(hw);
        let (gh_r, rest) = dgh[b * 3 * hw..][..3 * hw].split_at_mut(hw);
        let (gh_z, gh_n) = rest.split_at_mut(hw);
        for k in 0..hw {
            let dh = d_out[k] + keep * c[k];
            let (r, z, n) = (r[k], z[k], n[k]);
            let dn_pre = dh * (1.0 - z) * (1.0 - n * n);
            let dr_pre = dn_pre * ghn[k] * r * (1.0 - r);
            let dz_pre = dh * (h[k] - n) * z * (1.0 - z);
            gi_r[k] = dr_pre;
            gi_z[k] = dz_pre;
            gi_n[k] = dn_pre;
            gh_r[k] = dr_pre;
            gh_z[k] = dz_pre;
            gh_n[k] = dn_pre * r;
            c[k] = dh * z;
        }
    }
}

dispatch!(
    /// The backward step over consecutive rows (see [`backward_step`]).
    backward_rows, backward_rows_body,
    (d_out: &[f32], carry: &mut [f32], keep_next: &[f32], saved: &[f32], h: &[f32],
     dgi: &mut [f32], dgh: &mut [f32])
);

/// Backward of one [`forward_step`] (hidden width `hw`), multithreaded. The gradient of the
/// step's output is `d_out + keep_next ⊙ carry` (`[rows × H]`): the loss's own gradient plus
/// the one coming back from the next step (`carry`; cut where `keep_next` is 0, because that
/// step reset the state; `keep_next: None` for the last step). Writes the gate gradients `dgi,
/// dgh: [rows × 3H]` (also those of the biases) and leaves in `carry` the direct part `z ⊙ dh'`
/// of the state's gradient; the caller adds `dgh · W_hh` to it.
///
/// # Panics
/// If the slice lengths do not match (a programming error).
#[allow(clippy::too_many_arguments)] // the step's operands; a struct would only rename them
pub fn backward_step(
    hw: usize,
    d_out: &[f32],
    carry: &mut [f32],
    keep_next: Option<&[f32]>,
    saved: &[f32],
    h: &[f32],
    dgi: &mut [f32],
    dgh: &mut [f32],
) {
    let rows = h.len() / hw.max(1);
    assert!(
        rows * hw == h.len() && d_out.len() == h.len() && carry.len() == h.len(),
        "gru backward step: state lengths"
    );
    assert!(
        saved.len() == rows * SAVED_PER_UNIT * hw
            && dgi.len() == rows * 3 * hw
            && dgh.len() == dgi.len(),
        "gru backward step: gate lengths"
    );
    if rows == 0 || hw == 0 {
        return;
    }
    let zeros;
    let keep_next = match keep_next {
        Some(k) => {
            assert_eq!(k.len(), rows, "gru backward step: keep length");
            k
        }
        None => {
            // The last step: nothing comes back from later steps.
            zeros = vec![0.0f32; rows];
            &zeros
        }
    };
    let per = rows_per_task(hw);
    carry
        .par_chunks_mut(per * hw)
        .zip(dgi.par_chunks_mut(per * 3 * hw))
        .zip(dgh.par_chunks_mut(per * 3 * hw))
        .enumerate()
        .for_each(|(c, ((carry, dgi), dgh))| {
            let (r0, n) = (c * per, carry.len() / hw);
            backward_rows(
                &d_out[r0 * hw..(r0 + n) * hw],
                carry,
                &keep_next[r0..r0 + n],
                &saved[r0 * SAVED_PER_UNIT * hw..(r0 + n) * SAVED_PER_UNIT * hw],
                &h[r0 * hw..(r0 + n) * hw],
                dgi,
                dgh,
            );
        });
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
        // The biases are already in `gi` and `gh` here; the taped step adds them itself.
        if out.is_empty() {
            return Ok((CpuStorage::F32(out), l3.shape().clone()));
        }
        let zero = vec![0.0f32; 3 * hw];
        let per = rows_per_task(hw);
        out.par_chunks_mut(per * hw).enumerate().for_each(|(c, o)| {
            let (r0, n) = (c * per, o.len() / hw);
            forward_rows(
                &gi[r0 * 3 * hw..(r0 + n) * 3 * hw],
                &gh[r0 * 3 * hw..(r0 + n) * 3 * hw],
                &zero,
                &zero,
                &h[r0 * hw..(r0 + n) * hw],
                o,
                &mut [],
            );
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
