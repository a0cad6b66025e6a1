//! MJCF (MuJoCo XML) export of a scene. The MuJoCo backend compiles scenes through this, and
//! `inhand export --format mjcf` prints it.
//!
//! The output is complete and self-contained (convex hulls are inline `<mesh vertex=...>`
//! assets) and hands MuJoCo exactly the scene's numbers:
//! - every body gets an explicit `<inertial>` (`inertiafromgeom="false"`), so MuJoCo never
//!   derives its own mass properties;
//! - angles are radians, quaternions `w x y z`, numbers printed in shortest round-trip form;
//! - capsules lie along local z in both conventions, with `size="radius half_length"`;
//! - convex hulls: MuJoCo collides with the convex hull of a mesh's vertices, which is exactly
//!   our hull;
//! - revolute joints are `hinge` joints, prismatic joints `slide` joints (m, N·s/m, kg, N);
//! - position servos are `<position kp kv>` with `forcerange`/`forcelimited`, so
//!   `τ = clamp(kp·(target − q) − kv·q̇, ±limit)` (a force in N with kp in N/m on a slide);
//! - couplings are fixed tendons `q_follower − ratio·q_leader` with `stiffness`, `damping` and
//!   `springlength="0 0"`: a spring-damper on the coupling error that pushes back on the
//!   leader, which is exactly the `JointCoupling` semantics;
//! - tendon limits are fixed tendons with `limited="true"` and their `range` (MuJoCo's soft
//!   limit row at its default `solreflimit`); a tendon actuator's tendon is a fixed tendon
//!   named `ACTUATOR/tendon`, which its `<position tendon>` drives;
//! - friction: each geom's sliding coefficient; MuJoCo combines two geoms by the maximum,
//!   which is the rule the scene documents;
//! - collision filtering: `contype = group`, `conaffinity = mask`, plus the body exclusions and
//!   explicit pairs of [`collision`] that turn MuJoCo's OR rule into the scene's AND rule.
//!   MuJoCo's parent–child filter is disabled (`filterparent="disable"`) so that the masks
//!   alone decide; geoms welded together (fixed joints) never collide, as they cannot move
//!   relative to each other.

pub mod collision;
// MJCF → Scene import (the other direction); documented in its own file (an outer doc here
// would make rustdoc resolve that file's intra-doc links in this module's scope).
pub mod import;

use std::fmt::Write as _;

use inhand_core::error::SceneError;
use inhand_core::glam::DVec3;
use inhand_core::math::Pose;
use inhand_core::scene::{
    BallJoint, Body, Equality, Geom, HeightField, Joint, JointKind, JointSpring, ScalarJoint,
    Scene, Shape,
};

use collision::{filter_fixups, MjBody};

/// Name of MuJoCo's world body (reserved: a scene body may not use it).
pub const WORLD_BODY: &str = "world";

/// The MJCF document of a scene. Validates the scene first.
pub fn scene_to_mjcf(scene: &Scene) -> Result<String, SceneError> {
    scene.validate()?;
    if scene.bodies.iter().any(|b| b.name == WORLD_BODY) {
        return Err(SceneError::Unsupported {
            backend: "mjcf",
            reason: format!("a body may not be named `{WORLD_BODY}` (MuJoCo's world body)"),
        });
    }
    let mut w = Writer::default();
    w.open(
        "mujoco",
        &[("model", scene.name.clone())],
        "MJCF written by inhand from a Scene",
    );
    w.empty(
        "compiler",
        &[
            ("angle", "radian".into()),
            ("inertiafromgeom", "false".into()),
            ("autolimits", "false".into()),
        ],
    );
    let o = &scene.options;
    let mut option_attrs = vec![
        ("timestep", num(o.timestep_s)),
        ("gravity", vec3(o.gravity_m_s2.to_array())),
        ("iterations", o.solver_iterations.to_string()),
        ("integrator", "implicitfast".into()),
        ("cone", "pyramidal".into()),
    ];
    if o.fluid_density_kg_m3 != 0.0 || o.fluid_viscosity_pa_s != 0.0 {
        option_attrs.push(("density", num(o.fluid_density_kg_m3)));
        option_attrs.push(("viscosity", num(o.fluid_viscosity_pa_s)));
    }
    w.open("option", &option_attrs, "");
    w.empty("flag", &[("filterparent", "disable".into())]);
    w.close("option");

    write_assets(&mut w, scene);

    w.open("worldbody", &[], "");
    for g in &scene.static_geoms {
        write_geom(&mut w, g);
    }
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); scene.bodies.len()];
    for (i, b) in scene.bodies.iter().enumerate() {
        if let Some(p) = b.parent {
            children[p].push(i);
        }
    }
    for (i, b) in scene.bodies.iter().enumerate() {
        if b.parent.is_none() {
            write_body(&mut w, scene, &children, i);
        }
    }
    w.close("worldbody");

    write_contact_filters(&mut w, scene);
    write_tendons(&mut w, scene);
    write_equalities(&mut w, scene);
    write_actuators(&mut w, scene);
    w.close("mujoco");
    Ok(w.out)
}

