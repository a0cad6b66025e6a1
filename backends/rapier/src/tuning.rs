//! Rapier-specific settings that a [`inhand_core::Scene`] does not fix.

/// Rapier settings that the scene does not fix (solver iterations, dt and gravity come from
/// the scene's `PhysicsOptions`).
#[derive(Clone, Debug, PartialEq)]
pub struct RapierTuning {
    /// Maximum CCD substeps; 0 turns continuous collision detection off entirely.
    pub max_ccd_substeps: usize,
    /// Reuse a contact pair's points while the pair moved less than
    /// `contact_recycle_distance_m` since its last full update (Rapier's default is on, 5 cm).
    pub contact_recycling: bool,
    /// Largest motion of a pair, since its last full update, at which its contact points are
    /// reused, m.
    pub contact_recycle_distance_m: f64,
    /// Merge manifolds sharing a normal into at most 4 solver points per plane.
    pub contact_clustering: bool,
    /// How the scene's `solver_iterations` map onto Rapier's solver.
    pub iterations: IterationMapping,
    /// Integrate the `kd` of unsaturated servos implicitly (Rapier's per-DoF damping, as
    /// MuJoCo's `implicitfast` does). `false` applies `−kd·q̇` as an explicit force, which
    /// diverges when `kd·dt / I > 2` for the joint's inertia `I`: kept to show that.
    pub implicit_servo_damping: bool,
    /// Linearize the multibodies' Coriolis, centrifugal and gyroscopic forces into the free
    /// accelerations (Rapier's own default: a second, non-symmetric matrix `M + dt·∂c/∂q̇`
    /// built and factorized every step, with an energy check). `false` takes them explicitly
    /// with the mass matrix the constraints use, as MuJoCo's `implicitfast` integrator (the
    /// one our MJCF selects) does, damping and servo `kd` still implicit: ≈ 1.2× faster on
    /// the hand, and what the consistency tests compare against. That explicit form is patch
    /// 0014: on the published rapier3d ([`crate::RAPIER_BUILD`]) only `true` exists, and
    /// `false` falls back to it (logged once).
    pub implicit_coriolis: bool,
}

/// What the scene's `solver_iterations` means to Rapier.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IterationMapping {
    /// Rapier's own meaning: N solver substeps of `dt/N`, each integrating positions and
    /// re-assembling the multibody mass matrices (one PGS sweep each).
    Substeps,
    /// MuJoCo's meaning: one integration step of `dt` with N PGS iterations; the mass
    /// matrices are assembled once per physics step.
    PgsIterations,
}

impl Default for RapierTuning {
    /// CCD on (one substep), recycling off (5 cm of stale contact points is most of a 5 cm
    /// object), clustering on, implicit servo damping, explicit velocity-product forces
    /// (linearized implicit ones on the published rapier3d, the only ones it has).
    fn default() -> Self {
        Self {
            max_ccd_substeps: 1,
            contact_recycling: false,
            contact_recycle_distance_m: 0.05,
            contact_clustering: true,
            iterations: IterationMapping::PgsIterations,
            implicit_servo_damping: true,
            implicit_coriolis: !crate::RAPIER_BUILD.is_patched(),
        }
    }
}
