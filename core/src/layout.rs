//! Names and indices derived from a [`Scene`]: the canonical order of joints, actuators,
//! bodies, geoms and sites that every backend and every task uses.

use std::collections::HashMap;

use crate::error::SimError;
use crate::scene::{BodyId, JointKind, Scene};

/// Index tables of a scene. Built once by [`ModelLayout::new`]; identical for every backend.
#[derive(Clone, Debug)]
pub struct ModelLayout {
    /// Names of the joints of joint space (revolute and prismatic, see
    /// [`Scene::scalar_joints`]) in canonical (body) order; joint-space vectors use this order.
    pub joint_names: Vec<String>,
    /// Kind of each joint, which fixes its unit: rad for revolute joints, m for prismatic ones.
    /// Every joint-space value named `…_rad` (positions, ranges, targets) is in metres for a
    /// prismatic joint, and `…_rad_s` in m/s.
    pub joint_kinds: Vec<JointKind>,
    /// Body id that each joint moves.
    pub joint_bodies: Vec<BodyId>,
    /// Joint limits, rad or m by `joint_kinds` (`[-inf, inf]` when unlimited).
    pub joint_ranges_rad: Vec<[f64; 2]>,
    /// Actuator names in scene order; actuator-target vectors use this order.
    pub actuator_names: Vec<String>,
    /// Index into `joint_names` of each actuator's joint (a tendon actuator's first term's).
    pub actuator_joints: Vec<usize>,
    /// Per actuator, the `(joint index, coef)` terms of the fixed tendon it drives; empty for
    /// a joint servo (see [`crate::scene::Actuator::tendon`]).
    pub actuator_tendons: Vec<Vec<(usize, f64)>>,
    /// Allowed targets per actuator, in its joint's unit (rad or m; a tendon's length unit).
    pub actuator_target_ranges_rad: Vec<[f64; 2]>,
    /// Body names in scene order, indexed by [`BodyId`].
    pub body_names: Vec<String>,
    /// Bodies with a free joint, in body order; `SimState::free_bodies` uses this order.
    pub free_bodies: Vec<BodyId>,
    /// Names of the ball joints in body order; `SimState::ball_joints` uses this order.
    pub ball_joint_names: Vec<String>,
    /// Body each ball joint turns, same order.
    pub ball_joint_bodies: Vec<BodyId>,
    /// Global geom order: every body's geoms in body order, then the static geoms.
    pub geom_names: Vec<String>,
    /// Owning body of each geom (`None` for static geoms).
    pub geom_bodies: Vec<Option<BodyId>>,
    /// Site names: every body's sites in body order.
    pub site_names: Vec<String>,
    /// Owning body of each site.
    pub site_bodies: Vec<BodyId>,
    /// Joint couplings (tendons) in scene order.
    pub coupling_names: Vec<String>,
    index: HashMap<(&'static str, String), usize>,
}

impl ModelLayout {
    /// Builds the index tables of `scene` (assumed validated).
    pub fn new(scene: &Scene) -> Self {
        let mut layout = ModelLayout {
            joint_names: Vec::new(),
            joint_kinds: Vec::new(),
            joint_bodies: Vec::new(),
            joint_ranges_rad: Vec::new(),
            actuator_names: Vec::new(),
            actuator_joints: Vec::new(),
            actuator_tendons: Vec::new(),
            actuator_target_ranges_rad: Vec::new(),
            body_names: scene.bodies.iter().map(|b| b.name.clone()).collect(),
            free_bodies: scene.free_bodies().collect(),
            ball_joint_names: scene.ball_joints().map(|(_, j)| j.name.clone()).collect(),
            ball_joint_bodies: scene.ball_joints().map(|(b, _)| b).collect(),
            geom_names: Vec::new(),
            geom_bodies: Vec::new(),
            site_names: Vec::new(),
            site_bodies: Vec::new(),
            coupling_names: scene.couplings.iter().map(|c| c.name.clone()).collect(),
            index: HashMap::new(),
        };
        for (body, joint) in scene.scalar_joints() {
            layout.joint_names.push(joint.name().to_string());
            layout.joint_kinds.push(joint.kind());
            layout.joint_bodies.push(body);
            layout
                .joint_ranges_rad
                .push(joint.range().unwrap_or([f64::NEG_INFINITY, f64::INFINITY]));
        }
        for (i, body) in scene.bodies.iter().enumerate() {
            for geom in &body.geoms {
                layout.geom_names.push(geom.name.clone());
                layout.geom_bodies.push(Some(i));
            }
            for site in &body.sites {
                layout.site_names.push(site.name.clone());
                layout.site_bodies.push(i);
            }
        }
        for geom in &scene.static_geoms {
            layout.geom_names.push(geom.name.clone());
            layout.geom_bodies.push(None);
        }
        for (i, name) in layout.joint_names.iter().enumerate() {
            layout.index.insert(("joint", name.clone()), i);
        }
        for (i, name) in layout.ball_joint_names.iter().enumerate() {
            layout.index.insert(("ball joint", name.clone()), i);
        }
        for (i, name) in layout.body_names.iter().enumerate() {
            layout.index.insert(("body", name.clone()), i);
        }
        for (i, name) in layout.geom_names.iter().enumerate() {
            layout.index.insert(("geom", name.clone()), i);
        }
        for (i, name) in layout.site_names.iter().enumerate() {
            layout.index.insert(("site", name.clone()), i);
        }
        for act in &scene.actuators {
            let joint = layout.index.get(&("joint", act.joint.clone())).copied();
            // Scene::validate guarantees the joint exists; an unknown one maps past the end.
            layout.actuator_joints.push(joint.unwrap_or(usize::MAX));
            let tendon = act
                .tendon
                .iter()
                .map(|t| {
                    let j = layout.index.get(&("joint", t.joint.clone())).copied();
                    (j.unwrap_or(usize::MAX), t.coef)
                })
                .collect();
            layout.actuator_tendons.push(tendon);
            layout.actuator_target_ranges_rad.push(act.target_range_rad);
            layout
                .index
                .insert(("actuator", act.name.clone()), layout.actuator_names.len());
            layout.actuator_names.push(act.name.clone());
        }
        layout
    }