fn write_assets(w: &mut Writer, scene: &Scene) {
    let hulls: Vec<&Geom> = scene
        .bodies
        .iter()
        .flat_map(|b| b.geoms.iter())
        .chain(scene.static_geoms.iter())
        .filter(|g| matches!(g.shape, Shape::ConvexHull(_) | Shape::HeightField(_)))
        .collect();
    if hulls.is_empty() {
        return;
    }
    w.open(
        "asset",
        &[],
        "convex hulls (MuJoCo collides with the hull of the vertices) and height fields",
    );
    for g in &hulls {
        if let Shape::HeightField(field) = &g.shape {
            write_hfield(w, &g.name, field);
        }
    }
    for g in hulls {
        if let Shape::ConvexHull(mesh) = &g.shape {
            let mut vertex = String::new();
            for (i, v) in mesh.vertices_m.iter().enumerate() {
                if i > 0 {
                    vertex.push(' ');
                }
                vertex.push_str(&vec3(v.to_array()));
            }
            w.empty("mesh", &[("name", g.name.clone()), ("vertex", vertex)]);
        }
    }
    w.close("asset");
}

fn write_body(w: &mut Writer, scene: &Scene, children: &[Vec<usize>], id: usize) {
    let body: &Body = &scene.bodies[id];
    let mut attrs = vec![("name", body.name.clone())];
    attrs.extend(pose_attrs(&body.pose_in_parent));
    w.open("body", &attrs, "");
    let i = &body.inertial;
    w.empty(
        "inertial",
        &[
            ("pos", vec3(i.com_m.to_array())),
            ("quat", quat(&i.principal_axes)),
            ("mass", num(i.mass_kg)),
            ("diaginertia", vec3(i.principal_inertia_kg_m2.to_array())),
        ],
    );
    match &body.joint {
        Joint::Fixed => {}
        Joint::Revolute(_) | Joint::Prismatic(_) => {
            if let Some(j) = body.joint.as_scalar() {
                let spring = scene.joint_springs.iter().find(|s| s.joint == j.name());
                write_scalar_joint(w, j, spring);
            }
        }
        Joint::Free(j) => {
            w.empty(
                "joint",
                &[
                    ("name", j.name.clone()),
                    ("type", "free".into()),
                    ("damping", num(j.damping)),
                ],
            );
        }
        Joint::Ball(j) => write_ball_joint(w, j),
    }
    for g in &body.geoms {
        write_geom(w, g);
    }
    for s in &body.sites {
        let mut attrs = vec![("name", s.name.clone()), ("size", "0.004".to_string())];
        attrs.extend(pose_attrs(&s.pose));
        w.empty("site", &attrs);
    }
    for &c in &children[id] {
        write_body(w, scene, children, c);
    }
    w.close("body");
}

/// A revolute joint as `type="hinge"` (rad, N·m·s/rad, kg·m², N·m), a prismatic one as
/// `type="slide"` (m, N·s/m, kg, N): MuJoCo reads `range`, `damping`, `armature` and
/// `frictionloss` in the joint's own units, which are the scene's.
fn write_scalar_joint(w: &mut Writer, j: ScalarJoint<'_>, spring: Option<&JointSpring>) {
    let kind = match j.kind() {
        JointKind::Revolute => "hinge",
        JointKind::Prismatic => "slide",
    };
    let mut attrs = vec![
        ("name", j.name().to_string()),
        ("type", kind.to_string()),
        ("pos", "0 0 0".to_string()),
        ("axis", vec3(j.axis().to_array())),
    ];
    match j.range() {
        Some([lo, hi]) => {
            attrs.push(("limited", "true".into()));
            attrs.push(("range", format!("{} {}", num(lo), num(hi))));
        }
        None => attrs.push(("limited", "false".into())),
    }
    attrs.push(("damping", num(j.damping())));
    attrs.push(("armature", num(j.armature())));
    attrs.push(("frictionloss", num(j.friction_loss())));
    if let Some(spring) = spring {
        attrs.push(("stiffness", num(spring.stiffness_nm_per_rad)));
        attrs.push(("springref", num(spring.reference_rad)));
    }
    w.empty("joint", &attrs);
}

