//! Translating the scene's AND collision-filter rule into MuJoCo's OR rule.
//!
//! Ours: geoms `a`, `b` collide when `(a.group & b.mask) != 0 && (b.group & a.mask) != 0`.
//! MuJoCo (with `contype = group`, `conaffinity = mask`) collides them when
//! `(a.contype & b.conaffinity) != 0 || (b.contype & a.conaffinity) != 0`, a superset of ours.
//! Where the two differ we emit, per body pair, either `<exclude>` (no geom pair of the two
//! bodies may collide) or `<exclude>` plus explicit `<pair>`s for the geom pairs that must
//! collide (explicit pairs are not subject to exclusions or bit masks). A body pair of
//! [`Scene::collision_excludes`] gets an `<exclude>` and no pairs.
//!
//! Geoms of bodies welded together (fixed joints, transitively; static geoms and bodies welded
//! to the world form one group) never collide in MuJoCo. They cannot move relative to each
//! other, so no engine would produce a force between them either: such pairs are skipped.

use inhand_core::scene::{Geom, Scene};

/// A body of the MuJoCo model: `None` is the world body.
pub type MjBody = Option<usize>;

/// Collision-filter fix-ups for one scene.
#[derive(Debug, Default, PartialEq)]
pub struct FilterFixups {
    /// Body pairs excluded from MuJoCo's automatic contact generation.
    pub excludes: Vec<(MjBody, MjBody)>,
    /// Explicit geom pairs (global geom indices) that must still collide, with their friction.
    pub pairs: Vec<(usize, usize, f64)>,
}

/// Whether two geoms collide under the scene's rule.
pub fn scene_rule(a: &Geom, b: &Geom) -> bool {
    (a.collision_group & b.collision_mask) != 0 && (b.collision_group & a.collision_mask) != 0
}

/// Whether MuJoCo's automatic mechanism would collide them (contype = group, conaffinity = mask).
pub fn mujoco_rule(a: &Geom, b: &Geom) -> bool {
    (a.collision_group & b.collision_mask) != 0 || (b.collision_group & a.collision_mask) != 0
}

/// The rigid group of each body: [`Scene::weld_roots`].
pub fn weld_groups(scene: &Scene) -> Vec<MjBody> {
    scene.weld_roots()
}

/// Computes the exclusions and explicit pairs that make MuJoCo follow the scene's rule.
pub fn filter_fixups(scene: &Scene) -> FilterFixups {
    // Geoms in global order (bodies' geoms in body order, then static), with their owner.
    let mut geoms: Vec<(&Geom, MjBody)> = Vec::new();
    for (i, body) in scene.bodies.iter().enumerate() {
        geoms.extend(body.geoms.iter().map(|g| (g, Some(i))));
    }
    geoms.extend(scene.static_geoms.iter().map(|g| (g, None)));
    let weld = weld_groups(scene);
    let group_of = |b: MjBody| b.and_then(|i| weld[i]);
    let filter = scene.body_filter();

    // Owners in MuJoCo order: world first, then bodies.
    let owners: Vec<MjBody> = std::iter::once(None)
        .chain((0..scene.bodies.len()).map(Some))
        .collect();
    let mut fixups = FilterFixups::default();
    for (ia, &body_a) in owners.iter().enumerate() {
        for &body_b in &owners[ia + 1..] {
            if group_of(body_a) == group_of(body_b) {
                continue;
            }
            // An excluded pair: one `<exclude>` where any geom pair would collide.
            let excluded = !filter.may_collide(body_a, body_b);
            let mut wanted = Vec::new();
            let mut spurious = false;
            for (ga, (geom_a, owner_a)) in geoms.iter().enumerate() {
                if *owner_a != body_a {
                    continue;
                }
                for (gb, (geom_b, owner_b)) in geoms.iter().enumerate() {
                    if *owner_b != body_b {
                        continue;
                    }
                    let ours = !excluded && scene_rule(geom_a, geom_b);
                    if ours {
                        wanted.push((ga.min(gb), ga.max(gb), geom_a.friction.max(geom_b.friction)));
                    } else if mujoco_rule(geom_a, geom_b) {
                        spurious = true;
                    }
                }
            }
            if spurious {
                fixups.excludes.push((body_a, body_b));
                fixups.pairs.extend(wanted);
            }
        }
    }
    fixups
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use inhand_core::math::Pose;
    use inhand_core::scene::{Body, FreeJoint, Inertial, Joint, Shape};

    fn ball(name: &str, group: u32, mask: u32) -> Geom {
        let mut g = Geom::new(name, Shape::Sphere { radius_m: 0.1 }, Pose::IDENTITY, 0.5);
        g.collision_group = group;
        g.collision_mask = mask;
        g
    }

    fn free_body(name: &str, geoms: Vec<Geom>) -> Body {
        Body {
            name: name.into(),
            parent: None,
            pose_in_parent: Pose::from_position(DVec3::Z),
            joint: Joint::Free(FreeJoint {
                name: format!("{name}_free"),
                damping: 0.0,
            }),
            geoms,
            inertial: Inertial {
                mass_kg: 1.0,
                com_m: DVec3::ZERO,
                principal_inertia_kg_m2: DVec3::splat(0.01),
                principal_axes: glam::DQuat::IDENTITY,
            },
            sites: Vec::new(),
        }
    }

    #[test]
    fn or_rule_is_a_superset_and_fixups_restore_and_rule() {
        let mut scene = Scene::new("filters");
        // a0 wants b0 only one way (group 1 vs mask 2): MuJoCo would collide, we must not.
        // a1/b1 collide both ways: must still collide after the body pair is excluded.
        scene.add_body(free_body("a", vec![ball("a0", 1, 1), ball("a1", 4, 4)]));
        scene.add_body(free_body("b", vec![ball("b0", 2, 1), ball("b1", 4, 4)]));
        // c only touches itself-type geoms: nothing to fix with a or b.
        scene.add_body(free_body("c", vec![ball("c0", 8, 8)]));
        let fix = filter_fixups(&scene);
        assert_eq!(fix.excludes, vec![(Some(0), Some(1))]);
        assert_eq!(fix.pairs, vec![(1, 3, 0.5)]);
        assert!(mujoco_rule(
            &scene.bodies[0].geoms[0],
            &scene.bodies[1].geoms[0]
        ));
        assert!(!scene_rule(
            &scene.bodies[0].geoms[0],
            &scene.bodies[1].geoms[0]
        ));
    }

    #[test]
    fn welded_bodies_share_a_group() {
        let mut scene = Scene::new("weld");
        let mut base = free_body("base", vec![]);
        base.joint = Joint::Fixed;
        scene.add_body(base);
        let mut child = free_body("child", vec![]);
        child.parent = Some(0);
        child.joint = Joint::Fixed;
        scene.add_body(child);
        scene.add_body(free_body("loose", vec![]));
        assert_eq!(weld_groups(&scene), vec![None, None, Some(2)]);
    }
}
