//! Reading and writing the scene-level state of a Rapier world: joint coordinates, free-body
//! poses and origin twists, link poses and twists, contacts.
//!
//! Rapier's linear velocities are those of the centre of mass; the scene's are those of the
//! body origin. Both directions convert with the same f64 lever arm `R·com_local`, so a state
//! read and written back is bit-identical in f32.

use inhand_core::glam::{DQuat, DVec3};
use inhand_core::math::{Pose, Twist};
use inhand_core::scene::{BodyId, Scene};
use inhand_core::state::unit_rotation;
use inhand_core::{BallJointState, Contact, FreeBodyState, ModelLayout};
use rapier3d::geometry::NEW_CONTACT_BIT;
use rapier3d::na::{DVector, Vector6};
use rapier3d::prelude::*;

use crate::convert::{
    pose_from_rapier, quat_from_rapier, quat_to_rapier_exact, vec_from_rapier, vec_to_rapier,
};
use crate::model::{BodyKind, ModelMap};

/// Quaternions closer to unit norm than this (about 8 f32 ulps of 1) are already as unit as f32
/// can make them: restored untouched.
const KEEP_UNIT_WITHIN: f64 = 1e-6;

/// Joint positions and velocities in canonical order (rad and rad/s, m and m/s on prismatic
/// joints).
pub fn joint_state(world: &PhysicsWorld, map: &ModelMap, q: &mut [f64], qd: &mut [f64]) {
    for (j, joint) in map.joints.iter().enumerate() {
        let Some(mb) = world.multibody_joints.get_multibody(joint.multibody) else {
            continue;
        };
        if let Some(link) = mb.link(joint.link_id) {
            if let Some(out) = q.get_mut(j) {
                *out = link.joint().coords()[joint.coord()] as f64;
            }
        }
        if let Some(out) = qd.get_mut(j) {
            *out = mb.generalized_velocity()[joint.dof] as f64;
        }
    }
}

/// Ball-joint rotations and body-frame angular velocities (`ModelLayout::ball_joint_names`
/// order). Rapier holds the rotation as the joint's `joint_rot` and the angular velocity in
/// the rest frame (frame 1); the body-frame value is `R⁻¹·u`, in f64.
pub fn ball_joint_states(world: &PhysicsWorld, map: &ModelMap) -> Vec<BallJointState> {
    map.balls
        .iter()
        .map(|ball| {
            let Some(mb) = world.multibody_joints.get_multibody(ball.multibody) else {
                return BallJointState::default();
            };
            let rotation = mb
                .link(ball.link_id)
                .map_or(DQuat::IDENTITY, |l| quat_from_rapier(l.joint().joint_rot()));
            let v = mb.generalized_velocity();
            let u = DVec3::new(
                v[ball.dof] as f64,
                v[ball.dof + 1] as f64,
                v[ball.dof + 2] as f64,
            );
            BallJointState {
                rotation,
                angular_velocity_rad_s: rotation.conjugate() * u,
            }
        })
        .collect()
}

/// Writes joint positions and velocities exactly (f64 → f32), ball joints to f32 round-off,
/// and updates the link poses.
pub fn write_joint_state(
    world: &mut PhysicsWorld,
    map: &ModelMap,
    q: &[f64],
    qd: &[f64],
    balls: &[BallJointState],
) {
    let mut touched: Vec<MultibodyIndex> = Vec::new();
    for multibody in map
        .joints
        .iter()
        .map(|j| j.multibody)
        .chain(map.balls.iter().map(|b| b.multibody))
    {
        if !touched.contains(&multibody) {
            touched.push(multibody);
        }
    }
    for index in touched {
        let Some(mb) = world.multibody_joints.get_multibody_mut(index) else {
            continue;
        };
        let ndofs = mb.ndofs();
        // Coordinates can only be displaced: `c + (−c)` is exactly 0 and `0 + t·1` exactly t.
        let mut back = vec![0.0f32; ndofs];
        let mut to = vec![0.0f32; ndofs];
        for (j, joint) in map.joints.iter().enumerate() {
            if joint.multibody != index {
                continue;
            }
            if let Some(link) = mb.link(joint.link_id) {
                back[joint.dof] = -link.joint().coords()[joint.coord()];
            }
            to[joint.dof] = q[j] as f32;
        }
        // A spherical joint integrates `R ← exp(d)·R`: one displacement `d = log(R*·R⁻¹)`,
        // computed in f64, takes it to the wanted rotation `R*`.
        for (ball, state) in map.balls.iter().zip(balls) {
            if ball.multibody != index {
                continue;
            }
            if let Some(link) = mb.link(ball.link_id) {
                let current = quat_from_rapier(link.joint().joint_rot());
                let wanted = unit_rotation(state.rotation, KEEP_UNIT_WITHIN);
                let delta = wanted * current.conjugate();
                // The short way round (q and −q are one rotation).
                let delta = if delta.w < 0.0 { -delta } else { delta };
                let d = delta.to_scaled_axis();
                to[ball.dof..ball.dof + 3].copy_from_slice(&[d.x as f32, d.y as f32, d.z as f32]);
            }
        }
        mb.apply_displacements(&back);
        mb.apply_displacements(&to);
        let mut v = mb.generalized_velocity_mut();
        for (j, joint) in map.joints.iter().enumerate() {
            if joint.multibody == index {
                v[joint.dof] = qd[j] as f32;
            }
        }
        for (ball, state) in map.balls.iter().zip(balls) {
            if ball.multibody == index {
                let u =
                    unit_rotation(state.rotation, KEEP_UNIT_WITHIN) * state.angular_velocity_rad_s;
                for (k, value) in u.to_array().into_iter().enumerate() {
                    v[ball.dof + k] = value as f32;
                }
            }
        }
        mb.forward_kinematics(&world.bodies, false);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }
    set_link_velocities(world, map, None);
}

