//! Observation spaces: the full 134-d teacher state and the reduced 31-d student state of the
//! paper (appendix Table "Full state"), each followed by the previous action (20).
//!
//! # Full state, `"full"` (134 + 20 = 154 floats)
//!
//! | offset | dim | field                                   | unit / scaling                         |
//! |-------:|----:|-----------------------------------------|----------------------------------------|
//! |      0 |  24 | joint positions `q`                     | normalized by limits to `[−1, 1]`      |
//! |     24 |  24 | joint velocities `q̇`                    | rad/s × 0.2                            |
//! |     48 |  15 | fingertip positions (FF, MF, RF, LF, TH)| m, world frame (hand base at origin)   |
//! |     63 |  20 | fingertip orientations                  | quaternion `[w, x, y, z]`, `w ≥ 0`     |
//! |     83 |  15 | fingertip linear velocities             | m/s × 0.2                              |
//! |     98 |  15 | fingertip angular velocities            | rad/s × 0.2                            |
//! |    113 |   3 | object position (centre of mass)        | m, world frame                         |
//! |    116 |   4 | object orientation                      | quaternion `[w, x, y, z]`, `w ≥ 0`     |
//! |    120 |   3 | object linear velocity (centre of mass) | m/s × 0.2                              |
//! |    123 |   3 | object angular velocity                 | rad/s × 0.2                            |
//! |    126 |   4 | goal orientation                        | quaternion `[w, x, y, z]`, `w ≥ 0`     |
//! |    130 |   4 | `β = α_obj · α_goal⁻¹`                   | quaternion `[w, x, y, z]`, `w ≥ 0`     |
//! |    134 |  20 | previous action                         | normalized, `[−1, 1]`                  |
//!
//! The paper's table lists the same fields in three columns; we read them as the issue orders
//! them (joints, fingertips, object, goal, difference). Velocities are scaled by 0.2 and joint
//! positions normalized as in the paper's follow-up code. Quaternions are sign-canonicalized
//! (`w ≥ 0`) so that the observation is a function of the rotation, not of its double cover.
//!
//! # Reduced state, `"reduced"` (31 + 20 = 51 floats)
//!
//! | offset | dim | field                      |
//! |-------:|----:|----------------------------|
//! |      0 |  24 | joint positions (as above) |
//! |     24 |   3 | object position            |
//! |     27 |   4 | `β`                        |
//! |     31 |  20 | previous action            |
//!
//! # Full state with the goal error, `"full_goal_error"` (154 + 5 = 159 floats)
//!
//! The full row, then the rotation still to undo written so that it stays legible near the
//! goal (ours, not the paper's). In `β`'s components the last 0.1 rad to the goal is a change
//! of 0.05, a tenth of their spread over uniform goals, so after normalization a policy must
//! resolve small differences of a few inputs to turn precisely; here the direction is a unit
//! vector and the distance has an entry that changes fastest near the goal:
//!
//! | offset | dim | field                   | unit / scaling                                   |
//! |-------:|----:|-------------------------|--------------------------------------------------|
//! |    154 |   3 | `goal_error_axis`       | unit rotation axis of `β` (world frame; 0 at Δθ = 0) |
//! |    157 |   1 | `goal_error_angle`      | Δθ / π, in `[0, 1]`                              |
//! |    158 |   1 | `goal_error_closeness`  | 0.1 / (Δθ + 0.1), in `(0.03, 1]`                 |
//!
//! Its first 154 entries are the full row, so a policy trained on `"full"` widens onto it
//! with its behaviour unchanged (`inhand_learners::checkpoint::load_weights_widened`).
//!
//! With randomization on, `+U(−0.001, 0.001)` is added to every state entry (not to the
//! previous action, which the policy produced itself).

use glam::{DQuat, DVec3};

