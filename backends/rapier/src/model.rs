//! Compiles a [`Scene`] into a Rapier world: rigid bodies with explicit mass properties,
//! colliders, and reduced-coordinate multibodies for the jointed tree.
//!
//! Mapping (see the crate docs for the semantics):
//! - a body welded (through `Joint::Fixed` links only) to the world → a fixed rigid body;
//! - a `Joint::Revolute` body → a multibody link with a revolute joint about the scene axis
//!   through the body origin; its parent is the parent body (or a fixed world anchor);
//! - a `Joint::Prismatic` body → a multibody link with a prismatic joint along the scene axis
//!   (the joint frame's x axis, coordinate `LinX`, in m), parented the same way;
//! - a `Joint::Ball` body → a multibody link with a spherical joint at the body origin (frame 1
//!   the body's rest frame in the parent, frame 2 the body frame), whose three velocity
//!   coordinates are the angular velocity in the rest frame; its rotation-angle limit, which
//!   the spherical multibody joint lacks, is a one-sided spring-damper (`sim::ball_limits`);
//! - a `Joint::Fixed` body under a moving body → a multibody link with a fixed joint;
//! - a `Joint::Free` body → an ordinary dynamic rigid body; when bodies hang from it (a
//!   floating base), the free root of their multibody, whose first six generalized coordinates
//!   are the root's pose (origin position and rotation, world frame) and whose first six
//!   velocities are the origin's linear and the angular velocity, world frame;
//! - a `connect` or `weld` equality → an impulse joint closing the loop ([`loops`]).

use inhand_core::glam::{DMat3, DQuat, DVec3};
use inhand_core::inertia::inertia_tensor;
use inhand_core::math::Pose;
use inhand_core::scene::{Body, Geom, HeightField, Inertial, Joint, JointKind, Scene, Shape};
use inhand_core::SceneError;
use rapier3d::prelude::*;

use crate::contact_filter::ContactFilter;
use crate::convert::{pose_to_rapier, quat_to_rapier, rotation_x_to, vec_to_rapier};

mod loops;

/// Name used in errors.
pub const BACKEND: &str = "rapier";

/// How a scene body is represented in Rapier.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// A fixed rigid body (welded to the world).
    Fixed,
    /// A link of a multibody.
    Link,
    /// A free-floating dynamic rigid body.
    Free,
}

/// One scene body in the Rapier world.
#[derive(Clone, Copy, Debug)]
pub struct BodyMap {
    pub kind: BodyKind,
    pub handle: RigidBodyHandle,
}

/// One joint of joint space (revolute or prismatic, canonical order) in the Rapier world.
#[derive(Clone, Copy, Debug)]
pub struct JointMap {
    /// Revolute (coordinate `AngX`, rad) or prismatic (coordinate `LinX`, m).
    pub kind: JointKind,
    /// The body the joint moves.
    pub child: RigidBodyHandle,
    /// Its parent (a fixed body, the world anchor, or another link).
    pub parent: RigidBodyHandle,
    pub multibody: MultibodyIndex,
    /// Link id inside the multibody.
    pub link_id: usize,
    /// Index of the joint's coordinate in the multibody's generalized vectors.
    pub dof: usize,
    /// Joint axis in the child body frame.
    pub axis_in_child: Vector,
}

impl JointMap {
    /// Index of the joint's coordinate in `MultibodyJoint::coords` (`LinX` = 0, `AngX` = 3).
    pub fn coord(&self) -> usize {
        match self.kind {
            JointKind::Revolute => 3,
            JointKind::Prismatic => 0,
        }
    }

    /// The joint's free axis, whose limit row the simulator switches on and off.
    pub fn limit_axis(&self) -> (JointAxis, JointAxesMask) {
        match self.kind {
            JointKind::Revolute => (JointAxis::AngX, JointAxesMask::ANG_X),
            JointKind::Prismatic => (JointAxis::LinX, JointAxesMask::LIN_X),
        }
    }
}

