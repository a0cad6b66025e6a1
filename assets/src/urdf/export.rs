//! URDF export of a scene: plain URDF 1.0 text, a `world` link welding the fixed roots,
//! `floating` joints for free bodies, `<mimic>` for couplings, OBJ side files for hulls.

use std::fmt::Write as _;

use inhand_core::math::Pose;
use inhand_core::scene::{ConvexMesh, Scene};

use super::*;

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
