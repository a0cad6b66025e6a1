//! URDF import into a [`Scene`] and URDF export of a scene.
//!
//! Import maps links to bodies (depth-first from the single root link, children in file order), revolute and
//! continuous joints to revolute joints, fixed joints to welds, `<mimic>` to a
//! [`JointCoupling`], `<dynamics>` to damping and friction loss, and gives every actuated
//! (non-mimic) joint a position servo. Prismatic, planar, spherical and floating joints are
//! rejected with a typed error naming the joint. Mesh collision geometry is loaded by the
//! caller-supplied [`MeshLoader`] and turned into convex hulls.
//!
//! Import is strict about values URDF defines and repairs only what established loaders repair,
//! with a warning naming the link:
//! - revolute joints need a `<limit>` with finite `lower < upper` (the URDF spec requires
//!   `<limit>` on revolute and prismatic joints); missing, empty (`lower = upper`), inverted or
//!   NaN/infinite limits are [`UrdfError::JointLimit`] errors, never silently unlimited;
//! - negative or NaN `effort`, `damping` and `friction` are [`UrdfError::InvalidJointValue`]
//!   errors (an `effort` of 0, missing or infinite means "use
//!   [`UrdfImportOptions::default_force_limit_nm`]");
//! - `<mimic>` joints following each other in a circle are a [`UrdfError::MimicCycle`] error;
//! - masses must be finite, ≥ 0 and at most [`MAX_LINK_MASS_KG`];
//! - massless links and all-zero inertia tensors get an inertia from their collision geometry
//!   (see [`UrdfImportOptions::min_link_mass_kg`]), with a warning when the link moves;
//! - principal moments that violate the triangle inequality are balanced as MuJoCo's
//!   `balanceinertia` does (see [`balance_inertia`]), with a warning.
//!
//! Export writes plain URDF 1.0 text: a `world` link welds the fixed roots, free bodies get
//! `floating` joints, couplings become `<mimic>`, convex hulls become OBJ side files.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat3, DQuat, DVec3};
use inhand_core::inertia::{inertial_from_geoms, symmetric_eigen};
use inhand_core::math::Pose;
use inhand_core::scene::{
    Actuator, Body, ConvexMesh, FreeJoint, Geom, Inertial, Joint, JointCoupling, RevoluteJoint,
    Scene, Shape,
};
use thiserror::Error;

/// Errors importing or exporting URDF.
#[derive(Debug, Error)]
pub enum UrdfError {
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("malformed URDF: {0}")]
    Parse(String),
    #[error("URDF has {count} root links ({names:?}); exactly one is required")]
    RootCount { count: usize, names: Vec<String> },
    #[error("joint `{joint}` refers to unknown link `{link}`")]
    UnknownLink { joint: String, link: String },
    #[error("link `{link}` is the child of more than one joint")]
    MultipleParents { link: String },
    #[error("joint `{joint}` has type {kind}, which inhand does not support (revolute, continuous and fixed are)")]
    UnsupportedJoint { joint: String, kind: String },
    #[error("mimic joint `{joint}` follows unknown joint `{leader}`")]
    UnknownMimic { joint: String, leader: String },
    #[error("link `{link}`: cannot load mesh `{filename}`: {reason}")]
    Mesh {
        link: String,
        filename: String,
        reason: String,
    },
    #[error("link `{link}` has an invalid {what}: {value}")]
    InvalidValue {
        link: String,
        what: &'static str,
        value: String,
    },
    /// A revolute joint without a usable `<limit>`: missing, `lower >= upper` or non-finite.
    #[error("joint `{joint}` ({kind}): {problem}; URDF requires `<limit lower=\"…\" upper=\"…\">` with finite lower < upper on revolute and prismatic joints (use type=\"continuous\" for an unlimited joint)")]
    JointLimit {
        joint: String,
        kind: &'static str,
        problem: String,
    },
    /// A joint attribute that must be finite and non-negative (effort, damping, friction) or
    /// finite (mimic multiplier).
    #[error("joint `{joint}` has an invalid {what}: {value:?} ({requirement})")]
    InvalidJointValue {
        joint: String,
        what: &'static str,
        value: f64,
        requirement: &'static str,
    },
    /// `<mimic>` joints that follow each other in a circle: none of them would be actuated.
    #[error("mimic joints form a cycle ({}): every chain of `<mimic>` joints must end at an actuated joint", joints.join(" -> "))]
    MimicCycle { joints: Vec<String> },
    #[error(transparent)]
    Scene(#[from] inhand_core::SceneError),
}

