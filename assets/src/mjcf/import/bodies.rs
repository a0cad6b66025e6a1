//! `<worldbody>` and the body tree: bodies, their joint, geoms, sites and mass properties.

use glam::{DMat3, DQuat, DVec3};
use inhand_core::inertia::{inertial_from_geoms, symmetric_eigen};
use inhand_core::math::Pose;
use inhand_core::scene::{
    BallJoint, Body, BodyId, FreeJoint, Geom, Inertial, Joint, JointSpring, PrismaticJoint,
    RevoluteJoint, Scene, Site,
};

use super::defaults::{Defaults, MAIN};
use super::geoms::{combine, read_geom, MassPart};
use super::xml::{Attrs, Element, IGNORED_EVERYWHERE};
use super::{Ctx, MjcfError};
use crate::urdf::{balance_inertia, MAX_LINK_MASS_KG};

/// Elements of a body (or the world) that are skipped: they only render or observe.
const SKIPPED_IN_BODY: &[&str] = &["camera", "light"];

/// Reads `<worldbody>`: its geoms become static geoms, its bodies roots of the tree.
pub(super) fn read_worldbody(ctx: &Ctx, el: &Element, scene: &mut Scene) -> Result<(), MjcfError> {
    Attrs::new(el, None).finish(&[])?;
    for child in &el.children {
        match child.name.as_str() {
            "geom" => {
                let name = format!("world_geom{}", scene.static_geoms.len());
                let g = read_geom(ctx, child, MAIN, name, true)?;
                scene.static_geoms.extend(g.geoms);
            }
            "body" => read_body(ctx, child, None, DVec3::ZERO, MAIN, scene)?,
            "site" => log::warn!(
                "<site> at line {} is on the world body, which has no sites in a scene: skipped",
                child.line
            ),
            s if SKIPPED_IN_BODY.contains(&s) => {}
            other => return Err(unsupported(other, child.line)),
        }
    }
    Ok(())
}

/// Mass of each helper body of a multi-joint body, kg (with the inertia of a 1 cm sphere):
/// small enough to leave the body's dynamics as MuJoCo computes them, large enough for every
/// engine to accept a moving body.
pub const HELPER_BODY_MASS_KG: f64 = 1e-6;

fn unsupported(element: &str, line: usize) -> MjcfError {
    MjcfError::UnsupportedElement {
        element: element.to_string(),
        line,
        hint: match element {
            "frame" | "replicate" | "attach" | "composite" | "flexcomp" => {
                ": expand it into plain bodies".into()
            }
            _ => String::new(),
        },
    }
}

