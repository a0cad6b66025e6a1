//! Equality constraints as MJCF's `<equality>` writes them. MuJoCo enforces them (softly, with
//! its default solver parameters); Rapier closes `connect` and `weld` loops with impulse joints
//! and runs joint equalities as spring-dampers along the row.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// One equality constraint.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Equality {
    /// `q1 = c0 + c1·q2 + c2·q2² + c3·q2³ + c4·q2⁴` between two revolute or prismatic joints
    /// (MJCF `<joint joint1 joint2 polycoef>`); without `joint2`, `q1 = c0`.
    Joint {
        /// Constraint name.
        name: String,
        /// The constrained joint.
        joint1: String,
        /// The joint it follows, if any.
        joint2: Option<String>,
        /// Polynomial coefficients `c0 … c4`, in the joints' units.
        polycoef: [f64; 5],
    },
    /// A point of `body1` (`anchor_m`, in its frame) held at the point of `body2` (the world
    /// when `None`) that coincides with it at rest: a ball-joint closure (MJCF `<connect>`).
    Connect {
        /// Constraint name.
        name: String,
        /// The first body.
        body1: String,
        /// The second body; `None` is the world.
        body2: Option<String>,
        /// The connected point in `body1`'s frame, m.
        anchor_m: DVec3,
    },
    /// Two bodies held at their relative pose at rest (MJCF `<weld>` without `relpose`).
    Weld {
        /// Constraint name.
        name: String,
        /// The first body.
        body1: String,
        /// The second body; `None` is the world.
        body2: Option<String>,
        /// The weld point in `body2`'s frame (the world's when `None`), m: where MuJoCo
        /// measures the position error, which sets how the soft weld yields under load.
        #[serde(default)]
        anchor_m: DVec3,
    },
}

impl Equality {
    /// The constraint's name.
    pub fn name(&self) -> &str {
        match self {
            Equality::Joint { name, .. }
            | Equality::Connect { name, .. }
            | Equality::Weld { name, .. } => name,
        }
    }

    /// MJCF's element name for it: `joint`, `connect` or `weld`.
    pub fn kind(&self) -> &'static str {
        match self {
            Equality::Joint { .. } => "joint",
            Equality::Connect { .. } => "connect",
            Equality::Weld { .. } => "weld",
        }
    }
}