/// Number of hand joints.
pub const NUM_JOINTS: usize = 24;
/// Number of actuators (action dimension).
pub const NUM_ACTIONS: usize = 20;
/// Number of fingertips.
pub const NUM_FINGERTIPS: usize = 5;
/// Dimension of the full state without the previous action.
pub const FULL_STATE_DIM: usize = 134;
/// Dimension of the reduced state without the previous action.
pub const REDUCED_STATE_DIM: usize = 31;
/// Dimension of the goal-error block that `"full_goal_error"` appends to the full row.
pub const GOAL_ERROR_DIM: usize = 5;
/// Scale of the closeness entry `s / (Δθ + s)`, rad.
pub const GOAL_CLOSENESS_SCALE_RAD: f64 = 0.1;
/// Scale applied to every velocity entry.
pub const VELOCITY_SCALE: f64 = 0.2;

/// One block of an observation vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObsField {
    /// Block name, e.g. `"joint_positions"`.
    pub name: &'static str,
    /// Index of the block's first value in the observation row.
    pub offset: usize,
    /// Number of values in the block.
    pub dim: usize,
}

const fn field(name: &'static str, offset: usize, dim: usize) -> ObsField {
    ObsField { name, offset, dim }
}

/// The full-state layout, in order (see the module table).
pub const FULL_LAYOUT: [ObsField; 13] = [
    field("joint_positions", 0, 24),
    field("joint_velocities", 24, 24),
    field("fingertip_positions", 48, 15),
    field("fingertip_orientations", 63, 20),
    field("fingertip_linear_velocities", 83, 15),
    field("fingertip_angular_velocities", 98, 15),
    field("object_position", 113, 3),
    field("object_orientation", 116, 4),
    field("object_linear_velocity", 120, 3),
    field("object_angular_velocity", 123, 3),
    field("goal_orientation", 126, 4),
    field("quaternion_difference", 130, 4),
    field("previous_action", 134, 20),
];

/// The reduced-state layout, in order.
pub const REDUCED_LAYOUT: [ObsField; 4] = [
    field("joint_positions", 0, 24),
    field("object_position", 24, 3),
    field("quaternion_difference", 27, 4),
    field("previous_action", 31, 20),
];

/// The goal-error block, at its offsets in the `"full_goal_error"` row.
pub const GOAL_ERROR_LAYOUT: [ObsField; 3] = [
    field("goal_error_axis", FULL_STATE_DIM + NUM_ACTIONS, 3),
    field("goal_error_angle", FULL_STATE_DIM + NUM_ACTIONS + 3, 1),
    field("goal_error_closeness", FULL_STATE_DIM + NUM_ACTIONS + 4, 1),
];

/// Total length of a layout.
pub fn layout_dim(layout: &[ObsField]) -> usize {
    layout.last().map_or(0, |f| f.offset + f.dim)
}

/// The physical quantities an observation is built from (SI units, world frame).
#[derive(Clone, Debug, PartialEq)]
pub struct RawState {
    /// Hand joint positions, rad, in layout order.
    pub joint_positions_rad: [f64; NUM_JOINTS],
    /// Hand joint velocities, rad/s.
    pub joint_velocities_rad_s: [f64; NUM_JOINTS],
    /// Fingertip site positions, m.
    pub fingertip_positions_m: [DVec3; NUM_FINGERTIPS],
    /// Fingertip site orientations.
    pub fingertip_orientations: [DQuat; NUM_FINGERTIPS],
    /// Fingertip site linear velocities, m/s.
    pub fingertip_linear_m_s: [DVec3; NUM_FINGERTIPS],
    /// Fingertip site angular velocities, rad/s.
    pub fingertip_angular_rad_s: [DVec3; NUM_FINGERTIPS],
    /// Object centre of mass, m.
    pub object_position_m: DVec3,
    /// Object orientation.
    pub object_orientation: DQuat,
    /// Object linear velocity, m/s.
    pub object_linear_m_s: DVec3,
    /// Object angular velocity, rad/s.
    pub object_angular_rad_s: DVec3,
    /// Goal orientation of the object.
    pub goal_orientation: DQuat,
}

