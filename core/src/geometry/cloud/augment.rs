//! The paper's point-cloud augmentations (appendix "Vision noise") and optional depth noise.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::{CloudError, PointCloud};

/// The four augmentations of the paper, each applied to a whole cloud with its own probability
/// (paper: 0.4 each, independently, per cloud and step). Lengths in m.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentConfig {
    /// RandomTrans: probability of shifting the cloud by a vector uniform in
    /// `[−translate_m, translate_m]³`.
    pub translate_prob: f64,
    /// RandomTrans: largest shift per axis, m (paper: 0.04).
    pub translate_m: f64,
    /// JitterPoints: probability of jittering `jitter_fraction` of the points (chosen at
    /// random) by per-coordinate `N(0, jitter_std_m²)` truncated to `±jitter_clip_m`.
    pub jitter_prob: f64,
    /// JitterPoints: fraction of the points jittered, in `[0, 1]`.
    pub jitter_fraction: f64,
    /// JitterPoints: standard deviation of the per-coordinate jitter, m.
    pub jitter_std_m: f64,
    /// JitterPoints: the jitter is truncated to `±jitter_clip_m`, m.
    pub jitter_clip_m: f64,
    /// RandomDropout: probability of dropping points, each with a ratio drawn uniform in
    /// `[0, dropout_max_ratio]`.
    pub dropout_prob: f64,
    /// RandomDropout: largest fraction of points dropped, in `[0, 1]`.
    pub dropout_max_ratio: f64,
    /// JitterColor: probability of colour jitter, which then applies each of its three parts
    /// independently with `colour_part_prob`: (1) brightness (×U[1 − b, 1 + b], b =
    /// `brightness`) and per-channel offsets (U[−rgb_shift, rgb_shift]); (2) turning
    /// `gray_fraction` of the points gray; (3) contrast about the mean colour (×U[1 − c,
    /// 1 + c], c = `contrast`). Colours stay in `[0, 1]`.
    pub colour_prob: f64,
    /// JitterColor: probability of each of its three parts, in `[0, 1]`.
    pub colour_part_prob: f64,
    /// JitterColor: brightness factor half-width `b` (×U[1 − b, 1 + b]).
    pub brightness: f64,
    /// JitterColor: largest per-channel colour offset, in colour units `[0, 1]`.
    pub rgb_shift: f64,
    /// JitterColor: fraction of the points turned gray.
    pub gray_fraction: f64,
    /// JitterColor: contrast factor half-width `c` (×U[1 − c, 1 + c]).
    pub contrast: f64,
    /// Whether the goal's points are augmented with the scene's (the paper augments the
    /// policy's whole input cloud).
    pub include_goal: bool,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        Self {
            translate_prob: 0.4,
            translate_m: 0.04,
            jitter_prob: 0.4,
            jitter_fraction: 0.1,
            jitter_std_m: 0.01,
            jitter_clip_m: 0.015,
            dropout_prob: 0.4,
            dropout_max_ratio: 0.4,
            colour_prob: 0.4,
            colour_part_prob: 0.3,
            brightness: 0.2,
            rgb_shift: 0.05,
            gray_fraction: 0.3,
            contrast: 0.2,
            include_goal: true,
        }
    }
}

impl AugmentConfig {
    /// No augmentation at all.
    pub fn off() -> Self {
        Self {
            translate_prob: 0.0,
            jitter_prob: 0.0,
            dropout_prob: 0.0,
            colour_prob: 0.0,
            ..Self::default()
        }
    }

    pub(super) fn validate(&self) -> Result<(), CloudError> {
        let unit = [
            ("translate_prob", self.translate_prob),
            ("jitter_prob", self.jitter_prob),
            ("jitter_fraction", self.jitter_fraction),
            ("dropout_prob", self.dropout_prob),
            ("dropout_max_ratio", self.dropout_max_ratio),
            ("colour_prob", self.colour_prob),
            ("colour_part_prob", self.colour_part_prob),
            ("brightness", self.brightness),
            ("gray_fraction", self.gray_fraction),
            ("contrast", self.contrast),
            ("rgb_shift", self.rgb_shift),
        ];
        for (what, v) in unit {
            if !(0.0..=1.0).contains(&v) {
                return Err(CloudError::InvalidConfig(format!(
                    "augment.{what} must lie in [0, 1], got {v}"
                )));
            }
        }
        let lengths = [
            ("translate_m", self.translate_m),
            ("jitter_std_m", self.jitter_std_m),
            ("jitter_clip_m", self.jitter_clip_m),
        ];
        for (what, v) in lengths {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(CloudError::InvalidConfig(format!(
                    "augment.{what} must lie in [0, 1] m, got {v}"
                )));
            }
        }
        Ok(())
    }
}

/// Which augmentations one call of [`augment`] applied.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Applied {
    /// RandomTrans was applied.
    pub translate: bool,
    /// JitterPoints was applied.
    pub jitter: bool,
    /// RandomDropout was applied.
    pub dropout: bool,
    /// JitterColor was applied.
    pub colour: bool,
}

