//! Domain randomization exactly as the paper's Table "Dynamics Randomization and Noise".
//!
//! | parameter               | rule                   | applied to                                  |
//! |-------------------------|------------------------|---------------------------------------------|
//! | object mass             | `× U(0.5, 1.5)`        | the object body                             |
//! | object static friction  | `× U(0.7, 1.3)`        | all object geoms (one factor)               |
//! | finger static friction  | `× U(0.7, 1.3)`        | all hand geoms (one factor)                 |
//! | joint damping           | `× E(0.3, 3.0)`        | each joint independently                   |
//! | joint stiffness         | `× E(0.75, 1.5)`       | each actuator's position gain `kp`          |
//! | joint lower/upper range | `+ N(0, 0.01)` rad     | each limit independently                    |
//! | state observation       | `+ U(−0.001, 0.001)`   | every state entry, every step               |
//! | action                  | `+ N(0, 0.01)`         | every action entry, every step              |
//!
//! `E(a, b) = exp(U(log a, log b))`. Tendon damping and stiffness (`× E(0.3, 3)`, `× E(0.75,
//! 1.5)`) belong to the distal couplings, which the `Simulator` trait's `DynamicsParams` does
//! not expose at run time; they are not randomized (documented gap).
//!
//! Resampling schedule: dynamics are drawn anew for an instance at every `resample_every`-th
//! episode reset of that instance (default: every reset), from the instance's own random
//! stream; observation and action noise are drawn every control step.

use inhand_core::{DynamicsParams, ModelLayout};
use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::error::TaskError;

/// Ranges of the randomization table (defaults are the paper's).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomizationConfig {
    /// Uniform bounds of the object's mass multiplier.
    pub object_mass_scale: [f64; 2],
    /// Uniform bounds of the object's friction multiplier.
    pub object_friction_scale: [f64; 2],
    /// Uniform bounds of the hand geoms' friction multiplier.
    pub finger_friction_scale: [f64; 2],
    /// Log-uniform bounds.
    pub joint_damping_scale: [f64; 2],
    /// Log-uniform bounds.
    pub joint_stiffness_scale: [f64; 2],
    /// Log-uniform bounds, applied to every tendon (joint coupling) alike.
    pub tendon_damping_scale: [f64; 2],
    /// Log-uniform bounds, applied to every tendon alike.
    pub tendon_stiffness_scale: [f64; 2],
    /// Standard deviation of the additive limit noise, rad.
    pub joint_limit_std_rad: f64,
    /// Half-width of the uniform observation noise.
    pub observation_noise: f64,
    /// Standard deviation of the Gaussian action noise.
    pub action_noise_std: f64,
    /// Resample the dynamics every this many episode resets of an instance.
    pub resample_every: usize,
}

impl Default for RandomizationConfig {
    fn default() -> Self {
        Self {
            object_mass_scale: [0.5, 1.5],
            object_friction_scale: [0.7, 1.3],
            finger_friction_scale: [0.7, 1.3],
            joint_damping_scale: [0.3, 3.0],
            joint_stiffness_scale: [0.75, 1.5],
            tendon_damping_scale: [0.3, 3.0],
            tendon_stiffness_scale: [0.75, 1.5],
            joint_limit_std_rad: 0.01,
            observation_noise: 0.001,
            action_noise_std: 0.01,
            resample_every: 1,
        }
    }
}

/// Which parts of a scene the randomization touches.
#[derive(Clone, Debug)]
pub struct RandomizationTargets {
    /// Body id of the object.
    pub object_body: usize,
    /// Global geom indices of the object.
    pub object_geoms: Vec<usize>,
    /// Global geom indices of the hand (every geom on a non-object body).
    pub hand_geoms: Vec<usize>,
}

impl RandomizationTargets {
    /// Object = the given body; hand = every other body's geoms; static geoms untouched.
    pub fn from_layout(layout: &ModelLayout, object_body: usize) -> Self {
        let mut object_geoms = Vec::new();
        let mut hand_geoms = Vec::new();
        for (g, owner) in layout.geom_bodies.iter().enumerate() {
            match owner {
                Some(b) if *b == object_body => object_geoms.push(g),
                Some(_) => hand_geoms.push(g),
                None => {}
            }
        }
        Self {
            object_body,
            object_geoms,
            hand_geoms,
        }
    }
}