/// One ball joint (`ModelLayout::ball_joint_names` order) in the Rapier world.
#[derive(Clone, Copy, Debug)]
pub struct BallMap {
    pub multibody: MultibodyIndex,
    /// Link id inside the multibody.
    pub link_id: usize,
    /// Index of the first of its three angular velocity coordinates in the multibody.
    pub dof: usize,
    /// The body it turns and its parent (a fixed body, the world anchor, or another link).
    pub child: RigidBodyHandle,
    pub parent: RigidBodyHandle,
    /// The rest frame's orientation in the parent frame (frame 1 of the Rapier joint).
    pub rest_in_parent: DQuat,
    /// The rotation-angle limit, if any, and the inertia tensor (kg·m², rest frame, about the
    /// joint) of everything the joint turns, at the rest pose: the limit's spring is sized by
    /// its moment about the limit's axis (see `sim::ball_limits`).
    pub max_angle_rad: Option<f64>,
    pub subtree_inertia_kg_m2: DMat3,
}

/// Index tables from scene items to Rapier handles.
#[derive(Clone, Debug)]
pub struct ModelMap {
    pub bodies: Vec<BodyMap>,
    pub joints: Vec<JointMap>,
    pub balls: Vec<BallMap>,
    /// Per global geom (`ModelLayout::geom_names` order).
    pub colliders: Vec<ColliderHandle>,
}

/// Everything Rapier needs, freshly built.
pub struct BuiltWorld {
    pub world: PhysicsWorld,
    pub map: ModelMap,
    /// The scene's body-pair rule; every step must pass it as the physics hooks.
    pub contact_filter: ContactFilter,
}

/// Rapier mass properties of a scene inertial, with the mass (and inertia) scaled by `scale`.
pub fn mass_properties(inertial: &Inertial, scale: f64) -> MassProperties {
    MassProperties::with_principal_inertia_frame(
        vec_to_rapier(inertial.com_m),
        (inertial.mass_kg * scale) as f32,
        vec_to_rapier(inertial.principal_inertia_kg_m2 * scale),
        quat_to_rapier(inertial.principal_axes),
    )
}

/// Collision groups with the scene's AND rule.
pub fn interaction_groups(geom: &Geom) -> InteractionGroups {
    InteractionGroups::new(
        Group::from_bits_retain(geom.collision_group),
        Group::from_bits_retain(geom.collision_mask),
        InteractionTestMode::And,
    )
}

/// A collider for a scene geom. Its density is 0: mass comes only from the body's `Inertial`.
fn collider(geom: &Geom, geom_index: usize) -> Result<Collider, SceneError> {
    let builder = match &geom.shape {
        Shape::Sphere { radius_m } => ColliderBuilder::ball(*radius_m as f32),
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => ColliderBuilder::capsule_z(*half_length_m as f32, *radius_m as f32),
        Shape::Box { half_extents_m } => ColliderBuilder::cuboid(
            half_extents_m.x as f32,
            half_extents_m.y as f32,
            half_extents_m.z as f32,
        ),
        Shape::ConvexHull(mesh) => {
            let points: Vec<Vector> = mesh.vertices_m.iter().map(|v| vec_to_rapier(*v)).collect();
            ColliderBuilder::convex_hull(&points).ok_or_else(|| SceneError::Unsupported {
                backend: BACKEND,
                reason: format!("convex hull of geom `{}` is degenerate", geom.name),
            })?
        }
        Shape::Plane => ColliderBuilder::new(SharedShape::halfspace(Vector::Z)),
        Shape::HeightField(field) => heightfield(field),
    };
    let pose = match geom.shape {
        // parry's height field is y-up over its xz plane: a quarter turn about x puts its
        // heights along the geom's z (and its z, the rows, along −y).
        Shape::HeightField(_) => geom.pose.compose(&Pose::new(
            DVec3::ZERO,
            DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
        )),
        _ => geom.pose,
    };
    Ok(builder
        .position(pose_to_rapier(&pose))
        .density(0.0)
        .friction(geom.friction as f32)
        .friction_combine_rule(CoefficientCombineRule::Max)
        .restitution(0.0)
        .collision_groups(interaction_groups(geom))
        .user_data(geom_index as u128)
        .build())
}

/// The scene's height field as parry's, in parry's frame: row `i` of parry's grid runs along its
/// +z, which the quarter turn of [`collider`] maps to the geom's −y, so it is the scene's row
/// `nrow − 1 − i`; columns run along x in both. parry stores its grid column-major.
fn heightfield(field: &HeightField) -> ColliderBuilder {
    let (nrow, ncol) = (field.nrow, field.ncol);
    let mut heights = vec![0.0f32; nrow * ncol];
    for i in 0..nrow {
        for j in 0..ncol {
            heights[i + j * nrow] = field.heights_m[(nrow - 1 - i) * ncol + j] as f32;
        }
    }
    let [hx, hy] = field.half_extents_m;
    ColliderBuilder::heightfield(
        rapier3d::parry::utils::Array2::new(nrow, ncol, heights),
        Vector::new(2.0 * hx as f32, 1.0, 2.0 * hy as f32),
    )
}

