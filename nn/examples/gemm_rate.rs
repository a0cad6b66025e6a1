//! GEMM FLOP rate of the matrix products inside one PPO minibatch update — the limit the update
//! is measured against (`benches/ppo_update.rs`, `scripts/ppo_parity.sh`). For each layer of a
//! 134-512-256-256-20 trunk on 4096 rows it times the forward product `x·W` and the two
//! backward products `xᵀ·dy` (weight gradient) and `dy·Wᵀ` (input gradient), best of 15, through
//! the same `matmul` the trunks train with:
//! `cargo run --release -p inhand-nn --example gemm_rate`.

use std::time::Instant;

use inhand_nn::kernels::matmul::{matmul, MatRef};

const ROWS: usize = 4096;
const WIDTHS: [usize; 5] = [134, 512, 256, 256, 20];

fn best_of(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::MAX, f64::min)
}

fn main() {
    inhand_nn::threads::configure(0);
    let filled =
        |n: usize| -> Vec<f32> { (0..n).map(|i| ((i % 97) as f32 - 48.0) / 97.0).collect() };
    let (mut total_flops, mut total_s) = (0.0f64, 0.0f64);
    for pair in WIDTHS.windows(2) {
        let (k, n) = (pair[0], pair[1]);
        let (x, w, dy) = (filled(ROWS * k), filled(k * n), filled(ROWS * n));
        let (mut out, mut d_w, mut d_x) =
            (vec![0.0; ROWS * n], vec![0.0; k * n], vec![0.0; ROWS * k]);
        let flops = 2.0 * (ROWS * k * n) as f64;
        let mut report = |name: &str, s: f64| {
            total_flops += flops;
            total_s += s;
            println!(
                "{k:>4}->{n:<4} {name:<10} {:6.2} ms {:6.1} GFLOP/s",
                s * 1e3,
                flops / s / 1e9
            );
        };
        let s = best_of(15, || {
            matmul(
                &mut out,
                MatRef::new(&x, ROWS, k),
                MatRef::new(&w, k, n),
                false,
            )
        });
        report("x·W", s);
        let s = best_of(15, || {
            matmul(
                &mut d_w,
                MatRef::new(&x, ROWS, k).t(),
                MatRef::new(&dy, ROWS, n),
                false,
            )
        });
        report("xᵀ·dy", s);
        if k != WIDTHS[0] {
            // The first layer's input gradient is never needed.
            let s = best_of(15, || {
                matmul(
                    &mut d_x,
                    MatRef::new(&dy, ROWS, n),
                    MatRef::new(&w, k, n).t(),
                    false,
                )
            });
            report("dy·Wᵀ", s);
        }
    }
    println!(
        "one trunk, forward + backward: {:.2} GFLOP in {:.1} ms = {:.1} GFLOP/s ({} threads)",
        total_flops / 1e9,
        total_s * 1e3,
        total_flops / total_s / 1e9,
        rayon::current_num_threads()
    );
}
