//! One PPO minibatch update on candle CPU with the fused kernels and taped backward passes
//! (forward + backward + Adam, see `inhand_learners::bench_support`):
//! - `mlp_4096x134_512-256-256`: 4096 × 134 inputs, 512-256-256 ELU actor and critic; compare
//!   with `scripts/ppo_update_torch.py`;
//! - `gru_64x50_512-256-256_gru256_256`: the paper's RNN over 64 sequences of 50 steps; compare
//!   with `scripts/ppo_update_gru_torch.py`.
//!
//! `cargo bench --bench ppo_update` (on the same machine as the PyTorch scripts).

use candle_core::Device;
use criterion::{criterion_group, criterion_main, Criterion};
use inhand_learners::bench_support::UpdateBench;

fn ppo_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("ppo_update");
    group.sample_size(20);
    let mut bench = UpdateBench::new(&Device::Cpu).expect("bench setup");
    group.bench_function("mlp_4096x134_512-256-256", |b| {
        b.iter(|| bench.step().expect("update"))
    });
    let mut bench = UpdateBench::recurrent(&Device::Cpu).expect("bench setup");
    group.bench_function("gru_64x50_512-256-256_gru256_256", |b| {
        b.iter(|| bench.step().expect("update"))
    });
    group.finish();
}

criterion_group!(benches, ppo_update);
criterion_main!(benches);
