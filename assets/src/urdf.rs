//! URDF import into a [`Scene`] and URDF export of a scene.
//!
//! Import maps links to bodies (depth-first from the single root link, children in file order), revolute and
//! continuous joints to revolute joints, fixed joints to welds, `<mimic>` to a
//! [`JointCoupling`], `<dynamics>` to damping and friction loss, and gives every actuated
//! (non-mimic) joint a position servo. Prismatic, planar, spherical and floating joints are
//! rejected with a typed error naming the joint. Mesh collision geometry is loaded by the
//! caller-supplied [`MeshLoader`] and turned into convex hulls.
//!
//! Export writes plain URDF 1.0 text: a `world` link welds the fixed roots, free bodies get
//! `floating` joints, couplings become `<mimic>`, convex hulls become OBJ side files.

use std::collections::HashMap;
use std::fmt::Write as _;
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
    #[error(transparent)]
    Scene(#[from] inhand_core::SceneError),
}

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
        let inertial = import_inertial(link, &geoms, options)?;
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
    for name in &joint_order {
        let j = revolute[name.as_str()];
        if let Some(mimic) = &j.mimic {
            if !revolute.contains_key(mimic.joint.as_str()) {
                return Err(UrdfError::UnknownMimic {
                    joint: j.name.clone(),
                    leader: mimic.joint.clone(),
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
                ratio: mimic.multiplier.unwrap_or(1.0),
                stiffness_nm_per_rad: options.mimic_stiffness_nm_per_rad,
                damping_nm_s_per_rad: options.mimic_damping_nm_s_per_rad,
            });
            continue;
        }
        let range = limits_of(j).unwrap_or([-std::f64::consts::TAU, std::f64::consts::TAU]);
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

fn limits_of(j: &urdf_rs::Joint) -> Option<[f64; 2]> {
    let (lo, hi) = (j.limit.lower, j.limit.upper);
    (j.joint_type == urdf_rs::JointType::Revolute && lo.is_finite() && hi.is_finite() && lo < hi)
        .then_some([lo, hi])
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
            let dynamics = j.dynamics.as_ref();
            Ok(Joint::Revolute(RevoluteJoint {
                name: j.name.clone(),
                axis: axis.normalize(),
                range_rad: limits_of(j),
                damping_nm_s_per_rad: dynamics.map_or(0.0, |d| d.damping.max(0.0)),
                armature_kg_m2: options.armature_kg_m2,
                friction_loss_nm: dynamics.map_or(0.0, |d| d.friction.max(0.0)),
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

fn import_inertial(
    link: &urdf_rs::Link,
    geoms: &[Geom],
    options: &UrdfImportOptions,
) -> Result<Inertial, UrdfError> {
    let inertial = &link.inertial;
    let mass = inertial.mass.value;
    if !mass.is_finite() || mass < 0.0 {
        return Err(UrdfError::InvalidValue {
            link: link.name.clone(),
            what: "mass",
            value: mass.to_string(),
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
        return Ok(inertial_from_geoms(
            geoms,
            mass.max(options.min_link_mass_kg),
            0.01,
        ));
    }
    let origin = pose_of(&inertial.origin);
    let rot = DMat3::from_quat(origin.rotation);
    let (principal, axes) = symmetric_eigen(rot * tensor_in_origin * rot.transpose());
    if principal.min_element() <= 0.0 {
        return Err(UrdfError::InvalidValue {
            link: link.name.clone(),
            what: "inertia (not positive definite)",
            value: format!("{i:?}"),
        });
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

/// A URDF document and the OBJ files its convex-hull geoms refer to.
#[derive(Clone, Debug)]
pub struct UrdfExport {
    pub urdf: String,
    /// `(relative path, OBJ text)` for each convex hull, referenced from `urdf`.
    pub meshes: Vec<(String, String)>,
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn origin_tag(pose: &Pose) -> String {
    let p = pose.position_m;
    let [r, pi, y] = rpy_from_quat(pose.rotation);
    format!(
        "<origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>",
        p.x, p.y, p.z, r, pi, y
    )
}

fn hull_obj(mesh: &ConvexMesh) -> String {
    let mut out = String::new();
    for v in &mesh.vertices_m {
        let _ = writeln!(out, "v {} {} {}", v.x, v.y, v.z);
    }
    for t in &mesh.triangles {
        let _ = writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    out
}

/// Writes a scene as URDF 1.0 (validated first).
///
/// URDF has no servo gains, armature or solver options; those are written as XML comments.
/// Capsules are written as `<capsule>` (understood by urdf-rs, MuJoCo and most ROS tools).
pub fn scene_to_urdf(scene: &Scene) -> Result<UrdfExport, UrdfError> {
    scene.validate()?;
    let mut out = String::new();
    let mut meshes = Vec::new();
    let _ = writeln!(out, "<?xml version=\"1.0\"?>");
    let _ = writeln!(out, "<!-- exported by inhand: servo gains, armature and physics options are not part of URDF -->");
    let _ = writeln!(out, "<robot name=\"{}\">", xml_escape(&scene.name));
    let _ = writeln!(out, "  <link name=\"world\"/>");
    for (bi, body) in scene.bodies.iter().enumerate() {
        let name = xml_escape(&body.name);
        let _ = writeln!(out, "  <link name=\"{name}\">");
        let inertial = &body.inertial;
        let ip = Pose::new(inertial.com_m, inertial.principal_axes);
        let i = inertial.principal_inertia_kg_m2;
        let _ = writeln!(
            out,
            "    <inertial>{}<mass value=\"{}\"/><inertia ixx=\"{}\" ixy=\"0\" ixz=\"0\" iyy=\"{}\" iyz=\"0\" izz=\"{}\"/></inertial>",
            origin_tag(&ip),
            inertial.mass_kg,
            i.x,
            i.y,
            i.z
        );
        for geom in &body.geoms {
            let geometry = match &geom.shape {
                Shape::Sphere { radius_m } => format!("<sphere radius=\"{radius_m}\"/>"),
                Shape::Capsule {
                    radius_m,
                    half_length_m,
                } => format!(
                    "<capsule radius=\"{radius_m}\" length=\"{}\"/>",
                    2.0 * half_length_m
                ),
                Shape::Box { half_extents_m: h } => {
                    format!("<box size=\"{} {} {}\"/>", 2.0 * h.x, 2.0 * h.y, 2.0 * h.z)
                }
                Shape::ConvexHull(mesh) => {
                    let path = format!("meshes/{}.obj", sanitize_file_name(&geom.name));
                    meshes.push((path.clone(), hull_obj(mesh)));
                    format!("<mesh filename=\"{}\"/>", xml_escape(&path))
                }
                Shape::Plane => continue,
            };
            let _ = writeln!(
                out,
                "    <collision name=\"{}\">{}<geometry>{geometry}</geometry></collision>",
                xml_escape(&geom.name),
                origin_tag(&geom.pose)
            );
        }
        let _ = writeln!(out, "  </link>");
        let parent = body.parent.map_or_else(
            || "world".to_string(),
            |p| xml_escape(&scene.bodies[p].name),
        );
        let origin = origin_tag(&body.pose_in_parent);
        match &body.joint {
            Joint::Fixed => {
                let _ = writeln!(
                    out,
                    "  <joint name=\"{name}_weld\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"{name}\"/>{origin}</joint>"
                );
            }
            Joint::Free(j) => {
                let _ = writeln!(
                    out,
                    "  <joint name=\"{}\" type=\"floating\"><parent link=\"{parent}\"/><child link=\"{name}\"/>{origin}</joint>",
                    xml_escape(&j.name)
                );
            }
            Joint::Revolute(j) => {
                let effort = scene
                    .actuators
                    .iter()
                    .find(|a| a.joint == j.name)
                    .map_or(0.0, |a| a.force_limit_nm);
                let (kind, limit) = match j.range_rad {
                    Some([lo, hi]) => (
                        "revolute",
                        format!("<limit lower=\"{lo}\" upper=\"{hi}\" effort=\"{effort}\" velocity=\"10\"/>"),
                    ),
                    None => ("continuous", format!("<limit effort=\"{effort}\" velocity=\"10\"/>")),
                };
                let mimic = scene
                    .couplings
                    .iter()
                    .find(|c| c.follower == j.name)
                    .map(|c| {
                        format!(
                            "<mimic joint=\"{}\" multiplier=\"{}\"/>",
                            xml_escape(&c.leader),
                            c.ratio
                        )
                    })
                    .unwrap_or_default();
                let a = j.axis;
                let _ = writeln!(
                    out,
                    "  <joint name=\"{}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{name}\"/>{origin}<axis xyz=\"{} {} {}\"/>{limit}<dynamics damping=\"{}\" friction=\"{}\"/>{mimic}</joint>",
                    xml_escape(&j.name),
                    a.x,
                    a.y,
                    a.z,
                    j.damping_nm_s_per_rad,
                    j.friction_loss_nm
                );
                let _ = writeln!(
                    out,
                    "  <!-- {}: armature {} kg m^2 -->",
                    xml_escape(&j.name),
                    j.armature_kg_m2
                );
            }
        }
        let _ = bi;
    }
    let _ = writeln!(out, "</robot>");
    Ok(UrdfExport { urdf: out, meshes })
}

fn sanitize_file_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenes::{hand_scene, HandSceneConfig};
    use inhand_core::layout::ModelLayout;

    #[test]
    fn rpy_round_trip() {
        let q = quat_from_rpy([0.3, -0.4, 1.2]);
        let back = quat_from_rpy(rpy_from_quat(q));
        assert!(inhand_core::math::rotation_distance_rad(q, back) < 1e-7);
        // Yaw 90°: x maps to y.
        let yaw = quat_from_rpy([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        assert!((yaw * DVec3::X - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn hand_round_trips_through_urdf() {
        let mut config = HandSceneConfig::palm_up_with_cube();
        config.object = None;
        let scene = hand_scene(&config);
        let export = scene_to_urdf(&scene).unwrap();
        assert!(export.meshes.is_empty());
        let imported = scene_from_urdf(&export.urdf, &UrdfImportOptions::default(), None).unwrap();
        let (a, b) = (ModelLayout::new(&scene), ModelLayout::new(&imported));
        assert_eq!(a.joint_names, b.joint_names);
        for (ra, rb) in a.joint_ranges_rad.iter().zip(&b.joint_ranges_rad) {
            assert!((ra[0] - rb[0]).abs() < 1e-12 && (ra[1] - rb[1]).abs() < 1e-12);
        }
        // The exported world link is the single root; the forearm hangs below it, welded.
        assert_eq!(imported.bodies[0].name, "world");
        assert_eq!(imported.couplings.len(), 4);
        // Rest poses agree body by body.
        let (pa, pb) = (scene.rest_poses(), imported.rest_poses());
        for (i, body) in scene.bodies.iter().enumerate() {
            let j = imported.body_id(&body.name).unwrap();
            assert!(
                (pa[i].position_m - pb[j].position_m).length() < 1e-9,
                "{}",
                body.name
            );
            assert!(
                inhand_core::math::rotation_distance_rad(pa[i].rotation, pb[j].rotation) < 1e-6
            );
            assert!((body.inertial.mass_kg - imported.bodies[j].inertial.mass_kg).abs() < 1e-12);
        }
    }

    #[test]
    fn malformed_urdf_gives_typed_errors() {
        assert!(matches!(
            scene_from_urdf("<robot", &UrdfImportOptions::default(), None),
            Err(UrdfError::Parse(_))
        ));
        let two_roots = r#"<robot name="r"><link name="a"/><link name="b"/></robot>"#;
        assert!(matches!(
            scene_from_urdf(two_roots, &UrdfImportOptions::default(), None),
            Err(UrdfError::RootCount { count: 2, .. })
        ));
        let prismatic = r#"<robot name="r"><link name="a"/><link name="b"/>
            <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
            <axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#;
        match scene_from_urdf(prismatic, &UrdfImportOptions::default(), None) {
            Err(UrdfError::UnsupportedJoint { joint, .. }) => assert_eq!(joint, "slide"),
            other => panic!("expected UnsupportedJoint, got {other:?}"),
        }
        let unknown = r#"<robot name="r"><link name="a"/>
            <joint name="j" type="fixed"><parent link="a"/><child link="zz"/></joint></robot>"#;
        assert!(matches!(
            scene_from_urdf(unknown, &UrdfImportOptions::default(), None),
            Err(UrdfError::UnknownLink { .. })
        ));
        let missing = scene_from_urdf_file(
            Path::new("/nonexistent/robot.urdf"),
            &UrdfImportOptions::default(),
            None,
        );
        assert!(matches!(missing, Err(UrdfError::Io { .. })));
    }

    #[test]
    fn cylinder_hull_volume_is_close_to_cylinder() {
        let hull = cylinder_hull(0.02, 0.1, 64);
        let props = inhand_core::inertia::shape_mass_properties(&Shape::ConvexHull(Arc::new(hull)))
            .unwrap();
        let exact = std::f64::consts::PI * 0.02f64.powi(2) * 0.1;
        assert!(
            (props.volume_m3 - exact).abs() / exact < 0.01,
            "{} vs {exact}",
            props.volume_m3
        );
    }
}
