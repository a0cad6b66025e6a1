//! Sparse convolution and pooling against plain-loop dense references and finite differences.

use std::sync::Arc;

use candle_core::{Device, Tensor, Var};
use inhand_nn::sparse::{
    global_avg_pool, global_max_pool, sparse_conv, sparse_max_pool, Coords, KernelMap,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const G: i32 = 6;

/// Random active voxels in a `G³` grid per sample (density `p`), shifted by `shift`.
fn random_coords(rng: &mut ChaCha8Rng, samples: i32, p: f64, shift: i32) -> Coords {
    let mut c = Vec::new();
    for b in 0..samples {
        for x in 0..G {
            for y in 0..G {
                for z in 0..G {
                    if rng.gen_bool(p) {
                        c.push([b, x + shift, y - shift, z]);
                    }
                }
            }
        }
    }
    Coords::new(c).unwrap()
}

fn random_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.gen_range(-1.0f32..1.0)).collect()
}

/// Dense voxel grid lookup (no hashing): row of `(b, x, y, z)` or `None`.
struct Dense {
    rows: Vec<Option<usize>>,
    lo: i32,
    side: i32,
}

impl Dense {
    fn new(c: &Coords, lo: i32, side: i32, samples: usize) -> Self {
        let mut rows = vec![None; samples * (side * side * side) as usize];
        let mut d = Self {
            rows: Vec::new(),
            lo,
            side,
        };
        for (i, v) in c.coords().iter().enumerate() {
            let at = d.at(*v).unwrap();
            rows[at] = Some(i);
        }
        d.rows = rows;
        d
    }
    fn at(&self, v: [i32; 4]) -> Option<usize> {
        let (s, lo) = (self.side, self.lo);
        let inside = v[1..].iter().all(|&q| q >= lo && q < lo + s);
        inside.then(|| (((v[0] * s + v[1] - lo) * s + v[2] - lo) * s + v[3] - lo) as usize)
    }
    fn get(&self, v: [i32; 4]) -> Option<usize> {
        self.at(v).and_then(|a| self.rows.get(a).copied().flatten())
    }
}

/// Dense convolution at the output sites: `y[o] = Σ_k x[o·stride + δ_k]·W_k`, and the gradients
/// of `Σ y ⊙ r` with respect to x and W.
#[allow(clippy::too_many_arguments)]
fn dense_reference(
    dense: &Dense,
    x: &[f32],
    out: &Coords,
    offsets: &[[i32; 3]],
    stride: i32,
    w: &[f32],
    (ci, co): (usize, usize),
    r: &[f32],
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let mut y = vec![0.0; out.len() * co];
    let mut dx = vec![0.0; x.len()];
    let mut dw = vec![0.0; w.len()];
    for (o, v) in out.coords().iter().enumerate() {
        for (k, d) in offsets.iter().enumerate() {
            let p = [
                v[0],
                v[1] * stride + d[0],
                v[2] * stride + d[1],
                v[3] * stride + d[2],
            ];
            let Some(i) = dense.get(p) else { continue };
            for a in 0..ci {
                for b in 0..co {
                    let wk = w[(k * ci + a) * co + b];
                    y[o * co + b] += x[i * ci + a] * wk;
                    dx[i * ci + a] += r[o * co + b] * wk;
                    dw[(k * ci + a) * co + b] += x[i * ci + a] * r[o * co + b];
                }
            }
        }
    }
    (y, dx, dw)
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f32::max)
}

