//! Quick timing of the benchmarked PPO minibatch update without criterion:
//! `cargo run --release -p inhand-learners --example ppo_update_time -- [iterations]`.

use std::time::Instant;

use candle_core::Device;
use inhand_learners::bench_support::UpdateBench;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let iters: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let mut bench = UpdateBench::new(&Device::Cpu)?;
    for _ in 0..3 {
        bench.step()?;
    }
    let mut times = Vec::new();
    for _ in 0..iters {
        let t = Instant::now();
        bench.step()?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    println!(
        "candle PPO update: median {:.1} ms, min {:.1} ms over {iters} ({} threads)",
        times[iters / 2],
        times[0],
        rayon::current_num_threads()
    );
    Ok(())
}
