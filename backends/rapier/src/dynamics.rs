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
        if let Some(rb) = world.bodies.get_mut(b.handle) {
            // Rapier compares and only flags a change when the properties differ.
            rb.set_additional_mass_properties(props, true);
        }
    }
    for (&handle, &friction) in map.colliders.iter().zip(&params.geom_friction) {
        if let Some(c) = world.colliders.get_mut(handle) {
            if c.friction() != friction as f32 {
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
        if lo.is_finite() || hi.is_finite() {
            // Only the values: whether the limit row is in the solver is decided before each
            // step from the joint position (see `RapierSimulator::update_active_limits`).
            let limits = &mut data.limits[JointAxis::AngX as usize];
            limits.min = lo as f32;
            limits.max = hi as f32;
        } else {
            data.limit_axes.remove(JointAxesMask::ANG_X);
        }
    }
}