fn vec_of(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

/// Candle forward and gradients of `Σ conv(x, w) ⊙ r`.
fn candle_conv(
    map: &Arc<KernelMap>,
    x: &[f32],
    w: &[f32],
    (ci, co): (usize, usize),
    r: &[f32],
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let dev = Device::Cpu;
    let xv = Var::from_vec(x.to_vec(), (map.n_in(), ci), &dev).unwrap();
    let wv = Var::from_vec(w.to_vec(), (map.volume(), ci, co), &dev).unwrap();
    let rt = Tensor::from_vec(r.to_vec(), (map.n_out(), co), &dev).unwrap();
    let y = sparse_conv(xv.as_tensor(), wv.as_tensor(), map).unwrap();
    let g = (&y * rt).unwrap().sum_all().unwrap().backward().unwrap();
    (
        vec_of(&y),
        vec_of(g.get(xv.as_tensor()).unwrap()),
        vec_of(g.get(wv.as_tensor()).unwrap()),
    )
}

#[test]
fn submanifold_conv_matches_dense_conv_with_gradients() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let coords = random_coords(&mut rng, 3, 0.4, -2);
    let dense = Dense::new(&coords, -10, 30, 3);
    for (size, (ci, co)) in [(3usize, (4usize, 5usize)), (1, (3, 2)), (5, (2, 3))] {
        let map = KernelMap::submanifold(&coords, size).unwrap().into_shared();
        let x = random_vec(&mut rng, coords.len() * ci);
        let w = random_vec(&mut rng, map.volume() * ci * co);
        let r = random_vec(&mut rng, coords.len() * co);
        let (y, dx, dw) = candle_conv(&map, &x, &w, (ci, co), &r);
        let (ry, rdx, rdw) =
            dense_reference(&dense, &x, &coords, map.offsets(), 1, &w, (ci, co), &r);
        assert!(max_diff(&y, &ry) < 1e-4, "size {size}: forward");
        assert!(max_diff(&dx, &rdx) < 1e-4, "size {size}: input gradient");
        assert!(max_diff(&dw, &rdw) < 1e-4, "size {size}: weight gradient");
    }
}

#[test]
fn strided_conv_matches_dense_conv_with_gradients() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let coords = random_coords(&mut rng, 2, 0.3, -3);
    let (map, out) = KernelMap::downsample(&coords).unwrap();
    let map = map.into_shared();
    // Every output block holds at least one input, and every input is in its block.
    let dense = Dense::new(&coords, -10, 30, 2);
    for v in out.coords() {
        let any = map.offsets().iter().any(|d| {
            dense
                .get([v[0], 2 * v[1] + d[0], 2 * v[2] + d[1], 2 * v[3] + d[2]])
                .is_some()
        });
        assert!(any);
    }
    assert_eq!(map.n_pairs(), coords.len());
    let (ci, co) = (3, 4);
    let x = random_vec(&mut rng, coords.len() * ci);
    let w = random_vec(&mut rng, 8 * ci * co);
    let r = random_vec(&mut rng, out.len() * co);
    let (y, dx, dw) = candle_conv(&map, &x, &w, (ci, co), &r);
    let (ry, rdx, rdw) = dense_reference(&dense, &x, &out, map.offsets(), 2, &w, (ci, co), &r);
    assert!(max_diff(&y, &ry) < 1e-4);
    assert!(max_diff(&dx, &rdx) < 1e-4);
    assert!(max_diff(&dw, &rdw) < 1e-4);
}

/// Central differences of `loss` at a few coordinates of `v`, against `grad`.
fn check_fd(v: &[f32], grad: &[f32], loss: impl Fn(&[f32]) -> f64, picks: &[usize], tol: f64) {
    let eps = 1e-2f32;
    for &j in picks {
        let j = j % v.len();
        let (mut up, mut dn) = (v.to_vec(), v.to_vec());
        up[j] += eps;
        dn[j] -= eps;
        let fd = (loss(&up) - loss(&dn)) / (2.0 * f64::from(eps));
        assert!(
            (fd - f64::from(grad[j])).abs() < tol * (1.0 + fd.abs()),
            "element {j}: finite difference {fd}, gradient {}",
            grad[j]
        );
    }
}

#[test]
fn conv_gradients_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let coords = random_coords(&mut rng, 2, 0.25, 0);
    let (ci, co) = (2, 3);
    let sub = KernelMap::submanifold(&coords, 3).unwrap().into_shared();
    let (down, _) = KernelMap::downsample(&coords).unwrap();
    for map in [sub, down.into_shared()] {
        let x = random_vec(&mut rng, map.n_in() * ci);
        let w = random_vec(&mut rng, map.volume() * ci * co);
        let r = random_vec(&mut rng, map.n_out() * co);
        let (_, dx, dw) = candle_conv(&map, &x, &w, (ci, co), &r);
        let loss = |x: &[f32], w: &[f32]| {
            let (y, _, _) = candle_conv(&map, x, w, (ci, co), &r);
            y.iter().zip(&r).map(|(a, b)| f64::from(a * b)).sum::<f64>()
        };
        let picks: Vec<usize> = (0..12).map(|i| i * 37 + 5).collect();
        check_fd(&x, &dx, |x| loss(x, &w), &picks, 2e-3);
        check_fd(&w, &dw, |w| loss(&x, w), &picks, 2e-3);
    }
}

