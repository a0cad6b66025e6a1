//! Vectorizable scalar loops compiled twice: once for AVX2 + FMA (picked at run time when the
//! CPU has them) and once for the portable x86-64 baseline. Rust's default target has no AVX, so
//! without the `target_feature` copies these loops would run at SSE2 width.

use std::sync::OnceLock;

/// Whether the CPU supports AVX2 and FMA (checked once).
pub fn has_avx2_fma() -> bool {
    static DETECTED: OnceLock<bool> = OnceLock::new();
    *DETECTED.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}

/// `exp(x)` for `x ≤ 0`, branch-free so that it vectorizes (Cody–Waite range reduction and a
/// degree-6 polynomial; relative error ≈ 2e-7, flushes to 0 below −87).
#[inline(always)]
pub fn exp_nonpositive(x: f32) -> f32 {
    let x = x.clamp(-87.0, 0.0);
    let n = (x * std::f32::consts::LOG2_E).round();
    let r = x - n * 0.693_145_75 - n * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (0.166_666_67
                    + r * (0.041_666_668 + r * (0.008_333_334 + r * 0.001_388_889)))));
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    p * scale
}

/// Logistic sigmoid through [`exp_nonpositive`] (vectorizes; relative error ≈ 3e-7).
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    // exp(−|x|) never overflows; the negative half is e/(1 + e), the positive 1/(1 + e).
    let e = exp_nonpositive(-x.abs());
    let s = 1.0 / (1.0 + e);
    if x >= 0.0 {
        s
    } else {
        e * s
    }
}

/// `tanh` through [`exp_nonpositive`] (vectorizes; relative error below 1e-6).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let e = exp_nonpositive(-2.0 * a);
    let large = (1.0 - e) / (1.0 + e);
    // Near 0, 1 − e cancels: the Taylor series to x⁹ is exact to f32 precision below 0.25.
    let a2 = a * a;
    let small = a
        * (1.0
            + a2 * (-1.0 / 3.0 + a2 * (2.0 / 15.0 + a2 * (-17.0 / 315.0 + a2 * (62.0 / 2835.0)))));
    let t = if a < 0.25 { small } else { large };
    t.copysign(x)
}

/// Defines `pub fn $name(args)` that runs `$body(args)` compiled for AVX2 + FMA when the CPU has
/// them, else for the baseline target. `$body` should be `#[inline(always)]` so that each copy
/// is compiled with its own target features.
macro_rules! dispatch {
    ($(#[$doc:meta])* $name:ident, $body:ident, ($($arg:ident : $ty:ty),*)) => {
        $(#[$doc])*
        pub fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) {
                    $body($($arg),*)
                }
                if $crate::kernels::simd::has_avx2_fma() {
                    // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
                    unsafe { avx2($($arg),*) };
                    return;
                }
            }
            $body($($arg),*)
        }
    };
}
pub(crate) use dispatch;

#[inline(always)]
fn bias_act_rows_body(z: &[f32], bias: &[f32], out: &mut [f32], elu: bool) {
    let cols = bias.len();
    for (zr, or) in z.chunks_exact(cols).zip(out.chunks_exact_mut(cols)) {
        if elu {
            for ((o, &zv), &b) in or.iter_mut().zip(zr).zip(bias) {
                let s = zv + b;
                let neg = exp_nonpositive(s) - 1.0;
                *o = if s > 0.0 { s } else { neg };
            }
        } else {
            for ((o, &zv), &b) in or.iter_mut().zip(zr).zip(bias) {
                *o = zv + b;
            }
        }
    }
}

dispatch!(
    /// `out = act(z + bias)` row by row (`act` = ELU with α = 1, or identity).
    bias_act_rows, bias_act_rows_body, (z: &[f32], bias: &[f32], out: &mut [f32], elu: bool)
);

#[inline(always)]
fn bias_elu_rows_in_place_body(z: &mut [f32], bias: &[f32]) {
    for row in z.chunks_exact_mut(bias.len()) {
        for (v, &b) in row.iter_mut().zip(bias) {
            let s = *v + b;
            let neg = exp_nonpositive(s) - 1.0;
            *v = if s > 0.0 { s } else { neg };
        }
    }
}

dispatch!(
    /// `z = ELU(z + bias)` row by row, in place.
    bias_elu_rows_in_place, bias_elu_rows_in_place_body, (z: &mut [f32], bias: &[f32])
);

