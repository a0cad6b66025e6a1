//! The backend-agnostic scene description: a kinematic tree of bodies with one joint each,
//! collision shapes, mass properties, position actuators, joint couplings, sites and physics
//! options. Every backend compiles exactly this into its engine's model.
//!
//! Conventions: lengths in m, angles in rad, masses in kg, torques in N·m, forces in N. A
//! body's pose is given in its parent's frame (the world for `parent: None`); a revolute joint
//! rotates the body about `axis` through the body's origin, a prismatic joint translates it
//! along `axis`. Capsules lie along their local z axis.
//!
//! Ball joints (three rotational coordinates) are outside joint space: their state is a
//! rotation and an angular velocity per joint (`SimState::ball_joints`, in
//! [`Scene::ball_joints`] order).
//!
//! Joint space: every one-coordinate joint (revolute or prismatic, see
//! [`Scene::scalar_joints`]) has one position in the vectors of `SimState`, `ModelLayout` and
//! `DynamicsParams`. Its unit follows its kind: rad (rad/s, N·m) for revolute joints, m
//! (m/s, N) for prismatic ones. The fields named `…_rad`, `…_nm…` in those types and in
//! [`Actuator`] and [`JointCoupling`] carry the prismatic unit on prismatic joints.

use std::sync::Arc;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::SceneError;
use crate::math::{is_finite_vec, Pose};

/// Index of a body in [`Scene::bodies`].
pub type BodyId = usize;

/// A whole simulation scene.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Scene {
    /// Scene name (MJCF `model` name, log and file labels).
    pub name: String,
    /// Topologically ordered: a body's parent always comes before it.
    pub bodies: Vec<Body>,
    /// Geometry fixed to the world (floor plane, table).
    pub static_geoms: Vec<Geom>,
    /// Position servos, each on one revolute or prismatic joint.
    pub actuators: Vec<Actuator>,
    /// Elastic joint couplings (tendons), e.g. the Shadow hand's distal joints.
    pub couplings: Vec<JointCoupling>,
    /// Timestep, substeps, gravity and solver iterations.
    pub options: PhysicsOptions,
    /// Body pairs that never collide, whatever their geoms' bits (MJCF `<exclude>`, the
    /// parent–child pairs of an imported robot; see [`Scene::bodies_may_collide`]). Each
    /// pair names two different bodies; the order within a pair does not matter.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub collision_excludes: Vec<[BodyId; 2]>,
    /// Passive springs on single joints (MJCF joint `stiffness` and `springref`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joint_springs: Vec<JointSpring>,
    /// Equality constraints (MJCF `<equality>`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub equalities: Vec<Equality>,
    /// Fixed-tendon length limits (MJCF `<fixed range>`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tendon_limits: Vec<TendonLimit>,
}

/// Integration settings and gravity.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PhysicsOptions {
    /// One physics step, s.
    pub timestep_s: f64,
    /// Physics steps per control step (`Simulator::step`).
    pub substeps: u32,
    /// Gravity acceleration in the world frame, m/s².
    pub gravity_m_s2: DVec3,
    /// Constraint-solver iterations (engines interpret this as their own iteration count).
    pub solver_iterations: u32,
    /// Density of the medium the scene sits in, kg/m³ (MuJoCo's `density`; 0: vacuum). Its
    /// drag and buoyancy are MuJoCo's inertia-box fluid model; backends without one refuse a
    /// scene that sets it.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub fluid_density_kg_m3: f64,
    /// Dynamic viscosity of that medium, Pa·s (MuJoCo's `viscosity`; 0: none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub fluid_viscosity_pa_s: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        Self {
            timestep_s: 1.0 / 120.0,
            substeps: 2,
            gravity_m_s2: DVec3::new(0.0, 0.0, -9.81),
            solver_iterations: 4,
            fluid_density_kg_m3: 0.0,
            fluid_viscosity_pa_s: 0.0,
        }
    }
}

impl PhysicsOptions {
    /// Duration of one control step, s.
    pub fn control_period_s(&self) -> f64 {
        self.timestep_s * self.substeps as f64
    }
}

