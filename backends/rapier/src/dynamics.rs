//! Applying [`DynamicsParams`] (domain randomization) to a Rapier world.
//!
//! Values are only written where they differ from what the world holds, so re-applying the
//! parameters in force to a restored snapshot leaves it bit-identical.

use inhand_core::scene::Scene;
use inhand_core::DynamicsParams;
use rapier3d::prelude::*;

use crate::model::{mass_properties, BodyKind, ModelMap};
use crate::snapshot::WorldParts;

/// Writes masses (inertia scaled alike), geom frictions, joint dampings and joint ranges.
/// Actuator gains live in the simulator, not in the world.
pub fn apply_dynamics(
    world: &mut PhysicsWorld,
    map: &ModelMap,
    scene: &Scene,
    _template: &WorldParts,
    params: &DynamicsParams,
) {
    for ((body, b), &mass) in scene
        .bodies
        .iter()
        .zip(&map.bodies)
        .zip(&params.body_mass_kg)
    {
        if b.kind == BodyKind::Fixed {
            continue;
        }
        let props = mass_properties(&body.inertial, mass / body.inertial.mass_kg);
        let wanted = Some(Box::new(RigidBodyAdditionalMassProps::MassProps(props)));
        // `get_mut` alone enters a body in Rapier's modified set (which the next step
        // processes and a snapshot records): only take it for a real change.
        let unchanged = world
            .bodies
            .get(b.handle)
            .is_none_or(|rb| rb.mass_properties().additional_local_mprops == wanted);
        if !unchanged {
            if let Some(rb) = world.bodies.get_mut(b.handle) {
                rb.set_additional_mass_properties(props, true);
            }
        }
    }
    for (&handle, &friction) in map.colliders.iter().zip(&params.geom_friction) {
        // Same as for bodies: `get_mut` flags the collider as modified.
        let unchanged = world
            .colliders
            .get(handle)
            .is_none_or(|c| c.friction() == friction as f32);
        if !unchanged {
            if let Some(c) = world.colliders.get_mut(handle) {
                c.set_friction(friction as f32);
            }
        }
    }
    for ((joint, &damping), &[lo, hi]) in map
        .joints
        .iter()
        .zip(&params.joint_damping)
        .zip(&params.joint_range_rad)
    {
        let Some(mb) = world.multibody_joints.get_multibody_mut(joint.multibody) else {
            continue;
        };
        mb.damping_mut()[joint.dof] = damping as f32;
        let Some(link) = mb.link_mut(joint.link_id) else {
            continue;
        };
        let data = &mut link.joint.data;
        let (axis, mask) = joint.limit_axis();
        if lo.is_finite() || hi.is_finite() {
            // Only the values: whether the limit row is in the solver is decided before each
            // step from the joint position (see `RapierSimulator::update_active_limits`).
            let limits = &mut data.limits[axis as usize];
            limits.min = lo as f32;
            limits.max = hi as f32;
        } else {
            data.limit_axes.remove(mask);
        }
    }
}