/// COM velocity and angular velocity of a multibody link from `J·q̇`.
fn link_com_velocity(world: &PhysicsWorld, handle: RigidBodyHandle) -> Option<(Vector, Vector)> {
    let link = world.multibody_joints.rigid_body_link(handle)?;
    let mb = world.multibody_joints.get_multibody(link.multibody)?;
    let jac = mb.body_jacobian(link.id);
    let qd: DVector<Real> = mb.generalized_velocity().into_owned();
    if jac.ncols() != qd.len() {
        return None;
    }
    let v: Vector6<Real> = jac * qd;
    Some((Vector::new(v[0], v[1], v[2]), Vector::new(v[3], v[4], v[5])))
}

/// Lever arm from the body origin to its centre of mass, world frame, f64. The COM comes from
/// the scene (as Rapier holds it, in f32), not from the body, whose mass properties are only
/// refreshed by the next step.
fn com_offset(scene: &Scene, body: BodyId, pose: &Pose) -> DVec3 {
    let com = scene
        .bodies
        .get(body)
        .map_or(DVec3::ZERO, |b| b.inertial.com_m);
    pose.rotation * vec_from_rapier(vec_to_rapier(com))
}

/// Pose and origin twist of a free body.
pub fn free_body_state(
    world: &PhysicsWorld,
    map: &ModelMap,
    scene: &Scene,
    body: BodyId,
) -> FreeBodyState {
    FreeBodyState {
        pose: body_pose(world, map, body),
        twist: body_twist(world, map, scene, body),
    }
}

/// Writes a free body's pose and origin twist.
pub fn write_free_body(
    world: &mut PhysicsWorld,
    map: &ModelMap,
    scene: &Scene,
    body: BodyId,
    state: &FreeBodyState,
) {
    let Some(b) = map.bodies.get(body) else {
        return;
    };
    let Some(rb) = world.bodies.get_mut(b.handle) else {
        return;
    };
    let p = &state.pose;
    // `SimState::validate` accepted the norm; one Rapier normalized itself (in f32) is kept
    // bit for bit, anything further from unit is normalized in f64 first.
    let rotation = unit_rotation(p.rotation, KEEP_UNIT_WITHIN);
    let pose = rapier3d::math::Pose::from_parts(
        vec_to_rapier(p.position_m),
        quat_to_rapier_exact(rotation),
    );
    rb.set_position(pose, true);
    let omega = state.twist.angular_rad_s;
    let r = com_offset(scene, body, &pose_from_rapier(&pose));
    let v_com = state.twist.linear_m_s + omega.cross(r);
    rb.set_linvel(vec_to_rapier(v_com), true);
    rb.set_angvel(vec_to_rapier(omega), true);
    let Some(link) = world.multibody_joints.rigid_body_link(b.handle).copied() else {
        return;
    };
    // A floating base: its multibody holds the pose (read from the body by forward
    // kinematics) and the velocity (the root's first six generalized velocities: the
    // origin's linear velocity, then the angular velocity, world frame).
    let Some(mb) = world.multibody_joints.get_multibody_mut(link.multibody) else {
        return;
    };
    let mut v = mb.generalized_velocity_mut();
    let (linear, angular) = (vec_to_rapier(state.twist.linear_m_s), vec_to_rapier(omega));
    for (k, value) in [
        linear.x, linear.y, linear.z, angular.x, angular.y, angular.z,
    ]
    .into_iter()
    .enumerate()
    {
        v[k] = value;
    }
    mb.forward_kinematics(&world.bodies, true);
    mb.update_rigid_bodies(&mut world.bodies, true);
    set_link_velocities(world, map, Some(link.multibody));
}