/// One rigid body of the tree.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Body {
    /// Unique body name.
    pub name: String,
    /// Parent body, always earlier in [`Scene::bodies`]; `None` for the world.
    pub parent: Option<BodyId>,
    /// Pose of the body frame in the parent frame at joint position zero.
    pub pose_in_parent: Pose,
    /// How the body moves relative to its parent.
    pub joint: Joint,
    /// Collision shapes fixed to the body.
    pub geoms: Vec<Geom>,
    /// Mass, centre of mass and inertia in the body frame.
    pub inertial: Inertial,
    /// Named frames on the body (fingertips, palm centre).
    pub sites: Vec<Site>,
}

/// How a body moves relative to its parent.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Joint {
    /// Welded to the parent.
    Fixed,
    /// A hinge: one rotation about an axis.
    Revolute(RevoluteJoint),
    /// A slider: one translation along an axis.
    Prismatic(PrismaticJoint),
    /// Six degrees of freedom; only allowed on bodies whose parent is the world.
    Free(FreeJoint),
    /// A passive spherical joint: three rotational degrees of freedom about the body origin.
    Ball(BallJoint),
}

/// A hinge about `axis` (unit, body frame) through the body origin.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RevoluteJoint {
    /// Unique joint name (actuators and couplings refer to it).
    pub name: String,
    /// Rotation axis, unit vector in the body frame.
    pub axis: DVec3,
    /// Position limits, rad; `None` is unlimited.
    pub range_rad: Option<[f64; 2]>,
    /// Viscous damping, N·m·s/rad.
    pub damping_nm_s_per_rad: f64,
    /// Rotor inertia added to the joint's own diagonal of the mass matrix, kg·m².
    pub armature_kg_m2: f64,
    /// Coulomb friction torque, N·m.
    pub friction_loss_nm: f64,
}

/// A slide along `axis` (unit, body frame): at joint position `q` (m) the body origin sits at
/// `q·axis` (in the body's rest frame) from its rest pose, its orientation unchanged.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PrismaticJoint {
    /// Unique joint name (actuators and couplings refer to it).
    pub name: String,
    /// Slide direction, unit vector in the body frame.
    pub axis: DVec3,
    /// Position limits, m; `None` is unlimited.
    pub range_m: Option<[f64; 2]>,
    /// Viscous damping, N·s/m.
    pub damping_n_s_per_m: f64,
    /// Inertia added to the joint's own diagonal of the mass matrix (a rotor reflected through
    /// the drive), kg.
    pub armature_kg: f64,
    /// Coulomb friction force, N.
    pub friction_loss_n: f64,
}

/// A ball (spherical) joint: the body turns freely about its own origin, which stays fixed in
/// the parent. Its state is not in joint space but in `SimState::ball_joints`: the rotation of
/// the body relative to its rest frame (`parent ∘ pose_in_parent ∘ rotation`) and its angular
/// velocity relative to the parent, in the body frame (MuJoCo's `qpos`/`qvel` convention).
///
/// Ball joints are passive: no actuator or coupling may name one. Damping, armature and
/// friction act on each of the three rotational coordinates alike.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BallJoint {
    /// Unique joint name.
    pub name: String,
    /// Largest rotation angle from the rest frame, rad (a cone-and-twist bound on the rotation
    /// angle, MuJoCo's ball `range="0 max"`); `None` is unlimited.
    pub max_angle_rad: Option<f64>,
    /// Viscous damping per rotational coordinate, N·m·s/rad.
    pub damping_nm_s_per_rad: f64,
    /// Rotor inertia added to each rotational coordinate, kg·m².
    pub armature_kg_m2: f64,
    /// Coulomb friction torque per rotational coordinate, N·m.
    pub friction_loss_nm: f64,
}

/// The kind of a one-coordinate joint, which fixes the unit of its coordinate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum JointKind {
    /// Position in rad, velocity in rad/s, effort in N·m.
    Revolute,
    /// Position in m, velocity in m/s, effort in N.
    Prismatic,
}

impl JointKind {
    /// Unit of the joint position: `"rad"` or `"m"`.
    pub fn position_unit(self) -> &'static str {
        match self {
            JointKind::Revolute => "rad",
            JointKind::Prismatic => "m",
        }
    }
}

