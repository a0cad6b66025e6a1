//! Which bodies may collide: the one collision-filtering rule every backend follows.
//!
//! Two geoms collide when all of these hold:
//! 1. their bits agree: `(a.group & b.mask) != 0 && (b.group & a.mask) != 0`;
//! 2. their bodies are not welded together: bodies joined by fixed joints (transitively) form
//!    one rigid group, and static geoms share the group of the bodies welded to the world;
//!    no force can arise inside a rigid group, so no engine computes one;
//! 3. their bodies are not a pair of [`Scene::collision_excludes`].
//!
//! Importers put a parent filter into rule 3 ([`Scene::exclude_parent_child_contacts`]): a
//! body never collides with its parent, where bodies welded together count as one. MJCF
//! follows MuJoCo's `filterparent` (on by default), where the bodies welded to the world are
//! nobody's parent; URDF follows the convention of URDF simulators, where every pair of
//! adjacent links is kept apart (their collision meshes usually overlap at the joint).

use super::*;

impl Scene {
    /// The rigid group of each body: the nearest ancestor-or-self reached through a non-fixed
    /// joint, `None` for bodies welded to the world.
    pub fn weld_roots(&self) -> Vec<Option<BodyId>> {
        let mut weld: Vec<Option<BodyId>> = Vec::with_capacity(self.bodies.len());
        for (i, body) in self.bodies.iter().enumerate() {
            let root = match body.joint {
                Joint::Fixed => body.parent.and_then(|p| weld[p]),
                _ => Some(i),
            };
            weld.push(root);
        }
        weld
    }

    /// Whether geoms of these two bodies (`None`: the static geoms) may collide at all, by
    /// rules 2 and 3 of the module's rule; their bits decide the rest. For many queries build
    /// [`Scene::body_filter`] once.
    pub fn bodies_may_collide(&self, a: Option<BodyId>, b: Option<BodyId>) -> bool {
        self.body_filter().may_collide(a, b)
    }

    /// Rules 2 and 3 of the module's rule, precomputed for this scene.
    pub fn body_filter(&self) -> BodyFilter {
        BodyFilter {
            weld: self.weld_roots(),
            excluded: self
                .collision_excludes
                .iter()
                .map(|&[a, b]| [a.min(b), a.max(b)])
                .collect(),
        }
    }

    /// The body pairs a parent filter keeps apart: every pair of bodies whose rigid groups are
    /// parent and child (a group's parent is the group of its root's parent body), in body
    /// order, each pair `[lower, higher]`.
    ///
    /// The group of the bodies welded to the world is nobody's parent in MuJoCo's
    /// `filterparent` (`world_welded_parents = false`); in the URDF convention
    /// (`world_welded_parents = true`) a base link welded to the world is its child link's
    /// parent like any other. A body jointed to the world directly (no parent body), free or
    /// not, has no parent either way.
    pub fn parent_child_pairs(&self, world_welded_parents: bool) -> Vec<[BodyId; 2]> {
        // A group: `None` for the bodies welded to the world, else its root.
        let weld = self.weld_roots();
        // The parent group of a moving group's root, if it has one.
        let parent_group = |root: BodyId| -> Option<Option<BodyId>> {
            let p = self.bodies[root].parent?;
            (weld[p].is_some() || world_welded_parents).then_some(weld[p])
        };
        let mut pairs = Vec::new();
        for (b, &wb) in weld.iter().enumerate() {
            for (a, &wa) in weld.iter().enumerate().take(b) {
                let parent_of = |w: Option<BodyId>| w.and_then(parent_group);
                if wa != wb && (parent_of(wb) == Some(wa) || parent_of(wa) == Some(wb)) {
                    pairs.push([a, b]);
                }
            }
        }
        pairs
    }

    /// Adds [`Scene::parent_child_pairs`] to [`Scene::collision_excludes`] (those not in it
    /// yet).
    pub fn exclude_parent_child_contacts(&mut self, world_welded_parents: bool) {
        for pair in self.parent_child_pairs(world_welded_parents) {
            self.add_collision_exclude(pair[0], pair[1]);
        }
    }