/// Gives the link bodies (of one multibody, or of all) their velocities from `J·q̇`: Rapier
/// recomputes them each step; this keeps read-outs and collision prediction consistent right
/// after a restore.
fn set_link_velocities(world: &mut PhysicsWorld, map: &ModelMap, only: Option<MultibodyIndex>) {
    for body in &map.bodies {
        if body.kind == BodyKind::Fixed {
            continue;
        }
        let Some(link) = world.multibody_joints.rigid_body_link(body.handle).copied() else {
            continue;
        };
        if only.is_some_and(|m| m != link.multibody) {
            continue;
        }
        if let Some((v, w)) = link_com_velocity(world, body.handle) {
            if let Some(rb) = world.bodies.get_mut(body.handle) {
                rb.set_linvel(v, false);
                rb.set_angvel(w, false);
            }
        }
    }
}

/// World pose of a body frame.
pub fn body_pose(world: &PhysicsWorld, map: &ModelMap, body: BodyId) -> Pose {
    let Some(b) = map.bodies.get(body) else {
        return Pose::IDENTITY;
    };
    if b.kind == BodyKind::Link {
        if let Some(link) = world.multibody_joints.rigid_body_link(b.handle) {
            if let Some(l) = world
                .multibody_joints
                .get_multibody(link.multibody)
                .and_then(|mb| mb.link(link.id))
            {
                return pose_from_rapier(l.local_to_world());
            }
        }
    }
    world
        .bodies
        .get(b.handle)
        .map_or(Pose::IDENTITY, |rb| pose_from_rapier(rb.position()))
}

/// Velocity of a body's origin and its angular velocity, world frame.
pub fn body_twist(world: &PhysicsWorld, map: &ModelMap, scene: &Scene, body: BodyId) -> Twist {
    let Some(b) = map.bodies.get(body) else {
        return Twist::default();
    };
    let Some(rb) = world.bodies.get(b.handle) else {
        return Twist::default();
    };
    let (v_com, omega) = match b.kind {
        BodyKind::Fixed => return Twist::default(),
        // A floating base (the free root of a multibody) moves with its multibody.
        BodyKind::Free => {
            if let Some(twist) = floating_base_twist(world, b.handle) {
                return twist;
            }
            (rb.linvel(), rb.angvel())
        }
        BodyKind::Link => match link_com_velocity(world, b.handle) {
            Some(v) => v,
            None => return Twist::default(),
        },
    };
    let omega = vec_from_rapier(omega);
    let r = com_offset(scene, body, &body_pose(world, map, body));
    Twist {
        linear_m_s: vec_from_rapier(v_com) - omega.cross(r),
        angular_rad_s: omega,
    }
}

/// The twist of a floating base (the free root of a multibody), exactly as its multibody holds
/// it: the first six generalized velocities are the origin's linear velocity and the angular
/// velocity, world frame. `None` for a body that is no multibody's free root.
fn floating_base_twist(world: &PhysicsWorld, handle: RigidBodyHandle) -> Option<Twist> {
    let link = world.multibody_joints.rigid_body_link(handle)?;
    let mb = world.multibody_joints.get_multibody(link.multibody)?;
    let v = mb.generalized_velocity();
    if link.id != 0 || v.len() < 6 {
        return None;
    }
    let at = |k: usize| v[k] as f64;
    Some(Twist {
        linear_m_s: DVec3::new(at(0), at(1), at(2)),
        angular_rad_s: DVec3::new(at(3), at(4), at(5)),
    })
}

/// Active contacts with their normal forces over the last physics step.
pub fn contacts(world: &PhysicsWorld, layout: &ModelLayout, out: &mut Vec<Contact>) {
    out.clear();
    let dt = world.integration_parameters.dt as f64;
    let geom_of = |h: ColliderHandle| world.colliders.get(h).map(|c| c.user_data as usize);
    for pair in world.narrow_phase.contact_pairs() {
        let Some(rigid) = pair.rigid() else {
            continue;
        };
        let (Some(ga), Some(gb)) = (geom_of(pair.collider1), geom_of(pair.collider2)) else {
            continue;
        };
        for m in rigid.solver_manifolds() {
            let normal = vec_from_rapier(m.data.normal);
            for sc in m.data.solver_contacts.iter() {
                let id = (sc.contact_id[0] & !NEW_CONTACT_BIT) as usize;
                let impulse = m.points.get(id).map_or(0.0, |p| p.data.impulse as f64);
                let (p1, p2) = m.data.solver_contact_world_points(sc, &world.bodies);
                out.push(Contact {
                    geom_a: ga,
                    geom_b: gb,
                    body_a: layout.geom_bodies.get(ga).copied().flatten(),
                    body_b: layout.geom_bodies.get(gb).copied().flatten(),
                    position_m: (vec_from_rapier(p1) + vec_from_rapier(p2)) * 0.5,
                    normal,
                    depth_m: -(sc.dist as f64),
                    normal_force_n: if dt > 0.0 { impulse / dt } else { 0.0 },
                });
            }
        }
    }
}
