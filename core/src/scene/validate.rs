//! [`Scene::validate`]: the checks every backend relies on.

use super::*;

impl Scene {
    /// Checks everything a backend relies on; every backend calls this before building.
    pub fn validate(&self) -> Result<(), SceneError> {
        self.validate_options()?;
        // Names are unique across bodies, joints, geoms, sites, actuators and couplings.
        let mut names = NameSet::default();
        self.validate_bodies(&mut names)?;
        for geom in &self.static_geoms {
            names.insert("geom", &geom.name)?;
            check_geom(geom, true)?;
        }
        // One map, not a scan per actuator: a URDF chain of 20 000 joints spent seconds here.
        let ranges: std::collections::HashMap<&str, _> = self
            .scalar_joints()
            .map(|(_, j)| (j.name(), j.range()))
            .collect();
        let joint_range = |name: &str| ranges.get(name).copied();
        self.validate_actuators(&mut names, &joint_range)?;
        self.validate_couplings(&mut names, &joint_range)?;
        self.validate_springs()?;
        self.validate_equalities()?;
        self.validate_tendon_limits(&joint_range)?;
        self.validate_collision_excludes()
    }

    /// The physics options: step, iterations, fluid and gravity.
    fn validate_options(&self) -> Result<(), SceneError> {
        let opts = &self.options;
        positive("timestep_s", &self.name, opts.timestep_s)?;
        if opts.substeps == 0 || opts.solver_iterations == 0 {
            return Err(SceneError::InvalidValue {
                what: "substeps/solver_iterations",
                name: self.name.clone(),
                reason: "must be at least 1".into(),
            });
        }
        non_negative("fluid density", &self.name, opts.fluid_density_kg_m3)?;
        non_negative("fluid viscosity", &self.name, opts.fluid_viscosity_pa_s)?;
        if !is_finite_vec(opts.gravity_m_s2) {
            return Err(SceneError::InvalidValue {
                what: "gravity",
                name: self.name.clone(),
                reason: "not finite".into(),
            });
        }
        Ok(())
    }

    /// Every body: its parent, pose, mass, inertia, joint, geoms and sites.
    fn validate_bodies(&self, names: &mut NameSet) -> Result<(), SceneError> {
        for (i, body) in self.bodies.iter().enumerate() {
            names.insert("body", &body.name)?;
            if let Some(p) = body.parent {
                if p >= i {
                    return Err(SceneError::BadParent {
                        body: body.name.clone(),
                        parent: p,
                    });
                }
            }
            check_pose("body pose", &body.name, &body.pose_in_parent)?;
            positive("mass", &body.name, body.inertial.mass_kg)?;
            let inertia = body.inertial.principal_inertia_kg_m2;
            for v in [inertia.x, inertia.y, inertia.z] {
                positive("inertia", &body.name, v)?;
            }
            match &body.joint {
                Joint::Fixed => {}
                Joint::Revolute(j) => check_scalar_joint(names, ScalarJoint::Revolute(j))?,
                Joint::Prismatic(j) => check_scalar_joint(names, ScalarJoint::Prismatic(j))?,
                Joint::Free(j) => {
                    names.insert("joint", &j.name)?;
                    if body.parent.is_some() {
                        return Err(SceneError::InvalidValue {
                            what: "free joint",
                            name: j.name.clone(),
                            reason: "a free body must be a child of the world".into(),
                        });
                    }
                    non_negative("free-joint damping", &j.name, j.damping)?;
                }
                Joint::Ball(j) => {
                    names.insert("joint", &j.name)?;
                    non_negative("ball-joint damping", &j.name, j.damping_nm_s_per_rad)?;
                    non_negative("ball-joint armature", &j.name, j.armature_kg_m2)?;
                    non_negative("ball-joint friction loss", &j.name, j.friction_loss_nm)?;
                    if let Some(max) = j.max_angle_rad {
                        if !(max.is_finite() && max > 0.0 && max <= std::f64::consts::PI) {
                            return Err(SceneError::InvalidValue {
                                what: "ball-joint max angle",
                                name: j.name.clone(),
                                reason: format!("must be in (0, π] rad, got {max}"),
                            });
                        }
                    }
                }
            }
            for geom in &body.geoms {
                names.insert("geom", &geom.name)?;
                check_geom(geom, false)?;
            }
            for site in &body.sites {
                names.insert("site", &site.name)?;
                check_pose("site pose", &site.name, &site.pose)?;
            }
        }
        Ok(())
    }