impl RandomizationConfig {
    /// Checks that every scale range is positive, finite and ordered, the noise levels finite
    /// and non-negative, and `resample_every` at least 1.
    pub fn validate(&self) -> Result<(), TaskError> {
        let range = |field: &'static str, [a, b]: [f64; 2]| {
            if a.is_finite() && b.is_finite() && a > 0.0 && a <= b {
                Ok(())
            } else {
                Err(TaskError::InvalidConfig {
                    field,
                    reason: format!("need 0 < a <= b, got [{a}, {b}]"),
                })
            }
        };
        range("randomization.object_mass_scale", self.object_mass_scale)?;
        range(
            "randomization.object_friction_scale",
            self.object_friction_scale,
        )?;
        range(
            "randomization.finger_friction_scale",
            self.finger_friction_scale,
        )?;
        range(
            "randomization.joint_damping_scale",
            self.joint_damping_scale,
        )?;
        range(
            "randomization.joint_stiffness_scale",
            self.joint_stiffness_scale,
        )?;
        range(
            "randomization.tendon_damping_scale",
            self.tendon_damping_scale,
        )?;
        range(
            "randomization.tendon_stiffness_scale",
            self.tendon_stiffness_scale,
        )?;
        for (field, v) in [
            (
                "randomization.joint_limit_std_rad",
                self.joint_limit_std_rad,
            ),
            ("randomization.observation_noise", self.observation_noise),
            ("randomization.action_noise_std", self.action_noise_std),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(TaskError::InvalidConfig {
                    field,
                    reason: format!("must be finite and >= 0, got {v}"),
                });
            }
        }
        if self.resample_every == 0 {
            return Err(TaskError::InvalidConfig {
                field: "randomization.resample_every",
                reason: "must be at least 1".into(),
            });
        }
        Ok(())
    }

    /// Draws randomized dynamics around the nominal parameters.
    pub fn sample<R: Rng + ?Sized>(
        &self,
        nominal: &DynamicsParams,
        targets: &RandomizationTargets,
        rng: &mut R,
    ) -> DynamicsParams {
        let mut p = nominal.clone();
        if let Some(m) = p.body_mass_kg.get_mut(targets.object_body) {
            *m *= uniform(rng, self.object_mass_scale);
        }
        let object_f = uniform(rng, self.object_friction_scale);
        for &g in &targets.object_geoms {
            if let Some(f) = p.geom_friction.get_mut(g) {
                *f *= object_f;
            }
        }
        let finger_f = uniform(rng, self.finger_friction_scale);
        for &g in &targets.hand_geoms {
            if let Some(f) = p.geom_friction.get_mut(g) {
                *f *= finger_f;
            }
        }
        for d in &mut p.joint_damping {
            *d *= log_uniform(rng, self.joint_damping_scale);
        }
        for kp in &mut p.actuator_kp {
            *kp *= log_uniform(rng, self.joint_stiffness_scale);
        }
        let tendon_damping = log_uniform(rng, self.tendon_damping_scale);
        for c in &mut p.coupling_damping_nm_s_per_rad {
            *c *= tendon_damping;
        }
        let tendon_stiffness = log_uniform(rng, self.tendon_stiffness_scale);
        for k in &mut p.coupling_stiffness_nm_per_rad {
            *k *= tendon_stiffness;
        }
        if self.joint_limit_std_rad > 0.0 {
            let normal = Normal::new(0.0, self.joint_limit_std_rad).ok();
            for r in &mut p.joint_range_rad {
                if let Some(n) = &normal {
                    let (lo, hi) = (r[0] + n.sample(rng), r[1] + n.sample(rng));
                    // Keep a valid interval; a crossed pair keeps the nominal limits.
                    if lo < hi {
                        *r = [lo, hi];
                    }
                }
            }
        }
        p
    }

    /// Adds `N(0, σ)` action noise in place.
    pub fn add_action_noise<R: Rng + ?Sized>(&self, actions: &mut [f32], rng: &mut R) {
        if self.action_noise_std <= 0.0 {
            return;
        }
        if let Ok(n) = Normal::new(0.0, self.action_noise_std) {
            for a in actions {
                *a += n.sample(rng) as f32;
            }
        }
    }
}