/// A borrowed one-coordinate joint (revolute or prismatic) with its values in the joint's own
/// units (see [`JointKind`]).
#[derive(Clone, Copy, Debug)]
pub enum ScalarJoint<'a> {
    /// A hinge; values in rad, rad/s, N·m.
    Revolute(&'a RevoluteJoint),
    /// A slider; values in m, m/s, N.
    Prismatic(&'a PrismaticJoint),
}

impl<'a> ScalarJoint<'a> {
    /// Revolute or prismatic: the kind fixes the unit of the coordinate.
    pub fn kind(&self) -> JointKind {
        match self {
            ScalarJoint::Revolute(_) => JointKind::Revolute,
            ScalarJoint::Prismatic(_) => JointKind::Prismatic,
        }
    }
    /// The joint's name.
    pub fn name(&self) -> &'a str {
        match self {
            ScalarJoint::Revolute(j) => &j.name,
            ScalarJoint::Prismatic(j) => &j.name,
        }
    }
    /// Unit axis in the body frame.
    pub fn axis(&self) -> DVec3 {
        match self {
            ScalarJoint::Revolute(j) => j.axis,
            ScalarJoint::Prismatic(j) => j.axis,
        }
    }
    /// Position limits, rad or m; `None` is unlimited.
    pub fn range(&self) -> Option<[f64; 2]> {
        match self {
            ScalarJoint::Revolute(j) => j.range_rad,
            ScalarJoint::Prismatic(j) => j.range_m,
        }
    }
    /// Viscous damping, N·m·s/rad or N·s/m.
    pub fn damping(&self) -> f64 {
        match self {
            ScalarJoint::Revolute(j) => j.damping_nm_s_per_rad,
            ScalarJoint::Prismatic(j) => j.damping_n_s_per_m,
        }
    }
    /// Armature, kg·m² or kg.
    pub fn armature(&self) -> f64 {
        match self {
            ScalarJoint::Revolute(j) => j.armature_kg_m2,
            ScalarJoint::Prismatic(j) => j.armature_kg,
        }
    }
    /// Coulomb friction, N·m or N.
    pub fn friction_loss(&self) -> f64 {
        match self {
            ScalarJoint::Revolute(j) => j.friction_loss_nm,
            ScalarJoint::Prismatic(j) => j.friction_loss_n,
        }
    }
}

impl Joint {
    /// The joint as a one-coordinate joint, `None` for fixed and free joints.
    pub fn as_scalar(&self) -> Option<ScalarJoint<'_>> {
        match self {
            Joint::Revolute(j) => Some(ScalarJoint::Revolute(j)),
            Joint::Prismatic(j) => Some(ScalarJoint::Prismatic(j)),
            Joint::Fixed | Joint::Free(_) | Joint::Ball(_) => None,
        }
    }

    /// The joint's name, `None` for a weld.
    pub fn name(&self) -> Option<&str> {
        match self {
            Joint::Fixed => None,
            Joint::Revolute(j) => Some(&j.name),
            Joint::Prismatic(j) => Some(&j.name),
            Joint::Free(j) => Some(&j.name),
            Joint::Ball(j) => Some(&j.name),
        }
    }
}

/// A six-DoF joint for a loose object.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FreeJoint {
    /// Unique joint name.
    pub name: String,
    /// Linear and angular velocity damping, in N·s/m and N·m·s/rad.
    pub damping: f64,
}

/// A collision shape attached to a body (or to the world).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Geom {
    /// Geom name (unique within the scene).
    pub name: String,
    /// The collision shape, in the geom's frame.
    pub shape: Shape,
    /// Pose in the body frame.
    pub pose: Pose,
    /// Sliding (Coulomb) friction coefficient. Engines combine the two geoms' values by their
    /// own rule; backends are configured to use the maximum (MuJoCo's rule) on both.
    pub friction: f64,
    /// Collision filtering: two geoms collide when `(a.group & b.mask) != 0 && (b.group & a.mask) != 0`.
    pub collision_group: u32,
    /// Groups this geom collides with (see `collision_group`).
    pub collision_mask: u32,
    /// Display colour for cameras, linear RGB in `[0, 1]`; `None` leaves it to the renderer's
    /// default for the geom's role (see `geometry::camera::ColourScheme`). Physics ignores it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rgb: Option<[f32; 3]>,
}

