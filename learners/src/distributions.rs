//! Diagonal Gaussian: log-probability, entropy, KL divergence (tensor versions for losses, host
//! versions for acting).

use candle_core::{Result, Tensor};

const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// `Σ_k log N(a_k; μ_k, σ_k)` per row. `log_std` broadcasts (`[1 × A]` or `[rows × A]`).
pub fn log_prob(actions: &Tensor, mean: &Tensor, log_std: &Tensor) -> Result<Tensor> {
    let z = (actions - mean)?.broadcast_mul(&log_std.neg()?.exp()?)?;
    let per_dim = ((z.sqr()? * -0.5)?.broadcast_sub(log_std)? - HALF_LN_2PI)?;
    per_dim.sum(1)
}

/// Entropy per row (`[rows]`, or `[1]` for a broadcast log-std).
pub fn entropy(log_std: &Tensor) -> Result<Tensor> {
    (log_std + (0.5 + HALF_LN_2PI))?.sum(1)
}

/// `KL(p ‖ q)` per row for Gaussians p (target, e.g. teacher) and q (e.g. student).
pub fn kl(
    p_mean: &Tensor,
    p_log_std: &Tensor,
    q_mean: &Tensor,
    q_log_std: &Tensor,
) -> Result<Tensor> {
    let p_var = (p_log_std * 2.0)?.exp()?;
    let q_inv_var = (q_log_std * -2.0)?.exp()?;
    let diff2 = (p_mean - q_mean)?.sqr()?;
    let ratio = diff2.broadcast_add(&p_var)?.broadcast_mul(&q_inv_var)?;
    let per_dim = ((q_log_std.broadcast_sub(p_log_std)? + (ratio * 0.5)?)? - 0.5)?;
    per_dim.sum(1)
}

/// Host log-probability of one row.
pub fn log_prob_row(action: &[f32], mean: &[f32], log_std: &[f32]) -> f32 {
    let mut total = 0.0f64;
    for k in 0..action.len() {
        let z = (action[k] - mean[k]) as f64 * (-(log_std[k] as f64)).exp();
        total += -0.5 * z * z - log_std[k] as f64 - HALF_LN_2PI;
    }
    total as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn closed_forms() {
        let d = Device::Cpu;
        let a = Tensor::new(&[[0.5f32, -1.0]], &d).unwrap();
        let m = Tensor::new(&[[0.0f32, 0.0]], &d).unwrap();
        let s = Tensor::new(&[[0.0f32, (2.0f32).ln()]], &d).unwrap();
        let lp = log_prob(&a, &m, &s).unwrap().to_vec1::<f32>().unwrap()[0];
        let want = -0.125 - HALF_LN_2PI as f32 + (-0.125 - 2f32.ln() - HALF_LN_2PI as f32);
        assert!((lp - want).abs() < 1e-5);
        assert!((log_prob_row(&[0.5, -1.0], &[0.0, 0.0], &[0.0, 2f32.ln()]) - want).abs() < 1e-5);
        let zero = kl(&m, &s, &m, &s).unwrap().to_vec1::<f32>().unwrap()[0];
        assert!(zero.abs() < 1e-6);
        // KL(N(0,1) ‖ N(1,1)) = 0.5 per dim.
        let one = Tensor::new(&[[1.0f32, 1.0]], &d).unwrap();
        let z2 = Tensor::zeros((1, 2), candle_core::DType::F32, &d).unwrap();
        let k = kl(&m, &z2, &one, &z2).unwrap().to_vec1::<f32>().unwrap()[0];
        assert!((k - 1.0).abs() < 1e-6);
        let h = entropy(&z2).unwrap().to_vec1::<f32>().unwrap()[0];
        assert!((h as f64 - 2.0 * (0.5 + HALF_LN_2PI)).abs() < 1e-5);
    }
}