    /// Servos: their joint or tendon, gains, force limit and target range.
    fn validate_actuators<R>(
        &self,
        names: &mut NameSet,
        joint_range: &dyn Fn(&str) -> Option<R>,
    ) -> Result<(), SceneError> {
        for act in &self.actuators {
            names.insert("actuator", &act.name)?;
            if joint_range(&act.joint).is_none() {
                return Err(SceneError::UnknownReference {
                    kind: "actuator",
                    name: act.name.clone(),
                    target_kind: "revolute or prismatic joint",
                    target: act.joint.clone(),
                });
            }
            if !act.tendon.is_empty() {
                check_tendon_terms("actuator", &act.name, &act.tendon, &joint_range)?;
                if act.tendon[0].joint != act.joint {
                    return Err(SceneError::InvalidValue {
                        what: "actuator",
                        name: act.name.clone(),
                        reason: format!(
                            "a tendon actuator's joint must be its first term's, `{}`",
                            act.tendon[0].joint
                        ),
                    });
                }
            }
            positive("actuator kp", &act.name, act.kp_nm_per_rad)?;
            non_negative("actuator kd", &act.name, act.kd_nm_s_per_rad)?;
            positive("actuator force limit", &act.name, act.force_limit_nm)?;
            let [lo, hi] = act.target_range_rad;
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(SceneError::InvalidValue {
                    what: "actuator target range",
                    name: act.name.clone(),
                    reason: format!("need finite lo <= hi, got [{lo}, {hi}]"),
                });
            }
        }
        Ok(())
    }

    /// Joint couplings: two different known joints, a finite ratio, a stiff spring.
    fn validate_couplings<R>(
        &self,
        names: &mut NameSet,
        joint_range: &dyn Fn(&str) -> Option<R>,
    ) -> Result<(), SceneError> {
        for c in &self.couplings {
            names.insert("coupling", &c.name)?;
            for target in [&c.follower, &c.leader] {
                if joint_range(target).is_none() {
                    return Err(SceneError::UnknownReference {
                        kind: "coupling",
                        name: c.name.clone(),
                        target_kind: "revolute or prismatic joint",
                        target: target.clone(),
                    });
                }
            }
            if c.follower == c.leader || !c.ratio.is_finite() {
                return Err(SceneError::InvalidValue {
                    what: "coupling",
                    name: c.name.clone(),
                    reason: "needs two different joints and a finite ratio".into(),
                });
            }
            positive("coupling stiffness", &c.name, c.stiffness_nm_per_rad)?;
            non_negative("coupling damping", &c.name, c.damping_nm_s_per_rad)?;
        }
        Ok(())
    }

    /// Joint springs: a known joint, a stiffness ≥ 0 and a finite reference.
    fn validate_springs(&self) -> Result<(), SceneError> {
        for spring in &self.joint_springs {
            if !self.scalar_joints().any(|(_, j)| j.name() == spring.joint) {
                return Err(SceneError::UnknownReference {
                    kind: "joint spring",
                    name: spring.joint.clone(),
                    target_kind: "revolute or prismatic joint",
                    target: spring.joint.clone(),
                });
            }
            non_negative(
                "spring stiffness",
                &spring.joint,
                spring.stiffness_nm_per_rad,
            )?;
            if !spring.reference_rad.is_finite() {
                return Err(SceneError::InvalidValue {
                    what: "spring reference",
                    name: spring.joint.clone(),
                    reason: format!("must be finite, got {}", spring.reference_rad),
                });
            }
        }
        Ok(())
    }

    /// Equality constraints: known joints or bodies, finite coefficients and anchors.
    fn validate_equalities(&self) -> Result<(), SceneError> {
        for eq in &self.equalities {
            let unknown = |target_kind: &'static str, target: &str| SceneError::UnknownReference {
                kind: "equality",
                name: eq.name().to_string(),
                target_kind,
                target: target.to_string(),
            };
            let has_joint = |j: &str| self.scalar_joints().any(|(_, s)| s.name() == j);
            let has_body = |b: &str| self.body_id(b).is_some();
            match eq {
                Equality::Joint {
                    joint1,
                    joint2,
                    polycoef,
                    ..
                } => {
                    for j in std::iter::once(joint1).chain(joint2) {
                        if !has_joint(j) {
                            return Err(unknown("revolute or prismatic joint", j));
                        }
                    }
                    if polycoef.iter().any(|c| !c.is_finite()) {
                        return Err(SceneError::InvalidValue {
                            what: "equality polycoef",
                            name: eq.name().to_string(),
                            reason: format!("must be finite, got {polycoef:?}"),
                        });
                    }
                }
                Equality::Connect {
                    body1,
                    body2,
                    anchor_m,
                    ..
                } => {
                    for b in std::iter::once(body1).chain(body2) {
                        if !has_body(b) {
                            return Err(unknown("body", b));
                        }
                    }
                    if !is_finite_vec(*anchor_m) {
                        return Err(SceneError::InvalidValue {
                            what: "equality anchor",
                            name: eq.name().to_string(),
                            reason: "not finite".into(),
                        });
                    }
                }
                Equality::Weld {
                    body1,
                    body2,
                    anchor_m,
                    ..
                } => {
                    for b in std::iter::once(body1).chain(body2) {
                        if !has_body(b) {
                            return Err(unknown("body", b));
                        }
                    }
                    if !is_finite_vec(*anchor_m) {
                        return Err(SceneError::InvalidValue {
                            what: "equality anchor",
                            name: eq.name().to_string(),
                            reason: "not finite".into(),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Fixed-tendon limits: unique names, valid terms, a finite range.
    fn validate_tendon_limits<R>(
        &self,
        joint_range: &dyn Fn(&str) -> Option<R>,
    ) -> Result<(), SceneError> {
        let mut limit_names = NameSet::default();
        for limit in &self.tendon_limits {
            limit_names.insert("tendon limit", &limit.name)?;
            check_tendon_terms("tendon limit", &limit.name, &limit.terms, &joint_range)?;
            let [lo, hi] = limit.range;
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(SceneError::InvalidValue {
                    what: "tendon limit",
                    name: limit.name.clone(),
                    reason: format!("range [{lo}, {hi}] must be finite with lo <= hi"),
                });
            }
        }
        Ok(())
    }

    /// Collision excludes: pairs of two different bodies of the scene.
    fn validate_collision_excludes(&self) -> Result<(), SceneError> {
        for &[a, b] in &self.collision_excludes {
            if a == b || a >= self.bodies.len() || b >= self.bodies.len() {
                return Err(SceneError::InvalidValue {
                    what: "collision exclude",
                    name: self.name.clone(),
                    reason: format!(
                        "[{a}, {b}] must name two different bodies of {}",
                        self.bodies.len()
                    ),
                });
            }
        }
        Ok(())
    }
}

fn positive(what: &'static str, name: &str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SceneError::InvalidValue {
            what,
            name: name.to_string(),
            reason: format!("must be finite and > 0, got {v}"),
        })
    }
}

fn non_negative(what: &'static str, name: &str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SceneError::InvalidValue {
            what,
            name: name.to_string(),
            reason: format!("must be finite and >= 0, got {v}"),
        })
    }
}

