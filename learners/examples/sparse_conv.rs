//! Sparse convolution benchmark: one 3×3×3 submanifold layer, 32→32 channels, on 20 k voxels
//! of a random spherical shell (radius 0.1 m, 3 mm voxels), forward and forward + backward, on 1
//! and 2 threads; effective GFLOP/s (2·pairs·C_in·C_out per pass) against the dense GEMM rate of
//! the same product size measured in the same process:
//! `cargo run --release -p inhand-learners --example sparse_conv`.

use std::time::Instant;

use candle_core::{Device, Tensor, Var};
use inhand_learners::kernels::matmul::{matmul, MatRef};
use inhand_learners::sparse::conv::{forward_kernel, input_grad_kernel, weight_grad_kernel};
use inhand_learners::sparse::{sparse_conv, Coords, KernelMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const VOXELS: usize = 20_000;
const VOXEL_M: f32 = 0.003;
const RADIUS_M: f32 = 0.1;
const C: usize = 32;
const RUNS: usize = 10;

fn best_of(mut f: impl FnMut()) -> f64 {
    f();
    (0..RUNS)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::MAX, f64::min)
}

/// Random points in a 6 mm thick shell until `VOXELS` voxels are occupied.
fn shell(rng: &mut ChaCha8Rng) -> Coords {
    let mut points = Vec::new();
    loop {
        for _ in 0..5000 {
            let d: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0f32..1.0));
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-6);
            let r = RADIUS_M + rng.gen_range(-VOXEL_M..VOXEL_M);
            points.push(d.map(|q| q / n * r));
        }
        let c = Coords::from_points(&[&points], VOXEL_M).expect("voxelize");
        if c.len() >= VOXELS {
            return Coords::new(c.coords()[..VOXELS].to_vec()).expect("coords");
        }
    }
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let coords = shell(&mut rng);
    let t = Instant::now();
    let map = KernelMap::submanifold(&coords, 3)
        .expect("map")
        .into_shared();
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let pairs = map.n_pairs();
    let flops = 2.0 * (pairs * C * C) as f64;
    println!(
        "{} voxels, {} pairs ({:.1} neighbours/voxel), kernel map built in {:.1} ms; \
         one pass = {:.3} GFLOP",
        coords.len(),
        pairs,
        pairs as f64 / coords.len() as f64,
        build_ms,
        flops / 1e9
    );
    let fill = |n: usize, rng: &mut ChaCha8Rng| -> Vec<f32> {
        (0..n).map(|_| rng.gen_range(-1.0f32..1.0)).collect()
    };
    let (x, w, dy) = (
        fill(VOXELS * C, &mut rng),
        fill(27 * C * C, &mut rng),
        fill(VOXELS * C, &mut rng),
    );
    let (a, b) = (fill(pairs * C, &mut rng), fill(C * C, &mut rng));
    let dev = Device::Cpu;
    let xv = Var::from_vec(x.clone(), (VOXELS, C), &dev).expect("x");
    let wv = Var::from_vec(w.clone(), (27, C, C), &dev).expect("w");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut out = vec![0.0f32; pairs * C];
            let gemm = best_of(|| {
                matmul(
                    &mut out,
                    MatRef::new(&a, pairs, C),
                    MatRef::new(&b, C, C),
                    false,
                )
            });
            let (mut y, mut dx, mut dw) = (
                vec![0.0f32; VOXELS * C],
                vec![0.0f32; VOXELS * C],
                vec![0.0f32; 27 * C * C],
            );
            let fwd = best_of(|| forward_kernel(&map, &x, &w, &mut y, (C, C)).expect("fwd"));
            let bx = best_of(|| input_grad_kernel(&map, &dy, &w, &mut dx, (C, C)).expect("dx"));
            let bw = best_of(|| weight_grad_kernel(&map, &x, &dy, &mut dw, (C, C)).expect("dw"));
            let candle_fwd = best_of(|| {
                sparse_conv(xv.as_tensor(), wv.as_tensor(), &map).expect("conv");
            });
            let candle_both = best_of(|| {
                let y: Tensor = sparse_conv(xv.as_tensor(), wv.as_tensor(), &map).expect("conv");
                y.backward().expect("backward");
            });
            let rate = |s: f64, passes: f64| passes * flops / s / 1e9;
            let g = rate(gemm, 1.0);
            println!("--- {threads} thread(s) ---");
            println!(
                "dense GEMM [{pairs}×{C}]·[{C}×{C}]: {:6.2} ms {:6.1} GFLOP/s",
                gemm * 1e3,
                g
            );
            for (name, s, passes) in [
                ("forward kernel", fwd, 1.0),
                ("input-grad kernel", bx, 1.0),
                ("weight-grad kernel", bw, 1.0),
                ("candle forward", candle_fwd, 1.0),
                ("candle forward+backward", candle_both, 3.0),
            ] {
                println!(
                    "{name:<24} {:6.2} ms {:6.1} GFLOP/s ({:3.0} % of GEMM)",
                    s * 1e3,
                    rate(s, passes),
                    100.0 * rate(s, passes) / g
                );
            }
        });
    }
    println!("peer: spconv 2.3.8 CPU forward, same layer and size, 2 threads: 16.5-19 ms");
}
