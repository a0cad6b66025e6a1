//! URDF export of a scene: plain URDF 1.0 text, a `world` link welding the fixed roots,
//! `floating` joints for free bodies, `spherical` joints for ball joints,
//! `revolute`/`continuous`/`prismatic` joints with their
//! limits, effort and dynamics, `<mimic>` for couplings, OBJ side files for hulls.

use std::fmt::Write as _;

use inhand_core::math::Pose;
use inhand_core::scene::{ConvexMesh, ScalarJoint, Scene};

use super::*;

/// A URDF document and the OBJ files its convex-hull geoms refer to.
#[derive(Clone, Debug)]
pub struct UrdfExport {
    /// The URDF XML text.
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
/// Prismatic joints are `type="prismatic"` (limits in m, effort in N); an unlimited one gets
/// the limits ±[`UNLIMITED_PRISMATIC_RANGE_M`], URDF having no unlimited slide.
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
                Shape::Plane | Shape::HeightField(_) => continue,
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
            Joint::Ball(j) => {
                let limit = j.max_angle_rad.map_or_else(String::new, |max| {
                    format!("<limit lower=\"0\" upper=\"{max}\" effort=\"0\" velocity=\"0\"/>")
                });
                let _ = writeln!(
                    out,
                    "  <joint name=\"{}\" type=\"spherical\"><parent link=\"{parent}\"/><child link=\"{name}\"/>{origin}{limit}<dynamics damping=\"{}\" friction=\"{}\"/></joint>",
                    xml_escape(&j.name),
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
            Joint::Revolute(_) | Joint::Prismatic(_) => {
                if let Some(j) = body.joint.as_scalar() {
                    write_scalar_joint(&mut out, scene, j, &parent, &name, &origin);
                }
            }
        }
        let _ = bi;
    }
    let _ = writeln!(out, "</robot>");
    Ok(UrdfExport { urdf: out, meshes })
}

/// URDF has no unlimited prismatic joint: one is written with this range, m.
pub const UNLIMITED_PRISMATIC_RANGE_M: f64 = 1e6;

/// A revolute (`revolute`, or `continuous` when unlimited) or prismatic joint with its limit,
/// effort (the servo's force limit), dynamics, mimic and, as a comment, its armature.
fn write_scalar_joint(
    out: &mut String,
    scene: &Scene,
    j: ScalarJoint<'_>,
    parent: &str,
    child: &str,
    origin: &str,
) {
    let joint_name = xml_escape(j.name());
    let effort = scene
        .actuators
        .iter()
        .find(|a| a.joint == j.name())
        .map_or(0.0, |a| a.force_limit_nm);
    let limit = |lo: f64, hi: f64| {
        format!("<limit lower=\"{lo}\" upper=\"{hi}\" effort=\"{effort}\" velocity=\"10\"/>")
    };
    let (kind, limit, armature_unit) = match (j.kind(), j.range()) {
        (JointKind::Revolute, Some([lo, hi])) => ("revolute", limit(lo, hi), "kg m^2"),
        (JointKind::Revolute, None) => (
            "continuous",
            format!("<limit effort=\"{effort}\" velocity=\"10\"/>"),
            "kg m^2",
        ),
        (JointKind::Prismatic, Some([lo, hi])) => ("prismatic", limit(lo, hi), "kg"),
        (JointKind::Prismatic, None) => (
            "prismatic",
            limit(-UNLIMITED_PRISMATIC_RANGE_M, UNLIMITED_PRISMATIC_RANGE_M),
            "kg",
        ),
    };
    let mimic = scene
        .couplings
        .iter()
        .find(|c| c.follower == j.name())
        .map(|c| {
            format!(
                "<mimic joint=\"{}\" multiplier=\"{}\"/>",
                xml_escape(&c.leader),
                c.ratio
            )
        })
        .unwrap_or_default();
    let a = j.axis();
    let _ = writeln!(
        out,
        "  <joint name=\"{joint_name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/>{origin}<axis xyz=\"{} {} {}\"/>{limit}<dynamics damping=\"{}\" friction=\"{}\"/>{mimic}</joint>",
        a.x,
        a.y,
        a.z,
        j.damping(),
        j.friction_loss()
    );
    let _ = writeln!(
        out,
        "  <!-- {joint_name}: armature {} {armature_unit} -->",
        j.armature()
    );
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