/// A fixed tendon's terms (of a tendon limit or a tendon actuator `name`): at least one, each
/// on a different revolute or prismatic joint (`joint_range` finds it), finite coefficients,
/// not all zero.
fn check_tendon_terms<R>(
    kind: &'static str,
    name: &str,
    terms: &[TendonTerm],
    joint_range: &dyn Fn(&str) -> Option<R>,
) -> Result<(), SceneError> {
    let invalid = |reason: String| SceneError::InvalidValue {
        what: kind,
        name: name.to_string(),
        reason,
    };
    if terms.is_empty() {
        return Err(invalid("needs at least one joint term".into()));
    }
    for (i, term) in terms.iter().enumerate() {
        if joint_range(&term.joint).is_none() {
            return Err(SceneError::UnknownReference {
                kind,
                name: name.to_string(),
                target_kind: "revolute or prismatic joint",
                target: term.joint.clone(),
            });
        }
        if terms[..i].iter().any(|t| t.joint == term.joint) {
            return Err(invalid(format!("names joint `{}` twice", term.joint)));
        }
        if !term.coef.is_finite() {
            return Err(invalid(format!(
                "coef of `{}` is {}",
                term.joint, term.coef
            )));
        }
    }
    if terms.iter().all(|t| t.coef == 0.0) {
        return Err(invalid("every coef is 0: its length never changes".into()));
    }
    Ok(())
}