#[test]
fn batched_samples_do_not_mix_and_threads_do_not_change_results() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let one = random_coords(&mut rng, 1, 0.5, 0);
    let n = one.len();
    let mut both = one.coords().to_vec();
    both.extend(one.coords().iter().map(|c| [1, c[1], c[2], c[3]]));
    let both = Coords::new(both).unwrap();
    let (ci, co) = (3, 4);
    let x = random_vec(&mut rng, 2 * n * ci);
    let w = random_vec(&mut rng, 27 * ci * co);
    let r = random_vec(&mut rng, 2 * n * co);
    let map1 = KernelMap::submanifold(&one, 3).unwrap().into_shared();
    let map2 = KernelMap::submanifold(&both, 3).unwrap().into_shared();
    let (y, _, _) = candle_conv(&map2, &x, &w, (ci, co), &r);
    let (y0, _, _) = candle_conv(&map1, &x[..n * ci], &w, (ci, co), &r[..n * co]);
    let (y1, _, _) = candle_conv(&map1, &x[n * ci..], &w, (ci, co), &r[n * co..]);
    assert!(max_diff(&y[..n * co], &y0) < 1e-5);
    assert!(max_diff(&y[n * co..], &y1) < 1e-5);
    let pool = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
    };
    let a = pool(1).install(|| candle_conv(&map2, &x, &w, (ci, co), &r));
    let b = pool(3).install(|| candle_conv(&map2, &x, &w, (ci, co), &r));
    assert_eq!(a, b, "results depend on the thread count");
}

#[test]
fn bad_inputs_are_errors() {
    let coords = Coords::new(vec![[0, 0, 0, 0], [0, 1, 0, 0]]).unwrap();
    let map = KernelMap::submanifold(&coords, 3).unwrap().into_shared();
    let dev = Device::Cpu;
    let x = Tensor::zeros((3, 2), candle_core::DType::F32, &dev).unwrap();
    let w = Tensor::zeros((27, 2, 4), candle_core::DType::F32, &dev).unwrap();
    assert!(sparse_conv(&x, &w, &map).is_err());
    let x = Tensor::zeros((2, 3), candle_core::DType::F32, &dev).unwrap();
    assert!(sparse_conv(&x, &w, &map).is_err());
    let w8 = Tensor::zeros((8, 3, 4), candle_core::DType::F32, &dev).unwrap();
    assert!(sparse_conv(&x, &w8, &map).is_err());
    assert!(sparse_max_pool(
        &Tensor::zeros((5, 3), candle_core::DType::F32, &dev).unwrap(),
        &map
    )
    .is_err());
}

fn pool_and_grad(
    f: &dyn Fn(&Tensor) -> Tensor,
    x: &[f32],
    shape: (usize, usize),
    r: &[f32],
) -> (Vec<f32>, Vec<f32>) {
    let xv = Var::from_vec(x.to_vec(), shape, &Device::Cpu).unwrap();
    let y = f(xv.as_tensor());
    let rt = Tensor::from_vec(r.to_vec(), y.shape(), &Device::Cpu).unwrap();
    let g = (&y * rt).unwrap().sum_all().unwrap().backward().unwrap();
    (vec_of(&y), vec_of(g.get(xv.as_tensor()).unwrap()))
}

fn fd_loss(f: &dyn Fn(&Tensor) -> Tensor, x: &[f32], c: usize, r: &[f32]) -> f64 {
    let (y, _) = pool_and_grad(f, x, (x.len() / c, c), r);
    y.iter().zip(r).map(|(a, b)| f64::from(a * b)).sum::<f64>()
}