#[inline(always)]
fn elu_grad_body(y: &[f32], grad: &[f32], out: &mut [f32]) {
    for ((o, &yv), &g) in out.iter_mut().zip(y).zip(grad) {
        // ELU'(s) = 1 for s > 0, exp(s) = y + 1 otherwise: computed from the output.
        *o = if yv > 0.0 { g } else { g * (yv + 1.0) };
    }
}

dispatch!(
    /// `out = grad · ELU'(s)` expressed with the ELU output `y`.
    elu_grad, elu_grad_body, (y: &[f32], grad: &[f32], out: &mut [f32])
);

#[inline(always)]
fn add_rows_into_body(x: &[f32], acc: &mut [f32]) {
    let cols = acc.len();
    for row in x.chunks_exact(cols) {
        for (a, &v) in acc.iter_mut().zip(row) {
            *a += v;
        }
    }
}

dispatch!(
    /// `acc[c] += Σ_r x[r, c]`.
    add_rows_into, add_rows_into_body, (x: &[f32], acc: &mut [f32])
);

#[inline(always)]
fn sum_squares_body(x: &[f32], out: &mut f64) {
    // Eight lanes of f32 partial sums vectorize; the lanes are summed in f64.
    let mut lanes = [0.0f32; 8];
    let mut chunks = x.chunks_exact(8);
    for c in &mut chunks {
        for k in 0..8 {
            lanes[k] += c[k] * c[k];
        }
    }
    let tail: f32 = chunks.remainder().iter().map(|v| v * v).sum();
    *out = lanes.iter().map(|&v| v as f64).sum::<f64>() + tail as f64;
}

dispatch!(
    /// `out = Σ x²`.
    sum_squares, sum_squares_body, (x: &[f32], out: &mut f64)
);

/// Constants of one Adam step (bias corrections folded in).
#[derive(Clone, Copy, Debug)]
pub struct AdamStep {
    /// First-moment decay β₁.
    pub beta1: f32,
    /// Second-moment decay β₂.
    pub beta2: f32,
    /// `lr · sqrt(1 − β₂ᵗ) / (1 − β₁ᵗ)`.
    pub step_size: f32,
    /// `eps · sqrt(1 − β₂ᵗ)`, so that the update equals PyTorch's `m̂ / (sqrt(v̂) + eps)`.
    pub eps_hat: f32,
    /// Gradient scale (global-norm clipping).
    pub grad_scale: f32,
}

#[inline(always)]
fn adam_body(param: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32], s: AdamStep) {
    for (((p, &g), m), v) in param
        .iter_mut()
        .zip(grad)
        .zip(m.iter_mut())
        .zip(v.iter_mut())
    {
        let g = g * s.grad_scale;
        *m = s.beta1 * *m + (1.0 - s.beta1) * g;
        *v = s.beta2 * *v + (1.0 - s.beta2) * g * g;
        *p -= s.step_size * *m / (v.sqrt() + s.eps_hat);
    }
}

dispatch!(
    /// One Adam update of a slice.
    adam, adam_body, (param: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32], s: AdamStep)
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_is_accurate() {
        let mut worst = 0.0f32;
        for i in 0..=20000 {
            let x = -30.0 * i as f32 / 20000.0;
            let rel = (exp_nonpositive(x) - x.exp()).abs() / x.exp();
            worst = worst.max(rel);
        }
        assert!(worst < 1e-6, "worst relative error {worst}");
        assert_eq!(exp_nonpositive(-200.0), 0.0f32.max(exp_nonpositive(-200.0)));
        assert!(exp_nonpositive(-200.0) < 1e-37);
    }

    #[test]
    fn fast_sigmoid_and_tanh_are_accurate() {
        let (mut worst_s, mut worst_t) = (0.0f64, 0.0f64);
        for i in -40000..=40000 {
            // Fine steps near 0, out to ±60.
            let x = i as f32 * 5e-4 * (1.0 + (i as f32).abs() * 5e-5);
            let s = 1.0 / (1.0 + (-(x as f64)).exp());
            worst_s = worst_s.max((sigmoid(x) as f64 - s).abs() / s);
            let t = (x as f64).tanh();
            if t != 0.0 {
                worst_t = worst_t.max((tanh(x) as f64 - t).abs() / t.abs());
            }
        }
        assert!(worst_s < 1e-6, "sigmoid: worst relative error {worst_s}");
        assert!(worst_t < 1e-6, "tanh: worst relative error {worst_t}");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(100.0), 1.0);
        assert_eq!(tanh(-100.0), -1.0);
        assert!(sigmoid(-200.0) < 1e-37);
    }
}
