//! Quick timing of the benchmarked PPO minibatch updates without criterion:
//! `cargo run --release -p inhand-learners --example ppo_update_time -- [--gru] [--graph]
//! [iterations]`. `--gru` times the recurrent update (the paper's RNN over 50-step sequences,
//! see `inhand_learners::bench_support`) instead of the feed-forward one; `--graph` runs the
//! backward pass through candle's autograd graph instead of the taped passes.

use std::time::Instant;

use candle_core::Device;
use inhand_learners::bench_support::{UpdateBench, SEQUENCES, SEQ_STEPS};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| args.iter().any(|a| a == name);
    let (gru, graph) = (flag("--gru"), flag("--graph"));
    let iters: usize = match args.iter().find(|a| !a.starts_with("--")) {
        Some(s) => s
            .parse()
            .map_err(|_| format!("not an iteration count: {s}"))?,
        None => 20,
    };
    if iters == 0 {
        return Err("iterations must be ≥ 1".into());
    }
    let mut bench = if gru {
        UpdateBench::recurrent(&Device::Cpu)?
    } else {
        UpdateBench::new(&Device::Cpu)?
    };
    let mut step = || {
        if graph {
            bench.step_graph()
        } else {
            bench.step()
        }
    };
    for _ in 0..3 {
        step()?;
    }
    let mut times = Vec::new();
    for _ in 0..iters {
        let t = Instant::now();
        step()?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let what = match (gru, graph) {
        (false, false) => "PPO update".to_string(),
        (false, true) => "PPO update (autograd graph)".to_string(),
        (true, g) => format!(
            "recurrent PPO update ({SEQUENCES} × {SEQ_STEPS} steps{})",
            if g { ", autograd graph" } else { "" }
        ),
    };
    println!(
        "candle {what}: median {:.1} ms, min {:.1} ms over {iters} ({} threads)",
        times[iters / 2],
        times[0],
        rayon::current_num_threads()
    );
    Ok(())
}
