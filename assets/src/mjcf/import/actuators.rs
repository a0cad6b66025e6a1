//! `<actuator>` (position servos; motors as derived servos) and `<tendon><fixed>` couplings
//! and limits.
//!
//! A fixed tendon of two joints `L = c_f·q_f + c_l·q_l` with `stiffness k`, `damping d` and
//! spring length 0 stores `½·k·L² = ½·(k·c_f²)·(q_f − r·q_l)²` with `r = −c_l/c_f`: the
//! [`JointCoupling`] with follower `q_f` (the first joint), leader `q_l`, ratio `r`,
//! stiffness `k·c_f²` and damping `d·c_f²`. `inhand export` writes couplings exactly so.
//!
//! A fixed tendon with a `range` (limited as a joint is: `limited`, or `autolimits` and the
//! range) of any number of joints is a [`TendonLimit`] on its length `Σ coef_i·q_i`, beside the
//! coupling when it also has a spring.

use inhand_core::scene::{Actuator, JointCoupling, JointKind, Scene, TendonLimit, TendonTerm};

use super::bodies::limited_range;
use super::defaults::{Defaults, MAIN};
use super::xml::{Attrs, Element, IGNORED_EVERYWHERE};
use super::{Ctx, MjcfError, MjcfImportOptions};
use crate::urdf::joint_inertia_ranges;

/// Reads `<tendon>`: fixed tendons become couplings and limits; spatial ones are errors.
pub(super) fn read_tendons(ctx: &Ctx, el: &Element, scene: &mut Scene) -> Result<(), MjcfError> {
    for (index, t) in el.children.iter().enumerate() {
        if t.name != "fixed" {
            return Err(MjcfError::UnsupportedElement {
                element: t.name.clone(),
                line: t.line,
                hint: ": only fixed tendons (joint couplings) are supported".into(),
            });
        }
        let class = Defaults::class_of(t, MAIN);
        let a = Attrs::new(t, ctx.defaults.get(class, "tendon", t)?);
        a.str("class");
        let name = a
            .str("name")
            .map_or_else(|| format!("tendon{index}"), str::to_string);
        let stiffness = a.non_negative("stiffness", 0.0)?;
        let damping = a.non_negative("damping", 0.0)?;
        if let Some(l) = a.list("springlength", 1, 2)? {
            if l.iter().any(|v| *v != 0.0 && *v != -1.0) {
                return Err(a.invalid("springlength", "only a rest length of 0 is supported"));
            }
        }
        let range = limited_range(ctx, &a)?;
        if range.is_some_and(|[lo, hi]| lo > hi) {
            return Err(a.invalid("range", "a tendon range needs lo <= hi"));
        }
        if a.float("frictionloss")?.is_some_and(|f| f != 0.0) {
            return Err(a.invalid("frictionloss", "tendon friction is not supported"));
        }
        a.finish(IGNORED_EVERYWHERE)?;
        let mut terms = Vec::new();
        for j in &t.children {
            if j.name != "joint" {
                return Err(MjcfError::UnsupportedElement {
                    element: j.name.clone(),
                    line: j.line,
                    hint: ": a fixed tendon holds <joint> terms".into(),
                });
            }
            let ja = Attrs::new(j, None);
            let joint = ja
                .str("joint")
                .ok_or_else(|| ja.invalid("joint", "a tendon term names a joint"))?
                .to_string();
            let coef = ja.float("coef")?.unwrap_or(1.0);
            ja.finish(&[])?;
            if !scene.scalar_joints().any(|(_, s)| s.name() == joint) {
                return Err(MjcfError::UnknownReference {
                    element: "joint".into(),
                    kind: "hinge or slide joint",
                    name: joint,
                    line: j.line,
                });
            }
            if terms.iter().any(|(j, _)| *j == joint) {
                return Err(ja.invalid("joint", "a tendon names each joint once"));
            }
            terms.push((joint, coef));
        }
        if a.str("name").is_some() {
            ctx.fixed_tendons.borrow_mut().insert(
                name.clone(),
                terms
                    .iter()
                    .map(|(joint, coef)| TendonTerm {
                        joint: joint.clone(),
                        coef: *coef,
                    })
                    .collect(),
            );
        }
        if range.is_some() && terms.iter().all(|(_, coef)| *coef == 0.0) {
            return Err(MjcfError::Structure {
                line: t.line,
                message: format!("tendon `{name}`: every coef is 0, so its length never changes"),
            });
        }
        if let Some(range) = range {
            scene.tendon_limits.push(TendonLimit {
                name: name.clone(),
                terms: terms
                    .iter()
                    .map(|(joint, coef)| TendonTerm {
                        joint: joint.clone(),
                        coef: *coef,
                    })
                    .collect(),
                range,
            });
        }
        if stiffness == 0.0 && damping == 0.0 {
            if range.is_none() {
                log::warn!(
                    "tendon `{name}` (line {}) has no stiffness, damping or range: no coupling or \
                     limit (an actuator may still drive it)",
                    t.line
                );
            }
            continue;
        }
        let [(follower, cf), (leader, cl)] =
            <[(String, f64); 2]>::try_from(terms).map_err(|_| MjcfError::Structure {
                line: t.line,
                message: format!(
                    "tendon `{name}`: a coupling is a fixed tendon of exactly two joints"
                ),
            })?;
        if cf == 0.0 || stiffness == 0.0 {
            return Err(MjcfError::Structure {
                line: t.line,
                message: format!(
                    "tendon `{name}`: a coupling needs a stiffness and a non-zero first coef"
                ),
            });
        }
        scene.couplings.push(JointCoupling {
            name,
            follower,
            leader,
            ratio: -cl / cf,
            stiffness_nm_per_rad: stiffness * cf * cf,
            damping_nm_s_per_rad: damping * cf * cf,
        });
    }
    Ok(())
}

