//! Deterministic weight initialization from a seed (candle's CPU RNG cannot be seeded).
//!
//! PyTorch's defaults: weights and GRU biases uniform in ±1/√fan_in, dense biases zero; the
//! policy-mean head is scaled by 0.01 so the first policy is near zero-mean; `log_std` takes the
//! configured constant.

use candle_core::{Result, Tensor};
use candle_nn::VarMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn name_hash(name: &str) -> u64 {
    // FNV-1a: stable across runs and platforms (std's hasher is randomized).
    name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Sets every variable of `varmap` from `seed` by its name.
pub fn initialize(varmap: &VarMap, seed: u64, init_log_std: f32) -> Result<()> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| candle_core::Error::Msg("poisoned varmap".into()))?;
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    for name in names {
        let var = &data[name];
        let dims = var.dims().to_vec();
        let count: usize = dims.iter().product();
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ name_hash(name));
        let values: Vec<f32> = if name.ends_with("log_std") || name.ends_with("log_std_head.bias") {
            vec![init_log_std; count]
        } else if name.ends_with(".bias") && !name.contains("gru.") {
            vec![0.0; count]
        } else {
            let fan_in = if name.contains("gru.") {
                // GRU tensors are [3H × in] / [3H]: PyTorch uses 1/√H for all of them.
                dims[0] / 3
            } else {
                dims[0]
            };
            let gain = if name.ends_with("mu.weight") || name.ends_with("log_std_head.weight") {
                0.01
            } else {
                1.0
            };
            let bound = gain / (fan_in.max(1) as f32).sqrt();
            (0..count).map(|_| rng.gen_range(-bound..=bound)).collect()
        };
        var.set(&Tensor::from_vec(values, dims, var.device())?)?;
    }
    Ok(())
}
