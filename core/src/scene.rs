//! The backend-agnostic scene description: a kinematic tree of bodies with one joint each,
//! collision shapes, mass properties, position actuators, joint couplings, sites and physics
//! options. Every backend compiles exactly this into its engine's model.
//!
//! Conventions: lengths in m, angles in rad, masses in kg, torques in N·m. A body's pose is
//! given in its parent's frame (the world for `parent: None`); a revolute joint rotates the
//! body about `axis` through the body's origin. Capsules lie along their local z axis.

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
    pub name: String,
    /// Topologically ordered: a body's parent always comes before it.
    pub bodies: Vec<Body>,
    /// Geometry fixed to the world (floor plane, table).
    pub static_geoms: Vec<Geom>,
    pub actuators: Vec<Actuator>,
    pub couplings: Vec<JointCoupling>,
    pub options: PhysicsOptions,
}

/// Integration settings and gravity.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PhysicsOptions {
    /// One physics step, s.
    pub timestep_s: f64,
    /// Physics steps per control step (`Simulator::step`).
    pub substeps: u32,
    pub gravity_m_s2: DVec3,
    /// Constraint-solver iterations (engines interpret this as their own iteration count).
    pub solver_iterations: u32,
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        Self {
            timestep_s: 1.0 / 120.0,
            substeps: 2,
            gravity_m_s2: DVec3::new(0.0, 0.0, -9.81),
            solver_iterations: 4,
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
    pub name: String,
    pub parent: Option<BodyId>,
    /// Pose of the body frame in the parent frame at joint position zero.
    pub pose_in_parent: Pose,
    pub joint: Joint,
    pub geoms: Vec<Geom>,
    pub inertial: Inertial,
    pub sites: Vec<Site>,
}

/// How a body moves relative to its parent.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Joint {
    /// Welded to the parent.
    Fixed,
    Revolute(RevoluteJoint),
    /// Six degrees of freedom; only allowed on bodies whose parent is the world.
    Free(FreeJoint),
}

/// A hinge about `axis` (unit, body frame) through the body origin.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RevoluteJoint {
    pub name: String,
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

/// A six-DoF joint for a loose object.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FreeJoint {
    pub name: String,
    /// Linear and angular velocity damping, in N·s/m and N·m·s/rad.
    pub damping: f64,
}

/// A collision shape attached to a body (or to the world).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Geom {
    pub name: String,
    pub shape: Shape,
    /// Pose in the body frame.
    pub pose: Pose,
    /// Sliding (Coulomb) friction coefficient. Engines combine the two geoms' values by their
    /// own rule; backends are configured to use the maximum (MuJoCo's rule) on both.
    pub friction: f64,
    /// Collision filtering: two geoms collide when `(a.group & b.mask) != 0 && (b.group & a.mask) != 0`.
    pub collision_group: u32,
    pub collision_mask: u32,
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
        }
    }
}

/// Collision shape primitives.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Shape {
    Sphere {
        radius_m: f64,
    },
    /// A cylinder of `half_length_m` along local z with hemispherical caps.
    Capsule {
        radius_m: f64,
        half_length_m: f64,
    },
    Box {
        half_extents_m: DVec3,
    },
    /// A convex polyhedron. A compound of convex hulls is several geoms on one body.
    ConvexHull(Arc<ConvexMesh>),
    /// An infinite plane through the geom origin with normal +z; static geoms only.
    Plane,
}

/// Vertices and outward-facing triangles (counter-clockwise seen from outside) of a convex hull.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConvexMesh {
    pub vertices_m: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// Mass properties in the body frame.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Inertial {
    pub mass_kg: f64,
    pub com_m: DVec3,
    /// Principal moments about the centre of mass, kg·m².
    pub principal_inertia_kg_m2: DVec3,
    /// Rotation from the principal-axes frame to the body frame.
    pub principal_axes: glam::DQuat,
}

/// A position servo on one revolute joint: `τ = clamp(kp·(target − q) − kd·q̇, ±force_limit)`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Actuator {
    pub name: String,
    pub joint: String,
    pub kp_nm_per_rad: f64,
    pub kd_nm_s_per_rad: f64,
    pub force_limit_nm: f64,
    /// Allowed targets, rad.
    pub target_range_rad: [f64; 2],
}

/// An elastic coupling that makes `follower ≈ ratio · leader`.
///
/// Semantics (identical on every backend): a spring-damper on the coupling error
/// `e = q_follower − ratio·q_leader` with energy `½·k·e²` and dissipation `c·ė`, which applies
/// `τ_follower = −(k·e + c·ė)` and the reaction `τ_leader = +ratio·(k·e + c·ė)`. The reaction
/// makes it a tendon, not a second motor: the leader's actuator feels the follower's load.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JointCoupling {
    pub name: String,
    pub follower: String,
    pub leader: String,
    pub ratio: f64,
    pub stiffness_nm_per_rad: f64,
    pub damping_nm_s_per_rad: f64,
}