impl Default for RawState {
    fn default() -> Self {
        Self {
            joint_positions_rad: [0.0; NUM_JOINTS],
            joint_velocities_rad_s: [0.0; NUM_JOINTS],
            fingertip_positions_m: [DVec3::ZERO; NUM_FINGERTIPS],
            fingertip_orientations: [DQuat::IDENTITY; NUM_FINGERTIPS],
            fingertip_linear_m_s: [DVec3::ZERO; NUM_FINGERTIPS],
            fingertip_angular_rad_s: [DVec3::ZERO; NUM_FINGERTIPS],
            object_position_m: DVec3::ZERO,
            object_orientation: DQuat::IDENTITY,
            object_linear_m_s: DVec3::ZERO,
            object_angular_rad_s: DVec3::ZERO,
            goal_orientation: DQuat::IDENTITY,
        }
    }
}

/// `β = α_obj · α_goal⁻¹`, the rotation still to undo (its angle is Δθ).
pub fn quaternion_difference(object: DQuat, goal: DQuat) -> DQuat {
    (object * goal.conjugate()).normalize()
}

/// `[w, x, y, z]` with `w ≥ 0`.
pub fn canonical_wxyz(q: DQuat) -> [f64; 4] {
    let q = if q.w < 0.0 { -q } else { q };
    [q.w, q.x, q.y, q.z]
}

/// Maps a joint position into `[−1, 1]` by its limits (unlimited joints pass through).
pub fn normalize_joint(q_rad: f64, [lo, hi]: [f64; 2]) -> f64 {
    if lo.is_finite() && hi.is_finite() && hi > lo {
        2.0 * (q_rad - lo) / (hi - lo) - 1.0
    } else {
        q_rad
    }
}

/// Packs observations into caller-provided rows.
#[derive(Clone, Debug)]
pub struct ObservationPacker {
    /// Nominal joint limits used for normalization (the policy never sees randomized limits).
    joint_ranges_rad: Vec<[f64; 2]>,
}

impl ObservationPacker {
    /// A packer normalizing joint positions by these nominal limits (rad, layout order).
    pub fn new(joint_ranges_rad: Vec<[f64; 2]>) -> Self {
        Self { joint_ranges_rad }
    }

    /// Writes the 154-float full observation.
    pub fn pack_full(&self, raw: &RawState, prev_action: &[f32], out: &mut [f32]) {
        debug_assert_eq!(out.len(), FULL_STATE_DIM + NUM_ACTIONS);
        let mut w = Writer::new(out);
        self.write_joint_positions(&mut w, raw);
        for &v in &raw.joint_velocities_rad_s {
            w.push(v * VELOCITY_SCALE);
        }
        for p in &raw.fingertip_positions_m {
            w.vec3(*p, 1.0);
        }
        for q in &raw.fingertip_orientations {
            w.quat(*q);
        }
        for v in &raw.fingertip_linear_m_s {
            w.vec3(*v, VELOCITY_SCALE);
        }
        for v in &raw.fingertip_angular_rad_s {
            w.vec3(*v, VELOCITY_SCALE);
        }
        w.vec3(raw.object_position_m, 1.0);
        w.quat(raw.object_orientation);
        w.vec3(raw.object_linear_m_s, VELOCITY_SCALE);
        w.vec3(raw.object_angular_rad_s, VELOCITY_SCALE);
        w.quat(raw.goal_orientation);
        w.quat(quaternion_difference(
            raw.object_orientation,
            raw.goal_orientation,
        ));
        debug_assert_eq!(w.at, FULL_STATE_DIM);
        w.actions(prev_action);
    }

    /// Writes the 51-float reduced observation.
    pub fn pack_reduced(&self, raw: &RawState, prev_action: &[f32], out: &mut [f32]) {
        debug_assert_eq!(out.len(), REDUCED_STATE_DIM + NUM_ACTIONS);
        let mut w = Writer::new(out);
        self.write_joint_positions(&mut w, raw);
        w.vec3(raw.object_position_m, 1.0);
        w.quat(quaternion_difference(
            raw.object_orientation,
            raw.goal_orientation,
        ));
        debug_assert_eq!(w.at, REDUCED_STATE_DIM);
        w.actions(prev_action);
    }