    /// Adds one body pair to [`Scene::collision_excludes`] unless it is there already, in
    /// either order.
    pub fn add_collision_exclude(&mut self, a: BodyId, b: BodyId) {
        let pair = [a.min(b), a.max(b)];
        if !self
            .collision_excludes
            .iter()
            .any(|&[x, y]| [x.min(y), x.max(y)] == pair)
        {
            self.collision_excludes.push(pair);
        }
    }
}

/// Which body pairs may collide (rules 2 and 3 of the module's rule), from
/// [`Scene::body_filter`].
#[derive(Clone, Debug)]
pub struct BodyFilter {
    weld: Vec<Option<BodyId>>,
    excluded: std::collections::HashSet<[BodyId; 2]>,
}

impl BodyFilter {
    /// Whether geoms of bodies `a` and `b` (`None`: the static geoms) may collide.
    pub fn may_collide(&self, a: Option<BodyId>, b: Option<BodyId>) -> bool {
        let root = |x: Option<BodyId>| x.and_then(|i| self.weld[i]);
        if root(a) == root(b) {
            return false;
        }
        match (a, b) {
            (Some(a), Some(b)) => !self.excluded.contains(&[a.min(b), a.max(b)]),
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Pose;

    fn body(name: &str, parent: Option<BodyId>, joint: Joint) -> Body {
        Body {
            name: name.into(),
            parent,
            pose_in_parent: Pose::IDENTITY,
            joint,
            geoms: Vec::new(),
            inertial: Inertial {
                mass_kg: 1.0,
                com_m: DVec3::ZERO,
                principal_inertia_kg_m2: DVec3::ONE,
                principal_axes: glam::DQuat::IDENTITY,
            },
            sites: Vec::new(),
        }
    }

    fn hinge(name: &str) -> Joint {
        Joint::Revolute(RevoluteJoint {
            name: name.into(),
            axis: DVec3::Z,
            range_rad: None,
            damping_nm_s_per_rad: 0.0,
            armature_kg_m2: 0.0,
            friction_loss_nm: 0.0,
        })
    }

    /// base (welded to the world) ← a ← flange (fixed) ← b ← c; d on a hinge from the world.
    fn chain() -> Scene {
        let mut scene = Scene::new("chain");
        scene.add_body(body("base", None, Joint::Fixed));
        scene.add_body(body("a", Some(0), hinge("ja")));
        scene.add_body(body("flange", Some(1), Joint::Fixed));
        scene.add_body(body("b", Some(2), hinge("jb")));
        scene.add_body(body("c", Some(3), hinge("jc")));
        scene.add_body(body("d", None, hinge("jd")));
        scene
    }

    #[test]
    fn the_parent_filter_works_on_rigid_groups_and_spares_the_world() {
        let scene = chain();
        assert_eq!(
            scene.weld_roots(),
            [None, Some(1), Some(1), Some(3), Some(4), Some(5)]
        );
        // a–b and flange–b (one group is b's parent), b–c; base–a only in the URDF
        // convention; d (jointed to the world itself) has no parent.
        assert_eq!(scene.parent_child_pairs(false), [[1, 3], [2, 3], [3, 4]]);
        assert_eq!(
            scene.parent_child_pairs(true),
            [[0, 1], [0, 2], [1, 3], [2, 3], [3, 4]]
        );
    }

    #[test]
    fn excludes_and_welds_keep_bodies_apart_in_either_order() {
        let mut scene = chain();
        assert!(!scene.bodies_may_collide(Some(1), Some(2)), "welded");
        assert!(
            !scene.bodies_may_collide(Some(0), None),
            "welded to the world"
        );
        assert!(scene.bodies_may_collide(Some(1), None));
        assert!(scene.bodies_may_collide(Some(3), Some(1)));
        scene.exclude_parent_child_contacts(false);
        scene.exclude_parent_child_contacts(false);
        assert_eq!(scene.collision_excludes.len(), 3, "no duplicates");
        assert!(!scene.bodies_may_collide(Some(3), Some(1)));
        assert!(!scene.bodies_may_collide(Some(4), Some(3)));
        assert!(scene.bodies_may_collide(Some(4), Some(1)), "grandparent");
        scene.add_collision_exclude(4, 1);
        assert!(!scene.bodies_may_collide(Some(1), Some(4)));
    }
}