/// A named frame on a body (fingertips, palm centre).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Site {
    pub name: String,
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
        }
    }

    /// Appends a body and returns its id.
    pub fn add_body(&mut self, body: Body) -> BodyId {
        self.bodies.push(body);
        self.bodies.len() - 1
    }

    pub fn body_id(&self, name: &str) -> Option<BodyId> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// Revolute joints in canonical order (body order): `(body id, joint)`.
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

    /// World pose of every body at zero joint positions (free bodies at their `pose_in_parent`).
    pub fn rest_poses(&self) -> Vec<Pose> {
        let mut poses: Vec<Pose> = Vec::with_capacity(self.bodies.len());
        for body in &self.bodies {
            let parent = body.parent.map_or(Pose::IDENTITY, |p| poses[p]);
            poses.push(parent.compose(&body.pose_in_parent));
        }
        poses
    }

    /// Checks everything a backend relies on; every backend calls this before building.
    pub fn validate(&self) -> Result<(), SceneError> {
        let positive = |what: &'static str, name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SceneError::InvalidValue {
                    what,
                    name: name.to_string(),
                    reason: format!("must be finite and > 0, got {v}"),
                })
            }
        };
        let non_negative = |what: &'static str, name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(SceneError::InvalidValue {
                    what,
                    name: name.to_string(),
                    reason: format!("must be finite and >= 0, got {v}"),
                })
            }
        };
        let opts = &self.options;
        positive("timestep_s", &self.name, opts.timestep_s)?;
        if opts.substeps == 0 || opts.solver_iterations == 0 {
            return Err(SceneError::InvalidValue {
                what: "substeps/solver_iterations",
                name: self.name.clone(),
                reason: "must be at least 1".into(),
            });
        }
        if !is_finite_vec(opts.gravity_m_s2) {
            return Err(SceneError::InvalidValue {
                what: "gravity",
                name: self.name.clone(),
                reason: "not finite".into(),
            });
        }

        let mut names = NameSet::default();
        for (i, body) in self.bodies.iter().enumerate() {
            names.insert("body", &body.name)?;
            if let Some(p) = body.parent {
                if p >= i {
                    return Err(SceneError::BadParent {
                        body: body.name.clone(),
                        parent: p,
                    });
                }
            }
            check_pose("body pose", &body.name, &body.pose_in_parent)?;
            positive("mass", &body.name, body.inertial.mass_kg)?;
            let inertia = body.inertial.principal_inertia_kg_m2;
            for v in [inertia.x, inertia.y, inertia.z] {
                positive("inertia", &body.name, v)?;
            }
            match &body.joint {
                Joint::Fixed => {}
                Joint::Revolute(j) => {
                    names.insert("joint", &j.name)?;
                    if !is_finite_vec(j.axis) || (j.axis.length() - 1.0).abs() > 1e-6 {
                        return Err(SceneError::InvalidValue {
                            what: "joint axis",
                            name: j.name.clone(),
                            reason: format!("must be a unit vector, got {:?}", j.axis),
                        });
                    }
                    if let Some([lo, hi]) = j.range_rad {
                        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                            return Err(SceneError::InvalidValue {
                                what: "joint range",
                                name: j.name.clone(),
                                reason: format!("need finite lo < hi, got [{lo}, {hi}]"),
                            });
                        }
                    }
                    non_negative("joint damping", &j.name, j.damping_nm_s_per_rad)?;
                    non_negative("joint armature", &j.name, j.armature_kg_m2)?;
                    non_negative("joint friction loss", &j.name, j.friction_loss_nm)?;
                }
                Joint::Free(j) => {
                    names.insert("joint", &j.name)?;
                    if body.parent.is_some() {
                        return Err(SceneError::InvalidValue {
                            what: "free joint",
                            name: j.name.clone(),
                            reason: "a free body must be a child of the world".into(),
                        });
                    }
                    non_negative("free-joint damping", &j.name, j.damping)?;
                }
            }
            for geom in &body.geoms {
                names.insert("geom", &geom.name)?;
                check_geom(geom, false)?;
            }
            for site in &body.sites {
                names.insert("site", &site.name)?;
                check_pose("site pose", &site.name, &site.pose)?;
            }
        }
        for geom in &self.static_geoms {
            names.insert("geom", &geom.name)?;
            check_geom(geom, true)?;
        }
        // One map, not a scan per actuator: a URDF chain of 20 000 joints spent seconds here.
        let ranges: std::collections::HashMap<&str, _> = self
            .revolute_joints()
            .map(|(_, j)| (j.name.as_str(), j.range_rad))
            .collect();
        let joint_range = |name: &str| ranges.get(name).copied();
        for act in &self.actuators {
            names.insert("actuator", &act.name)?;
            if joint_range(&act.joint).is_none() {
                return Err(SceneError::UnknownReference {
                    kind: "actuator",
                    name: act.name.clone(),
                    target_kind: "revolute joint",
                    target: act.joint.clone(),
                });
            }
            positive("actuator kp", &act.name, act.kp_nm_per_rad)?;
            non_negative("actuator kd", &act.name, act.kd_nm_s_per_rad)?;
            positive("actuator force limit", &act.name, act.force_limit_nm)?;
            let [lo, hi] = act.target_range_rad;
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(SceneError::InvalidValue {
                    what: "actuator target range",
                    name: act.name.clone(),
                    reason: format!("need finite lo <= hi, got [{lo}, {hi}]"),
                });
            }
        }
        for c in &self.couplings {
            names.insert("coupling", &c.name)?;
            for target in [&c.follower, &c.leader] {
                if joint_range(target).is_none() {
                    return Err(SceneError::UnknownReference {
                        kind: "coupling",
                        name: c.name.clone(),
                        target_kind: "revolute joint",
                        target: target.clone(),
                    });
                }
            }
            if c.follower == c.leader || !c.ratio.is_finite() {
                return Err(SceneError::InvalidValue {
                    what: "coupling",
                    name: c.name.clone(),
                    reason: "needs two different joints and a finite ratio".into(),
                });
            }
            positive("coupling stiffness", &c.name, c.stiffness_nm_per_rad)?;
            non_negative("coupling damping", &c.name, c.damping_nm_s_per_rad)?;
        }
        Ok(())
    }
}

