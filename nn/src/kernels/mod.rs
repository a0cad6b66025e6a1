//! Fused, multithreaded CPU kernels for the hot spots of a PPO update.
//!
//! candle's CPU elementwise ops and reductions run on one thread and allocate per op; the profile
//! of a 4096-row minibatch showed bias + ELU (forward and backward), the bias-gradient column sum
//! and Adam as the costs outside the matrix products. Each is one pass here, split over rayon in
//! fixed-size row chunks: partial sums are combined in chunk order, so results do not depend on
//! how many threads ran them (same seed + same code → same numbers).

pub mod gru_cell;
pub mod matmul;
pub mod ops;
pub mod simd;

use rayon::prelude::*;

/// Rows per parallel task: big enough to amortize scheduling, small enough to balance 2–64 cores.
const ROWS_PER_TASK: usize = 64;
/// Elements per parallel task for flat (1-d) kernels.
const ELEMS_PER_TASK: usize = 1 << 15;

/// `out = act(z + bias)` for a row-major `[rows × bias.len()]` matrix.
pub fn bias_act(z: &[f32], bias: &[f32], out: &mut [f32], elu: bool) {
    let chunk = ROWS_PER_TASK * bias.len().max(1);
    out.par_chunks_mut(chunk)
        .zip(z.par_chunks(chunk))
        .for_each(|(o, zc)| simd::bias_act_rows(zc, bias, o, elu));
}

/// `z = ELU(z + bias)` in place for a row-major `[rows × bias.len()]` matrix.
pub fn bias_elu_in_place(z: &mut [f32], bias: &[f32]) {
    let chunk = ROWS_PER_TASK * bias.len().max(1);
    z.par_chunks_mut(chunk)
        .for_each(|c| simd::bias_elu_rows_in_place(c, bias));
}

/// `out = grad · ELU'(·)` from the ELU output `y`.
pub fn elu_backward(y: &[f32], grad: &[f32], out: &mut [f32]) {
    out.par_chunks_mut(ELEMS_PER_TASK)
        .zip(
            y.par_chunks(ELEMS_PER_TASK)
                .zip(grad.par_chunks(ELEMS_PER_TASK)),
        )
        .for_each(|(o, (yc, gc))| simd::elu_grad(yc, gc, o));
}

/// Column sums of a row-major `[rows × cols]` matrix, independent of the thread count.
pub fn column_sum(x: &[f32], cols: usize) -> Vec<f32> {
    if cols == 0 {
        return Vec::new();
    }
    let chunk = ROWS_PER_TASK * cols;
    let partials: Vec<Vec<f32>> = x
        .par_chunks(chunk)
        .map(|c| {
            let mut acc = vec![0.0f32; cols];
            simd::add_rows_into(c, &mut acc);
            acc
        })
        .collect();
    let mut total = vec![0.0f32; cols];
    for p in &partials {
        for (t, v) in total.iter_mut().zip(p) {
            *t += v;
        }
    }
    total
}

/// `Σ x²` in f64, independent of the thread count.
pub fn sum_squares(x: &[f32]) -> f64 {
    let partials: Vec<f64> = x
        .par_chunks(ELEMS_PER_TASK)
        .map(|c| {
            let mut s = 0.0;
            simd::sum_squares(c, &mut s);
            s
        })
        .collect();
    partials.iter().sum()
}

/// One Adam step over a flat parameter slice (multithreaded).
pub fn adam(param: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32], step: simd::AdamStep) {
    param
        .par_chunks_mut(ELEMS_PER_TASK)
        .zip(grad.par_chunks(ELEMS_PER_TASK))
        .zip(
            m.par_chunks_mut(ELEMS_PER_TASK)
                .zip(v.par_chunks_mut(ELEMS_PER_TASK)),
        )
        .for_each(|((p, g), (mc, vc))| simd::adam(p, g, mc, vc, step));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_sum_and_sum_squares_match_naive() {
        let rows = 300;
        let cols = 7;
        let x: Vec<f32> = (0..rows * cols)
            .map(|i| ((i * 37) % 11) as f32 - 5.0)
            .collect();
        let sums = column_sum(&x, cols);
        for c in 0..cols {
            let naive: f32 = (0..rows).map(|r| x[r * cols + c]).sum();
            assert_eq!(sums[c], naive);
        }
        let naive: f64 = x.iter().map(|v| (*v as f64).powi(2)).sum();
        assert!((sum_squares(&x) - naive).abs() < 1e-6);
    }

    #[test]
    fn bias_elu_forward_and_backward() {
        let z = vec![-2.0f32, -0.1, 0.0, 0.5, 3.0, -30.0];
        let bias = vec![0.5f32, -0.5, 0.0];
        let mut y = vec![0.0; 6];
        bias_act(&z, &bias, &mut y, true);
        let mut in_place = z.clone();
        bias_elu_in_place(&mut in_place, &bias);
        assert_eq!(in_place, y);
        for i in 0..6 {
            let s = z[i] + bias[i % 3];
            let want = if s > 0.0 { s } else { s.exp() - 1.0 };
            assert!((y[i] - want).abs() < 1e-6, "{i}: {} vs {want}", y[i]);
        }
        let g = vec![1.0f32; 6];
        let mut dz = vec![0.0; 6];
        elu_backward(&y, &g, &mut dz);
        for i in 0..6 {
            let s = z[i] + bias[i % 3];
            let want = if s > 0.0 { 1.0 } else { s.exp() };
            assert!((dz[i] - want).abs() < 1e-6);
        }
    }
}