/// Largest link mass accepted, kg. Anything heavier in a hand or object model is a unit or typing
/// error (1e5 kg is a loaded truck); it would also wreck every engine's conditioning.
pub const MAX_LINK_MASS_KG: f64 = 1e5;

/// Relative tolerance of the inertia triangle-inequality check: `a + b ≥ c·(1 − tol)`, so
/// exact flat bodies (a disc has `Ixx + Iyy = Izz`) written with rounding are not "repaired".
pub const INERTIA_TRIANGLE_TOLERANCE: f64 = 1e-6;

/// Loads a mesh file referenced by a URDF and returns its convex pieces (object frame, m).
pub type MeshLoader = dyn Fn(&Path, DVec3) -> Result<Vec<ConvexMesh>, String>;

/// Choices URDF does not encode.
#[derive(Clone, Debug)]
pub struct UrdfImportOptions {
    /// World pose of the root link.
    pub base_pose: Pose,
    /// Give the root a free joint instead of welding it to the world.
    pub floating_base: bool,
    /// Servo stiffness for every actuated joint, N·m/rad.
    pub default_kp_nm_per_rad: f64,
    /// Servo damping, N·m·s/rad.
    pub default_kd_nm_s_per_rad: f64,
    /// Torque limit when the URDF's `effort` is zero or missing, N·m.
    pub default_force_limit_nm: f64,
    /// Rotor inertia for every joint (URDF has none), kg·m².
    pub armature_kg_m2: f64,
    /// Friction of every collision geom.
    pub friction: f64,
    /// Mass given to massless links so every engine accepts them, kg.
    ///
    /// Rule for a link whose mass is below this or whose inertia tensor is all zero (a missing
    /// `<inertial>` reads as both): mass `max(mass, min_link_mass_kg)`, inertia of its collision
    /// geometry at that mass as a uniform solid (a solid sphere of radius 1 cm when it has no
    /// geometry), centre of mass at the geometry's centroid. Links on a moving joint get a
    /// warning naming them; massless helper links welded to their parent are repaired quietly.
    pub min_link_mass_kg: f64,
    /// Stiffness and damping of the elastic coupling used for `<mimic>` joints.
    pub mimic_stiffness_nm_per_rad: f64,
    pub mimic_damping_nm_s_per_rad: f64,
    /// Directory that relative mesh file names are resolved against.
    pub mesh_root: Option<PathBuf>,
}

impl Default for UrdfImportOptions {
    fn default() -> Self {
        Self {
            base_pose: Pose::IDENTITY,
            floating_base: false,
            default_kp_nm_per_rad: 1.0,
            default_kd_nm_s_per_rad: 0.0,
            default_force_limit_nm: 1.0,
            armature_kg_m2: 0.001,
            friction: 1.0,
            min_link_mass_kg: 1e-3,
            mimic_stiffness_nm_per_rad: 10.0,
            mimic_damping_nm_s_per_rad: 0.05,
            mesh_root: None,
        }
    }
}

