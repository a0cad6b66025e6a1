//! `<equality>`: `joint`, `connect` and `weld` constraints as [`Equality`] (MuJoCo enforces
//! them; a backend without a counterpart refuses the scene by name). MuJoCo's solver tuning
//! (`solref`, `solimp`) is skipped; an initially inactive constraint (`active="false"`) is
//! skipped with a warning; `site`-based forms, a weld's `relpose` and `torquescale` are errors.

use inhand_core::scene::{Equality, Scene};

use super::defaults::{Defaults, MAIN};
use super::xml::{Attrs, Element};
use super::{Ctx, MjcfError};

/// Attributes of every equality element that tune MuJoCo's solver only.
const SOLVER_TUNING: &[&str] = &["solref", "solimp", "class"];

/// Reads one `<equality>` section into `scene.equalities`.
pub(super) fn read_equalities(ctx: &Ctx, el: &Element, scene: &mut Scene) -> Result<(), MjcfError> {
    for child in &el.children {
        let class = Defaults::class_of(child, MAIN);
        let a = Attrs::new(child, ctx.defaults.get(class, "equality", child)?);
        let name = a.str("name").map_or_else(
            || format!("equality{}", scene.equalities.len()),
            str::to_string,
        );
        let required = |key: &str| -> Result<String, MjcfError> {
            a.str(key)
                .map(str::to_string)
                .ok_or_else(|| a.invalid(key, "required"))
        };
        let equality = match child.name.as_str() {
            "joint" => {
                let polycoef = match a.list("polycoef", 1, 5)? {
                    None => [0.0, 1.0, 0.0, 0.0, 0.0],
                    Some(v) => {
                        let mut c = [0.0; 5];
                        c[..v.len()].copy_from_slice(&v);
                        c
                    }
                };
                Equality::Joint {
                    name,
                    joint1: required("joint1")?,
                    joint2: a.str("joint2").map(str::to_string),
                    polycoef,
                }
            }
            "connect" => {
                refuse_sites(&a)?;
                let body1 = required("body1")?;
                let anchor = glam::DVec3::from_array(
                    a.array::<3>("anchor")?
                        .ok_or_else(|| a.invalid("anchor", "required"))?,
                );
                // The anchor is in body1's MJCF frame; the scene's frame sits at its hinge.
                let shift = ctx.body_frame_shift_m.borrow().get(&body1).copied();
                Equality::Connect {
                    name,
                    anchor_m: anchor - shift.unwrap_or_default(),
                    body1,
                    body2: a.str("body2").map(str::to_string),
                }
            }
            "weld" => {
                refuse_sites(&a)?;
                if a.str("relpose").is_some() {
                    return Err(a.invalid(
                        "relpose",
                        "only welds at the rest pose are supported (leave relpose out)",
                    ));
                }
                if a.float("torquescale")?.is_some_and(|t| t != 1.0) {
                    return Err(a.invalid("torquescale", "only torquescale 1 is supported"));
                }
                let body2 = a.str("body2").map(str::to_string);
                let anchor = glam::DVec3::from_array(a.array::<3>("anchor")?.unwrap_or_default());
                // The anchor is in body2's MJCF frame (the world's without one).
                let shift = body2
                    .as_ref()
                    .and_then(|b| ctx.body_frame_shift_m.borrow().get(b).copied());
                Equality::Weld {
                    name,
                    body1: required("body1")?,
                    body2,
                    anchor_m: anchor - shift.unwrap_or_default(),
                }
            }
            other => {
                return Err(MjcfError::UnsupportedElement {
                    element: other.to_string(),
                    line: child.line,
                    hint: ": <equality> holds joint, connect and weld".into(),
                })
            }
        };
        let active = a.tristate("active")?.unwrap_or(true);
        a.finish(SOLVER_TUNING)?;
        if !active {
            log::warn!(
                "<{}> `{}` at line {} skipped: it starts inactive (active=\"false\")",
                child.name,
                equality.name(),
                child.line
            );
            continue;
        }
        scene.equalities.push(equality);
    }
    Ok(())
}

fn refuse_sites(a: &Attrs) -> Result<(), MjcfError> {
    for key in ["site1", "site2"] {
        if a.str(key).is_some() {
            return Err(a.invalid(key, "site-based equalities are not supported (name bodies)"));
        }
    }
    Ok(())
}