/// Reads one `<body>` and, recursively, its children. `parent_shift` is how far the parent's
/// frame was moved to its hinge anchor (in the parent frame).
fn read_body(
    ctx: &Ctx,
    el: &Element,
    parent: Option<BodyId>,
    parent_shift: DVec3,
    childclass: &str,
    scene: &mut Scene,
) -> Result<(), MjcfError> {
    let a = Attrs::new(el, None);
    let name = a
        .str("name")
        .map_or_else(|| format!("body{}", scene.bodies.len()), str::to_string);
    let pose = ctx.compiler.pose(&a)?;
    let childclass = match a.str("childclass") {
        Some(c) if !ctx.defaults.has(c) => {
            return Err(MjcfError::UnknownClass {
                class: c.to_string(),
                element: "body".into(),
                line: el.line,
            })
        }
        Some(c) => c.to_string(),
        None => childclass.to_string(),
    };
    if a.tristate("mocap")? == Some(true) {
        return Err(a.invalid("mocap", "mocap bodies are not supported"));
    }
    if a.float("gravcomp")?.is_some_and(|g| g != 0.0) {
        return Err(a.invalid("gravcomp", "gravity compensation is not supported"));
    }
    a.finish(&["user", "sleep"])?;

    let joints: Vec<&Element> = el
        .children
        .iter()
        .filter(|c| c.name == "joint" || c.name == "freejoint")
        .collect();
    // Several joints in one body act in order, each in the frame the ones before it moved
    // (MuJoCo's rule): all but the last become a chain of massless helper bodies.
    let mut read = Vec::with_capacity(joints.len());
    for (k, j) in joints.iter().enumerate() {
        let default_stem = if k == 0 {
            name.clone()
        } else {
            format!("{name}_{k}")
        };
        let (joint, anchor) = read_joint(ctx, j, &childclass, &default_stem)?;
        if matches!(joint, Joint::Free(_)) && joints.len() > 1 {
            return Err(MjcfError::Structure {
                line: j.line,
                message: format!(
                    "body `{name}` has a free joint among {} joints; a free joint moves its \
                     body alone",
                    joints.len()
                ),
            });
        }
        read.push((joint, anchor));
    }
    let (joint, anchor) = read.pop().unwrap_or((Joint::Fixed, DVec3::ZERO));
    if matches!(joint, Joint::Free(_)) && parent.is_some() {
        return Err(MjcfError::Structure {
            line: joints[0].line,
            message: format!("body `{name}` has a free joint but is not directly in <worldbody>"),
        });
    }
    // The body frame moves to the hinge anchor; everything in it shifts back.
    let first_in_parent = |anchor: DVec3| {
        Pose::new(
            pose.position_m - parent_shift + pose.rotation * anchor,
            pose.rotation,
        )
    };
    let mut parent = parent;
    let mut previous_anchor: Option<DVec3> = None;
    for (helper_joint, helper_anchor) in read {
        let helper_name = format!("{name}/{}", helper_joint.name().unwrap_or("weld"));
        let id = scene.add_body(Body {
            name: helper_name,
            parent,
            pose_in_parent: match previous_anchor {
                None => first_in_parent(helper_anchor),
                Some(prev) => Pose::new(helper_anchor - prev, DQuat::IDENTITY),
            },
            joint: helper_joint,
            geoms: Vec::new(),
            inertial: inertial_from_geoms(&[], HELPER_BODY_MASS_KG, 0.01),
            sites: Vec::new(),
        });
        parent = Some(id);
        previous_anchor = Some(helper_anchor);
    }
    let pose_in_parent = match previous_anchor {
        None => first_in_parent(anchor),
        Some(prev) => Pose::new(anchor - prev, DQuat::IDENTITY),
    };
    let shift = |p: Pose| Pose::new(p.position_m - anchor, p.rotation);

    let mut geoms: Vec<Geom> = Vec::new();
    let mut parts: Vec<MassPart> = Vec::new();
    let mut sites: Vec<Site> = Vec::new();
    let mut inertial_el: Option<&Element> = None;
    for child in &el.children {
        match child.name.as_str() {
            "joint" | "freejoint" | "body" => {}
            "geom" => {
                let default_name = format!("{name}_geom{}", geoms.len());
                let g = read_geom(ctx, child, &childclass, default_name, false)?;
                geoms.extend(g.geoms.into_iter().map(|mut g| {
                    g.pose = shift(g.pose);
                    g
                }));
                parts.extend(g.mass.map(|mut m| {
                    m.com_m -= anchor;
                    m
                }));
            }
            "site" => {
                let class = Defaults::class_of(child, &childclass);
                let s = Attrs::new(child, ctx.defaults.get(class, "site", child)?);
                s.str("class");
                let site_name = s
                    .str("name")
                    .map_or_else(|| format!("{name}_site{}", sites.len()), str::to_string);
                let pose = shift(ctx.compiler.pose(&s)?);
                s.finish(&[IGNORED_EVERYWHERE, &["type", "size", "fromto"]].concat())?;
                sites.push(Site {
                    name: site_name,
                    pose,
                });
            }
            "inertial" => {
                if inertial_el.replace(child).is_some() {
                    return Err(MjcfError::Structure {
                        line: child.line,
                        message: format!("body `{name}` has two <inertial> elements"),
                    });
                }
            }
            s if SKIPPED_IN_BODY.contains(&s) => {}
            other => return Err(unsupported(other, child.line)),
        }
    }
    let given = match inertial_el {
        Some(i) => Some(read_inertial(ctx, i, &name)?),
        None => None,
    };
    let from_geoms = combine(&parts).map(|p| inertial_of_part(&p));
    let inertial = match (ctx.compiler.inertia_from_geom, given) {
        (Some(true), _) | (None, None) => from_geoms,
        (_, Some(mut i)) => {
            i.com_m -= anchor;
            Some(i)
        }
        (Some(false), None) => None,
    };
    let moving = !matches!(joint, Joint::Fixed);
    let inertial = finish_inertial(ctx, inertial, &geoms, &name, moving);
    if anchor != DVec3::ZERO {
        ctx.body_frame_shift_m
            .borrow_mut()
            .insert(name.clone(), anchor);
    }
    let id = scene.add_body(Body {
        name,
        parent,
        pose_in_parent,
        joint,
        geoms,
        inertial,
        sites,
    });
    for child in el.children.iter().filter(|c| c.name == "body") {
        read_body(ctx, child, Some(id), anchor, &childclass, scene)?;
    }
    Ok(())
}

