//! Sparse pooling: max over a kernel map (the 2×2×2 stride-2 map gives the usual sparse
//! max-pool) and global max/avg pooling per sample. Gradients flow to the first maximal input
//! (in offset order for the sparse max-pool, in row order for the global one).

use std::sync::Arc;

use candle_core::{bail, CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};
use rayon::prelude::*;

use super::coords::Coords;
use super::kernel_map::{KernelMap, TILE_ROWS};
use super::{Result, SparseError};
use crate::kernels::ops::contiguous_f32;

fn cols(l: &Layout) -> candle_core::Result<(usize, usize)> {
    l.shape().dims2()
}

fn check_features(x: &Tensor, rows: usize) -> Result<()> {
    if !x.device().is_cpu() || x.dtype() != candle_core::DType::F32 {
        return Err(SparseError::Invalid(
            "sparse pooling takes f32 CPU tensors".into(),
        ));
    }
    let (n, _) = x.dims2()?;
    if n != rows {
        return Err(SparseError::Length {
            what: "feature rows",
            expected: rows,
            got: n,
        });
    }
    Ok(())
}

/// Max over the pairs of each output row and the input row it came from (outputs without
/// pairs are 0 with argmax `u32::MAX`).
fn map_max(map: &KernelMap, x: &[f32], c: usize) -> (Vec<f32>, Vec<u32>) {
    let (t, vol) = (map.output_side(), map.volume());
    let mut y = vec![f32::NEG_INFINITY; map.n_out() * c];
    let mut arg = vec![u32::MAX; map.n_out() * c];
    y.par_chunks_mut(TILE_ROWS * c)
        .zip(arg.par_chunks_mut(TILE_ROWS * c))
        .enumerate()
        .for_each(|(tile, (y, arg))| {
            let base = tile * TILE_ROWS;
            for p in t.ptr[tile * vol]..t.ptr[(tile + 1) * vol] {
                let (i, o) = (t.src[p] as usize, t.dst[p] as usize - base);
                for ch in 0..c {
                    let v = x[i * c + ch];
                    if v > y[o * c + ch] || arg[o * c + ch] == u32::MAX {
                        y[o * c + ch] = v;
                        arg[o * c + ch] = i as u32;
                    }
                }
            }
            for (v, a) in y.iter_mut().zip(arg.iter()) {
                if *a == u32::MAX {
                    *v = 0.0;
                }
            }
        });
    (y, arg)
}

struct MapMaxOp(Arc<KernelMap>);
struct MapMaxGradOp(Arc<KernelMap>);

impl CustomOp1 for MapMaxOp {
    fn name(&self) -> &'static str {
        "sparse-max-pool"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, (_, c)) = (contiguous_f32(s, l)?, cols(l)?);
        let (y, _) = map_max(&self.0, x, c);
        Ok((CpuStorage::F32(y), Shape::from((self.0.n_out(), c))))
    }

    fn bwd(&self, x: &Tensor, _y: &Tensor, dy: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(x.apply_op2_no_bwd(
            &dy.contiguous()?,
            &MapMaxGradOp(self.0.clone()),
        )?))
    }
}

impl CustomOp2 for MapMaxGradOp {
    fn name(&self) -> &'static str {
        "sparse-max-pool-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, dy, (n, c)) = (contiguous_f32(s1, l1)?, contiguous_f32(s2, l2)?, cols(l1)?);
        if dy.len() != self.0.n_out() * c {
            bail!("sparse max-pool gradient: shape {:?}", l2.shape());
        }
        let (_, arg) = map_max(&self.0, x, c);
        let (t, vol) = (self.0.input_side(), self.0.volume());
        let mut dx = vec![0.0f32; n * c];
        dx.par_chunks_mut(TILE_ROWS * c)
            .enumerate()
            .for_each(|(tile, dx)| {
                let base = tile * TILE_ROWS;
                for p in t.ptr[tile * vol]..t.ptr[(tile + 1) * vol] {
                    let (o, i) = (t.src[p] as usize, t.dst[p] as usize);
                    for ch in 0..c {
                        if arg[o * c + ch] == i as u32 {
                            dx[(i - base) * c + ch] += dy[o * c + ch];
                        }
                    }
                }
            });
        Ok((CpuStorage::F32(dx), l1.shape().clone()))
    }
}

/// Max-pooling over a kernel map: `[n_in, C] → [n_out, C]`, each output the channel-wise max of
/// its inputs. With [`KernelMap::downsample`] this is the 2×2×2 stride-2 sparse max-pool (the
/// output coordinates are the ones `downsample` returns).
pub fn sparse_max_pool(x: &Tensor, map: &Arc<KernelMap>) -> Result<Tensor> {
    check_features(x, map.n_in())?;
    Ok(x.contiguous()?.apply_op1(MapMaxOp(map.clone()))?)
}

/// Rows per sample, shared by the global pooling ops.
struct Samples {
    ptr: Vec<usize>,
    rows: Vec<u32>,
    sample_of_row: Vec<u32>,
}