/// A ball joint as `type="ball"` at the body origin; its limit is MuJoCo's `range="0 max"` on
/// the rotation angle.
fn write_ball_joint(w: &mut Writer, j: &BallJoint) {
    let mut attrs = vec![
        ("name", j.name.clone()),
        ("type", "ball".to_string()),
        ("pos", "0 0 0".to_string()),
    ];
    match j.max_angle_rad {
        Some(max) => {
            attrs.push(("limited", "true".into()));
            attrs.push(("range", format!("0 {}", num(max))));
        }
        None => attrs.push(("limited", "false".into())),
    }
    attrs.push(("damping", num(j.damping_nm_s_per_rad)));
    attrs.push(("armature", num(j.armature_kg_m2)));
    attrs.push(("frictionloss", num(j.friction_loss_nm)));
    w.empty("joint", &attrs);
}

fn write_geom(w: &mut Writer, g: &Geom) {
    let mut attrs = vec![("name", g.name.clone())];
    match &g.shape {
        Shape::Sphere { radius_m } => {
            attrs.push(("type", "sphere".into()));
            attrs.push(("size", num(*radius_m)));
        }
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => {
            attrs.push(("type", "capsule".into()));
            attrs.push((
                "size",
                format!("{} {}", num(*radius_m), num(*half_length_m)),
            ));
        }
        Shape::Box { half_extents_m } => {
            attrs.push(("type", "box".into()));
            attrs.push(("size", vec3(half_extents_m.to_array())));
        }
        Shape::ConvexHull(_) => {
            attrs.push(("type", "mesh".into()));
            attrs.push(("mesh", g.name.clone()));
        }
        Shape::Plane => {
            // Size 0 0: infinite; the third value is the rendering grid spacing.
            attrs.push(("type", "plane".into()));
            attrs.push(("size", "0 0 1".into()));
        }
        Shape::HeightField(_) => {
            attrs.push(("type", "hfield".into()));
            attrs.push(("hfield", g.name.clone()));
        }
    }
    match &g.shape {
        // MuJoCo's elevation starts at the geom origin: lift it to the lowest height.
        Shape::HeightField(field) => {
            let lowest = DVec3::new(0.0, 0.0, field.height_range_m()[0]);
            attrs.extend(pose_attrs(&g.pose.compose(&Pose::from_position(lowest))));
        }
        _ => attrs.extend(pose_attrs(&g.pose)),
    }
    attrs.push(("friction", friction(g.friction)));
    attrs.push(("condim", "3".into()));
    // MuJoCo stores the bit masks as C ints; the bit pattern is what matters.
    attrs.push(("contype", (g.collision_group as i32).to_string()));
    attrs.push(("conaffinity", (g.collision_mask as i32).to_string()));
    w.empty("geom", &attrs);
}

/// A height field as MuJoCo's `<hfield>`: elevation normalized to [0, 1] (what MuJoCo does
/// with any elevation data) over `size[2]` = the height range, its rows from +y down (MuJoCo
/// stores the attribute's first row at +y, measured); the base box below it is a tenth of the
/// range deep (at least 1 cm).
fn write_hfield(w: &mut Writer, name: &str, field: &HeightField) {
    let [lo, hi] = field.height_range_m();
    let range = hi - lo;
    // MJCF lists the rows from +y down (as an image's rows): the scene's last row first.
    let elevation = field
        .heights_m
        .chunks(field.ncol)
        .rev()
        .flatten()
        .map(|h| num(if range > 0.0 { (h - lo) / range } else { 0.0 }))
        .collect::<Vec<_>>()
        .join(" ");
    let [hx, hy] = field.half_extents_m;
    // A flat field still needs a positive elevation scale.
    let scale = if range > 0.0 { range } else { 1e-3 };
    w.empty(
        "hfield",
        &[
            ("name", name.to_string()),
            ("nrow", field.nrow.to_string()),
            ("ncol", field.ncol.to_string()),
            (
                "size",
                format!(
                    "{} {} {} {}",
                    num(hx),
                    num(hy),
                    num(scale),
                    num((0.1 * range).max(0.01_f64))
                ),
            ),
            ("elevation", elevation),
        ],
    );
}