/// The scene joint of a `<joint>` or `<freejoint>`, and its anchor in the body frame (the
/// point a hinge turns about; zero otherwise).
fn read_joint(
    ctx: &Ctx,
    el: &Element,
    childclass: &str,
    body: &str,
) -> Result<(Joint, DVec3), MjcfError> {
    let default_name = format!("{body}_joint");
    if el.name == "freejoint" {
        let a = Attrs::new(el, None);
        let name = a.str("name").map_or(default_name, str::to_string);
        a.finish(&["group", "align"])?;
        return Ok((Joint::Free(FreeJoint { name, damping: 0.0 }), DVec3::ZERO));
    }
    let class = Defaults::class_of(el, childclass);
    let a = Attrs::new(el, ctx.defaults.get(class, "joint", el)?);
    a.str("class");
    let name = a.str("name").map_or(default_name, str::to_string);
    let kind = a
        .keyword("type", &["hinge", "slide", "ball", "free"])?
        .unwrap_or_else(|| "hinge".into());
    let damping = a.non_negative("damping", 0.0)?;
    match kind.as_str() {
        "ball" => return read_ball_joint(ctx, &a, name, damping),
        "free" => {
            a.finish(IGNORED_EVERYWHERE)?;
            return Ok((Joint::Free(FreeJoint { name, damping }), DVec3::ZERO));
        }
        _ => {}
    }
    let hinge = kind == "hinge";
    let axis = a.array::<3>("axis")?.map_or(DVec3::Z, DVec3::from_array);
    let axis = super::frames::unit(&a, "axis", axis)?;
    let anchor = a.array::<3>("pos")?.map_or(DVec3::ZERO, DVec3::from_array);
    let range = match limited_range(ctx, &a)? {
        None => None,
        Some([lo, hi]) if lo >= hi => return Err(a.invalid("range", "needs lower < upper")),
        Some(r) if hinge => Some(r.map(|v| ctx.compiler.angle_rad(v))),
        Some(r) => Some(r),
    };
    let armature = a.non_negative("armature", 0.0)?;
    let friction = a.non_negative("frictionloss", 0.0)?;
    reject_reference_offsets(&a)?;
    let stiffness = a.non_negative("stiffness", 0.0)?;
    let spring_ref = a.float("springref")?.unwrap_or(0.0);
    if stiffness > 0.0 {
        ctx.joint_springs.borrow_mut().push(JointSpring {
            joint: name.clone(),
            stiffness_nm_per_rad: stiffness,
            reference_rad: if hinge {
                ctx.compiler.angle_rad(spring_ref)
            } else {
                spring_ref
            },
        });
    }
    let force_range = a.array::<2>("actuatorfrcrange")?;
    let force_limited = a
        .tristate("actuatorfrclimited")?
        .unwrap_or(ctx.compiler.autolimits && force_range.is_some());
    if let (true, Some([lo, hi])) = (force_limited, force_range) {
        let limit = lo.abs().min(hi.abs());
        if limit > 0.0 {
            ctx.joint_force_limits
                .borrow_mut()
                .insert(name.clone(), limit);
        }
    }
    a.finish(&[IGNORED_EVERYWHERE, &["actuatorgravcomp"]].concat())?;
    let joint = if hinge {
        Joint::Revolute(RevoluteJoint {
            name,
            axis,
            range_rad: range,
            damping_nm_s_per_rad: damping,
            armature_kg_m2: armature,
            friction_loss_nm: friction,
        })
    } else {
        Joint::Prismatic(PrismaticJoint {
            name,
            axis,
            range_m: range,
            damping_n_s_per_m: damping,
            armature_kg: armature,
            friction_loss_n: friction,
        })
    };
    Ok((joint, if hinge { anchor } else { DVec3::ZERO }))
}

