//! Sparse convolution: gather → GEMM → scatter, forward and backward, as a candle custom op.
//!
//! With `W: [K, C_in, C_out]` and the pairs `(i, o)` of offset `k` from a [`KernelMap`]:
//! `y[o] = Σ_k Σ_(i,o) x[i]·W_k`, `dx[i] = Σ_k Σ_(i,o) dy[o]·W_kᵀ`,
//! `dW_k = Σ_(i,o) x[i]ᵀ·dy[o]`. The first two run over destination tiles (each tile owns its
//! rows: one GEMM per offset on gathered rows, then a scatter-add inside the tile); the weight
//! gradient runs over (tile group, offset) partial sums reduced in a fixed order.

use std::sync::Arc;

use candle_core::{bail, CpuStorage, CustomOp2, Layout, Shape, Tensor};
use candle_nn::{Init, VarBuilder};
use rayon::prelude::*;

use super::gemm::{gather, gemm, is_run, View};
use super::kernel_map::{KernelMap, Tiling, TILE_ROWS};
use super::{Result, SparseError};
use crate::kernels::ops::contiguous_f32;

/// Destination tiles per weight-gradient partial sum.
const TILES_PER_GROUP: usize = 8;

/// `out = Σ_k gather(src)·W_k` (or `·W_kᵀ` when `transpose`) over the tiling, `out` row-major
/// `[t.n_dst × c_dst]`, fully overwritten.
fn tiled_product(
    t: &Tiling,
    volume: usize,
    src: &[f32],
    w: &[f32],
    (c_in, c_out): (usize, usize),
    transpose: bool,
    out: &mut [f32],
) {
    let (c_src, c_dst) = if transpose {
        (c_out, c_in)
    } else {
        (c_in, c_out)
    };
    let wk = |k: usize| {
        let v = View::rows(&w[k * c_in * c_out..(k + 1) * c_in * c_out], c_in, c_out);
        if transpose {
            v.t()
        } else {
            v
        }
    };
    out.par_chunks_mut(TILE_ROWS * c_dst)
        .enumerate()
        .for_each_init(
            || (Vec::new(), Vec::new()),
            |(gbuf, pbuf), (tile, o)| {
                o.fill(0.0);
                let base = tile * TILE_ROWS;
                for k in 0..volume {
                    let r = t.ptr[tile * volume + k]..t.ptr[tile * volume + k + 1];
                    let (si, di) = (&t.src[r.clone()], &t.dst[r]);
                    let n = si.len();
                    if n == 0 {
                        continue;
                    }
                    let a = if is_run(si) {
                        let s0 = si[0] as usize * c_src;
                        View::rows(&src[s0..s0 + n * c_src], n, c_src)
                    } else {
                        gather(gbuf, src, si, c_src);
                        View::rows(gbuf, n, c_src)
                    };
                    if is_run(di) {
                        let d0 = (di[0] as usize - base) * c_dst;
                        gemm(&mut o[d0..d0 + n * c_dst], a, wk(k), true);
                    } else {
                        pbuf.resize(n * c_dst, 0.0);
                        gemm(pbuf, a, wk(k), false);
                        for (row, &d) in pbuf.chunks_exact(c_dst).zip(di) {
                            let d0 = (d as usize - base) * c_dst;
                            for (y, p) in o[d0..d0 + c_dst].iter_mut().zip(row) {
                                *y += p;
                            }
                        }
                    }
                }
            },
        );
}

fn check_lengths(
    map: &KernelMap,
    x: usize,
    w: usize,
    y: usize,
    (ci, co): (usize, usize),
) -> Result<()> {
    for (what, expected, got) in [
        ("input features", map.n_in() * ci, x),
        ("weight", map.volume() * ci * co, w),
        ("output features", map.n_out() * co, y),
    ] {
        if expected != got {
            return Err(SparseError::Length {
                what,
                expected,
                got,
            });
        }
    }
    Ok(())
}

/// Forward kernel on host slices: `y [n_out × C_out] = conv(x [n_in × C_in], w [K × C_in × C_out])`.
pub fn forward_kernel(
    map: &KernelMap,
    x: &[f32],
    w: &[f32],
    y: &mut [f32],
    ch: (usize, usize),
) -> Result<()> {
    check_lengths(map, x.len(), w.len(), y.len(), ch)?;
    tiled_product(map.output_side(), map.volume(), x, w, ch, false, y);
    Ok(())
}

