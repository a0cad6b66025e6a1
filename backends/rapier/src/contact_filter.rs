//! The scene's body-pair rule ([`Scene::body_filter`]: welded bodies and
//! [`Scene::collision_excludes`] never collide) as a Rapier contact-pair hook.
//!
//! Rapier itself skips contacts between fixed bodies, and between two links joined directly
//! by a multibody joint with contacts disabled; neither covers an exclude across a fixed
//! joint (a child of a flange and the flange's parent) or two bodies welded to one moving
//! link. The hook is active only on the colliders of bodies that take part in such a pair,
//! and for any pair it allows it answers what Rapier's own path would
//! (`SolverFlags::default()`), so a scene without excludes steps exactly as without the hook.

use std::collections::HashMap;

use inhand_core::scene::{BodyFilter, BodyId, Scene};
use rapier3d::prelude::*;

/// The body-pair rule of one scene, keyed by the Rapier handles of its bodies.
pub struct ContactFilter {
    body_of: HashMap<RigidBodyHandle, BodyId>,
    filter: BodyFilter,
}

impl ContactFilter {
    /// The rule of `scene`, with `handles[i]` the rigid body of scene body `i`.
    pub fn new(scene: &Scene, handles: &[RigidBodyHandle]) -> Self {
        Self {
            body_of: handles.iter().enumerate().map(|(i, &h)| (h, i)).collect(),
            filter: scene.body_filter(),
        }
    }

    /// The scene bodies whose colliders need the hook: those named by an exclude, and those
    /// that share a moving rigid group with another body.
    pub fn hooked_bodies(scene: &Scene) -> Vec<bool> {
        let weld = scene.weld_roots();
        let mut hooked = vec![false; scene.bodies.len()];
        for &[a, b] in &scene.collision_excludes {
            hooked[a] = true;
            hooked[b] = true;
        }
        for (i, root) in weld.iter().enumerate() {
            if let Some(root) = root {
                if weld.iter().filter(|w| **w == Some(*root)).count() > 1 {
                    hooked[i] = true;
                }
            }
        }
        hooked
    }

    fn body(&self, handle: Option<RigidBodyHandle>) -> Option<BodyId> {
        handle.and_then(|h| self.body_of.get(&h).copied())
    }
}

impl PhysicsHooks for ContactFilter {
    fn filter_contact_pair(&self, context: &PairFilterContext) -> Option<SolverFlags> {
        let (a, b) = (
            self.body(context.rigid_body1),
            self.body(context.rigid_body2),
        );
        self.filter.may_collide(a, b).then(SolverFlags::default)
    }
}
