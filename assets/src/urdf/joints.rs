//! Per-joint import: URDF joint types to scene joints (the table in the [module
//! docs](super)), then one position servo per actuated joint (its gains are set afterwards by
//! [`super::gains`]) and one elastic coupling per `<mimic>` joint, with stiffnesses in the
//! units of the joint they act on.

use super::*;

/// The scene joint of a URDF joint (its limits, axis, effort, velocity and dynamics checked).
pub(super) fn import_joint(
    j: &urdf_rs::Joint,
    options: &UrdfImportOptions,
) -> Result<Joint, UrdfError> {
    use urdf_rs::JointType as T;
    let prismatic = match j.joint_type {
        T::Fixed => return Ok(Joint::Fixed),
        T::Floating => {
            // Valid only from the world; `Scene::validate` names the joint otherwise.
            return Ok(Joint::Free(FreeJoint {
                name: j.name.clone(),
                damping: 0.0,
            }));
        }
        T::Spherical => return import_spherical(j, options),
        T::Revolute | T::Continuous => false,
        T::Prismatic => true,
        ref other => {
            return Err(UrdfError::UnsupportedJoint {
                joint: j.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            })
        }
    };
    let axis = DVec3::from_array(j.axis.xyz.0);
    if !(axis.length() > 1e-9 && axis.is_finite()) {
        return Err(UrdfError::InvalidValue {
            link: j.child.link.clone(),
            what: "joint axis",
            value: format!("{:?}", j.axis.xyz.0),
        });
    }
    let range = limits_of(j)?;
    // URDF 1.2 reads a missing effort as +inf ("no limit"): the default then applies.
    non_negative(j, "effort", j.limit.effort, true)?;
    non_negative(j, "velocity", j.limit.velocity, true)?;
    let (damping, friction) = match j.dynamics.as_ref() {
        Some(d) => (
            non_negative(j, "damping", d.damping, false)?,
            non_negative(j, "friction", d.friction, false)?,
        ),
        None => (0.0, 0.0),
    };
    let axis = axis.normalize();
    Ok(if prismatic {
        Joint::Prismatic(PrismaticJoint {
            name: j.name.clone(),
            axis,
            range_m: range,
            damping_n_s_per_m: damping,
            armature_kg: options.prismatic_armature_kg,
            friction_loss_n: friction,
        })
    } else {
        Joint::Revolute(RevoluteJoint {
            name: j.name.clone(),
            axis,
            range_rad: range,
            damping_nm_s_per_rad: damping,
            armature_kg_m2: options.armature_kg_m2,
            friction_loss_nm: friction,
        })
    })
}

/// A `spherical` joint (not in the URDF spec; PyBullet's and Drake's extension) as a passive
/// [`BallJoint`]: `<dynamics>` damping and friction per rotational coordinate, the importer's
/// revolute armature, and a rotation-angle limit when `<limit lower="0" upper="MAX"/>` gives one
/// (what [`super::scene_to_urdf`] writes); otherwise unlimited.
fn import_spherical(j: &urdf_rs::Joint, options: &UrdfImportOptions) -> Result<Joint, UrdfError> {
    let (damping, friction) = match j.dynamics.as_ref() {
        Some(d) => (
            non_negative(j, "damping", d.damping, false)?,
            non_negative(j, "friction", d.friction, false)?,
        ),
        None => (0.0, 0.0),
    };
    let upper = j.limit.upper;
    let max_angle_rad = if j.limit.lower == 0.0 && upper > 0.0 && upper.is_finite() {
        if upper > std::f64::consts::PI {
            return Err(UrdfError::InvalidJointValue {
                joint: j.name.clone(),
                what: "spherical limit upper",
                value: upper,
                requirement: "must be at most π rad (a rotation angle)",
            });
        }
        Some(upper)
    } else {
        None
    };
    Ok(Joint::Ball(BallJoint {
        name: j.name.clone(),
        max_angle_rad,
        damping_nm_s_per_rad: damping,
        armature_kg_m2: options.armature_kg_m2,
        friction_loss_nm: friction,
    }))
}

/// Adds a position servo for every actuated joint and a [`JointCoupling`] for every `<mimic>`
/// joint, in the scene's canonical joint order.
pub(super) fn add_actuators_and_couplings(
    scene: &mut Scene,
    joints: &[urdf_rs::Joint],
    options: &UrdfImportOptions,
) -> Result<(), UrdfError> {
    use urdf_rs::JointType as T;
    let movable: HashMap<&str, &urdf_rs::Joint> = joints
        .iter()
        .filter(|j| matches!(j.joint_type, T::Revolute | T::Continuous | T::Prismatic))
        .map(|j| (j.name.as_str(), j))
        .collect();
    // Keep actuators in the scene's canonical joint order.
    let joint_order: Vec<(String, JointKind)> = scene
        .scalar_joints()
        .map(|(_, j)| (j.name().to_string(), j.kind()))
        .collect();
    check_mimic_cycles(joints)?;
    for (name, kind) in &joint_order {
        let Some(&j) = movable.get(name.as_str()) else {
            continue;
        };
        let prismatic = *kind == JointKind::Prismatic;
        if let Some(mimic) = &j.mimic {
            if !movable.contains_key(mimic.joint.as_str()) {
                return Err(UrdfError::UnknownMimic {
                    joint: j.name.clone(),
                    leader: mimic.joint.clone(),
                });
            }
            let ratio = mimic.multiplier.unwrap_or(1.0);
            if !ratio.is_finite() {
                return Err(UrdfError::InvalidJointValue {
                    joint: j.name.clone(),
                    what: "mimic multiplier",
                    value: ratio,
                    requirement: "must be finite",
                });
            }
            if mimic.offset.unwrap_or(0.0) != 0.0 {
                log::warn!(
                    "mimic joint `{}`: offset {:?} ignored",
                    j.name,
                    mimic.offset
                );
            }
            // The spring acts on the follower: its units are the follower's.
            let (stiffness, damping) = if prismatic {
                (
                    options.mimic_stiffness_n_per_m,
                    options.mimic_damping_n_s_per_m,
                )
            } else {
                (
                    options.mimic_stiffness_nm_per_rad,
                    options.mimic_damping_nm_s_per_rad,
                )
            };
            scene.couplings.push(JointCoupling {
                name: format!("{}_mimic", j.name),
                follower: j.name.clone(),
                leader: mimic.joint.clone(),
                ratio,
                stiffness_nm_per_rad: stiffness,
                damping_nm_s_per_rad: damping,
            });
            continue;
        }
        let range = limits_of(j)?.unwrap_or([-std::f64::consts::TAU, std::f64::consts::TAU]);
        // Checked finite-or-+inf and non-negative by `import_joint`.
        let effort = j.limit.effort;
        let default_limit = if prismatic {
            options.default_force_limit_n
        } else {
            options.default_force_limit_nm
        };
        scene.actuators.push(Actuator {
            name: format!("A_{}", j.name),
            joint: j.name.clone(),
            // Set by `gains::assign_gains` once the whole tree is known.
            kp_nm_per_rad: 0.0,
            kd_nm_s_per_rad: 0.0,
            force_limit_nm: if effort.is_finite() && effort > 0.0 {
                effort
            } else {
                default_limit
            },
            target_range_rad: range,
            tendon: Vec::new(),
        });
    }
    Ok(())
}
