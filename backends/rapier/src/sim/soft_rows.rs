//! Scalar constraints on joint coordinates that Rapier's solver has no row for: fixed-tendon
//! length limits (MJCF `<fixed range>`) and joint equalities (`<equality><joint>`,
//! `q1 = c0 + c1·q2 + … + c4·q2⁴`). Each is a spring-damper along its row, the way MuJoCo's
//! soft constraints behave at their default `solref` (0.02 s, critically damped).
//!
//! A row has a residual `r(q)` and its gradient `J` (over joint coordinates). With `M` Rapier's
//! augmented mass matrix of the last step, the row's effective mass is `m = 1/(Jᵀ·M⁻¹·J)` (the
//! joints the row does not name move as a constraint solver would let them), and the row
//! applies the generalized force `J·f` with `f = −m·(ω_n²·r + 2·ω_n·ṙ)`: a critically damped
//! spring of bandwidth `ω_n` whatever the row's units. Equalities pull both ways; a limit only
//! pushes back into its range.
//!
//! `ω_n` is MuJoCo's steady-state stiffness at its default `solref` (0.02 s, damping ratio 1)
//! and `solimp` (impedance `d` = 0.95 once violated): MuJoCo's row accelerates as
//! `r̈ = d·(−b·ṙ − k·r) + (1 − d)·a_free` with `k = 1/(0.95²·0.02²)`, so a steady load
//! `a_free` holds it at `r = (1 − d)·a_free/(d·k)`, a spring of `√(d·k/(1 − d))` = 229 rad/s.
//! It is capped at `1/(2·dt)` for the explicit step's sake (125 rad/s at 4 ms). Before the
//! first physics step Rapier has no mass matrix and the rows wait one step.

use inhand_core::scene::{Equality, Scene, TendonLimit};
use inhand_core::{ModelLayout, SimError};
use rapier3d::na::DVector;

use super::RapierSimulator;
use crate::rapier_api::solve_augmented_mass;

/// Bandwidth of a row's spring, rad/s (see the module docs).
const ROW_BANDWIDTH_RAD_S: f64 = 229.0;

/// One joint-space row, in joint indices.
#[derive(Clone, Debug)]
pub(crate) enum SoftRow {
    /// `lo ≤ Σ coef·q ≤ hi`.
    TendonLimit {
        terms: Vec<(usize, f64)>,
        range: [f64; 2],
    },
    /// `q1 = poly(q2)`, or `q1 = c0` without a second joint.
    JointEquality {
        joint1: usize,
        joint2: Option<usize>,
        polycoef: [f64; 5],
    },
}

impl SoftRow {
    /// The scene's tendon limits and joint equalities as rows.
    pub(crate) fn of_scene(scene: &Scene, layout: &ModelLayout) -> Result<Vec<Self>, SimError> {
        let mut rows = Vec::new();
        for TendonLimit { terms, range, .. } in &scene.tendon_limits {
            let terms = terms
                .iter()
                .map(|t| Ok((layout.joint(&t.joint)?, t.coef)))
                .collect::<Result<_, SimError>>()?;
            rows.push(SoftRow::TendonLimit {
                terms,
                range: *range,
            });
        }
        for eq in &scene.equalities {
            if let Equality::Joint {
                joint1,
                joint2,
                polycoef,
                ..
            } = eq
            {
                rows.push(SoftRow::JointEquality {
                    joint1: layout.joint(joint1)?,
                    joint2: joint2.as_deref().map(|j| layout.joint(j)).transpose()?,
                    polycoef: *polycoef,
                });
            }
        }
        Ok(rows)
    }