impl Samples {
    fn new(coords: &Coords) -> Self {
        let (ptr, rows) = coords.sample_rows();
        let sample_of_row = coords.coords().iter().map(|c| c[0] as u32).collect();
        Self {
            ptr,
            rows,
            sample_of_row,
        }
    }

    fn n(&self) -> usize {
        self.ptr.len() - 1
    }

    /// `[n_samples × c]` max (or mean) and, for max, the argmax rows.
    fn reduce(&self, x: &[f32], c: usize, max: bool) -> (Vec<f32>, Vec<u32>) {
        let mut y = vec![0.0f32; self.n() * c];
        let mut arg = vec![u32::MAX; if max { self.n() * c } else { 0 }];
        let rows = |b: usize| &self.rows[self.ptr[b]..self.ptr[b + 1]];
        if max {
            y.par_chunks_mut(c)
                .zip(arg.par_chunks_mut(c))
                .enumerate()
                .for_each(|(b, (y, arg))| {
                    y.fill(f32::NEG_INFINITY);
                    for &i in rows(b) {
                        let xi = &x[i as usize * c..(i as usize + 1) * c];
                        for ch in 0..c {
                            if xi[ch] > y[ch] || arg[ch] == u32::MAX {
                                y[ch] = xi[ch];
                                arg[ch] = i;
                            }
                        }
                    }
                    if rows(b).is_empty() {
                        y.fill(0.0);
                    }
                });
        } else {
            y.par_chunks_mut(c).enumerate().for_each(|(b, y)| {
                for &i in rows(b) {
                    let xi = &x[i as usize * c..(i as usize + 1) * c];
                    y.iter_mut().zip(xi).for_each(|(a, v)| *a += v);
                }
                let n = rows(b).len().max(1) as f32;
                y.iter_mut().for_each(|a| *a /= n);
            });
        }
        (y, arg)
    }
}

struct GlobalPoolOp {
    samples: Arc<Samples>,
    max: bool,
}

impl CustomOp1 for GlobalPoolOp {
    fn name(&self) -> &'static str {
        if self.max {
            "sparse-global-max-pool"
        } else {
            "sparse-global-avg-pool"
        }
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, (_, c)) = (contiguous_f32(s, l)?, cols(l)?);
        let (y, _) = self.samples.reduce(x, c, self.max);
        Ok((CpuStorage::F32(y), Shape::from((self.samples.n(), c))))
    }

    fn bwd(&self, x: &Tensor, _y: &Tensor, dy: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let op = GlobalPoolGradOp {
            samples: self.samples.clone(),
            max: self.max,
        };
        Ok(Some(x.apply_op2_no_bwd(&dy.contiguous()?, &op)?))
    }
}

struct GlobalPoolGradOp {
    samples: Arc<Samples>,
    max: bool,
}

impl CustomOp2 for GlobalPoolGradOp {
    fn name(&self) -> &'static str {
        "sparse-global-pool-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, dy, (n, c)) = (contiguous_f32(s1, l1)?, contiguous_f32(s2, l2)?, cols(l1)?);
        let s = &self.samples;
        if dy.len() != s.n() * c {
            bail!("global pool gradient: shape {:?}", l2.shape());
        }
        let arg = if self.max {
            s.reduce(x, c, true).1
        } else {
            Vec::new()
        };
        let mut dx = vec![0.0f32; n * c];
        dx.par_chunks_mut(c).enumerate().for_each(|(i, dx)| {
            let b = s.sample_of_row[i] as usize;
            let g = &dy[b * c..(b + 1) * c];
            if self.max {
                for ch in 0..c {
                    if arg[b * c + ch] == i as u32 {
                        dx[ch] = g[ch];
                    }
                }
            } else {
                let inv = 1.0 / (s.ptr[b + 1] - s.ptr[b]) as f32;
                dx.iter_mut().zip(g).for_each(|(d, g)| *d = g * inv);
            }
        });
        Ok((CpuStorage::F32(dx), l1.shape().clone()))
    }
}

fn global_pool(x: &Tensor, coords: &Coords, max: bool) -> Result<Tensor> {
    check_features(x, coords.len())?;
    let op = GlobalPoolOp {
        samples: Arc::new(Samples::new(coords)),
        max,
    };
    Ok(x.contiguous()?.apply_op1(op)?)
}

/// Channel-wise max over the voxels of each sample: `[n, C] → [coords.n_samples(), C]`
/// (0 for a sample without voxels).
pub fn global_max_pool(x: &Tensor, coords: &Coords) -> Result<Tensor> {
    global_pool(x, coords, true)
}

/// Channel-wise mean over the voxels of each sample: `[n, C] → [coords.n_samples(), C]`
/// (0 for a sample without voxels).
pub fn global_avg_pool(x: &Tensor, coords: &Coords) -> Result<Tensor> {
    global_pool(x, coords, false)
}