impl Geom {
    /// A geom that collides with everything.
    pub fn new(name: impl Into<String>, shape: Shape, pose: Pose, friction: f64) -> Self {
        Self {
            name: name.into(),
            shape,
            pose,
            friction,
            collision_group: 1,
            collision_mask: u32::MAX,
            rgb: None,
        }
    }
}

/// Collision shape primitives.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Shape {
    /// A sphere centred on the geom origin.
    Sphere {
        /// Radius, m.
        radius_m: f64,
    },
    /// A cylinder of `half_length_m` along local z with hemispherical caps.
    Capsule {
        /// Radius of the cylinder and of its caps, m.
        radius_m: f64,
        /// Half the length of the cylinder part (caps excluded), m.
        half_length_m: f64,
    },
    /// A box centred on the geom origin, aligned with its axes.
    Box {
        /// Half the side lengths along x, y, z, m.
        half_extents_m: DVec3,
    },
    /// A convex polyhedron. A compound of convex hulls is several geoms on one body.
    ConvexHull(Arc<ConvexMesh>),
    /// An infinite plane through the geom origin with normal +z; static geoms only.
    Plane,
    /// Terrain: heights over a rectangle of the geom's xy plane; static geoms only.
    HeightField(Arc<HeightField>),
}

/// Vertices and outward-facing triangles (counter-clockwise seen from outside) of a convex hull.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConvexMesh {
    /// Vertices in the geom frame, m.
    pub vertices_m: Vec<DVec3>,
    /// Vertex indices of each triangle, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// Mass properties in the body frame.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Inertial {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the body frame, m.
    pub com_m: DVec3,
    /// Principal moments about the centre of mass, kg·m².
    pub principal_inertia_kg_m2: DVec3,
    /// Rotation from the principal-axes frame to the body frame.
    pub principal_axes: glam::DQuat,
}

/// A position servo on one revolute or prismatic joint:
/// `τ = clamp(kp·(target − q) − kd·q̇, ±force_limit)`.
///
/// On a revolute joint: kp in N·m/rad, kd in N·m·s/rad, the limit in N·m, targets in rad. On a
/// prismatic joint the same fields hold N/m, N·s/m, N and m.
///
/// With a `tendon` the servo drives a fixed tendon instead (MJCF `<position tendon>`, how the
/// public Shadow hand models move each finger's two distal joints): the tendon's length
/// `L = Σ coef·q` takes the place of `q`, the gains, limit and targets are in the tendon's
/// units, and the force `f` reaches each term's joint as `coef·f`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Actuator {
    /// Unique actuator name.
    pub name: String,
    /// Name of the driven revolute or prismatic joint; with a `tendon`, its first term's joint.
    pub joint: String,
    /// Stiffness, N·m/rad (N/m on a prismatic joint).
    pub kp_nm_per_rad: f64,
    /// Damping, N·m·s/rad (N·s/m on a prismatic joint).
    pub kd_nm_s_per_rad: f64,
    /// Largest torque, N·m (force, N, on a prismatic joint).
    pub force_limit_nm: f64,
    /// Allowed targets, rad (m on a prismatic joint).
    pub target_range_rad: [f64; 2],
    /// The fixed tendon driven instead of `joint` alone; empty for a joint servo.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tendon: Vec<TendonTerm>,
}

/// An elastic coupling that makes `follower ≈ ratio · leader`.
///
/// Semantics (identical on every backend): a spring-damper on the coupling error
/// `e = q_follower − ratio·q_leader` with energy `½·k·e²` and dissipation `c·ė`, which applies
/// `τ_follower = −(k·e + c·ė)` and the reaction `τ_leader = +ratio·(k·e + c·ė)`. The reaction
/// makes it a tendon, not a second motor: the leader's actuator feels the follower's load.
///
/// Either joint may be revolute or prismatic: `ratio` is in follower units per leader unit
/// (rad/rad, m/m, m/rad or rad/m) and the stiffness and damping are in the follower's units
/// (N·m/rad and N·m·s/rad, or N/m and N·s/m for a prismatic follower).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JointCoupling {
    /// Unique coupling name.
    pub name: String,
    /// Name of the joint pulled towards `ratio · leader`.
    pub follower: String,
    /// Name of the joint whose position sets the follower's target.
    pub leader: String,
    /// Follower units per leader unit (rad/rad, m/m, m/rad or rad/m).
    pub ratio: f64,
    /// Spring on the coupling error, N·m/rad (N/m for a prismatic follower).
    pub stiffness_nm_per_rad: f64,
    /// Damper on the coupling error rate, N·m·s/rad (N·s/m for a prismatic follower).
    pub damping_nm_s_per_rad: f64,
}

