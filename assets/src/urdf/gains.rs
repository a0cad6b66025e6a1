//! Servo gains of imported joints: given ones (per joint from a gains file, or the importer's
//! defaults) and, where none is given, gains derived from the joint's inertia.
//!
//! # The rule for derived gains
//!
//! ```text
//! ω     = min(servo_bandwidth_rad_s, ω_cap)     ω_cap = max_servo_omega_dt / timestep_s
//! kp_j  = min(I_j,max · ω², I_j,min · ω_cap²)                      (N·m/rad or N/m)
//! kd_j  = 2ζ · √(kp_j · I_j,max)                                   (N·m·s/rad or N·s/m)
//! ```
//!
//! - `I_j,min` and `I_j,max` ([`joint_inertia_ranges`]) are the smallest and largest inertia
//!   the joint moves with the other joints held still — the diagonal `M_jj(q)` of the
//!   joint-space mass matrix, armature included — over the rest pose and configurations
//!   spread over the joint ranges; kg·m² on a revolute joint, kg on a prismatic one.
//! - `timestep_s` is the scene's physics step (`PhysicsOptions::timestep_s`, 1/120 s for an
//!   import). The defaults are `servo_bandwidth_rad_s` = 25 rad/s (4 Hz),
//!   `max_servo_omega_dt` = 0.5 (so `ω_cap` = 60 rad/s at 1/120 s) and ζ =
//!   `servo_damping_ratio` = 1.
//!
//! So each servo reaches the bandwidth `ω`, critically damped, where its joint carries the
//! most (a shoulder holding the stretched arm), unless that would make it faster than `ω_cap`
//! where the joint carries the least (the same shoulder turning the upright arm about its own
//! axis): then it is as stiff as `ω_cap` allows there, and slower and overdamped elsewhere.
//!
//! Why that is stable on both engines: both integrate a servo's stiffness explicitly and its
//! damping implicitly (MuJoCo's `implicitfast`; the Rapier backend does the same while the
//! servo is inside its force limit). For one joint, semi-implicit Euler is then stable for
//! `kp·dt²/I < 4 + 2·kd·dt/I` — for any `kd ≥ 0` once `kp·dt²/I < 4` — and the rule keeps
//! `kp·dt²/I ≤ (ω_cap·dt)² = 0.25` in every sampled configuration: 16× inside the undamped
//! limit, the margin that coupling between joints (which can make a mode stiffer than any
//! joint alone) and configurations between the samples use up. With an explicit damper, as
//! the Rapier backend had it, a joint also needs `kd·dt/I < 2`: violated by the derived
//! `kd` where `I_max/I_min` is large, and by gains users bring (`kd·dt/I ≫ 2` on a light
//! wrist). A single joint's bandwidth at the heaviest load, `ω`, is also kept `≤ ω_cap` so
//! that the discretization error stays small. URDF `<dynamics>` damping only adds
//! dissipation.
//!
//! A given `kp` without a `kd` gets `kd = 2ζ·√(kp·I_max)` (critically damped at the heaviest
//! load); a given `kd` without a `kp` gets the derived `kp`. Given gains are used as given.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use glam::{DMat3, DQuat, DVec3};
use inhand_core::math::Pose;
use inhand_core::scene::{JointKind, Scene};
use serde::Deserialize;

use super::{UrdfError, UrdfImportOptions};

/// Gains for one joint's servo; a missing value is derived (see the [module docs](self)).
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoGains {
    /// Stiffness, N·m/rad (N/m on a prismatic joint).
    pub kp: Option<f64>,
    /// Damping, N·m·s/rad (N·s/m on a prismatic joint).
    pub kd: Option<f64>,
}

