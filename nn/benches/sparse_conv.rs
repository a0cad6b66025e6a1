//! The sparse engine on the shell of `examples/sparse_conv.rs` (20 k voxels of a 0.1 m sphere at
//! 3 mm, 32 → 32 channels, a 3×3×3 submanifold layer): the kernel map, the forward op and
//! forward + backward. Each row is compared with the dense GEMM of the same FLOPs in the same
//! run (`dense_gemm_same_flops`), the engine's ceiling on this machine:
//! `cargo bench -p inhand-nn --bench sparse_conv`.

use candle_core::{Device, Var};
use criterion::{criterion_group, criterion_main, Criterion};
use inhand_nn::kernels::matmul::{matmul, MatRef};
use inhand_nn::sparse::{sparse_conv, KernelMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[path = "support/shell.rs"]
mod shell;
use shell::{shell, VOXELS};

const CHANNELS: usize = 32;

fn sparse_engine(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let coords = shell(&mut rng);
    let map = KernelMap::submanifold(&coords, 3)
        .expect("map")
        .into_shared();
    let dev = Device::Cpu;
    let values = |n: usize, rng: &mut ChaCha8Rng| -> Vec<f32> {
        (0..n).map(|_| rng.gen_range(-1.0f32..1.0)).collect()
    };
    let x = Var::from_vec(
        values(VOXELS * CHANNELS, &mut rng),
        (VOXELS, CHANNELS),
        &dev,
    )
    .expect("x");
    let w = Var::from_vec(
        values(27 * CHANNELS * CHANNELS, &mut rng),
        (27, CHANNELS, CHANNELS),
        &dev,
    )
    .expect("w");
    // The dense product with the layer's multiply-adds: pairs × C_in × C_out.
    let rows = map.n_pairs();
    let (a, b) = (
        values(rows * CHANNELS, &mut rng),
        values(CHANNELS * CHANNELS, &mut rng),
    );
    let mut out = vec![0.0f32; rows * CHANNELS];

    let mut group = c.benchmark_group("sparse_conv_20k_voxels_32ch");
    group.sample_size(20);
    group.bench_function("kernel_map", |bench| {
        bench.iter(|| KernelMap::submanifold(&coords, 3).expect("map"))
    });
    group.bench_function("forward", |bench| {
        bench.iter(|| sparse_conv(x.as_tensor(), w.as_tensor(), &map).expect("conv"))
    });
    group.bench_function("forward_backward", |bench| {
        bench.iter(|| {
            let y = sparse_conv(x.as_tensor(), w.as_tensor(), &map).expect("conv");
            y.backward().expect("backward")
        })
    });
    group.bench_function("dense_gemm_same_flops", |bench| {
        bench.iter(|| {
            matmul(
                &mut out,
                MatRef::new(&a, rows, CHANNELS),
                MatRef::new(&b, CHANNELS, CHANNELS),
                false,
            )
        })
    });
    group.finish();
}

criterion_group!(benches, sparse_engine);
criterion_main!(benches);
