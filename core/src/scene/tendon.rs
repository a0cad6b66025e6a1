//! Fixed-tendon length limits as MJCF's `<tendon><fixed range>` writes them: a bound on a
//! linear combination of joint positions. MuJoCo enforces it as a soft limit row; the Rapier
//! backend, which has no such row, as a one-sided spring-damper calibrated on MuJoCo's.

use serde::{Deserialize, Serialize};

/// One term `coef · q_joint` of a fixed tendon's length.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TendonTerm {
    /// A revolute or prismatic joint.
    pub joint: String,
    /// Tendon length per unit of the joint's coordinate (per rad, or per m).
    pub coef: f64,
}

/// A fixed tendon whose length `L = Σ coef_i · q_i` is held inside `range` (MJCF `<fixed
/// limited="true" range="lo hi">`). The OpenAI Shadow hand model couples each finger's two
/// distal joints this way: a tendon `0.00705·q_J0 − 0.00805·q_J1` limited to ±0.001.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TendonLimit {
    /// Unique tendon-limit name.
    pub name: String,
    /// The length's terms, at least one, each on a different joint.
    pub terms: Vec<TendonTerm>,
    /// Allowed lengths `[lo, hi]`, in the tendon's units (lo ≤ hi).
    pub range: [f64; 2],
}