/// Reads `<actuator>` into scene actuators; returns the indices of those that were motors
/// (their gains are derived once the whole tree is known).
pub(super) fn read_actuators(
    ctx: &Ctx,
    el: &Element,
    scene: &mut Scene,
) -> Result<Vec<usize>, MjcfError> {
    let mut motors = Vec::new();
    for act in &el.children {
        let motor = match act.name.as_str() {
            "position" => false,
            "motor" => true,
            other => {
                return Err(MjcfError::UnsupportedElement {
                    element: other.to_string(),
                    line: act.line,
                    hint: ": position and motor actuators are supported".into(),
                })
            }
        };
        let class = Defaults::class_of(act, MAIN);
        let a = Attrs::new(act, ctx.defaults.get(class, &act.name, act)?);
        a.str("class");
        let name = a.str("name").map_or_else(
            || format!("actuator{}", scene.actuators.len()),
            str::to_string,
        );
        for key in ["site", "body", "jointinparent", "cranksite", "slidersite"] {
            if a.str(key).is_some() {
                return Err(a.invalid(
                    key,
                    "only joint and fixed-tendon transmissions are supported",
                ));
            }
        }
        let tendon = match a.str("tendon") {
            None => Vec::new(),
            Some(_) if motor => {
                return Err(a.invalid(
                    "tendon",
                    "a <motor> on a tendon is not supported (a <position> on one is)",
                ))
            }
            Some(t) => ctx.fixed_tendons.borrow().get(t).cloned().ok_or_else(|| {
                MjcfError::UnknownReference {
                    element: act.name.clone(),
                    kind: "fixed tendon (defined before the actuator)",
                    name: t.to_string(),
                    line: act.line,
                }
            })?,
        };
        let joint = match (tendon.first(), a.str("joint")) {
            (Some(_), Some(_)) => {
                return Err(a.invalid("joint", "an actuator drives a joint or a tendon, not both"))
            }
            (Some(first), None) => first.joint.clone(),
            (None, Some(j)) => j.to_string(),
            (None, None) => return Err(a.invalid("joint", "an actuator needs a joint or a tendon")),
        };
        let Some((kind, range)) = scene
            .scalar_joints()
            .find(|(_, j)| j.name() == joint)
            .map(|(_, j)| (j.kind(), j.range()))
        else {
            return Err(MjcfError::UnknownReference {
                element: act.name.clone(),
                kind: "hinge or slide joint",
                name: joint,
                line: act.line,
            });
        };
        if tendon.is_empty()
            && scene
                .actuators
                .iter()
                .any(|x| x.tendon.is_empty() && x.joint == joint)
        {
            return Err(a.invalid("joint", "a second actuator on this joint"));
        }
        let gear = match a.list("gear", 1, 6)? {
            None => 1.0,
            Some(g) if g[0] > 0.0 && g[1..].iter().all(|v| *v == 0.0) => g[0],
            Some(_) => return Err(a.invalid("gear", "only a positive scalar gear is supported")),
        };
        let ctrl_range = a.array::<2>("ctrlrange")?;
        let ctrl_limited = a
            .tristate("ctrllimited")?
            .unwrap_or(ctx.compiler.autolimits && ctrl_range.is_some());
        let ctrl_range = match (ctrl_limited, ctrl_range) {
            (true, Some([lo, hi])) if lo <= hi => Some([lo, hi]),
            (true, Some(_)) => return Err(a.invalid("ctrlrange", "needs lower <= upper")),
            (true, None) => return Err(a.invalid("ctrllimited", "needs a ctrlrange")),
            (false, _) => None,
        };
        let force_range = a.array::<2>("forcerange")?;
        let force_limited = a
            .tristate("forcelimited")?
            .unwrap_or(ctx.compiler.autolimits && force_range.is_some());
        let force_limit = match (force_limited, force_range) {
            (true, Some([lo, hi])) if lo < 0.0 && hi > 0.0 && lo == -hi => Some(hi * gear),
            (true, Some(_)) => {
                return Err(a.invalid("forcerange", "only a symmetric range -f..f is supported"))
            }
            (true, None) => return Err(a.invalid("forcelimited", "needs a forcerange")),
            (false, _) => None,
        };
        // A joint's `actuatorfrcrange` bounds the actuators on that joint, not a tendon's.
        let joint_limit = if tendon.is_empty() {
            ctx.joint_force_limits.borrow().get(&joint).copied()
        } else {
            None
        };
        // A tendon servo's targets are tendon lengths: its ctrlrange, else the tendon's range.
        let range = if tendon.is_empty() {
            range
        } else {
            let tendon_name = a.str("tendon").unwrap_or_default();
            let limit = scene.tendon_limits.iter().find(|l| l.name == tendon_name);
            match (ctrl_range, limit) {
                (Some(_), _) => None,
                (None, Some(l)) => Some(l.range),
                (None, None) => {
                    return Err(a.invalid(
                        "tendon",
                        "a servo on a tendon needs a ctrlrange (or a tendon range)",
                    ))
                }
            }
        };
        let unit = match kind {
            JointKind::Revolute => std::f64::consts::TAU,
            JointKind::Prismatic => 1.0,
        };
        let (kp, kd, force, targets) = if motor {
            let from_ctrl = ctrl_range.map(|[lo, hi]| gear * lo.abs().max(hi.abs()));
            let force = force_limit.or(from_ctrl).or(joint_limit);
            log::warn!(
                "<motor> `{name}` (line {}) drives `{joint}` with torque; scene actuators are \
                 position servos: imported as one with derived gains",
                act.line
            );
            (0.0, 0.0, force, range.unwrap_or([-unit, unit]))
        } else {
            let kp = a.float("kp")?.unwrap_or(1.0);
            let kv = a.non_negative("kv", 0.0)?;
            if kp <= 0.0 {
                return Err(a.invalid("kp", "must be > 0"));
            }
            for key in ["dampratio", "timeconst", "inheritrange"] {
                if a.float(key)?.is_some_and(|v| v != 0.0) {
                    return Err(a.invalid(key, "not supported; give kv and ctrlrange"));
                }
            }
            let targets = ctrl_range
                .map(|r| r.map(|v| v / gear))
                .or(range)
                .unwrap_or([-unit, unit]);
            (
                kp * gear * gear,
                kv * gear * gear,
                force_limit.or(joint_limit),
                targets,
            )
        };
        a.finish(
            &[
                IGNORED_EVERYWHERE,
                &["actlimited", "actrange", "actearly", "lengthrange"],
            ]
            .concat(),
        )?;
        if motor {
            motors.push(scene.actuators.len());
        }
        scene.actuators.push(Actuator {
            name,
            joint,
            kp_nm_per_rad: kp,
            kd_nm_s_per_rad: kd,
            force_limit_nm: force.unwrap_or(ctx.options.unlimited_force),
            target_range_rad: targets,
            tendon,
        });
    }
    Ok(motors)
}