/// A `type="ball"` joint: a passive [`BallJoint`] about its `pos` (the anchor the body frame
/// moves to), limited by `range="0 MAX"` (compiler angle units) when limited.
fn read_ball_joint(
    ctx: &Ctx,
    a: &Attrs,
    name: String,
    damping: f64,
) -> Result<(Joint, DVec3), MjcfError> {
    let anchor = a.array::<3>("pos")?.map_or(DVec3::ZERO, DVec3::from_array);
    // A ball joint has no axis; MuJoCo ignores one set by a default class.
    a.str("axis");
    let max_angle_rad = match limited_range(ctx, a)? {
        None => None,
        Some([lo, hi]) => {
            let max = ctx.compiler.angle_rad(hi);
            if lo != 0.0 || !(max > 0.0 && max <= std::f64::consts::PI) {
                return Err(a.invalid(
                    "range",
                    "a ball joint's range is \"0 MAX\" with 0 < MAX <= π rad",
                ));
            }
            Some(max)
        }
    };
    let armature = a.non_negative("armature", 0.0)?;
    let friction = a.non_negative("frictionloss", 0.0)?;
    reject_reference_offsets(a)?;
    if a.float("stiffness")?.is_some_and(|v| v != 0.0) {
        return Err(a.invalid("stiffness", "springs on ball joints are not supported"));
    }
    a.float("springref")?;
    a.finish(&[IGNORED_EVERYWHERE, &["actuatorgravcomp"]].concat())?;
    Ok((
        Joint::Ball(BallJoint {
            name,
            max_angle_rad,
            damping_nm_s_per_rad: damping,
            armature_kg_m2: armature,
            friction_loss_nm: friction,
        }),
        anchor,
    ))
}

/// A joint's `range` when it is limited (`limited`, or `autolimits` and a range), as written.
pub(super) fn limited_range(ctx: &Ctx, a: &Attrs) -> Result<Option<[f64; 2]>, MjcfError> {
    let range = a.array::<2>("range")?;
    let limited = a
        .tristate("limited")?
        .unwrap_or(ctx.compiler.autolimits && range.is_some());
    match (limited, range) {
        (false, _) => Ok(None),
        (true, None) => Err(a.invalid("limited", "a limited joint needs a range")),
        (true, range) => Ok(range),
    }
}

/// Reference offsets (`ref`, a joint's zero elsewhere than its rest pose) and MuJoCo's
/// `springdamper` shorthand would silently change the robot: refused.
fn reject_reference_offsets(a: &Attrs) -> Result<(), MjcfError> {
    if a.float("ref")?.is_some_and(|v| v != 0.0) {
        return Err(a.invalid("ref", "reference offsets are not supported"));
    }
    if a.str("springdamper").is_some() {
        return Err(a.invalid(
            "springdamper",
            "give `stiffness` and `damping` instead of the springdamper shorthand",
        ));
    }
    Ok(())
}