fn check_pose(what: &'static str, name: &str, pose: &Pose) -> Result<(), SceneError> {
    let q = pose.rotation;
    let ok = is_finite_vec(pose.position_m)
        && [q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
        && (q.length() - 1.0).abs() < 1e-6;
    if ok {
        Ok(())
    } else {
        Err(SceneError::InvalidValue {
            what,
            name: name.to_string(),
            reason: format!("needs a finite position and a unit quaternion, got {pose:?}"),
        })
    }
}

fn check_geom(geom: &Geom, is_static: bool) -> Result<(), SceneError> {
    check_pose("geom pose", &geom.name, &geom.pose)?;
    let bad = |reason: String| SceneError::InvalidValue {
        what: "geom",
        name: geom.name.clone(),
        reason,
    };
    if !(geom.friction.is_finite() && geom.friction >= 0.0) {
        return Err(bad(format!("friction must be >= 0, got {}", geom.friction)));
    }
    let pos = |v: f64| v.is_finite() && v > 0.0;
    match &geom.shape {
        Shape::Sphere { radius_m } if !pos(*radius_m) => {
            Err(bad("sphere radius must be > 0".into()))
        }
        Shape::Capsule {
            radius_m,
            half_length_m,
        } if !(pos(*radius_m) && half_length_m.is_finite() && *half_length_m >= 0.0) => {
            Err(bad("capsule needs radius > 0 and half-length >= 0".into()))
        }
        Shape::Box { half_extents_m }
            if !(pos(half_extents_m.x) && pos(half_extents_m.y) && pos(half_extents_m.z)) =>
        {
            Err(bad("box half extents must be > 0".into()))
        }
        Shape::ConvexHull(mesh) => {
            if mesh.vertices_m.len() < 4 || mesh.triangles.len() < 4 {
                return Err(bad(format!(
                    "convex hull needs >= 4 vertices and triangles, got {} and {}",
                    mesh.vertices_m.len(),
                    mesh.triangles.len()
                )));
            }
            if !mesh.vertices_m.iter().all(|v| is_finite_vec(*v)) {
                return Err(bad("convex hull has non-finite vertices".into()));
            }
            let n = mesh.vertices_m.len() as u32;
            if mesh.triangles.iter().flatten().any(|&i| i >= n) {
                return Err(bad("convex hull triangle index out of bounds".into()));
            }
            Ok(())
        }
        Shape::Plane if !is_static => Err(bad("planes must be static geoms".into())),
        _ => Ok(()),
    }
}

#[derive(Default)]
struct NameSet(std::collections::HashSet<(&'static str, String)>);

impl NameSet {
    fn insert(&mut self, kind: &'static str, name: &str) -> Result<(), SceneError> {
        if name.is_empty() {
            return Err(SceneError::InvalidValue {
                what: "name",
                name: String::new(),
                reason: format!("{kind} names must not be empty"),
            });
        }
        if !self.0.insert((kind, name.to_string())) {
            return Err(SceneError::DuplicateName {
                kind,
                name: name.to_string(),
            });
        }
        Ok(())
    }
}