    /// The row's force law at joint positions `q` and velocities `qd`: its gradient (into
    /// `jacobian`) and the spring-damper input `(r, ṙ)` it should act on, or `None` while it
    /// is inactive (a limit inside its range). A limit's residual is signed so that a
    /// positive force pushes back inside.
    fn evaluate(&self, q: &[f64], qd: &[f64], jacobian: &mut Vec<(usize, f64)>) -> Option<Side> {
        jacobian.clear();
        match self {
            SoftRow::TendonLimit { terms, range } => {
                let length: f64 = terms.iter().map(|&(j, c)| c * q[j]).sum();
                let rate: f64 = terms.iter().map(|&(j, c)| c * qd[j]).sum();
                jacobian.extend_from_slice(terms);
                if length > range[1] {
                    Some(Side::Upper(length - range[1], rate))
                } else if length < range[0] {
                    Some(Side::Lower(range[0] - length, -rate))
                } else {
                    None
                }
            }
            SoftRow::JointEquality {
                joint1,
                joint2,
                polycoef: c,
            } => {
                let (x, x_dot) = joint2.map_or((0.0, 0.0), |j| (q[j], qd[j]));
                let value = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4])));
                let slope = c[1] + x * (2.0 * c[2] + x * (3.0 * c[3] + x * 4.0 * c[4]));
                jacobian.push((*joint1, 1.0));
                if let Some(j) = *joint2 {
                    jacobian.push((j, -slope));
                }
                Some(Side::Both(q[*joint1] - value, qd[*joint1] - slope * x_dot))
            }
        }
    }
}

/// Which way an active row acts: `(violation, its rate)`.
enum Side {
    /// Two-sided: `f = −m·(k·r + c·ṙ)`.
    Both(f64, f64),
    /// Past the upper end: pushes down, never pulls.
    Upper(f64, f64),
    /// Past the lower end: pushes up, never pulls.
    Lower(f64, f64),
}

impl RapierSimulator {
    /// Adds every soft row's generalized force to `self.tau` (after
    /// [`Self::compute_joint_forces`] filled it from this step's state).
    pub(super) fn add_soft_row_forces(&mut self) {
        if self.soft_rows.is_empty() {
            return;
        }
        let dt = self.scene.options.timestep_s;
        let bandwidth = ROW_BANDWIDTH_RAD_S.min(0.5 / dt);
        let (k, c) = (bandwidth * bandwidth, 2.0 * bandwidth);
        let mut jacobian = Vec::new();
        for row in &self.soft_rows {
            let Some(side) = row.evaluate(&self.q, &self.qd, &mut jacobian) else {
                continue;
            };
            let Some(mass) = self.row_mass(&jacobian) else {
                continue;
            };
            let force = match side {
                Side::Both(r, rate) => -mass * (k * r + c * rate),
                Side::Upper(r, rate) => -(mass * (k * r + c * rate)).max(0.0),
                Side::Lower(r, rate) => (mass * (k * r + c * rate)).max(0.0),
            };
            for &(j, g) in &jacobian {
                self.tau[j] += g * force;
            }
        }
    }

    /// `1/(Jᵀ·M⁻¹·J)` for a row over joint coordinates, summed over the multibodies it spans
    /// (a row across two trees sees both compliances); `None` without a factorization.
    fn row_mass(&self, jacobian: &[(usize, f64)]) -> Option<f64> {
        let mut compliance = 0.0;
        let mut done: Vec<_> = Vec::new();
        for &(j, _) in jacobian {
            let index = self.map.joints[j].multibody;
            if done.contains(&index) {
                continue;
            }
            done.push(index);
            let mb = self.world.multibody_joints.get_multibody(index)?;
            let mut x = DVector::<f32>::zeros(mb.ndofs());
            let in_this = || {
                jacobian
                    .iter()
                    .map(|&(j, g)| (&self.map.joints[j], g))
                    .filter(|(joint, _)| joint.multibody == index)
            };
            for (joint, g) in in_this() {
                x[joint.dof] += g as f32;
            }
            if !solve_augmented_mass(mb, &mut x) {
                return None;
            }
            compliance += in_this()
                .map(|(joint, g)| g * x[joint.dof] as f64)
                .sum::<f64>();
        }
        (compliance.is_finite() && compliance > 0.0).then(|| 1.0 / compliance)
    }
}