fn write_contact_filters(w: &mut Writer, scene: &Scene) {
    let fix = filter_fixups(scene);
    if fix.excludes.is_empty() && fix.pairs.is_empty() {
        return;
    }
    let body_name = |b: MjBody| b.map_or(WORLD_BODY.to_string(), |i| scene.bodies[i].name.clone());
    let geom_names: Vec<&str> = scene
        .bodies
        .iter()
        .flat_map(|b| b.geoms.iter())
        .chain(scene.static_geoms.iter())
        .map(|g| g.name.as_str())
        .collect();
    w.open(
        "contact",
        &[],
        "turn MuJoCo's OR filter rule into the scene's AND rule",
    );
    for (a, b) in &fix.excludes {
        w.empty(
            "exclude",
            &[("body1", body_name(*a)), ("body2", body_name(*b))],
        );
    }
    for &(a, b, mu) in &fix.pairs {
        w.empty(
            "pair",
            &[
                ("geom1", geom_names[a].to_string()),
                ("geom2", geom_names[b].to_string()),
                ("condim", "3".into()),
                ("friction", format!("{0} {0} 0.005 0.0001 0.0001", num(mu))),
            ],
        );
    }
    w.close("contact");
}

/// The name of the fixed tendon the export writes for a tendon actuator.
fn actuator_tendon_name(actuator: &str) -> String {
    format!("{actuator}/tendon")
}

fn write_tendons(w: &mut Writer, scene: &Scene) {
    let driven: Vec<_> = scene
        .actuators
        .iter()
        .filter(|a| !a.tendon.is_empty())
        .collect();
    if scene.couplings.is_empty() && scene.tendon_limits.is_empty() && driven.is_empty() {
        return;
    }
    w.open(
        "tendon",
        &[],
        "couplings: length = q_follower - ratio*q_leader, spring-damper to 0; then limits",
    );
    for c in &scene.couplings {
        w.open(
            "fixed",
            &[
                ("name", c.name.clone()),
                ("stiffness", num(c.stiffness_nm_per_rad)),
                ("damping", num(c.damping_nm_s_per_rad)),
                ("springlength", "0 0".into()),
                ("limited", "false".into()),
            ],
            "",
        );
        w.empty(
            "joint",
            &[("joint", c.follower.clone()), ("coef", "1".into())],
        );
        w.empty(
            "joint",
            &[("joint", c.leader.clone()), ("coef", num(-c.ratio))],
        );
        w.close("fixed");
    }
    for limit in &scene.tendon_limits {
        // A tendon with a spring and a range imports as a coupling and a limit of one name;
        // MuJoCo's tendon names are unique, so the limit's gets a suffix.
        let name = if scene.couplings.iter().any(|c| c.name == limit.name) {
            format!("{}/range", limit.name)
        } else {
            limit.name.clone()
        };
        w.open(
            "fixed",
            &[
                ("name", name),
                ("limited", "true".into()),
                (
                    "range",
                    format!("{} {}", num(limit.range[0]), num(limit.range[1])),
                ),
            ],
            "",
        );
        for term in &limit.terms {
            w.empty(
                "joint",
                &[("joint", term.joint.clone()), ("coef", num(term.coef))],
            );
        }
        w.close("fixed");
    }
    for actuator in driven {
        w.open(
            "fixed",
            &[
                ("name", actuator_tendon_name(&actuator.name)),
                ("limited", "false".into()),
            ],
            "",
        );
        for term in &actuator.tendon {
            w.empty(
                "joint",
                &[("joint", term.joint.clone()), ("coef", num(term.coef))],
            );
        }
        w.close("fixed");
    }
    w.close("tendon");
}

