//! MuJoCo's parent filter and `<contact><exclude>` as scene body-pair excludes.
//!
//! MuJoCo never collides a body with its parent (`<flag filterparent="enable">`, its default)
//! unless the parent is the world; bodies welded together count as one (their "weld"). The
//! scene says the same with [`Scene::collision_excludes`], which every backend honours, so
//! the geoms keep the bits the file gives them, for any number of bodies.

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

/// MuJoCo's parent filter and the `<exclude>`d body pairs as [`Scene::collision_excludes`]
/// (the geoms' bits stay as written): with `filterparent` on, every parent–child pair of rigid
/// groups but the world's ([`Scene::exclude_parent_child_contacts`]); every `<exclude>` either
/// way. An `<exclude>` naming the world excludes the bodies welded to it; the static geoms,
/// which belong to no body, keep colliding (a warning says so).
pub fn apply_contact_filters(
    scene: &mut Scene,
    filter_parent: bool,
    excludes: &[(MjBody, MjBody)],
) {
    if filter_parent {
        scene.exclude_parent_child_contacts(false);
    }
    let weld = weld_groups(scene);
    // A side of an exclude: the body, or every body welded to the world.
    let side = |b: MjBody| -> Vec<usize> {
        match b {
            Some(i) => vec![i],
            None => (0..weld.len()).filter(|&i| weld[i].is_none()).collect(),
        }
    };
    for &(a, b) in excludes {
        if (a.is_none() || b.is_none()) && !scene.static_geoms.is_empty() {
            log::warn!(
                "<exclude> with the world: the bodies welded to the world are excluded, its \
                 static geoms still collide"
            );
        }
        for x in side(a) {
            for y in side(b) {
                if x != y {
                    scene.add_collision_exclude(x, y);
                }
            }
        }
    }
}
