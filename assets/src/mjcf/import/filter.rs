//! MuJoCo's parent filter in scene collision bits.
//!
//! MuJoCo never collides a body with its parent (`<flag filterparent="enable">`, its default)
//! unless the parent is the world; bodies welded together count as one (their "weld"). The
//! scene has no such rule, only bits: when every geom keeps MJCF's default bits
//! (`contype = conaffinity = 1`), each moving weld gets a bit of its own (bit 0 stays with the
//! world and the bodies welded to it) and a mask with every bit but its parent weld's and its
//! child welds', which is exactly MuJoCo's rule. With custom bits, or more than 31 moving
//! welds, the bits are kept as written and a warning says parent–child pairs may collide.

use inhand_core::scene::Scene;

use super::xml::{Attrs, Element};
use super::MjcfError;
use crate::mjcf::collision::{weld_groups, MjBody};

/// The body pairs of `<contact><exclude>` (`None` is the world); `<pair>`s are skipped with a
/// warning, anything else is an error.
pub(super) fn read_excludes(
    sections: &[&Element],
    scene: &Scene,
) -> Result<Vec<(MjBody, MjBody)>, MjcfError> {
    let body = |attrs: &Attrs, key: &str| -> Result<MjBody, MjcfError> {
        let name = attrs
            .str(key)
            .ok_or_else(|| attrs.invalid(key, "required"))?;
        if name == "world" {
            return Ok(None);
        }
        scene
            .bodies
            .iter()
            .position(|b| b.name == name)
            .map(Some)
            .ok_or_else(|| MjcfError::UnknownReference {
                element: attrs.element.clone(),
                kind: "body",
                name: name.to_string(),
                line: attrs.line,
            })
    };
    let mut excludes = Vec::new();
    for section in sections {
        for el in &section.children {
            match el.name.as_str() {
                "exclude" => {
                    let attrs = Attrs::new(el, None);
                    excludes.push((body(&attrs, "body1")?, body(&attrs, "body2")?));
                    attrs.finish(&["name"])?;
                }
                "pair" => log::warn!(
                    "<contact><pair> at line {} skipped: explicit contact pairs are not part of \
                     a scene (the geoms' bits decide which geoms collide)",
                    el.line
                ),
                other => {
                    return Err(MjcfError::UnsupportedElement {
                        element: other.to_string(),
                        line: el.line,
                        hint: ": <contact> holds <exclude> and <pair>".into(),
                    })
                }
            }
        }
    }
    Ok(excludes)
}

/// Rewrites the collision bits of a scene read from MJCF with the parent filter on, and the
/// `<exclude>`d body pairs on top.
pub fn rebuild_parent_filter(scene: &mut Scene, excludes: &[(MjBody, MjBody)]) {
    let all_default = scene
        .bodies
        .iter()
        .flat_map(|b| b.geoms.iter())
        .chain(scene.static_geoms.iter())
        .all(|g| g.collision_group == 1 && g.collision_mask == 1);
    let weld = weld_groups(scene);
    // Moving welds in body order; a weld is named by its root body.
    let mut welds: Vec<usize> = weld.iter().flatten().copied().collect();
    welds.sort_unstable();
    welds.dedup();
    if !all_default || welds.len() > 31 {
        if !welds.is_empty() {
            log::warn!(
                "MJCF parent filter not rebuilt ({}): parent and child geoms collide where \
                 their contype/conaffinity bits say so",
                if all_default {
                    "more than 31 moving bodies"
                } else {
                    "custom contype/conaffinity bits"
                }
            );
        }
        return;
    }
    let bit = |w: Option<usize>| match w {
        None => 1u32,
        Some(root) => 2u32 << welds.iter().position(|&x| x == root).unwrap_or(0),
    };
    let parent_weld = |root: usize| scene.bodies[root].parent.and_then(|p| weld[p]);
    let mut masks: Vec<u32> = (0..scene.bodies.len())
        .map(|b| match weld[b] {
            None => u32::MAX,
            Some(w) => {
                let mut mask = u32::MAX;
                if let Some(pw) = parent_weld(w) {
                    mask &= !bit(Some(pw));
                }
                for &c in &welds {
                    if parent_weld(c) == Some(w) {
                        mask &= !bit(Some(c));
                    }
                }
                mask
            }
        })
        .collect();
    let weld_of = |b: MjBody| b.and_then(|b| weld[b]);
    for &(a, b) in excludes {
        let (wa, wb) = (weld_of(a), weld_of(b));
        let shared = |w: Option<usize>, body: MjBody| {
            (0..scene.bodies.len()).any(|o| Some(o) != body && weld[o] == w)
        };
        if wa == wb {
            continue; // one rigid group: never in contact anyway
        }
        if wa.is_none() || wb.is_none() || shared(wa, a) || shared(wb, b) {
            log::warn!(
                "<exclude> of `{}` and `{}` also excludes the bodies welded to them (one \
                 collision bit per rigid group)",
                a.map_or("world", |i| scene.bodies[i].name.as_str()),
                b.map_or("world", |i| scene.bodies[i].name.as_str())
            );
        }
        for (body, other) in (0..scene.bodies.len()).map(|o| (o, weld[o])) {
            if other == wa && wa.is_some() {
                masks[body] &= !bit(wb);
            }
            if other == wb && wb.is_some() {
                masks[body] &= !bit(wa);
            }
        }
    }
    let groups: Vec<u32> = (0..scene.bodies.len()).map(|b| bit(weld[b])).collect();
    for (b, body) in scene.bodies.iter_mut().enumerate() {
        for g in &mut body.geoms {
            g.collision_group = groups[b];
            g.collision_mask = masks[b];
        }
    }
    for g in &mut scene.static_geoms {
        g.collision_group = 1;
        g.collision_mask = u32::MAX;
    }
}