/// Applies the augmentations drawn with their probabilities, in the order translate, jitter,
/// dropout, colour. With every probability 0 the cloud is untouched and no random number is
/// drawn.
pub fn augment<R: Rng + ?Sized>(
    cloud: &mut PointCloud,
    config: &AugmentConfig,
    rng: &mut R,
) -> Result<Applied, CloudError> {
    config.validate()?;
    let draw = |p: f64, rng: &mut R| p > 0.0 && rng.gen::<f64>() < p;
    let applied = Applied {
        translate: draw(config.translate_prob, rng),
        jitter: draw(config.jitter_prob, rng),
        dropout: draw(config.dropout_prob, rng),
        colour: draw(config.colour_prob, rng),
    };
    let touch = |i: usize, cloud: &PointCloud| config.include_goal || !cloud.goal[i];
    if applied.translate {
        let s = config.translate_m as f32;
        let shift: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-s..=s));
        for i in 0..cloud.len() {
            if touch(i, cloud) {
                for (x, d) in cloud.points_m[i].iter_mut().zip(shift) {
                    *x += d;
                }
            }
        }
    }
    if applied.jitter && config.jitter_std_m > 0.0 {
        let normal = Normal::new(0.0, config.jitter_std_m).expect("std checked");
        let clip = config.jitter_clip_m;
        for i in 0..cloud.len() {
            if rng.gen::<f64>() < config.jitter_fraction && touch(i, cloud) {
                for x in cloud.points_m[i].iter_mut() {
                    let d: f64 = normal.sample(rng);
                    *x += d.clamp(-clip, clip) as f32;
                }
            }
        }
    }
    if applied.dropout {
        let ratio = rng.gen_range(0.0..=config.dropout_max_ratio);
        let drop: Vec<bool> = (0..cloud.len())
            .map(|i| rng.gen::<f64>() < ratio && touch(i, cloud))
            .collect();
        cloud.retain_indices(|i| !drop[i]);
    }
    if applied.colour {
        jitter_colours(cloud, config, rng, &touch);
    }
    Ok(applied)
}

fn jitter_colours<R: Rng + ?Sized>(
    cloud: &mut PointCloud,
    config: &AugmentConfig,
    rng: &mut R,
    touch: &dyn Fn(usize, &PointCloud) -> bool,
) {
    let part =
        |rng: &mut R| config.colour_part_prob > 0.0 && rng.gen::<f64>() < config.colour_part_prob;
    let (brightness, gray, contrast) = (part(rng), part(rng), part(rng));
    let around = |w: f64, rng: &mut R| 1.0 + rng.gen_range(-w..=w) as f32;
    if brightness {
        let gain = around(config.brightness, rng);
        let s = config.rgb_shift as f32;
        let shift: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-s..=s));
        for i in 0..cloud.len() {
            if touch(i, cloud) {
                for (c, d) in cloud.rgb[i].iter_mut().zip(shift) {
                    *c = (*c * gain + d).clamp(0.0, 1.0);
                }
            }
        }
    }
    if gray {
        for i in 0..cloud.len() {
            if rng.gen::<f64>() < config.gray_fraction && touch(i, cloud) {
                let [r, g, b] = cloud.rgb[i];
                let y = 0.299 * r + 0.587 * g + 0.114 * b;
                cloud.rgb[i] = [y; 3];
            }
        }
    }
    if contrast {
        let gain = around(config.contrast, rng);
        let touched: Vec<usize> = (0..cloud.len()).filter(|&i| touch(i, cloud)).collect();
        if !touched.is_empty() {
            let mean = touched
                .iter()
                .map(|&i| cloud.rgb[i].iter().sum::<f32>() / 3.0)
                .sum::<f32>()
                / touched.len() as f32;
            for i in touched {
                for c in cloud.rgb[i].iter_mut() {
                    *c = ((*c - mean) * gain + mean).clamp(0.0, 1.0);
                }
            }
        }
    }
}

/// Depth-sensor noise applied before back-projection (off by default). Lengths in m.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthNoiseConfig {
    /// Whether depth noise is applied at all.
    pub enabled: bool,
    /// Standard deviation at zero depth, m.
    pub std_m: f64,
    /// Growth of the standard deviation with the squared depth, 1/m: σ = `std_m` +
    /// `std_quadratic_per_m`·depth² (stereo and structured-light sensors grow like depth²).
    pub std_quadratic_per_m: f64,
    /// Probability that a pixel's return is lost.
    pub dropout: f64,
}

impl Default for DepthNoiseConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            std_m: 0.0005,
            std_quadratic_per_m: 0.002,
            dropout: 0.0,
        }
    }
}

impl DepthNoiseConfig {
    pub(super) fn validate(&self) -> Result<(), CloudError> {
        let ok = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if ok(self.std_m) && ok(self.std_quadratic_per_m) && ok(self.dropout) {
            Ok(())
        } else {
            Err(CloudError::InvalidConfig(format!(
                "depth_noise values must lie in [0, 1], got {self:?}"
            )))
        }
    }
}
