//! MJCF's `connect` and `weld` equalities as Rapier impulse joints: loop closures on the
//! multibodies (or joints between free bodies), solved with the contacts. A `connect` is a
//! spherical joint whose anchors coincide at the rest pose; a `weld` a fixed joint holding the
//! two bodies' relative pose at rest. Both keep contacts between the two bodies on, as MuJoCo
//! does. Joint equalities (`q1 = poly(q2)`) are joint-space rows of the simulator instead
//! (`sim::soft_rows`).

use inhand_core::math::Pose;
use inhand_core::scene::{Equality, Scene};
use rapier3d::prelude::*;

use super::{BodyKind, BodyMap};
use crate::convert::{pose_to_rapier, vec_to_rapier};

/// Inserts an impulse joint for every `connect` and `weld` of the scene, given its bodies in
/// the world and their rest poses. A constraint between two bodies welded to the world holds
/// by itself and gets none.
pub(super) fn insert_loop_joints(
    scene: &Scene,
    rest: &[Pose],
    bodies: &[BodyMap],
    world: &mut PhysicsWorld,
) {
    let mut ground: Option<RigidBodyHandle> = None;
    for eq in &scene.equalities {
        let (body1, body2) = match eq {
            Equality::Connect { body1, body2, .. } | Equality::Weld { body1, body2, .. } => {
                (body1, body2)
            }
            Equality::Joint { .. } => continue,
        };
        // Validation checked that the bodies exist.
        let Some(b1) = scene.body_id(body1) else {
            continue;
        };
        let b2 = body2.as_deref().and_then(|name| scene.body_id(name));
        let kind2 = b2.map_or(BodyKind::Fixed, |b| bodies[b].kind);
        if bodies[b1].kind == BodyKind::Fixed && kind2 == BodyKind::Fixed {
            continue;
        }
        let pose1 = rest[b1];
        let pose2 = b2.map_or(Pose::IDENTITY, |b| rest[b]);
        let handle2 = match b2 {
            Some(b) => bodies[b].handle,
            None => *ground.get_or_insert_with(|| {
                world
                    .bodies
                    .insert(RigidBodyBuilder::fixed().pose(pose_to_rapier(&Pose::IDENTITY)))
            }),
        };
        let joint: GenericJoint = match eq {
            Equality::Connect { anchor_m, .. } => {
                let in_world = pose1.transform_point(*anchor_m);
                let in_body2 = pose2.inverse().transform_point(in_world);
                SphericalJointBuilder::new()
                    .local_anchor1(vec_to_rapier(*anchor_m))
                    .local_anchor2(vec_to_rapier(in_body2))
                    .build()
                    .into()
            }
            Equality::Weld { anchor_m, .. } => {
                // Both frames sit at the weld point, aligned with body2 at rest.
                let frame2 = Pose::new(*anchor_m, inhand_core::glam::DQuat::IDENTITY);
                let frame1 = pose1.inverse().compose(&pose2).compose(&frame2);
                FixedJointBuilder::new()
                    .local_frame1(pose_to_rapier(&frame1))
                    .local_frame2(pose_to_rapier(&frame2))
                    .build()
                    .into()
            }
            Equality::Joint { .. } => continue,
        };
        world
            .impulse_joints
            .insert(bodies[b1].handle, handle2, joint, true);
    }
}