    fn find(&self, kind: &'static str, name: &str) -> Result<usize, SimError> {
        self.index
            .get(&(kind, name.to_string()))
            .copied()
            .ok_or_else(|| SimError::UnknownName {
                kind,
                name: name.to_string(),
            })
    }

    /// Index of a joint in `joint_names` (joint space).
    pub fn joint(&self, name: &str) -> Result<usize, SimError> {
        self.find("joint", name)
    }
    /// Index of a ball joint in `ball_joint_names` (and `SimState::ball_joints`).
    pub fn ball_joint(&self, name: &str) -> Result<usize, SimError> {
        self.find("ball joint", name)
    }
    /// Index of an actuator in `actuator_names`.
    pub fn actuator(&self, name: &str) -> Result<usize, SimError> {
        self.find("actuator", name)
    }
    /// Id of the body named `name`.
    pub fn body(&self, name: &str) -> Result<BodyId, SimError> {
        self.find("body", name)
    }
    /// Index of a geom in the global geom order (`geom_names`).
    pub fn geom(&self, name: &str) -> Result<usize, SimError> {
        self.find("geom", name)
    }
    /// Index of a site in `site_names`.
    pub fn site(&self, name: &str) -> Result<usize, SimError> {
        self.find("site", name)
    }

    /// Number of joints in joint space (revolute and prismatic).
    pub fn num_joints(&self) -> usize {
        self.joint_names.len()
    }
    /// Number of actuators.
    pub fn num_actuators(&self) -> usize {
        self.actuator_names.len()
    }

    /// Checks a vector of actuator targets (rad, or m on prismatic joints): right length,
    /// finite, inside each target range.
    pub fn check_actuator_targets(&self, targets_rad: &[f64]) -> Result<(), SimError> {
        if targets_rad.len() != self.num_actuators() {
            return Err(SimError::WrongLength {
                what: "actuator targets",
                expected: self.num_actuators(),
                got: targets_rad.len(),
            });
        }
        for (i, (&value, &[min, max])) in targets_rad
            .iter()
            .zip(&self.actuator_target_ranges_rad)
            .enumerate()
        {
            if !value.is_finite() {
                return Err(SimError::NotFinite {
                    what: "actuator targets",
                    index: i,
                    name: self.actuator_names[i].clone(),
                    value,
                });
            }
            // A small slack absorbs round-off from targets clamped in f32.
            let slack = 1e-6;
            if value < min - slack || value > max + slack {
                return Err(SimError::OutOfRange {
                    what: "actuator targets",
                    index: i,
                    name: self.actuator_names[i].clone(),
                    value,
                    min,
                    max,
                });
            }
        }
        Ok(())
    }
}