fn uniform<R: Rng + ?Sized>(rng: &mut R, [a, b]: [f64; 2]) -> f64 {
    if a < b {
        rng.gen_range(a..b)
    } else {
        a
    }
}

fn log_uniform<R: Rng + ?Sized>(rng: &mut R, [a, b]: [f64; 2]) -> f64 {
    uniform(rng, [a.ln(), b.ln()]).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn nominal() -> DynamicsParams {
        DynamicsParams {
            body_mass_kg: vec![1.0, 0.1],
            geom_friction: vec![1.0, 1.0, 0.8],
            joint_damping: vec![0.1; 200],
            joint_range_rad: vec![[-1.0, 1.0]; 200],
            actuator_kp: vec![2.0; 200],
            actuator_kd: vec![0.0; 200],
            coupling_stiffness_nm_per_rad: vec![4.0; 4],
            coupling_damping_nm_s_per_rad: vec![0.2; 4],
        }
    }

    #[test]
    fn samples_stay_in_the_tables_ranges() {
        let cfg = RandomizationConfig::default();
        let targets = RandomizationTargets {
            object_body: 1,
            object_geoms: vec![2],
            hand_geoms: vec![0, 1],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let nom = nominal();
        let mut mean_log_damping = 0.0;
        let mut limit_shift_sq = 0.0;
        for _ in 0..50 {
            let p = cfg.sample(&nom, &targets, &mut rng);
            assert_eq!(p.body_mass_kg[0], 1.0, "hand mass untouched");
            let m = p.body_mass_kg[1] / 0.1;
            assert!((0.5..=1.5).contains(&m));
            let fo = p.geom_friction[2] / 0.8;
            assert!((0.7..=1.3).contains(&fo));
            assert_eq!(p.geom_friction[0], p.geom_friction[1], "one finger factor");
            for (d, kp) in p.joint_damping.iter().zip(&p.actuator_kp) {
                assert!((0.03..=0.3 + 1e-12).contains(d));
                assert!((1.5..=3.0 + 1e-12).contains(kp));
                mean_log_damping += (d / 0.1).ln() / (50.0 * 200.0);
            }
            let k = p.coupling_stiffness_nm_per_rad[0] / 4.0;
            let c = p.coupling_damping_nm_s_per_rad[0] / 0.2;
            assert!((0.75..=1.5 + 1e-12).contains(&k), "tendon stiffness ×{k}");
            assert!((0.3..=3.0 + 1e-12).contains(&c), "tendon damping ×{c}");
            assert!(p
                .coupling_stiffness_nm_per_rad
                .iter()
                .all(|&v| v == 4.0 * k));
            assert!(p
                .coupling_damping_nm_s_per_rad
                .iter()
                .all(|&v| v == 0.2 * c));
            for r in &p.joint_range_rad {
                limit_shift_sq += ((r[0] + 1.0).powi(2) + (r[1] - 1.0).powi(2)) / (50.0 * 400.0);
            }
        }
        // Log-uniform on [0.3, 3]: mean of the log is log(0.3·3)/2 = log(0.9)/2.
        assert!((mean_log_damping - 0.9f64.ln() / 2.0).abs() < 0.05);
        // N(0, 0.01) on the limits: RMS shift 0.01.
        assert!((limit_shift_sq.sqrt() - 0.01).abs() < 0.001);
    }

    #[test]
    fn same_seed_same_sample() {
        let cfg = RandomizationConfig::default();
        let targets = RandomizationTargets {
            object_body: 1,
            object_geoms: vec![2],
            hand_geoms: vec![0, 1],
        };
        let draw = |seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            cfg.sample(&nominal(), &targets, &mut rng)
        };
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
    }

    #[test]
    fn action_noise_has_the_tables_spread() {
        let cfg = RandomizationConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut a = vec![0.0f32; 20_000];
        cfg.add_action_noise(&mut a, &mut rng);
        let var: f64 = a.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>() / a.len() as f64;
        assert!((var.sqrt() - 0.01).abs() < 0.0005);
    }

    #[test]
    fn bad_ranges_are_rejected() {
        let cfg = RandomizationConfig {
            object_mass_scale: [1.5, 0.5],
            ..Default::default()
        };
        assert!(cfg.validate().is_err());
        assert!(RandomizationConfig::default().validate().is_ok());
    }
}