/// Gives the servos that were motors the URDF importer's derived gains (see
/// [`crate::urdf::gains`]): `kp = min(I_max·ω², I_min·ω_cap²)`, `kd = 2ζ·√(kp·I_max)`.
pub(super) fn derive_motor_gains(
    scene: &mut Scene,
    motors: &[usize],
    options: &MjcfImportOptions,
) -> Result<(), MjcfError> {
    if motors.is_empty() {
        return Ok(());
    }
    for (what, v) in [
        ("servo_bandwidth_rad_s", options.servo_bandwidth_rad_s),
        ("max_servo_omega_dt", options.max_servo_omega_dt),
        ("servo_damping_ratio", options.servo_damping_ratio),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(MjcfError::InvalidOption { what, value: v });
        }
    }
    let inertias = joint_inertia_ranges(scene);
    let names: Vec<String> = scene
        .scalar_joints()
        .map(|(_, j)| j.name().to_string())
        .collect();
    let omega_cap = options.max_servo_omega_dt / scene.options.timestep_s;
    let omega = options.servo_bandwidth_rad_s.min(omega_cap);
    for &m in motors {
        let a = &mut scene.actuators[m];
        let [lightest, heaviest] = names
            .iter()
            .position(|n| *n == a.joint)
            .map_or([0.0, 0.0], |j| inertias[j]);
        a.kp_nm_per_rad = (heaviest * omega * omega).min(lightest * omega_cap * omega_cap);
        a.kd_nm_s_per_rad = 2.0 * options.servo_damping_ratio * (a.kp_nm_per_rad * heaviest).sqrt();
    }
    Ok(())
}
