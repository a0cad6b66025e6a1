//! The relative joint-target control law of the paper (§2.1):
//! `q_target(t+1) = clamp(q_target(t) + clamp(a·v_max·Δt, ±Δq_max), joint limits)`,
//! at 60 Hz with `Δq_max = 0.33` rad (see [`crate::config::ControlConfig`] for the scaling).

use crate::config::ControlConfig;

/// Replaces non-finite actions by zero and clips the rest to `[−1, 1]`; returns how many
/// values were non-finite.
pub fn sanitize_actions(actions: &mut [f32]) -> usize {
    let mut bad = 0;
    for a in actions.iter_mut() {
        if a.is_finite() {
            *a = a.clamp(-1.0, 1.0);
        } else {
            *a = 0.0;
            bad += 1;
        }
    }
    bad
}

/// Integrates one control step of relative targets in place.
///
/// `bounds_rad` are the per-actuator limits the targets are clamped to (the actuator target
/// range intersected with the joint's — possibly randomized — limits).
pub fn update_targets(
    targets_rad: &mut [f64],
    actions: &[f32],
    bounds_rad: &[[f64; 2]],
    control: &ControlConfig,
    control_period_s: f64,
) {
    let max = control.max_target_change_rad;
    for ((t, &a), &[lo, hi]) in targets_rad.iter_mut().zip(actions).zip(bounds_rad) {
        let change =
            (f64::from(a) * control.action_speed_rad_s * control_period_s).clamp(-max, max);
        *t = (*t + change).clamp(lo, hi);
    }
}

/// Per-actuator target bounds: the actuator's target range intersected with its joint's range.
/// An empty intersection (possible after randomizing limits) falls back to the actuator range.
pub fn target_bounds(
    actuator_ranges_rad: &[[f64; 2]],
    actuator_joints: &[usize],
    joint_ranges_rad: &[[f64; 2]],
) -> Vec<[f64; 2]> {
    actuator_ranges_rad
        .iter()
        .zip(actuator_joints)
        .map(|(&[alo, ahi], &j)| {
            let [jlo, jhi] = joint_ranges_rad
                .get(j)
                .copied()
                .unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
            let (lo, hi) = (alo.max(jlo), ahi.min(jhi));
            if lo <= hi {
                [lo, hi]
            } else {
                [alo, ahi]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_actions_are_zeroed_and_counted() {
        let mut a = [f32::NAN, 2.0, -3.0, 0.5, f32::INFINITY];
        assert_eq!(sanitize_actions(&mut a), 2);
        assert_eq!(a, [0.0, 1.0, -1.0, 0.5, 0.0]);
    }

    #[test]
    fn change_is_clamped_to_033_and_targets_to_limits() {
        let control = ControlConfig::default();
        let dt = 1.0 / 60.0;
        let bounds = [[-1.0, 1.0], [-1.0, 1.0], [-1.0, 0.1]];
        let mut t = [0.0, 0.0, 0.0];
        update_targets(&mut t, &[1.0, -0.5, 1.0], &bounds, &control, dt);
        // 20 rad/s · 1/60 s = 0.333 → clamped to 0.33; half action → 0.1667; third at its limit.
        assert!((t[0] - 0.33).abs() < 1e-12);
        assert!((t[1] + 10.0 / 60.0).abs() < 1e-12);
        assert!((t[2] - 0.1).abs() < 1e-12);
        for _ in 0..10 {
            update_targets(&mut t, &[1.0, -1.0, 1.0], &bounds, &control, dt);
        }
        assert_eq!(t, [1.0, -1.0, 0.1]);
    }

    #[test]
    fn bounds_intersect_and_fall_back() {
        let b = target_bounds(
            &[[-1.0, 1.0], [0.0, 2.0]],
            &[0, 1],
            &[[-0.5, 2.0], [3.0, 4.0]],
        );
        assert_eq!(b, vec![[-0.5, 1.0], [0.0, 2.0]]);
    }
}
