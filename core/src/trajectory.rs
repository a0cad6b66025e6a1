//! Scripted actuator trajectories shared by consistency tests, `inhand compare` and benchmarks.

use crate::layout::ModelLayout;

/// A smooth open/close sweep: every actuator moves between 10 % and `closure` of its target
/// range as `½ − ½·cos(2π·t/period)`, so targets start at the open end with zero velocity.
/// Returns targets in actuator order, always inside each target range.
pub fn open_close_targets(
    layout: &ModelLayout,
    time_s: f64,
    period_s: f64,
    closure: f64,
) -> Vec<f64> {
    let phase = 0.5 - 0.5 * (std::f64::consts::TAU * time_s / period_s).cos();
    let closure = closure.clamp(0.1, 1.0);
    layout
        .actuator_target_ranges_rad
        .iter()
        .map(|&[lo, hi]| {
            let (lo, hi) = finite_range(lo, hi);
            let fraction = 0.1 + (closure - 0.1) * phase;
            lo + (hi - lo) * fraction
        })
        .collect()
}

/// Targets that hold every actuator at the joint position `q` (a tendon actuator at its
/// tendon's length), clamped into range.
pub fn hold_targets(layout: &ModelLayout, joint_positions_rad: &[f64]) -> Vec<f64> {
    let position = |joint: usize| joint_positions_rad.get(joint).copied().unwrap_or(0.0);
    layout
        .actuator_joints
        .iter()
        .zip(&layout.actuator_tendons)
        .zip(&layout.actuator_target_ranges_rad)
        .map(|((&joint, tendon), &[lo, hi])| {
            let held = if tendon.is_empty() {
                position(joint)
            } else {
                tendon.iter().map(|&(j, coef)| coef * position(j)).sum()
            };
            held.clamp(lo, hi)
        })
        .collect()
}

fn finite_range(lo: f64, hi: f64) -> (f64, f64) {
    let lo = if lo.is_finite() {
        lo
    } else {
        -std::f64::consts::PI
    };
    let hi = if hi.is_finite() {
        hi
    } else {
        std::f64::consts::PI
    };
    (lo, hi)
}
