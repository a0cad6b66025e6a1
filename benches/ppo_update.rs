//! One PPO minibatch update (4096 × 134 input, 512-256-256 ELU actor and critic, forward +
//! backward + Adam) on candle CPU with the fused kernels. Compare with
//! `scripts/ppo_update_torch.py` on the same machine: `cargo bench --bench ppo_update`.

use candle_core::Device;
use criterion::{criterion_group, criterion_main, Criterion};
use inhand_learners::bench_support::UpdateBench;

fn ppo_update(c: &mut Criterion) {
    let mut bench = UpdateBench::new(&Device::Cpu).expect("bench setup");
    let mut group = c.benchmark_group("ppo_update");
    group.sample_size(20);
    group.bench_function("mlp_4096x134_512-256-256", |b| {
        b.iter(|| bench.step().expect("update"))
    });
    group.finish();
}

criterion_group!(benches, ppo_update);
criterion_main!(benches);