/// Reads a URDF file; relative mesh paths resolve against the file's directory.
pub fn scene_from_urdf_file(
    path: &Path,
    options: &UrdfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<Scene, UrdfError> {
    let text = std::fs::read_to_string(path).map_err(|source| UrdfError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut options = options.clone();
    if options.mesh_root.is_none() {
        options.mesh_root = path.parent().map(Path::to_path_buf);
    }
    scene_from_urdf(&text, &options, mesh_loader)
}

/// URDF `rpy` (fixed-axis roll about x, pitch about y, yaw about z) as a quaternion.
pub fn quat_from_rpy(rpy: [f64; 3]) -> DQuat {
    (DQuat::from_rotation_z(rpy[2])
        * DQuat::from_rotation_y(rpy[1])
        * DQuat::from_rotation_x(rpy[0]))
    .normalize()
}

/// Inverse of [`quat_from_rpy`].
pub fn rpy_from_quat(q: DQuat) -> [f64; 3] {
    let (yaw, pitch, roll) = q.to_euler(glam::EulerRot::ZYX);
    [roll, pitch, yaw]
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    Pose::new(DVec3::from_array(p.xyz.0), quat_from_rpy(p.rpy.0))
}

/// Parses URDF text into a scene (validated).
pub fn scene_from_urdf(
    text: &str,
    options: &UrdfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<Scene, UrdfError> {
    if let Some(depth) = xml_depth_exceeds(text, MAX_XML_DEPTH) {
        return Err(UrdfError::Parse(format!(
            "elements nested {depth} deep (at most {MAX_XML_DEPTH}; a URDF needs about 6)"
        )));
    }
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))?;
    let link_index: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, joint) in robot.joints.iter().enumerate() {
        let find = |link: &str| {
            link_index
                .get(link)
                .copied()
                .ok_or_else(|| UrdfError::UnknownLink {
                    joint: joint.name.clone(),
                    link: link.to_string(),
                })
        };
        let (parent, child) = (find(&joint.parent.link)?, find(&joint.child.link)?);
        if parent_joint[child].replace(ji).is_some() {
            return Err(UrdfError::MultipleParents {
                link: joint.child.link.clone(),
            });
        }
        children[parent].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    if roots.len() != 1 {
        return Err(UrdfError::RootCount {
            count: roots.len(),
            names: roots.iter().map(|&i| robot.links[i].name.clone()).collect(),
        });
    }

    let mut scene = Scene::new(robot.name.clone());
    let mut body_of_link: HashMap<usize, usize> = HashMap::new();
    // Depth-first in file order, so joints keep the order a URDF author expects.
    let mut stack = vec![roots[0]];
    while let Some(link_i) = stack.pop() {
        let link = &robot.links[link_i];
        let (parent, pose_in_parent, joint) = match parent_joint[link_i] {
            None if options.floating_base => (
                None,
                options.base_pose,
                Joint::Free(FreeJoint {
                    name: format!("{}_free", link.name),
                    damping: 0.0,
                }),
            ),
            None => (None, options.base_pose, Joint::Fixed),
            Some(ji) => {
                let j = &robot.joints[ji];
                let parent_link = link_index[j.parent.link.as_str()];
                (
                    Some(body_of_link[&parent_link]),
                    pose_of(&j.origin),
                    import_joint(j, options)?,
                )
            }
        };
        let geoms = import_collisions(link, options, mesh_loader)?;
        let moving = !matches!(joint, Joint::Fixed);
        let inertial = import_inertial(link, &geoms, options, moving)?;
        let body = scene.add_body(Body {
            name: link.name.clone(),
            parent,
            pose_in_parent,
            joint,
            geoms,
            inertial,
            sites: Vec::new(),
        });
        body_of_link.insert(link_i, body);
        for &ji in children[link_i].iter().rev() {
            stack.push(link_index[robot.joints[ji].child.link.as_str()]);
        }
    }

    let revolute: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .filter(|j| {
            matches!(
                j.joint_type,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
            )
        })
        .map(|j| (j.name.as_str(), j))
        .collect();
    // Keep actuators in the scene's canonical joint order.
    let joint_order: Vec<String> = scene
        .revolute_joints()
        .map(|(_, j)| j.name.clone())
        .collect();
    check_mimic_cycles(&robot.joints)?;
    for name in &joint_order {
        let j = revolute[name.as_str()];
        if let Some(mimic) = &j.mimic {
            if !revolute.contains_key(mimic.joint.as_str()) {
                return Err(UrdfError::UnknownMimic {
                    joint: j.name.clone(),
                    leader: mimic.joint.clone(),
                });
            }
            let ratio = mimic.multiplier.unwrap_or(1.0);
            if !ratio.is_finite() {
                return Err(UrdfError::InvalidJointValue {
                    joint: j.name.clone(),
                    what: "mimic multiplier",
                    value: ratio,
                    requirement: "must be finite",
                });
            }
            if mimic.offset.unwrap_or(0.0) != 0.0 {
                log::warn!(
                    "mimic joint `{}`: offset {:?} ignored",
                    j.name,
                    mimic.offset
                );
            }
            scene.couplings.push(JointCoupling {
                name: format!("{}_mimic", j.name),
                follower: j.name.clone(),
                leader: mimic.joint.clone(),
                ratio,
                stiffness_nm_per_rad: options.mimic_stiffness_nm_per_rad,
                damping_nm_s_per_rad: options.mimic_damping_nm_s_per_rad,
            });
            continue;
        }
        let range = limits_of(j)?.unwrap_or([-std::f64::consts::TAU, std::f64::consts::TAU]);
        // Checked finite-or-+inf and non-negative by `import_joint`.
        let effort = j.limit.effort;
        scene.actuators.push(Actuator {
            name: format!("A_{}", j.name),
            joint: j.name.clone(),
            kp_nm_per_rad: options.default_kp_nm_per_rad,
            kd_nm_s_per_rad: options.default_kd_nm_s_per_rad,
            force_limit_nm: if effort.is_finite() && effort > 0.0 {
                effort
            } else {
                options.default_force_limit_nm
            },
            target_range_rad: range,
        });
    }
    scene.validate()?;
    Ok(scene)
}

fn import_joint(j: &urdf_rs::Joint, options: &UrdfImportOptions) -> Result<Joint, UrdfError> {
    use urdf_rs::JointType as T;
    match j.joint_type {
        T::Fixed => Ok(Joint::Fixed),
        T::Revolute | T::Continuous => {
            let axis = DVec3::from_array(j.axis.xyz.0);
            if !(axis.length() > 1e-9 && axis.is_finite()) {
                return Err(UrdfError::InvalidValue {
                    link: j.child.link.clone(),
                    what: "joint axis",
                    value: format!("{:?}", j.axis.xyz.0),
                });
            }
            let range_rad = limits_of(j)?;
            // URDF 1.2 reads a missing effort as +inf ("no limit"): the default then applies.
            non_negative(j, "effort", j.limit.effort, true)?;
            let (damping, friction) = match j.dynamics.as_ref() {
                Some(d) => (
                    non_negative(j, "damping", d.damping, false)?,
                    non_negative(j, "friction", d.friction, false)?,
                ),
                None => (0.0, 0.0),
            };
            Ok(Joint::Revolute(RevoluteJoint {
                name: j.name.clone(),
                axis: axis.normalize(),
                range_rad,
                damping_nm_s_per_rad: damping,
                armature_kg_m2: options.armature_kg_m2,
                friction_loss_nm: friction,
            }))
        }
        ref other => Err(UrdfError::UnsupportedJoint {
            joint: j.name.clone(),
            kind: format!("{other:?}").to_lowercase(),
        }),
    }
}

fn import_collisions(
    link: &urdf_rs::Link,
    options: &UrdfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<Vec<Geom>, UrdfError> {
    let mut geoms = Vec::new();
    for (ci, collision) in link.collision.iter().enumerate() {
        let base_name = collision
            .name
            .clone()
            .unwrap_or_else(|| format!("{}_collision{ci}", link.name));
        let origin = pose_of(&collision.origin);
        let invalid = |what: &'static str, value: String| UrdfError::InvalidValue {
            link: link.name.clone(),
            what,
            value,
        };
        let shapes: Vec<(Shape, Pose)> = match &collision.geometry {
            urdf_rs::Geometry::Box { size } => vec![(
                Shape::Box {
                    half_extents_m: DVec3::from_array(size.0) / 2.0,
                },
                origin,
            )],
            urdf_rs::Geometry::Sphere { radius } => {
                vec![(Shape::Sphere { radius_m: *radius }, origin)]
            }
            urdf_rs::Geometry::Capsule { radius, length } => vec![(
                Shape::Capsule {
                    radius_m: *radius,
                    half_length_m: length / 2.0,
                },
                origin,
            )],
            urdf_rs::Geometry::Cylinder { radius, length } => {
                if !(*radius > 0.0 && *length > 0.0) {
                    return Err(invalid("cylinder size", format!("r={radius}, l={length}")));
                }
                vec![(
                    Shape::ConvexHull(Arc::new(cylinder_hull(*radius, *length, 32))),
                    origin,
                )]
            }
            urdf_rs::Geometry::Mesh { filename, scale } => {
                let loader = mesh_loader.ok_or_else(|| UrdfError::Mesh {
                    link: link.name.clone(),
                    filename: filename.clone(),
                    reason: "no mesh loader was given for mesh geometry".into(),
                })?;
                let path = resolve_mesh_path(filename, options.mesh_root.as_deref());
                let scale = scale.map_or(DVec3::ONE, |s| DVec3::from_array(s.0));
                // The loader multiplies the mesh by it and decomposes the result: a NaN,
                // infinite or zero factor would hand it a degenerate mesh.
                if !scale
                    .to_array()
                    .iter()
                    .all(|s| s.is_finite() && s.abs() > 0.0 && s.abs() <= 1e6)
                {
                    return Err(invalid(
                        "mesh scale",
                        format!("{filename}: {} {} {}", scale.x, scale.y, scale.z),
                    ));
                }
                loader(&path, scale)
                    .map_err(|reason| UrdfError::Mesh {
                        link: link.name.clone(),
                        filename: filename.clone(),
                        reason,
                    })?
                    .into_iter()
                    .map(|hull| (Shape::ConvexHull(Arc::new(hull)), origin))
                    .collect()
            }
        };
        let count = shapes.len();
        for (si, (shape, pose)) in shapes.into_iter().enumerate() {
            let name = if count == 1 {
                base_name.clone()
            } else {
                format!("{base_name}_{si}")
            };
            geoms.push(Geom::new(name, shape, pose, options.friction));
        }
    }
    Ok(geoms)
}

fn resolve_mesh_path(filename: &str, root: Option<&Path>) -> PathBuf {
    let stripped = filename
        .strip_prefix("file://")
        .or_else(|| filename.strip_prefix("package://"))
        .unwrap_or(filename);
    let path = PathBuf::from(stripped);
    match root {
        Some(root) if path.is_relative() => root.join(path),
        _ => path,
    }
}

/// Balances principal moments that violate the triangle inequality (`a + b ≥ c` for every
/// permutation, which every physical body satisfies), the way MuJoCo's compiler does with
/// `balanceinertia="true"`: all three moments become their mean (the trace is kept, and equal
/// moments satisfy the inequality). Returns `None` when the moments already satisfy it within
/// [`INERTIA_TRIANGLE_TOLERANCE`].
pub fn balance_inertia(principal: DVec3) -> Option<DVec3> {
    let [a, b, c] = principal.to_array();
    let holds = |x: f64, y: f64, z: f64| x + y >= z * (1.0 - INERTIA_TRIANGLE_TOLERANCE);
    if holds(a, b, c) && holds(b, c, a) && holds(c, a, b) {
        None
    } else {
        Some(DVec3::splat((a + b + c) / 3.0))
    }
}

fn import_inertial(
    link: &urdf_rs::Link,
    geoms: &[Geom],
    options: &UrdfImportOptions,
    moving: bool,
) -> Result<Inertial, UrdfError> {
    let inertial = &link.inertial;
    let mass = inertial.mass.value;
    if !(mass.is_finite() && (0.0..=MAX_LINK_MASS_KG).contains(&mass)) {
        return Err(UrdfError::InvalidValue {
            link: link.name.clone(),
            what: "mass (must be finite, >= 0 and <= 1e5 kg)",
            value: format!("{mass:?} kg"),
        });
    }
    let i = &inertial.inertia;
    let tensor_in_origin = DMat3::from_cols_array(&[
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    ]);
    let all_finite = tensor_in_origin
        .to_cols_array()
        .iter()
        .all(|v| v.is_finite());
    if !all_finite {
        return Err(UrdfError::InvalidValue {
            link: link.name.clone(),
            what: "inertia",
            value: format!("{i:?}"),
        });
    }
    if mass < options.min_link_mass_kg || tensor_in_origin.to_cols_array().iter().all(|v| *v == 0.0)
    {
        // Massless helper links: give them a small, engine-friendly inertia.
        let repaired = inertial_from_geoms(geoms, mass.max(options.min_link_mass_kg), 0.01);
        if moving {
            log::warn!(
                "link `{}` moves on a joint but has mass {mass} kg and inertia {:?}: using {} kg \
                 and the inertia of its collision geometry, {:?} kg m^2",
                link.name,
                [i.ixx, i.iyy, i.izz, i.ixy, i.ixz, i.iyz],
                repaired.mass_kg,
                repaired.principal_inertia_kg_m2.to_array()
            );
        }
        return Ok(repaired);
    }
    let origin = pose_of(&inertial.origin);
    let rot = DMat3::from_quat(origin.rotation);
    let (mut principal, axes) = symmetric_eigen(rot * tensor_in_origin * rot.transpose());
    if principal.min_element() <= 0.0 {
        return Err(UrdfError::InvalidValue {
            link: link.name.clone(),
            what: "inertia (not positive definite)",
            value: format!("{i:?}"),
        });
    }
    if let Some(balanced) = balance_inertia(principal) {
        log::warn!(
            "link `{}`: principal moments of inertia {:?} kg m^2 violate the triangle inequality \
             (no rigid body has them); balanced to {:?} as MuJoCo's balanceinertia does",
            link.name,
            principal.to_array(),
            balanced.to_array()
        );
        principal = balanced;
    }
    Ok(Inertial {
        mass_kg: mass,
        com_m: origin.position_m,
        principal_inertia_kg_m2: principal,
        principal_axes: axes,
    })
}

/// A closed prism approximating a cylinder along z, with outward triangles.
pub fn cylinder_hull(radius_m: f64, length_m: f64, segments: u32) -> ConvexMesh {
    let h = length_m / 2.0;
    let mut vertices_m = Vec::with_capacity(2 * segments as usize);
    for k in 0..segments {
        let a = std::f64::consts::TAU * k as f64 / segments as f64;
        let (s, c) = a.sin_cos();
        vertices_m.push(DVec3::new(radius_m * c, radius_m * s, -h));
        vertices_m.push(DVec3::new(radius_m * c, radius_m * s, h));
    }
    let mut triangles = Vec::new();
    for k in 0..segments {
        let (b0, t0) = (2 * k, 2 * k + 1);
        let (b1, t1) = (2 * ((k + 1) % segments), 2 * ((k + 1) % segments) + 1);
        triangles.push([b0, b1, t1]);
        triangles.push([b0, t1, t0]);
        if k > 0 && k + 1 < segments {
            triangles.push([0, b1, b0]); // bottom fan, normal −z
            triangles.push([1, t0, t1]); // top fan, normal +z
        }
    }
    ConvexMesh {
        vertices_m,
        triangles,
    }
}

mod checks;
mod export;
pub use checks::MAX_XML_DEPTH;
use checks::{check_mimic_cycles, limits_of, non_negative, xml_depth_exceeds};
pub use export::{scene_to_urdf, UrdfExport};

#[cfg(test)]
mod tests;