    /// Writes the 5-float goal-error block (see the module table).
    pub fn pack_goal_error(&self, raw: &RawState, out: &mut [f32]) {
        debug_assert_eq!(out.len(), GOAL_ERROR_DIM);
        let beta = quaternion_difference(raw.object_orientation, raw.goal_orientation);
        let beta = if beta.w < 0.0 { -beta } else { beta };
        let sin_half = DVec3::new(beta.x, beta.y, beta.z);
        let angle_rad = 2.0 * sin_half.length().atan2(beta.w);
        // Below 1e-9 rad the axis is rounding noise: report none.
        let axis = if angle_rad > 1e-9 {
            sin_half.normalize()
        } else {
            DVec3::ZERO
        };
        let mut w = Writer::new(out);
        w.vec3(axis, 1.0);
        w.push(angle_rad / std::f64::consts::PI);
        w.push(GOAL_CLOSENESS_SCALE_RAD / (angle_rad + GOAL_CLOSENESS_SCALE_RAD));
    }

    fn write_joint_positions(&self, w: &mut Writer<'_>, raw: &RawState) {
        for (i, &q) in raw.joint_positions_rad.iter().enumerate() {
            let range = self
                .joint_ranges_rad
                .get(i)
                .copied()
                .unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
            w.push(normalize_joint(q, range));
        }
    }
}

/// Mean and variance of each goal-error entry over uniform SO(3) goals (the paper's
/// evaluation), from `samples` draws of a fixed stream: the normalizer statistics a policy
/// widened onto `"full_goal_error"` starts from.
pub fn goal_error_statistics(samples: usize) -> ([f64; GOAL_ERROR_DIM], [f64; GOAL_ERROR_DIM]) {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let packer = ObservationPacker::new(Vec::new());
    let mut raw = RawState::default();
    let (mut sum, mut sum_sq) = ([0.0; GOAL_ERROR_DIM], [0.0; GOAL_ERROR_DIM]);
    let mut row = [0.0f32; GOAL_ERROR_DIM];
    for _ in 0..samples {
        raw.object_orientation = inhand_core::math::random_rotation(&mut rng);
        raw.goal_orientation = inhand_core::math::random_rotation(&mut rng);
        packer.pack_goal_error(&raw, &mut row);
        for ((s, q), &v) in sum.iter_mut().zip(&mut sum_sq).zip(&row) {
            *s += f64::from(v);
            *q += f64::from(v) * f64::from(v);
        }
    }
    let n = samples.max(1) as f64;
    let mean = sum.map(|s| s / n);
    let mut var = [0.0; GOAL_ERROR_DIM];
    for k in 0..GOAL_ERROR_DIM {
        var[k] = (sum_sq[k] / n - mean[k] * mean[k]).max(0.0);
    }
    (mean, var)
}

/// Adds `U(−amplitude, amplitude)` noise to the state part of a row (not the previous action).
pub fn add_state_noise<R: rand::Rng + ?Sized>(
    row: &mut [f32],
    state_dim: usize,
    amplitude: f64,
    rng: &mut R,
) {
    if amplitude <= 0.0 {
        return;
    }
    for v in row.iter_mut().take(state_dim) {
        *v += rng.gen_range(-amplitude..=amplitude) as f32;
    }
}

struct Writer<'a> {
    out: &'a mut [f32],
    at: usize,
}