/// An `<inertial>` in the body frame.
fn read_inertial(ctx: &Ctx, el: &Element, body: &str) -> Result<Inertial, MjcfError> {
    let a = Attrs::new(el, None);
    let frame = ctx.compiler.pose(&a)?;
    let mass = a
        .float("mass")?
        .ok_or_else(|| a.invalid("mass", "an <inertial> needs a mass"))?;
    if !(0.0..=MAX_LINK_MASS_KG).contains(&mass) {
        return Err(a.invalid("mass", "must lie in [0, 1e5] kg"));
    }
    let tensor = match (a.array::<3>("diaginertia")?, a.array::<6>("fullinertia")?) {
        // Principal moments in the inertial frame: kept as written.
        (Some(d), None) => {
            a.finish(&[])?;
            let inertial = Inertial {
                mass_kg: mass,
                com_m: frame.position_m,
                principal_inertia_kg_m2: DVec3::from_array(d),
                principal_axes: frame.rotation,
            };
            return check_inertia(inertial, el, body);
        }
        (None, Some([xx, yy, zz, xy, xz, yz])) => {
            DMat3::from_cols_array(&[xx, xy, xz, xy, yy, yz, xz, yz, zz])
        }
        _ => {
            return Err(a.invalid(
                "diaginertia",
                "an <inertial> needs exactly one of diaginertia and fullinertia",
            ))
        }
    };
    a.finish(&[])?;
    let r = DMat3::from_quat(frame.rotation);
    let inertial = inertial_of_part(&MassPart {
        mass_kg: mass,
        com_m: frame.position_m,
        inertia_kg_m2: r * tensor * r.transpose(),
    });
    check_inertia(inertial, el, body)
}

/// Positive moments where there is mass.
fn check_inertia(inertial: Inertial, el: &Element, body: &str) -> Result<Inertial, MjcfError> {
    if inertial.mass_kg > 0.0 && inertial.principal_inertia_kg_m2.min_element() <= 0.0 {
        return Err(MjcfError::InvalidValue {
            element: "inertial".into(),
            attribute: "diaginertia".into(),
            value: format!("{:?}", inertial.principal_inertia_kg_m2.to_array()),
            line: el.line,
            reason: format!("body `{body}`: the inertia is not positive definite"),
        });
    }
    Ok(inertial)
}

/// Principal axes of a mass part. A diagonal tensor keeps its own frame, so values written
/// as principal moments (what `inhand export` writes) come back exactly.
fn inertial_of_part(p: &MassPart) -> Inertial {
    let t = p.inertia_kg_m2;
    let off = [t.x_axis.y, t.x_axis.z, t.y_axis.z];
    let (principal, axes) = if off.iter().all(|v| *v == 0.0) {
        (
            DVec3::new(t.x_axis.x, t.y_axis.y, t.z_axis.z),
            glam::DQuat::IDENTITY,
        )
    } else {
        symmetric_eigen(t)
    };
    Inertial {
        mass_kg: p.mass_kg,
        com_m: p.com_m,
        principal_inertia_kg_m2: principal,
        principal_axes: axes,
    }
}

/// Bounds, balancing and the light-body repair (see *Mass* in the module docs).
fn finish_inertial(
    ctx: &Ctx,
    inertial: Option<Inertial>,
    geoms: &[Geom],
    body: &str,
    moving: bool,
) -> Inertial {
    let c = &ctx.compiler;
    let min_mass = ctx.options.min_body_mass_kg;
    let mut i = match inertial {
        Some(i) if i.mass_kg.max(c.bound_mass_kg) >= min_mass => i,
        other => {
            let mass = other.map_or(0.0, |i| i.mass_kg).max(c.bound_mass_kg);
            let repaired = inertial_from_geoms(geoms, mass.max(min_mass), 0.01);
            if moving {
                log::warn!(
                    "body `{body}` moves on a joint but has mass {mass} kg: using {} kg and the \
                     inertia of its collision geometry",
                    repaired.mass_kg
                );
            }
            repaired
        }
    };
    i.mass_kg = i.mass_kg.max(c.bound_mass_kg);
    i.principal_inertia_kg_m2 = i
        .principal_inertia_kg_m2
        .max(DVec3::splat(c.bound_inertia_kg_m2));
    if let Some(balanced) = balance_inertia(i.principal_inertia_kg_m2) {
        log::warn!(
            "body `{body}`: principal moments {:?} kg m^2 violate the triangle inequality; \
             balanced to {:?}",
            i.principal_inertia_kg_m2.to_array(),
            balanced.to_array()
        );
        i.principal_inertia_kg_m2 = balanced;
    }
    i
}