/// Input-gradient kernel: `dx [n_in × C_in]` from `dy [n_out × C_out]` and `w`.
pub fn input_grad_kernel(
    map: &KernelMap,
    dy: &[f32],
    w: &[f32],
    dx: &mut [f32],
    ch: (usize, usize),
) -> Result<()> {
    check_lengths(map, dx.len(), w.len(), dy.len(), ch)?;
    tiled_product(map.input_side(), map.volume(), dy, w, ch, true, dx);
    Ok(())
}

/// Weight-gradient kernel: `dw [K × C_in × C_out]` from `x` and `dy`.
pub fn weight_grad_kernel(
    map: &KernelMap,
    x: &[f32],
    dy: &[f32],
    dw: &mut [f32],
    (ci, co): (usize, usize),
) -> Result<()> {
    check_lengths(map, x.len(), dw.len(), dy.len(), (ci, co))?;
    let (t, vol, blk) = (map.output_side(), map.volume(), ci * co);
    let groups = t.n_tiles().div_ceil(TILES_PER_GROUP).max(1);
    let mut partial = vec![0.0f32; groups * vol * blk];
    partial.par_chunks_mut(blk).enumerate().for_each_init(
        || (Vec::new(), Vec::new()),
        |(xb, gb), (task, part)| {
            let (g, k) = (task / vol, task % vol);
            let tiles = g * TILES_PER_GROUP..((g + 1) * TILES_PER_GROUP).min(t.n_tiles());
            for tile in tiles {
                let r = t.ptr[tile * vol + k]..t.ptr[tile * vol + k + 1];
                let (si, di) = (&t.src[r.clone()], &t.dst[r]);
                let n = si.len();
                if n == 0 {
                    continue;
                }
                gather(xb, x, si, ci);
                let b = if is_run(di) {
                    let d0 = di[0] as usize * co;
                    View::rows(&dy[d0..d0 + n * co], n, co)
                } else {
                    gather(gb, dy, di, co);
                    View::rows(gb, n, co)
                };
                gemm(part, View::rows(xb, n, ci).t(), b, true);
            }
        },
    );
    dw.par_chunks_mut(blk).enumerate().for_each(|(k, d)| {
        d.fill(0.0);
        for g in 0..groups {
            let p = &partial[(g * vol + k) * blk..(g * vol + k + 1) * blk];
            d.iter_mut().zip(p).for_each(|(a, b)| *a += b);
        }
    });
    Ok(())
}

fn dims(l: &Layout, n: usize) -> candle_core::Result<Vec<usize>> {
    let d = l.shape().dims().to_vec();
    if d.len() != n {
        bail!("sparse conv: expected rank {n}, got shape {:?}", d);
    }
    Ok(d)
}

fn run(f: impl FnOnce() -> Result<()>) -> candle_core::Result<()> {
    f().map_err(|e| candle_core::Error::Msg(e.to_string()))
}

/// `(x, w) → y`.
struct ConvOp(Arc<KernelMap>);
/// `(dy, w) → dx`.
struct InputGradOp(Arc<KernelMap>);
/// `(x, dy) → dw`.
struct WeightGradOp(Arc<KernelMap>);

impl CustomOp2 for ConvOp {
    fn name(&self) -> &'static str {
        "sparse-conv3d"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, w) = (contiguous_f32(s1, l1)?, contiguous_f32(s2, l2)?);
        let (xd, wd) = (dims(l1, 2)?, dims(l2, 3)?);
        let mut y = vec![0.0f32; self.0.n_out() * wd[2]];
        run(|| forward_kernel(&self.0, x, w, &mut y, (xd[1], wd[2])))?;
        Ok((CpuStorage::F32(y), Shape::from((self.0.n_out(), wd[2]))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _y: &Tensor,
        dy: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let dy = dy.contiguous()?;
        let dx = dy.apply_op2_no_bwd(w, &InputGradOp(self.0.clone()))?;
        let dw = x.apply_op2_no_bwd(&dy, &WeightGradOp(self.0.clone()))?;
        Ok((Some(dx), Some(dw)))
    }
}

