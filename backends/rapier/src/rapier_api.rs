//! The few calls whose form depends on which rapier3d is compiled in ([`crate::RAPIER_BUILD`]):
//! the published crate, or this repository's patched fast path (cfg `inhand_rapier_patched`,
//! set by `build.rs`). Everything else in this crate uses only the published API.

use rapier3d::na::DVector;
use rapier3d::prelude::{Multibody, PhysicsWorld};

use crate::model::multibody_indices;

/// Chooses how every multibody takes its Coriolis, centrifugal and gyroscopic forces.
///
/// Patched: `implicit = false` takes them explicitly with the mass matrix the constraints use,
/// as MuJoCo's `implicitfast` does (patch 0014); `true` is Rapier's linearized implicit form.
/// Published: only Rapier's linearized form exists; `implicit = false` is logged once and the
/// linearized form is used. The two integrate the same equations and differ at first order in
/// `dt` on fast rotations (`docs/backends.md` has the measured difference).
pub(crate) fn set_implicit_coriolis(world: &mut PhysicsWorld, implicit: bool) {
    #[cfg(inhand_rapier_patched)]
    for index in multibody_indices(world) {
        if let Some(mb) = world.multibody_joints.get_multibody_mut(index) {
            mb.set_implicit_coriolis(implicit);
        }
    }
    #[cfg(not(inhand_rapier_patched))]
    if !implicit && !multibody_indices(world).is_empty() {
        use std::sync::Once;
        static WARNED: Once = Once::new();
        WARNED.call_once(|| {
            log::info!(
                "published rapier3d: the velocity-product forces stay Rapier's linearized \
                 implicit ones (the explicit, implicitfast-like option is patch 0014; \
                 ./scripts/setup.sh builds with it)"
            )
        });
    }
}

/// Solves `M·x = b` in place with the multibody's augmented mass matrix of its last step
/// (kinematic-reduced ordering, which is the DoF ordering when no DoF is kinematic). Returns
/// `false` while there is no factorization of that size (before the first step) or when it is
/// singular.
pub(crate) fn solve_augmented_mass(mb: &Multibody, b: &mut DVector<f32>) -> bool {
    #[cfg(inhand_rapier_patched)]
    {
        mb.solve_augmented_mass_mut(b)
    }
    #[cfg(not(inhand_rapier_patched))]
    {
        let lu = mb.inv_augmented_mass();
        // nalgebra's LU has no size accessor and panics on a size mismatch; `u()` copies a
        // triangle (only ball joints past their limit come here).
        if lu.u().ncols() != b.nrows() {
            return false;
        }
        lu.solve_mut(b)
    }
}