impl<'a> Writer<'a> {
    fn new(out: &'a mut [f32]) -> Self {
        Self { out, at: 0 }
    }
    fn push(&mut self, v: f64) {
        self.out[self.at] = v as f32;
        self.at += 1;
    }
    fn vec3(&mut self, v: DVec3, scale: f64) {
        self.push(v.x * scale);
        self.push(v.y * scale);
        self.push(v.z * scale);
    }
    fn quat(&mut self, q: DQuat) {
        for c in canonical_wxyz(q) {
            self.push(c);
        }
    }
    fn actions(&mut self, a: &[f32]) {
        let n = NUM_ACTIONS.min(a.len());
        self.out[self.at..self.at + n].copy_from_slice(&a[..n]);
        self.out[self.at + n..self.at + NUM_ACTIONS].fill(0.0);
        self.at += NUM_ACTIONS;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_core::math::rotation_distance_rad;

    #[test]
    fn layouts_are_contiguous_and_sized_as_the_paper() {
        for layout in [&FULL_LAYOUT[..], &REDUCED_LAYOUT[..]] {
            let mut at = 0;
            for f in layout {
                assert_eq!(f.offset, at, "{}", f.name);
                at += f.dim;
            }
        }
        assert_eq!(layout_dim(&FULL_LAYOUT), FULL_STATE_DIM + NUM_ACTIONS);
        assert_eq!(layout_dim(&REDUCED_LAYOUT), REDUCED_STATE_DIM + NUM_ACTIONS);
        // 24+24 joints, 5×(3+4+3+3) fingertips, 3+4+3+3 object, 4 goal, 4 difference.
        assert_eq!(24 + 24 + 5 * 13 + 13 + 4 + 4, FULL_STATE_DIM);
        assert_eq!(24 + 3 + 4, REDUCED_STATE_DIM);
    }

    fn sample_raw() -> RawState {
        let mut raw = RawState::default();
        for i in 0..NUM_JOINTS {
            raw.joint_positions_rad[i] = 0.01 * i as f64;
            raw.joint_velocities_rad_s[i] = -(i as f64);
        }
        for k in 0..NUM_FINGERTIPS {
            raw.fingertip_positions_m[k] = DVec3::new(k as f64, 0.5, -0.5);
            raw.fingertip_orientations[k] = DQuat::from_rotation_z(0.3 * k as f64);
            raw.fingertip_linear_m_s[k] = DVec3::splat(1.0 + k as f64);
            raw.fingertip_angular_rad_s[k] = DVec3::splat(-2.0);
        }
        raw.object_position_m = DVec3::new(0.1, 0.2, 0.3);
        raw.object_orientation = DQuat::from_rotation_x(1.0);
        raw.object_linear_m_s = DVec3::new(5.0, 0.0, 0.0);
        raw.object_angular_rad_s = DVec3::new(0.0, 0.0, 10.0);
        raw.goal_orientation = DQuat::from_rotation_y(-2.0);
        raw
    }

    fn block<'a>(layout: &[ObsField], row: &'a [f32], name: &str) -> &'a [f32] {
        let f = layout.iter().find(|f| f.name == name).unwrap();
        &row[f.offset..f.offset + f.dim]
    }

    #[test]
    fn full_packing_puts_each_field_where_the_table_says() {
        let ranges = vec![[-1.0, 1.0]; NUM_JOINTS];
        let packer = ObservationPacker::new(ranges);
        let raw = sample_raw();
        let prev: Vec<f32> = (0..20).map(|i| i as f32 / 20.0).collect();
        let mut row = vec![f32::NAN; 154];
        packer.pack_full(&raw, &prev, &mut row);
        assert!(row.iter().all(|v| v.is_finite()));
        let l = &FULL_LAYOUT;
        // Range [−1, 1] normalizes to itself.
        assert!((block(l, &row, "joint_positions")[5] - 0.05).abs() < 1e-6);
        assert!((block(l, &row, "joint_velocities")[3] - (-0.6)).abs() < 1e-6);
        assert_eq!(
            &block(l, &row, "fingertip_positions")[6..9],
            &[2.0, 0.5, -0.5]
        );
        assert!((block(l, &row, "fingertip_linear_velocities")[0] - 0.2).abs() < 1e-6);
        assert!((block(l, &row, "fingertip_angular_velocities")[14] + 0.4).abs() < 1e-6);
        assert_eq!(block(l, &row, "object_position"), &[0.1, 0.2, 0.3]);
        assert!((block(l, &row, "object_linear_velocity")[0] - 1.0).abs() < 1e-6);
        assert!((block(l, &row, "object_angular_velocity")[2] - 2.0).abs() < 1e-6);
        let goal = block(l, &row, "goal_orientation");
        assert!(goal[0] >= 0.0);
        assert!((goal[2].abs() - 1.0f32.sin()).abs() < 1e-6);
        // β's angle is the rotation distance.
        let beta = block(l, &row, "quaternion_difference");
        let angle = 2.0 * (beta[0] as f64).clamp(-1.0, 1.0).acos();
        let want = rotation_distance_rad(raw.object_orientation, raw.goal_orientation);
        assert!((angle - want).abs() < 1e-5, "{angle} vs {want}");
        assert_eq!(block(l, &row, "previous_action"), &prev[..]);
    }

    #[test]
    fn reduced_is_a_subset_of_full() {
        let mut ranges = vec![[-0.5, 1.5]; NUM_JOINTS];
        ranges[0] = [-0.2, 0.2];
        let packer = ObservationPacker::new(ranges);
        let raw = sample_raw();
        let prev = [0.25f32; 20];
        let mut full = vec![0.0; 154];
        let mut reduced = vec![0.0; 51];
        packer.pack_full(&raw, &prev, &mut full);
        packer.pack_reduced(&raw, &prev, &mut reduced);
        for name in [
            "joint_positions",
            "object_position",
            "quaternion_difference",
            "previous_action",
        ] {
            assert_eq!(
                block(&FULL_LAYOUT, &full, name),
                block(&REDUCED_LAYOUT, &reduced, name),
                "{name}"
            );
        }
        // Joint 0 at 0.0 inside [−0.2, 0.2] → 0; joint 1 at 0.01 inside [−0.5, 1.5] → −0.49.
        assert!(reduced[0].abs() < 1e-6);
        assert!((reduced[1] + 0.49).abs() < 1e-6);
    }

    #[test]
    fn goal_error_gives_the_axis_and_distance_of_the_rotation_left() {
        let packer = ObservationPacker::new(vec![[-1.0, 1.0]; NUM_JOINTS]);
        let mut raw = sample_raw();
        let axis = DVec3::new(1.0, -2.0, 0.5).normalize();
        // The object is 0.3 rad past the goal about `axis`: β = α_obj·α_goal⁻¹ turns by +0.3.
        raw.object_orientation = DQuat::from_axis_angle(axis, 0.3) * raw.goal_orientation;
        let mut row = [f32::NAN; GOAL_ERROR_DIM];
        packer.pack_goal_error(&raw, &mut row);
        let at = |name: &str| {
            let f = GOAL_ERROR_LAYOUT.iter().find(|f| f.name == name).unwrap();
            &row[f.offset - FULL_STATE_DIM - NUM_ACTIONS..][..f.dim]
        };
        let got_axis = at("goal_error_axis");
        for (g, w) in got_axis.iter().zip(axis.to_array()) {
            assert!((f64::from(*g) - w).abs() < 1e-5, "{got_axis:?} vs {axis}");
        }
        assert!((f64::from(at("goal_error_angle")[0]) - 0.3 / std::f64::consts::PI).abs() < 1e-6);
        assert!((f64::from(at("goal_error_closeness")[0]) - 0.1 / 0.4).abs() < 1e-6);
        // At the goal: no axis, distance 0, closeness 1.
        raw.object_orientation = raw.goal_orientation;
        packer.pack_goal_error(&raw, &mut row);
        for (g, w) in row.iter().zip([0.0, 0.0, 0.0, 0.0, 1.0]) {
            assert!((g - w).abs() < 1e-6, "{row:?}");
        }
        assert_eq!(
            GOAL_ERROR_LAYOUT[2].offset + 1,
            FULL_STATE_DIM + NUM_ACTIONS + GOAL_ERROR_DIM
        );
    }

    #[test]
    fn goal_error_statistics_are_those_of_uniform_rotations() {
        let (mean, var) = goal_error_statistics(20_000);
        // Axis components: mean 0, variance 1/3; angle: mean (π/2 + 2/π)/π = 0.7026.
        for k in 0..3 {
            assert!(
                mean[k].abs() < 0.02 && (var[k] - 1.0 / 3.0).abs() < 0.01,
                "{k}"
            );
        }
        assert!((mean[3] - 0.7026).abs() < 0.01, "{}", mean[3]);
        assert!(
            mean[4] > 0.03 && mean[4] < 0.2 && var[4] > 0.0,
            "{mean:?} {var:?}"
        );
    }

    #[test]
    fn noise_touches_only_the_state() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut row = vec![0.0f32; 51];
        add_state_noise(&mut row, 31, 0.001, &mut rng);
        assert!(row[..31].iter().all(|v| v.abs() <= 0.001));
        assert!(row[..31].iter().any(|v| *v != 0.0));
        assert!(row[31..].iter().all(|v| *v == 0.0));
    }
}