/// A passive spring on one revolute or prismatic joint: `τ = −stiffness·(q − reference)`,
/// explicit on every engine (MuJoCo's joint `stiffness` and `springref`). Units follow the
/// joint's kind: N·m/rad and rad, or N/m and m.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JointSpring {
    /// The joint it acts on.
    pub joint: String,
    /// Spring constant, N·m/rad (N/m on a prismatic joint).
    pub stiffness_nm_per_rad: f64,
    /// Position where the spring exerts no force, rad (m on a prismatic joint).
    pub reference_rad: f64,
}

/// A named frame on a body (fingertips, palm centre).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Site {
    /// Unique site name.
    pub name: String,
    /// Pose in the body frame.
    pub pose: Pose,
}

impl Scene {
    /// An empty scene with default physics options.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            bodies: Vec::new(),
            static_geoms: Vec::new(),
            actuators: Vec::new(),
            couplings: Vec::new(),
            options: PhysicsOptions::default(),
            collision_excludes: Vec::new(),
            joint_springs: Vec::new(),
            equalities: Vec::new(),
            tendon_limits: Vec::new(),
        }
    }

    /// Appends a body and returns its id.
    pub fn add_body(&mut self, body: Body) -> BodyId {
        self.bodies.push(body);
        self.bodies.len() - 1
    }

    /// The id of the body named `name`, if any.
    pub fn body_id(&self, name: &str) -> Option<BodyId> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// The joints of joint space, revolute and prismatic, in canonical order (body order):
    /// `(body id, joint)`. Every joint-space vector (`SimState`, `ModelLayout`,
    /// `DynamicsParams`) uses this order.
    pub fn scalar_joints(&self) -> impl Iterator<Item = (BodyId, ScalarJoint<'_>)> {
        self.bodies
            .iter()
            .enumerate()
            .filter_map(|(i, b)| b.joint.as_scalar().map(|j| (i, j)))
    }

    /// Only the revolute joints, in body order: `(body id, joint)`. Joint space also holds the
    /// prismatic joints; index it with [`Scene::scalar_joints`].
    pub fn revolute_joints(&self) -> impl Iterator<Item = (BodyId, &RevoluteJoint)> {
        self.bodies
            .iter()
            .enumerate()
            .filter_map(|(i, b)| match &b.joint {
                Joint::Revolute(j) => Some((i, j)),
                _ => None,
            })
    }

    /// Bodies with a free joint, in body order.
    pub fn free_bodies(&self) -> impl Iterator<Item = BodyId> + '_ {
        self.bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| matches!(b.joint, Joint::Free(_)))
            .map(|(i, _)| i)
    }

    /// Bodies with a ball joint, in body order: `(body id, joint)`; `SimState::ball_joints`
    /// uses this order.
    pub fn ball_joints(&self) -> impl Iterator<Item = (BodyId, &BallJoint)> {
        self.bodies
            .iter()
            .enumerate()
            .filter_map(|(i, b)| match &b.joint {
                Joint::Ball(j) => Some((i, j)),
                _ => None,
            })
    }

    /// World pose of every body at zero joint positions (free bodies at their `pose_in_parent`).
    pub fn rest_poses(&self) -> Vec<Pose> {
        let mut poses: Vec<Pose> = Vec::with_capacity(self.bodies.len());
        for body in &self.bodies {
            let parent = body.parent.map_or(Pose::IDENTITY, |p| poses[p]);
            poses.push(parent.compose(&body.pose_in_parent));
        }
        poses
    }
}

mod equality;
mod filter;
mod heightfield;
mod tendon;
pub use equality::Equality;
pub use filter::BodyFilter;
pub use heightfield::{HeightField, MAX_HEIGHT_FIELD_SAMPLES};
pub use tendon::{TendonLimit, TendonTerm};
mod validate;