/// Name, unit axis, range and non-negative dynamics of a revolute or prismatic joint.
fn check_scalar_joint(names: &mut NameSet, j: ScalarJoint<'_>) -> Result<(), SceneError> {
    let name = j.name();
    names.insert("joint", name)?;
    let axis = j.axis();
    if !is_finite_vec(axis) || (axis.length() - 1.0).abs() > 1e-6 {
        return Err(SceneError::InvalidValue {
            what: "joint axis",
            name: name.to_string(),
            reason: format!("must be a unit vector, got {axis:?}"),
        });
    }
    if let Some([lo, hi]) = j.range() {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(SceneError::InvalidValue {
                what: "joint range",
                name: name.to_string(),
                reason: format!(
                    "need finite lo < hi ({}), got [{lo}, {hi}]",
                    j.kind().position_unit()
                ),
            });
        }
    }
    for (what, v) in [
        ("joint damping", j.damping()),
        ("joint armature", j.armature()),
        ("joint friction loss", j.friction_loss()),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(SceneError::InvalidValue {
                what,
                name: name.to_string(),
                reason: format!("must be finite and >= 0, got {v}"),
            });
        }
    }
    Ok(())
}

fn check_pose(what: &'static str, name: &str, pose: &Pose) -> Result<(), SceneError> {
    let q = pose.rotation;
    let ok = is_finite_vec(pose.position_m)
        && [q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
        && (q.length() - 1.0).abs() < 1e-6;
    if ok {
        Ok(())
    } else {
        Err(SceneError::InvalidValue {
            what,
            name: name.to_string(),
            reason: format!("needs a finite position and a unit quaternion, got {pose:?}"),
        })
    }
}

fn check_geom(geom: &Geom, is_static: bool) -> Result<(), SceneError> {
    check_pose("geom pose", &geom.name, &geom.pose)?;
    let bad = |reason: String| SceneError::InvalidValue {
        what: "geom",
        name: geom.name.clone(),
        reason,
    };
    if !(geom.friction.is_finite() && geom.friction >= 0.0) {
        return Err(bad(format!("friction must be >= 0, got {}", geom.friction)));
    }
    if let Some(rgb) = geom.rgb {
        if !rgb.iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err(bad(format!("colour must lie in [0, 1], got {rgb:?}")));
        }
    }
    let pos = |v: f64| v.is_finite() && v > 0.0;
    match &geom.shape {
        Shape::Sphere { radius_m } if !pos(*radius_m) => {
            Err(bad("sphere radius must be > 0".into()))
        }
        Shape::Capsule {
            radius_m,
            half_length_m,
        } if !(pos(*radius_m) && half_length_m.is_finite() && *half_length_m >= 0.0) => {
            Err(bad("capsule needs radius > 0 and half-length >= 0".into()))
        }
        Shape::Box { half_extents_m }
            if !(pos(half_extents_m.x) && pos(half_extents_m.y) && pos(half_extents_m.z)) =>
        {
            Err(bad("box half extents must be > 0".into()))
        }
        Shape::ConvexHull(mesh) => {
            if mesh.vertices_m.len() < 4 || mesh.triangles.len() < 4 {
                return Err(bad(format!(
                    "convex hull needs >= 4 vertices and triangles, got {} and {}",
                    mesh.vertices_m.len(),
                    mesh.triangles.len()
                )));
            }
            if !mesh.vertices_m.iter().all(|v| is_finite_vec(*v)) {
                return Err(bad("convex hull has non-finite vertices".into()));
            }
            let n = mesh.vertices_m.len() as u32;
            if mesh.triangles.iter().flatten().any(|&i| i >= n) {
                return Err(bad("convex hull triangle index out of bounds".into()));
            }
            Ok(())
        }
        Shape::Plane if !is_static => Err(bad("planes must be static geoms".into())),
        Shape::HeightField(_) if !is_static => {
            Err(bad("height fields must be static geoms".into()))
        }
        Shape::HeightField(field) => field.problem().map_or(Ok(()), |p| Err(bad(p))),
        _ => Ok(()),
    }
}

#[derive(Default)]
struct NameSet(std::collections::HashSet<(&'static str, String)>);

impl NameSet {
    fn insert(&mut self, kind: &'static str, name: &str) -> Result<(), SceneError> {
        if name.is_empty() {
            return Err(SceneError::InvalidValue {
                what: "name",
                name: String::new(),
                reason: format!("{kind} names must not be empty"),
            });
        }
        if !self.0.insert((kind, name.to_string())) {
            return Err(SceneError::DuplicateName {
                kind,
                name: name.to_string(),
            });
        }
        Ok(())
    }
}