impl ServoGains {
    /// What is wrong with these values, if anything: `kp` must be finite and > 0, `kd` finite
    /// and ≥ 0.
    pub fn problem(&self) -> Option<String> {
        match (self.kp, self.kd) {
            (Some(kp), _) if !(kp.is_finite() && kp > 0.0) => {
                Some(format!("kp = {kp} (must be finite and > 0)"))
            }
            (_, Some(kd)) if !(kd.is_finite() && kd >= 0.0) => {
                Some(format!("kd = {kd} (must be finite and >= 0)"))
            }
            _ => None,
        }
    }
}

/// Per-joint gains by URDF joint name.
pub type JointGains = BTreeMap<String, ServoGains>;

/// Reads a gains file: a JSON object from joint name to `{"kp": …, "kd": …}` (either may be
/// left out), in the joint's units (N·m/rad and N·m·s/rad, or N/m and N·s/m):
///
/// ```json
/// { "shoulder_pan": { "kp": 800, "kd": 40 }, "wrist_roll": { "kd": 0.5 } }
/// ```
///
/// `kp` must be finite and > 0, `kd` finite and ≥ 0. Joint names are checked against the
/// robot at import ([`UrdfError::UnknownGainsJoint`]).
pub fn read_gains_file(path: &Path) -> Result<JointGains, UrdfError> {
    let text = std::fs::read_to_string(path).map_err(|e| UrdfError::GainsFile {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    gains_from_json(&text, path)
}

/// Parses the text of a gains file (see [`read_gains_file`]); `origin` names where the text
/// came from in errors (a file, or e.g. `<gains>` for a caller's own object).
pub fn gains_from_json(text: &str, origin: &Path) -> Result<JointGains, UrdfError> {
    let error = |reason: String| UrdfError::GainsFile {
        path: origin.to_path_buf(),
        reason,
    };
    let expected = "(expected a JSON object {\"JOINT\": {\"kp\": N, \"kd\": N}, …})";
    let gains: JointGains = inhand_core::strict_json::from_str(text)
        .and_then(serde_json::from_value)
        .map_err(|e| error(format!("{e} {expected}")))?;
    for (joint, g) in &gains {
        if let Some(problem) = g.problem() {
            return Err(error(format!("joint `{joint}`: {problem}")));
        }
    }
    Ok(gains)
}

/// Configurations sampled for [`joint_inertias`], besides the rest pose.
pub const INERTIA_SAMPLES: usize = 32;

/// The inertia each joint of joint space (canonical order) moves with the other joints held
/// still — the diagonal `M_jj(q)` of the joint-space mass matrix, armature included — at its
/// largest over the rest pose and [`INERTIA_SAMPLES`] configurations spread over the joint
/// ranges (a Halton sequence; continuous joints over ±π, unlimited slides over ±0.1 m).
/// kg·m² for revolute joints, kg for prismatic ones.
pub fn joint_inertias(scene: &Scene) -> Vec<f64> {
    joint_inertia_ranges(scene)
        .into_iter()
        .map(|[_, hi]| hi)
        .collect()
}

/// The smallest and largest `M_jj(q)` of every joint over the configurations of
/// [`joint_inertias`], `[min, max]` in kg·m² or kg.
pub fn joint_inertia_ranges(scene: &Scene) -> Vec<[f64; 2]> {
    let joints: Vec<(usize, JointKind, [f64; 2])> = scene
        .scalar_joints()
        .map(|(b, j)| {
            let fallback = match j.kind() {
                JointKind::Revolute => [-std::f64::consts::PI, std::f64::consts::PI],
                JointKind::Prismatic => [-0.1, 0.1],
            };
            (b, j.kind(), j.range().unwrap_or(fallback))
        })
        .collect();
    let mut best = vec![[f64::INFINITY, 0.0f64]; joints.len()];
    for sample in 0..=INERTIA_SAMPLES {
        let q: Vec<f64> = joints
            .iter()
            .enumerate()
            .map(|(j, &(_, _, [lo, hi]))| match sample {
                0 => 0.0f64.clamp(lo, hi),
                k => lo + (hi - lo) * halton(k, PRIMES[j % PRIMES.len()]),
            })
            .collect();
        for (b, m) in best.iter_mut().zip(diagonal_inertias(scene, &q)) {
            *b = [b[0].min(m), b[1].max(m)];
        }
    }
    best
}

const PRIMES: [usize; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// Element `k` of the van der Corput sequence in `base`, in (0, 1).
fn halton(mut k: usize, base: usize) -> f64 {
    let (mut value, mut scale) = (0.0, 1.0);
    while k > 0 {
        scale /= base as f64;
        value += scale * (k % base) as f64;
        k /= base;
    }
    value
}

/// World poses of every body at joint positions `q` (canonical order; free bodies at their
/// scene poses).
fn poses_at(scene: &Scene, q: &[f64]) -> Vec<Pose> {
    let mut next = 0;
    let mut poses: Vec<Pose> = Vec::with_capacity(scene.bodies.len());
    for body in &scene.bodies {
        let parent = body.parent.map_or(Pose::IDENTITY, |p| poses[p]);
        let mut pose = parent.compose(&body.pose_in_parent);
        if let Some(j) = body.joint.as_scalar() {
            let motion = match j.kind() {
                JointKind::Revolute => {
                    Pose::new(DVec3::ZERO, DQuat::from_axis_angle(j.axis(), q[next]))
                }
                JointKind::Prismatic => Pose::from_position(j.axis() * q[next]),
            };
            pose = pose.compose(&motion);
            next += 1;
        }
        poses.push(pose);
    }
    poses
}

/// `M_jj(q)` for every joint: what the joint moves (its body and all below it) about or along
/// its axis, plus its armature.
///
/// Linear in the number of bodies: one pass from the leaves up sums, for every subtree, its
/// mass `M`, first moment `Σ m c`, second moment `Σ m c cᵀ` and rotational inertia `Σ I`
/// (world frame); the inertia of a subtree about an axis `a` through `o` then follows from
/// these sums alone, `tr(P) − aᵀPa + aᵀ(ΣI)a` with `P = Σ m (c − o)(c − o)ᵀ`. Bodies come
/// parents first (see [`poses_at`]).
fn diagonal_inertias(scene: &Scene, q: &[f64]) -> Vec<f64> {
    let poses = poses_at(scene, q);
    let mut subtree: Vec<Moments> = scene
        .bodies
        .iter()
        .zip(&poses)
        .map(|(body, pose)| {
            let i = &body.inertial;
            let r = DMat3::from_quat(pose.rotation * i.principal_axes);
            let tensor = r * DMat3::from_diagonal(i.principal_inertia_kg_m2) * r.transpose();
            let com = pose.transform_point(i.com_m);
            Moments {
                mass: i.mass_kg,
                first: com * i.mass_kg,
                second: outer(com, com) * i.mass_kg,
                rotational: tensor,
            }
        })
        .collect();
    for b in (0..scene.bodies.len()).rev() {
        if let Some(p) = scene.bodies[b].parent {
            let child = subtree[b];
            subtree[p].add(&child);
        }
    }
    scene
        .scalar_joints()
        .map(|(jb, joint)| {
            let s = &subtree[jb];
            let moved = match joint.kind() {
                JointKind::Revolute => {
                    let axis = poses[jb].rotation * joint.axis();
                    let o = poses[jb].position_m;
                    // Σ m (c − o)(c − o)ᵀ from the sums about the world origin.
                    let p = s.second - outer(o, s.first) - outer(s.first, o) + outer(o, o) * s.mass;
                    let trace = p.x_axis.x + p.y_axis.y + p.z_axis.z;
                    (trace - axis.dot(p * axis)) + axis.dot(s.rotational * axis)
                }
                JointKind::Prismatic => s.mass,
            };
            moved + joint.armature()
        })
        .collect()
}

/// Mass moments of a set of bodies in the world frame (see [`diagonal_inertias`]).
#[derive(Clone, Copy)]
struct Moments {
    mass: f64,
    first: DVec3,
    second: DMat3,
    rotational: DMat3,
}

impl Moments {
    fn add(&mut self, other: &Moments) {
        self.mass += other.mass;
        self.first += other.first;
        self.second += other.second;
        self.rotational += other.rotational;
    }
}

/// `a bᵀ`.
fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// Sets the gains of every actuator of an imported scene: per joint from
/// `options.joint_gains`, else the importer's defaults, else derived (see the
/// [module docs](self)). A joint named in `joint_gains` that the scene does not actuate is an
/// error.
pub(super) fn assign_gains(
    scene: &mut Scene,
    options: &UrdfImportOptions,
) -> Result<(), UrdfError> {
    let actuated: HashMap<&str, usize> = scene
        .actuators
        .iter()
        .enumerate()
        .map(|(i, a)| (a.joint.as_str(), i))
        .collect();
    if let Some(unknown) = options
        .joint_gains
        .keys()
        .find(|name| !actuated.contains_key(name.as_str()))
    {
        let mut names: Vec<&str> = actuated.keys().copied().collect();
        names.sort_unstable();
        return Err(UrdfError::UnknownGainsJoint {
            joint: unknown.clone(),
            actuated: names.join(", "),
        });
    }
    for (joint, g) in &options.joint_gains {
        if let Some(problem) = g.problem() {
            return Err(UrdfError::InvalidGains {
                joint: joint.clone(),
                problem,
            });
        }
    }
    let kinds: HashMap<String, JointKind> = scene
        .scalar_joints()
        .map(|(_, j)| (j.name().to_string(), j.kind()))
        .collect();
    let joint_index: HashMap<String, usize> = scene
        .scalar_joints()
        .enumerate()
        .map(|(i, (_, j))| (j.name().to_string(), i))
        .collect();
    for (what, value) in [
        ("servo_bandwidth_rad_s", options.servo_bandwidth_rad_s),
        ("max_servo_omega_dt", options.max_servo_omega_dt),
        ("servo_damping_ratio", options.servo_damping_ratio),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(UrdfError::InvalidOption {
                what,
                value,
                requirement: "must be finite and > 0",
            });
        }
    }
    for (what, gains) in [
        (
            "default_kp_nm_per_rad / default_kd_nm_s_per_rad",
            ServoGains {
                kp: options.default_kp_nm_per_rad,
                kd: options.default_kd_nm_s_per_rad,
            },
        ),
        (
            "default_prismatic_kp_n_per_m / default_prismatic_kd_n_s_per_m",
            ServoGains {
                kp: options.default_prismatic_kp_n_per_m,
                kd: options.default_prismatic_kd_n_s_per_m,
            },
        ),
    ] {
        if let Some(problem) = gains.problem() {
            return Err(UrdfError::InvalidGains {
                joint: format!("(import option {what})"),
                problem,
            });
        }
    }
    let inertias = joint_inertia_ranges(scene);
    let omega_cap = options.max_servo_omega_dt / scene.options.timestep_s;
    let omega = options.servo_bandwidth_rad_s.min(omega_cap);
    let zeta = options.servo_damping_ratio;
    for actuator in &mut scene.actuators {
        let prismatic = kinds.get(&actuator.joint) == Some(&JointKind::Prismatic);
        let defaults = if prismatic {
            ServoGains {
                kp: options.default_prismatic_kp_n_per_m,
                kd: options.default_prismatic_kd_n_s_per_m,
            }
        } else {
            ServoGains {
                kp: options.default_kp_nm_per_rad,
                kd: options.default_kd_nm_s_per_rad,
            }
        };
        let given = options
            .joint_gains
            .get(&actuator.joint)
            .copied()
            .unwrap_or_default();
        let (kp, kd) = (given.kp.or(defaults.kp), given.kd.or(defaults.kd));
        let [lightest, heaviest] = joint_index
            .get(&actuator.joint)
            .and_then(|&j| inertias.get(j))
            .copied()
            .unwrap_or([0.0, 0.0]);
        let kp_value =
            kp.unwrap_or((heaviest * omega * omega).min(lightest * omega_cap * omega_cap));
        actuator.kp_nm_per_rad = kp_value;
        actuator.kd_nm_s_per_rad = match kd {
            Some(kd) => kd,
            None => 2.0 * zeta * (kp_value * heaviest).sqrt(),
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::urdf::scene_from_urdf;

    /// A 2 kg bob 0.2 m from a vertical hinge (its own inertia 0.001 kg·m² about z): the
    /// hinge moves 2·0.2² + 0.001 + armature 0.001 = 0.082 kg·m² in every configuration.
    const PENDULUM: &str = r#"<robot name="p"><link name="base"/>
        <link name="bob"><inertial><origin xyz="0.2 0 0"/><mass value="2"/>
          <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
        </link>
        <joint name="hinge" type="revolute"><parent link="base"/><child link="bob"/>
          <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
        </robot>"#;

    /// A pan joint (z) under a tilt joint (y) carrying a 1 kg rod, 0.4 m long, upright at
    /// q = 0: the pan moves almost nothing upright and most of the rod tilted.
    const PAN_TILT: &str = r#"<robot name="pt"><link name="base"/>
        <link name="yoke"><inertial><mass value="0.1"/>
          <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
        <link name="rod"><inertial><origin xyz="0 0 0.2"/><mass value="1"/>
          <inertia ixx="0.0134" ixy="0" ixz="0" iyy="0.0134" iyz="0" izz="2e-4"/></inertial>
        </link>
        <joint name="pan" type="revolute"><parent link="base"/><child link="yoke"/>
          <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
        <joint name="tilt" type="revolute"><parent link="yoke"/><child link="rod"/>
          <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="10" velocity="1"/></joint>
        </robot>"#;

    fn import(text: &str, options: &UrdfImportOptions) -> Result<Scene, UrdfError> {
        scene_from_urdf(text, options, None)
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * b.abs()
    }

    #[test]
    fn a_hinge_without_gains_gets_a_critically_damped_servo_at_the_bandwidth() {
        let scene = import(PENDULUM, &UrdfImportOptions::default()).unwrap();
        let [lo, hi] = joint_inertia_ranges(&scene)[0];
        assert!(close(lo, 0.082) && close(hi, 0.082), "{lo} {hi}");
        // ω = min(25, 0.5 · 120) = 25 rad/s.
        let a = &scene.actuators[0];
        assert!(close(a.kp_nm_per_rad, 0.082 * 625.0), "{}", a.kp_nm_per_rad);
        assert!(
            close(a.kd_nm_s_per_rad, 2.0 * 0.082 * 25.0),
            "{}",
            a.kd_nm_s_per_rad
        );
        // A finer timestep does not matter below the bound; a coarse one lowers ω.
        let mut options = UrdfImportOptions {
            max_servo_omega_dt: 0.1,
            ..UrdfImportOptions::default()
        };
        let slow = import(PENDULUM, &options).unwrap();
        assert!(close(slow.actuators[0].kp_nm_per_rad, 0.082 * 144.0));
        options.servo_bandwidth_rad_s = f64::NAN;
        assert!(matches!(
            import(PENDULUM, &options),
            Err(UrdfError::InvalidOption { .. })
        ));
    }

    #[test]
    fn a_joint_whose_load_varies_is_capped_where_it_is_lightest() {
        let scene = import(PAN_TILT, &UrdfImportOptions::default()).unwrap();
        let ranges = joint_inertia_ranges(&scene);
        let [pan_lo, pan_hi] = ranges[0];
        // Upright: the rod's own 2e-4 + the yoke's 1e-5 + armature 0.001.
        assert!(close(pan_lo, 0.00121), "{pan_lo}");
        assert!(pan_hi > 0.05, "{pan_hi}");
        let kp = scene.actuators[0].kp_nm_per_rad;
        assert!(close(kp, pan_lo * 3600.0), "{kp}");
        assert!(kp < pan_hi * 625.0);
        assert!(close(
            scene.actuators[0].kd_nm_s_per_rad,
            2.0 * (kp * pan_hi).sqrt()
        ));
        // The tilt carries the rod alike in every configuration.
        let [tilt_lo, tilt_hi] = ranges[1];
        assert!(close(tilt_lo, tilt_hi) && close(tilt_lo, 0.0134 + 0.04 + 0.001));
    }

    #[test]
    fn given_gains_come_first_and_the_missing_one_is_derived() {
        let gains = |kp, kd| UrdfImportOptions {
            joint_gains: [("hinge".to_string(), ServoGains { kp, kd })].into(),
            ..UrdfImportOptions::default()
        };
        let servo = |options: &UrdfImportOptions| {
            let a = &import(PENDULUM, options).unwrap().actuators[0];
            (a.kp_nm_per_rad, a.kd_nm_s_per_rad)
        };
        assert_eq!(servo(&gains(Some(10.0), Some(0.5))), (10.0, 0.5));
        let (kp, kd) = servo(&gains(Some(10.0), None));
        assert!(kp == 10.0 && close(kd, 2.0 * (10.0f64 * 0.082).sqrt()));
        let (kp, kd) = servo(&gains(None, Some(0.5)));
        assert!(close(kp, 0.082 * 625.0) && kd == 0.5);
        // The importer's defaults stand in for a joint the file leaves out.
        let defaults = UrdfImportOptions {
            default_kp_nm_per_rad: Some(3.0),
            ..UrdfImportOptions::default()
        };
        assert_eq!(servo(&defaults).0, 3.0);
        for bad in [
            gains(Some(0.0), None),
            gains(Some(f64::NAN), None),
            gains(None, Some(-1.0)),
        ] {
            assert!(matches!(
                import(PENDULUM, &bad),
                Err(UrdfError::InvalidGains { .. })
            ));
        }
        let unknown = UrdfImportOptions {
            joint_gains: [("elbow".to_string(), ServoGains::default())].into(),
            ..UrdfImportOptions::default()
        };
        match import(PENDULUM, &unknown) {
            Err(UrdfError::UnknownGainsJoint { joint, actuated }) => {
                assert_eq!((joint.as_str(), actuated.as_str()), ("elbow", "hinge"));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn gains_files_are_json_objects_of_joints() {
        let dir = std::env::temp_dir().join(format!("inhand-gains-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("gains.json");
        let read = |text: &str| {
            std::fs::write(&file, text).unwrap();
            read_gains_file(&file)
        };
        let gains = read(r#"{"hinge": {"kp": 12.5}, "wrist": {"kd": 0.25}}"#).unwrap();
        assert_eq!(
            gains["hinge"],
            ServoGains {
                kp: Some(12.5),
                kd: None
            }
        );
        assert_eq!(
            gains["wrist"],
            ServoGains {
                kp: None,
                kd: Some(0.25)
            }
        );
        for (text, says) in [
            (r#"{"hinge": {"kv": 1}}"#, "unknown field `kv`"),
            (r#"{"hinge": {"kp": -3}}"#, "kp = -3"),
            (r#"{"hinge": {"kd": -0.1}}"#, "kd = -0.1"),
            (r#"["hinge"]"#, "expected a JSON object"),
        ] {
            let err = read(text).unwrap_err().to_string();
            assert!(err.contains(says) && err.contains("gains.json"), "{err}");
        }
        let missing = read_gains_file(&dir.join("none.json")).unwrap_err();
        assert!(matches!(missing, UrdfError::GainsFile { .. }), "{missing}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[cfg(test)]
#[path = "gains_tree_tests.rs"]
mod tree_tests;