fn body_builder(kind: BodyKind, world_pose: &Pose, body: &Body) -> RigidBodyBuilder {
    let builder = match kind {
        BodyKind::Fixed => RigidBodyBuilder::fixed(),
        BodyKind::Link | BodyKind::Free => RigidBodyBuilder::dynamic()
            .additional_mass_properties(mass_properties(&body.inertial, 1.0))
            .can_sleep(false),
    };
    let builder = builder.pose(pose_to_rapier(world_pose));
    match (&body.joint, kind) {
        // Rapier's damping is per unit mass (and inertia); the scene's is absolute.
        (Joint::Free(free), BodyKind::Free) => {
            let inertia = body.inertial.principal_inertia_kg_m2;
            let mean_inertia = (inertia.x + inertia.y + inertia.z) / 3.0;
            builder
                .linear_damping((free.damping / body.inertial.mass_kg) as f32)
                .angular_damping((free.damping / mean_inertia) as f32)
        }
        _ => builder,
    }
}

/// The joint frame of a body in its own frame: origin at the body origin, x along the axis.
fn child_joint_frame(axis: DVec3) -> Pose {
    Pose::new(DVec3::ZERO, rotation_x_to(axis))
}

/// Builds the Rapier world of a validated scene.
pub fn build(scene: &Scene) -> Result<BuiltWorld, SceneError> {
    scene.validate()?;
    let opts = &scene.options;
    if opts.fluid_density_kg_m3 != 0.0 || opts.fluid_viscosity_pa_s != 0.0 {
        return Err(SceneError::Unsupported {
            backend: BACKEND,
            reason: format!(
                "fluid forces (density {} kg/m^3, viscosity {} Pa s) are MuJoCo's inertia-box \
                 model, which Rapier has no counterpart for; run this scene on MuJoCo",
                opts.fluid_density_kg_m3, opts.fluid_viscosity_pa_s
            ),
        });
    }
    let mut world = PhysicsWorld::new();
    world.gravity = vec_to_rapier(opts.gravity_m_s2);
    world.integration_parameters.dt = opts.timestep_s as f32;
    world.integration_parameters.num_solver_iterations = opts.solver_iterations as usize;
    // Rapier clamps every body's linear speed to 400 m/s by default. That is not physics:
    // an object that leaves the hand in a scene without a table free-falls past 400 m/s
    // after ~41 s, and from then on Rapier silently drifts from ½gt² (and from MuJoCo).
    // Blow-ups are caught by the simulator's own divergence checks instead.
    world.integration_parameters.normalized_max_linear_velocity = f32::MAX;

    let rest = scene.rest_poses();
    let mut bodies: Vec<BodyMap> = Vec::with_capacity(scene.bodies.len());
    let mut world_anchor: Option<RigidBodyHandle> = None;
    // (child handle, parent handle, joint) in body order; inserted after all bodies exist.
    let mut pending: Vec<(
        RigidBodyHandle,
        RigidBodyHandle,
        GenericJoint,
        Option<DVec3>,
    )> = Vec::new();
    // Global geom order: body geoms in body order, then static geoms.
    let mut colliders: Vec<ColliderHandle> = Vec::new();

    let hooked = ContactFilter::hooked_bodies(scene);
    for (i, body) in scene.bodies.iter().enumerate() {
        let parent_kind = body.parent.map(|p| bodies[p].kind);
        let kind = match (&body.joint, parent_kind) {
            (Joint::Free(_), _) => BodyKind::Free,
            (Joint::Fixed, None | Some(BodyKind::Fixed)) => BodyKind::Fixed,
            // A body jointed (or welded) to a free body makes that body the free root of a
            // multibody (a floating base): its six coordinates come first in the multibody.
            (Joint::Fixed, Some(BodyKind::Link | BodyKind::Free))
            | (Joint::Revolute(_) | Joint::Prismatic(_) | Joint::Ball(_), _) => BodyKind::Link,
        };
        let handle = world
            .bodies
            .insert(body_builder(kind, &rest[i], body).build());
        for geom in &body.geoms {
            let mut c = collider(geom, colliders.len())?;
            if hooked[i] {
                c.set_active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS);
            }
            colliders.push(
                world
                    .colliders
                    .insert_with_parent(c, handle, &mut world.bodies),
            );
        }
        if kind == BodyKind::Link {
            let parent = match body.parent {
                Some(p) => bodies[p].handle,
                None => *world_anchor
                    .get_or_insert_with(|| world.bodies.insert(RigidBodyBuilder::fixed().build())),
            };
            let (joint, axis) = match (&body.joint, body.joint.as_scalar()) {
                (Joint::Ball(_), _) => (
                    GenericJointBuilder::new(JointAxesMask::LOCKED_SPHERICAL_AXES)
                        .local_frame1(pose_to_rapier(&body.pose_in_parent))
                        .build(),
                    None,
                ),
                (_, Some(j)) => {
                    // Revolute joints turn about, prismatic joints slide along, the x axis of
                    // their frames; both frames coincide at q = 0.
                    let (mask, axis) = match j.kind() {
                        JointKind::Revolute => {
                            (JointAxesMask::LOCKED_REVOLUTE_AXES, JointAxis::AngX)
                        }
                        JointKind::Prismatic => {
                            (JointAxesMask::LOCKED_PRISMATIC_AXES, JointAxis::LinX)
                        }
                    };
                    let frame2 = child_joint_frame(j.axis());
                    let frame1 = body.pose_in_parent.compose(&frame2);
                    let mut builder = GenericJointBuilder::new(mask)
                        .local_frame1(pose_to_rapier(&frame1))
                        .local_frame2(pose_to_rapier(&frame2));
                    if let Some([lo, hi]) = j.range() {
                        builder = builder.limits(axis, [lo as f32, hi as f32]);
                    }
                    (builder.build(), Some(j.axis()))
                }
                (_, None) => (
                    GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
                        .local_frame1(pose_to_rapier(&body.pose_in_parent))
                        // Welded geoms never collide (as in the MJCF export).
                        .contacts_enabled(false)
                        .build(),
                    None,
                ),
            };
            pending.push((handle, parent, joint, axis));
        }
        bodies.push(BodyMap { kind, handle });
    }
    for geom in &scene.static_geoms {
        let c = collider(geom, colliders.len())?;
        colliders.push(world.colliders.insert(c));
    }
    // Rapier folds additional mass properties in at the next step; do it now so that forward
    // kinematics (COM lever arms, link Jacobians) is right before the first step.
    for b in &bodies {
        if let Some(rb) = world.bodies.get_mut(b.handle) {
            rb.recompute_mass_properties_from_colliders(&world.colliders);
        }
    }

    for (child, parent, joint, _) in &pending {
        world
            .multibody_joints
            .insert(*parent, *child, *joint, true)
            .ok_or_else(|| SceneError::Unsupported {
                backend: BACKEND,
                reason: "Rapier refused a multibody joint (the tree has a cycle?)".into(),
            })?;
    }
    settle_multibodies(&mut world);
    loops::insert_loop_joints(scene, &rest, &bodies, &mut world);

    // Joint tables (canonical order = body order of revolute and prismatic joints).
    let mut joints = Vec::new();
    for (body_id, joint) in scene.scalar_joints() {
        let child = bodies[body_id].handle;
        let Some((_, parent, _, _)) = pending.iter().find(|(c, ..)| *c == child) else {
            return Err(SceneError::Unsupported {
                backend: BACKEND,
                reason: format!("joint `{}` was not built", joint.name()),
            });
        };
        let link = world
            .multibody_joints
            .rigid_body_link(child)
            .copied()
            .ok_or_else(|| SceneError::Unsupported {
                backend: BACKEND,
                reason: format!("joint `{}` has no multibody link", joint.name()),
            })?;
        let mb = world
            .multibody_joints
            .get_multibody_mut(link.multibody)
            .ok_or_else(|| SceneError::Unsupported {
                backend: BACKEND,
                reason: "multibody vanished".into(),
            })?;
        let dof = mb.link(link.id).map(|l| l.assembly_id()).unwrap_or(0);
        // Per-DoF terms in the joint's own units (N·m·s/rad, kg·m², N·m or N·s/m, kg, N).
        mb.damping_mut()[dof] = joint.damping() as f32;
        mb.armature_mut()[dof] = joint.armature() as f32;
        mb.frictions_mut()[dof] = joint.friction_loss() as f32;
        joints.push(JointMap {
            kind: joint.kind(),
            child,
            parent: *parent,
            multibody: link.multibody,
            link_id: link.id,
            dof,
            axis_in_child: vec_to_rapier(joint.axis()),
        });
    }
    let mut balls = Vec::new();
    for (body_id, ball) in scene.ball_joints() {
        let (multibody, link_id) = link_of(&world, bodies[body_id].handle, &ball.name)?;
        let mb = world
            .multibody_joints
            .get_multibody_mut(multibody)
            .ok_or_else(|| SceneError::Unsupported {
                backend: BACKEND,
                reason: "multibody vanished".into(),
            })?;
        let dof = mb.link(link_id).map(|l| l.assembly_id()).unwrap_or(0);
        for k in dof..dof + 3 {
            mb.damping_mut()[k] = ball.damping_nm_s_per_rad as f32;
            mb.armature_mut()[k] = ball.armature_kg_m2 as f32;
            mb.frictions_mut()[k] = ball.friction_loss_nm as f32;
        }
        let child = bodies[body_id].handle;
        let Some((_, parent, _, _)) = pending.iter().find(|(c, ..)| *c == child) else {
            return Err(SceneError::Unsupported {
                backend: BACKEND,
                reason: format!("ball joint `{}` was not built", ball.name),
            });
        };
        balls.push(BallMap {
            multibody,
            link_id,
            dof,
            child,
            parent: *parent,
            rest_in_parent: scene.bodies[body_id].pose_in_parent.rotation,
            max_angle_rad: ball.max_angle_rad,
            subtree_inertia_kg_m2: subtree_inertia(scene, &rest, body_id),
        });
    }
    let handles: Vec<RigidBodyHandle> = bodies.iter().map(|b| b.handle).collect();
    Ok(BuiltWorld {
        world,
        contact_filter: ContactFilter::new(scene, &handles),
        map: ModelMap {
            bodies,
            joints,
            balls,
            colliders,
        },
    })
}