#[test]
fn pooling_matches_references_with_gradients() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let coords = random_coords(&mut rng, 3, 0.3, -1);
    let c = 3;
    let x = random_vec(&mut rng, coords.len() * c);
    let picks: Vec<usize> = (0..20).map(|i| i * 13 + 1).collect();

    // 2×2×2 max-pool against a dense block maximum.
    let (map, out) = KernelMap::downsample(&coords).unwrap();
    let map = map.into_shared();
    let dense = Dense::new(&coords, -10, 30, 3);
    let mut reference = vec![f32::NEG_INFINITY; out.len() * c];
    for (o, v) in out.coords().iter().enumerate() {
        for d in map.offsets() {
            let p = [v[0], 2 * v[1] + d[0], 2 * v[2] + d[1], 2 * v[3] + d[2]];
            if let Some(i) = dense.get(p) {
                for ch in 0..c {
                    reference[o * c + ch] = reference[o * c + ch].max(x[i * c + ch]);
                }
            }
        }
    }
    let r = random_vec(&mut rng, out.len() * c);
    let maxpool = |t: &Tensor| sparse_max_pool(t, &map).unwrap();
    let (y, dx) = pool_and_grad(&maxpool, &x, (coords.len(), c), &r);
    assert_eq!(y, reference);
    check_fd(&x, &dx, |x| fd_loss(&maxpool, x, c, &r), &picks, 2e-3);

    // Global max and mean per sample.
    let ns = coords.n_samples();
    let r = random_vec(&mut rng, ns * c);
    for max in [true, false] {
        let mut reference = vec![if max { f32::NEG_INFINITY } else { 0.0 }; ns * c];
        let mut count = vec![0.0f32; ns];
        for (i, v) in coords.coords().iter().enumerate() {
            let b = v[0] as usize;
            count[b] += 1.0;
            for ch in 0..c {
                let (acc, xi) = (&mut reference[b * c + ch], x[i * c + ch]);
                *acc = if max { acc.max(xi) } else { *acc + xi };
            }
        }
        if !max {
            for (j, v) in reference.iter_mut().enumerate() {
                *v /= count[j / c];
            }
        }
        let global = |t: &Tensor| {
            if max {
                global_max_pool(t, &coords).unwrap()
            } else {
                global_avg_pool(t, &coords).unwrap()
            }
        };
        let (y, dx) = pool_and_grad(&global, &x, (coords.len(), c), &r);
        assert!(max_diff(&y, &reference) < 1e-5, "max={max}");
        check_fd(&x, &dx, |x| fd_loss(&global, x, c, &r), &picks, 2e-3);
    }
}

/// A shell of radius 12 voxels in two samples: several tiles of rows, every code path.
#[test]
fn multi_tile_shell_matches_dense_conv() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut c = Vec::new();
    for b in 0..2 {
        for x in -14i32..=14 {
            for y in -14i32..=14 {
                for z in -14i32..=14 {
                    let r = ((x * x + y * y + z * z) as f32).sqrt();
                    if (r - 12.0).abs() < 0.9 && rng.gen_bool(0.9) {
                        c.push([b, x, y, z]);
                    }
                }
            }
        }
    }
    let coords = Coords::new(c).unwrap();
    assert!(coords.len() > 4 * 512, "{} voxels", coords.len());
    let dense = Dense::new(&coords, -20, 40, 2);
    let (ci, co) = (5, 7);
    let sub = KernelMap::submanifold(&coords, 3).unwrap().into_shared();
    let (down, out) = KernelMap::downsample(&coords).unwrap();
    for (map, out, stride) in [(sub, &coords, 1), (down.into_shared(), &out, 2)] {
        let x = random_vec(&mut rng, map.n_in() * ci);
        let w = random_vec(&mut rng, map.volume() * ci * co);
        let r = random_vec(&mut rng, map.n_out() * co);
        let (y, dx, dw) = candle_conv(&map, &x, &w, (ci, co), &r);
        let (ry, rdx, rdw) =
            dense_reference(&dense, &x, out, map.offsets(), stride, &w, (ci, co), &r);
        assert!(max_diff(&y, &ry) < 1e-4, "stride {stride}: forward");
        assert!(
            max_diff(&dx, &rdx) < 1e-4,
            "stride {stride}: input gradient"
        );
        assert!(
            max_diff(&dw, &rdw) < 2e-3,
            "stride {stride}: weight gradient"
        );
    }
}