fn write_equalities(w: &mut Writer, scene: &Scene) {
    if scene.equalities.is_empty() {
        return;
    }
    w.open("equality", &[], "");
    for eq in &scene.equalities {
        let mut attrs = vec![("name", eq.name().to_string())];
        match eq {
            Equality::Joint {
                joint1,
                joint2,
                polycoef,
                ..
            } => {
                attrs.push(("joint1", joint1.clone()));
                if let Some(j) = joint2 {
                    attrs.push(("joint2", j.clone()));
                }
                let coef: Vec<String> = polycoef.iter().map(|c| num(*c)).collect();
                attrs.push(("polycoef", coef.join(" ")));
            }
            Equality::Connect {
                body1,
                body2,
                anchor_m,
                ..
            } => {
                attrs.push(("body1", body1.clone()));
                if let Some(b) = body2 {
                    attrs.push(("body2", b.clone()));
                }
                attrs.push(("anchor", vec3(anchor_m.to_array())));
            }
            Equality::Weld {
                body1,
                body2,
                anchor_m,
                ..
            } => {
                attrs.push(("body1", body1.clone()));
                if let Some(b) = body2 {
                    attrs.push(("body2", b.clone()));
                }
                attrs.push(("anchor", vec3(anchor_m.to_array())));
            }
        }
        w.empty(eq.kind(), &attrs);
    }
    w.close("equality");
}

fn write_actuators(w: &mut Writer, scene: &Scene) {
    if scene.actuators.is_empty() {
        return;
    }
    w.open("actuator", &[], "");
    for a in &scene.actuators {
        let [lo, hi] = a.target_range_rad;
        let transmission = if a.tendon.is_empty() {
            ("joint", a.joint.clone())
        } else {
            ("tendon", actuator_tendon_name(&a.name))
        };
        w.empty(
            "position",
            &[
                ("name", a.name.clone()),
                transmission,
                ("kp", num(a.kp_nm_per_rad)),
                ("kv", num(a.kd_nm_s_per_rad)),
                ("ctrllimited", "true".into()),
                ("ctrlrange", format!("{} {}", num(lo), num(hi))),
                ("forcelimited", "true".into()),
                (
                    "forcerange",
                    format!("{} {}", num(-a.force_limit_nm), num(a.force_limit_nm)),
                ),
            ],
        );
    }
    w.close("actuator");
}

/// Shortest decimal that parses back to the same `f64`.
fn num(x: f64) -> String {
    // `{}` on f64 is round-trip exact; normalize -0 so the output is stable.
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x}")
    }
}

fn vec3(v: [f64; 3]) -> String {
    format!("{} {} {}", num(v[0]), num(v[1]), num(v[2]))
}

fn quat(q: &glam::DQuat) -> String {
    format!("{} {} {} {}", num(q.w), num(q.x), num(q.y), num(q.z))
}

fn friction(mu: f64) -> String {
    // Torsional and rolling coefficients only matter for condim 4/6; MuJoCo's defaults.
    format!("{} 0.005 0.0001", num(mu))
}

fn pose_attrs(p: &Pose) -> Vec<(&'static str, String)> {
    vec![
        ("pos", vec3(p.position_m.to_array())),
        ("quat", quat(&p.rotation)),
    ]
}

/// Escapes text for a double-quoted XML attribute.
pub fn escape_attr(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c => out.push(c),
        }
    }
    out
}

/// A minimal indenting XML writer.
#[derive(Default)]
struct Writer {
    out: String,
    depth: usize,
}

impl Writer {
    fn tag(&mut self, name: &str, attrs: &[(&str, String)], end: &str) {
        let indent = "  ".repeat(self.depth);
        let _ = write!(self.out, "{indent}<{name}");
        for (k, v) in attrs {
            let _ = write!(self.out, " {k}=\"{}\"", escape_attr(v));
        }
        self.out.push_str(end);
        self.out.push('\n');
    }

    fn open(&mut self, name: &str, attrs: &[(&str, String)], comment: &str) {
        if !comment.is_empty() {
            let indent = "  ".repeat(self.depth);
            // `--` is not allowed inside XML comments.
            let _ = writeln!(
                self.out,
                "{indent}<!-- {} -->",
                comment.replace("--", "- -")
            );
        }
        self.tag(name, attrs, ">");
        self.depth += 1;
    }

    fn empty(&mut self, name: &str, attrs: &[(&str, String)]) {
        self.tag(name, attrs, "/>");
    }

    fn close(&mut self, name: &str) {
        self.depth = self.depth.saturating_sub(1);
        let indent = "  ".repeat(self.depth);
        let _ = writeln!(self.out, "{indent}</{name}>");
    }
}

#[cfg(test)]
mod tests;