/// The inertia tensor, kg·m², of body `root` and everything hanging from it about `root`'s
/// origin, in `root`'s frame, at the rest poses `rest`.
fn subtree_inertia(scene: &Scene, rest: &[Pose], root: usize) -> DMat3 {
    let mut inside = vec![false; scene.bodies.len()];
    inside[root] = true;
    let pivot = rest[root];
    let mut tensor = DMat3::ZERO;
    for (i, body) in scene.bodies.iter().enumerate().skip(root) {
        if i != root {
            inside[i] = body.parent.is_some_and(|p| inside[p]);
        }
        if !inside[i] {
            continue;
        }
        let inertial = &body.inertial;
        let r = DMat3::from_quat(rest[i].rotation);
        let d = rest[i].transform_point(inertial.com_m) - pivot.position_m;
        // Parallel axes: I + m·(|d|²·1 − d·dᵀ).
        let shift = DMat3::from_diagonal(DVec3::splat(d.length_squared()))
            - DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        tensor += r * inertia_tensor(inertial) * r.transpose() + shift * inertial.mass_kg;
    }
    let to_root = DMat3::from_quat(pivot.rotation);
    to_root.transpose() * tensor * to_root
}

/// The multibody and link id of a jointed body.
fn link_of(
    world: &PhysicsWorld,
    handle: RigidBodyHandle,
    joint: &str,
) -> Result<(MultibodyIndex, usize), SceneError> {
    world
        .multibody_joints
        .rigid_body_link(handle)
        .map(|l| (l.multibody, l.id))
        .ok_or_else(|| SceneError::Unsupported {
            backend: BACKEND,
            reason: format!("joint `{joint}` has no multibody link"),
        })
}

/// The index of every multibody of the world.
pub(crate) fn multibody_indices(world: &PhysicsWorld) -> Vec<MultibodyIndex> {
    world
        .multibody_joints
        .multibodies()
        .filter_map(|mb| {
            world
                .multibody_joints
                .rigid_body_link(mb.root().rigid_body_handle())
                .map(|l| l.multibody)
        })
        .collect()
}

/// Resolves every multibody's root type (fixed roots drop their six free DoFs) so that DoF
/// indices are final, and places the links at their rest poses.
fn settle_multibodies(world: &mut PhysicsWorld) {
    for index in multibody_indices(world) {
        if let Some(mb) = world.multibody_joints.get_multibody_mut(index) {
            mb.forward_kinematics(&world.bodies, true);
            mb.update_rigid_bodies(&mut world.bodies, true);
        }
    }
}