impl CustomOp2 for InputGradOp {
    fn name(&self) -> &'static str {
        "sparse-conv3d-input-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (dy, w) = (contiguous_f32(s1, l1)?, contiguous_f32(s2, l2)?);
        let wd = dims(l2, 3)?;
        let mut dx = vec![0.0f32; self.0.n_in() * wd[1]];
        run(|| input_grad_kernel(&self.0, dy, w, &mut dx, (wd[1], wd[2])))?;
        Ok((CpuStorage::F32(dx), Shape::from((self.0.n_in(), wd[1]))))
    }
}

impl CustomOp2 for WeightGradOp {
    fn name(&self) -> &'static str {
        "sparse-conv3d-weight-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, dy) = (contiguous_f32(s1, l1)?, contiguous_f32(s2, l2)?);
        let (xd, yd) = (dims(l1, 2)?, dims(l2, 2)?);
        let (vol, ci, co) = (self.0.volume(), xd[1], yd[1]);
        let mut dw = vec![0.0f32; vol * ci * co];
        run(|| weight_grad_kernel(&self.0, x, dy, &mut dw, (ci, co)))?;
        Ok((CpuStorage::F32(dw), Shape::from((vol, ci, co))))
    }
}

/// Sparse convolution of features `x: [n_in, C_in]` (row `i` = voxel `i` of the map's input
/// coordinates) with weights `w: [K, C_in, C_out]` (`K = map.volume()`), giving
/// `[n_out, C_out]`; differentiable in `x` and `w`. CPU f32 only; errors on mismatched shapes.
pub fn sparse_conv(x: &Tensor, w: &Tensor, map: &Arc<KernelMap>) -> Result<Tensor> {
    if !x.device().is_cpu() || !w.device().is_cpu() {
        return Err(SparseError::Invalid(
            "sparse conv runs on the CPU only".into(),
        ));
    }
    if x.dtype() != candle_core::DType::F32 || w.dtype() != candle_core::DType::F32 {
        return Err(SparseError::Invalid("sparse conv takes f32 tensors".into()));
    }
    let (n, ci) = x.dims2()?;
    let (k, wci, _) = w.dims3()?;
    for (what, expected, got) in [
        ("input rows (map inputs)", map.n_in(), n),
        ("weight offsets (map volume)", map.volume(), k),
        ("weight input channels", ci, wci),
    ] {
        if expected != got {
            return Err(SparseError::Length {
                what,
                expected,
                got,
            });
        }
    }
    Ok(x.contiguous()?
        .apply_op2(&w.contiguous()?, ConvOp(map.clone()))?)
}

/// A sparse convolution layer: weight `[K, C_in, C_out]` and optional bias `[C_out]`.
#[derive(Clone, Debug)]
pub struct SparseConv3d {
    /// `[K, C_in, C_out]`.
    pub weight: Tensor,
    /// `[C_out]`.
    pub bias: Option<Tensor>,
}

impl SparseConv3d {
    /// New layer with He-uniform weights (bound `√(6 / (K·C_in))`) and zero bias, its
    /// variables `weight` and `bias` under `vb`. `volume` is the kernel map's `K` (27 for a
    /// 3×3×3 submanifold conv, 8 for the 2×2×2 stride-2 conv).
    pub fn new(
        vb: VarBuilder,
        volume: usize,
        c_in: usize,
        c_out: usize,
        bias: bool,
    ) -> Result<Self> {
        let bound = (6.0 / (volume * c_in).max(1) as f64).sqrt();
        let weight = vb.get_with_hints(
            (volume, c_in, c_out),
            "weight",
            Init::Uniform {
                lo: -bound,
                up: bound,
            },
        )?;
        let bias = if bias {
            Some(vb.get_with_hints(c_out, "bias", Init::Const(0.0))?)
        } else {
            None
        };
        Ok(Self { weight, bias })
    }

    /// `[n_in, C_in] → [n_out, C_out]` over `map`.
    pub fn forward(&self, x: &Tensor, map: &Arc<KernelMap>) -> Result<Tensor> {
        let y = sparse_conv(x, &self.weight, map)?;
        Ok(match &self.bias {
            Some(b) => y.broadcast_add(b)?,
            None => y,
        })
    }
}
