//! URDF import into a [`Scene`] and URDF export of a scene.
//!
//! Import maps links to bodies (depth-first from the single root link, children in file order),
//! revolute and continuous joints to revolute joints, prismatic joints to prismatic joints
//! (positions in m), fixed joints to welds, `<mimic>` to a [`JointCoupling`], `<dynamics>` to
//! damping and friction loss, and gives every actuated (non-mimic) joint a position servo
//! (see *Joints* below), `spherical` joints to passive [`BallJoint`]s and `floating` joints from
//! the world to free bodies. Planar joints, and floating joints below a moving link, are
//! rejected with a typed error naming the joint. Mesh collision geometry is found as [`resolve_mesh`] describes
//! (`package://` URIs against [`UrdfImportOptions::package_paths`]), loaded by the
//! caller-supplied [`MeshLoader`] and turned into convex hulls.
//!
//! The world: a root link named `world` (the Gazebo/ROS way of fixing a robot's base) is the
//! world itself, not a body. Its children hang from the world through their joints (welded,
//! or moving on a revolute/prismatic joint), its collision geometry becomes static geoms, and
//! its mass is ignored. Any other link whose name is reserved ([`RESERVED_BODY_NAMES`]) is
//! renamed (`world` → `world_link`), with a warning naming both.
//!
//! Import is strict about values URDF defines and repairs only what established loaders repair,
//! with a warning naming the link:
//! - revolute and prismatic joints need a `<limit>` with finite `lower < upper` (the URDF spec
//!   requires `<limit>` on both); missing, empty (`lower = upper`), inverted or NaN/infinite
//!   limits are [`UrdfError::JointLimit`] errors, never silently unlimited;
//! - negative or NaN `effort`, `velocity`, `damping` and `friction` are
//!   [`UrdfError::InvalidJointValue`] errors (an `effort` of 0, missing or infinite means "use
//!   [`UrdfImportOptions::default_force_limit_nm`]", or `default_force_limit_n` on a prismatic
//!   joint);
//! - `<mimic>` joints following each other in a circle are a [`UrdfError::MimicCycle`] error;
//! - masses must be finite, ≥ 0 and at most [`MAX_LINK_MASS_KG`];
//! - massless links and all-zero inertia tensors get an inertia from their collision geometry
//!   (see [`UrdfImportOptions::min_link_mass_kg`]), with a warning when the link moves;
//! - principal moments that violate the triangle inequality are balanced as MuJoCo's
//!   `balanceinertia` does (see [`balance_inertia`]), with a warning.
//!
//! # Joints
//!
//! | URDF type | scene joint | position unit | servo gains |
//! |---|---|---|---|
//! | `revolute` | [`RevoluteJoint`] with its limits | rad | `default_kp_nm_per_rad`, `default_kd_nm_s_per_rad` (derived by default) |
//! | `continuous` | unlimited [`RevoluteJoint`] | rad | same |
//! | `prismatic` | [`PrismaticJoint`] with its limits | m | `default_prismatic_kp_n_per_m`, `default_prismatic_kd_n_s_per_m` (200 N/m, 2 N·s/m) |
//! | `fixed` | [`Joint::Fixed`] | — | — |
//! | `spherical` (PyBullet/Drake extension) | passive [`BallJoint`], limited by `<limit lower="0" upper="MAX"/>` when given | quaternion (`SimState::ball_joints`) | none (passive) |
//! | `floating` (from the world only) | [`Joint::Free`] | pose (`SimState::free_bodies`) | none |
//!
//! Gains per joint: [`UrdfImportOptions::joint_gains`] (a gains file, [`read_gains_file`])
//! first, then the defaults of the table; a gain neither gives is derived from the joint's
//! inertia at the scene's timestep `dt`: `kp = min(I_max·ω², I_min·ω_cap²)`, `kd =
//! 2·√(kp·I_max)` with `ω = 25 rad/s`, `ω_cap = 0.5/dt`, and `I_min`, `I_max` the smallest and
//! largest inertia the joint moves ([`gains`] has the rule and why it is stable on both
//! engines).
//!
//! `effort` is the servo's torque (N·m) or force (N) limit; `velocity` is checked but not
//! enforced (neither engine's position servo has a speed limit).
//!
//! Export writes plain URDF 1.0 text: a `world` link welds the fixed roots, free bodies get
//! `floating` joints, couplings become `<mimic>`, convex hulls become OBJ side files.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat3, DQuat, DVec3};
use inhand_core::inertia::{inertial_from_geoms, symmetric_eigen};
use inhand_core::math::Pose;
use inhand_core::scene::{
    Actuator, BallJoint, Body, ConvexMesh, FreeJoint, Geom, Inertial, Joint, JointCoupling,
    JointKind, PrismaticJoint, RevoluteJoint, Scene, Shape,
};
use thiserror::Error;

/// Errors importing or exporting URDF.
#[derive(Debug, Error)]
pub enum UrdfError {
    /// The URDF file cannot be read.
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The XML is not a valid URDF.
    #[error("malformed URDF: {0}")]
    Parse(String),
    /// The link tree does not have exactly one root.
    #[error("URDF has {count} root links ({names:?}); exactly one is required")]
    RootCount {
        /// Root links found.
        count: usize,
        /// Their names.
        names: Vec<String>,
    },
    /// A joint names a link that does not exist.
    #[error("joint `{joint}` refers to unknown link `{link}`")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// The unknown link name.
        link: String,
    },
    /// A link is the child of several joints.
    #[error("link `{link}` is the child of more than one joint")]
    MultipleParents {
        /// The link.
        link: String,
    },
    /// A joint type other than revolute, continuous, prismatic or fixed.
    #[error("joint `{joint}` has type {kind}, which inhand does not support (revolute, continuous, prismatic and fixed are)")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A `<mimic>` names a joint that does not exist.
    #[error("mimic joint `{joint}` follows unknown joint `{leader}`")]
    UnknownMimic {
        /// The mimic joint.
        joint: String,
        /// The unknown joint it follows.
        leader: String,
    },
    /// A mesh file found nowhere: the URI as written and every directory searched.
    #[error("link `{link}`: mesh `{uri}` not found{}", searched_text(searched))]
    MeshNotFound {
        /// The link the mesh belongs to.
        link: String,
        /// The mesh URI as written.
        uri: String,
        /// Directories searched.
        searched: Vec<PathBuf>,
    },
    /// The `<robot>` element has no name (or an empty one): the scene, its exports and the
    /// cache are named after it.
    #[error("the <robot> element has no name; URDF requires <robot name=\"…\">")]
    UnnamedRobot,
    /// Two links share a name.
    #[error("two links are named `{link}`; link names must be unique")]
    DuplicateLink {
        /// The repeated name.
        link: String,
    },
    /// A mesh file exists but cannot be loaded.
    #[error("link `{link}`: cannot load mesh `{filename}`: {reason}")]
    Mesh {
        /// The link the mesh belongs to.
        link: String,
        /// The mesh file.
        filename: String,
        /// Why loading failed.
        reason: String,
    },
    /// A link value (mass, inertia, size) is out of its domain.
    #[error("link `{link}` has an invalid {what}: {value}")]
    InvalidValue {
        /// The link.
        link: String,
        /// Which value.
        what: &'static str,
        /// The value as written.
        value: String,
    },
    /// A revolute or prismatic joint without a usable `<limit>`: missing, `lower >= upper` or
    /// non-finite.
    #[error("joint `{joint}` ({kind}): {problem}; URDF requires `<limit lower=\"…\" upper=\"…\">` with finite lower < upper on revolute and prismatic joints (use type=\"continuous\" for an unlimited joint)")]
    JointLimit {
        /// The joint.
        joint: String,
        /// `"revolute"` or `"prismatic"`.
        kind: &'static str,
        /// What is wrong with the limit.
        problem: String,
    },
    /// A joint attribute that must be non-negative (effort and velocity, which may be +inf;
    /// damping and friction, which must be finite) or finite (mimic multiplier).
    #[error("joint `{joint}` has an invalid {what}: {value:?} ({requirement})")]
    InvalidJointValue {
        /// The joint.
        joint: String,
        /// Which attribute.
        what: &'static str,
        /// The value.
        value: f64,
        /// The domain it must lie in.
        requirement: &'static str,
    },
    /// `<mimic>` joints that follow each other in a circle: none of them would be actuated.
    #[error("mimic joints form a cycle ({}): every chain of `<mimic>` joints must end at an actuated joint", joints.join(" -> "))]
    MimicCycle {
        /// The joints of the cycle, in order.
        joints: Vec<String>,
    },
    /// A servo gains file that cannot be read or holds invalid values.
    #[error("servo gains file {path}: {reason}")]
    GainsFile {
        /// The gains file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// Gains given for a joint that has no servo (not in the URDF, fixed, or a `<mimic>`).
    #[error("servo gains given for `{joint}`, which has no servo; actuated joints: {actuated}")]
    UnknownGainsJoint {
        /// The joint named in the gains.
        joint: String,
        /// The actuated joints, comma-separated.
        actuated: String,
    },
    /// Servo gains outside their domain (given for a joint, or as an import default).
    #[error("servo gains of joint {joint}: {problem}")]
    InvalidGains {
        /// The joint (or `default`).
        joint: String,
        /// What is wrong.
        problem: String,
    },
    /// An import option outside its domain.
    #[error("import option {what} = {value} ({requirement})")]
    InvalidOption {
        /// The option.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The domain it must lie in.
        requirement: &'static str,
    },
    /// The imported scene failed validation.
    #[error(transparent)]
    Scene(#[from] inhand_core::SceneError),
}

fn searched_text(searched: &[PathBuf]) -> String {
    if searched.is_empty() {
        return " (an absolute path that does not exist)".into();
    }
    let dirs: Vec<String> = searched.iter().map(|d| d.display().to_string()).collect();
    format!(
        " in any of: {} (add the directory that holds it, or its package's parent, with \
         --package-path / UrdfImportOptions::package_paths)",
        dirs.join(", ")
    )
}

/// The name of the URDF link that stands for the world (a root link of that name is the world
/// itself, see the module docs).
pub const WORLD_LINK: &str = "world";

/// Body names no imported link may keep: MuJoCo's world body. A link so named (other than a
/// root `world`, which is the world) is renamed with a warning.
pub const RESERVED_BODY_NAMES: &[&str] = &[crate::mjcf::WORLD_BODY];

/// Largest link mass accepted, kg. Anything heavier in a hand or object model is a unit or typing
/// error (1e5 kg is a loaded truck); it would also wreck every engine's conditioning.
pub const MAX_LINK_MASS_KG: f64 = 1e5;

/// Relative tolerance of the inertia triangle-inequality check: `a + b ≥ c·(1 − tol)`, so
/// exact flat bodies (a disc has `Ixx + Iyy = Izz`) written with rounding are not "repaired".
pub const INERTIA_TRIANGLE_TOLERANCE: f64 = 1e-6;

/// Default bandwidth of derived servos, rad/s (about 4 Hz): see [`gains`].
pub const DEFAULT_SERVO_BANDWIDTH_RAD_S: f64 = 25.0;

/// Default bound on `ω·dt` of derived servos: see [`gains`] for why it is stable on both
/// engines.
pub const DEFAULT_MAX_SERVO_OMEGA_DT: f64 = 0.5;

/// Loads a mesh file referenced by a URDF and returns its convex pieces (object frame, m).
pub type MeshLoader = dyn Fn(&Path, DVec3) -> Result<Vec<ConvexMesh>, String>;

/// Choices URDF does not encode.
#[derive(Clone, Debug)]
pub struct UrdfImportOptions {
    /// World pose of the root link (of the `world` link, when the root is named so).
    pub base_pose: Pose,
    /// Give the root a free joint instead of welding it to the world. With a `world` root, the
    /// links welded to `world` get the free joints; links on moving joints stay jointed.
    pub floating_base: bool,
    /// Servo stiffness for every actuated revolute joint, N·m/rad; `None` derives it from the
    /// joint's inertia ([`gains`]).
    pub default_kp_nm_per_rad: Option<f64>,
    /// Servo damping of revolute joints, N·m·s/rad; `None` derives it ([`gains`]).
    pub default_kd_nm_s_per_rad: Option<f64>,
    /// Torque limit when a revolute joint's `effort` is zero or missing, N·m.
    pub default_force_limit_nm: f64,
    /// Servo stiffness for every actuated prismatic joint, N/m; `None` derives it ([`gains`]).
    pub default_prismatic_kp_n_per_m: Option<f64>,
    /// Servo damping of prismatic joints, N·s/m; `None` derives it ([`gains`]).
    pub default_prismatic_kd_n_s_per_m: Option<f64>,
    /// Force limit when a prismatic joint's `effort` is zero or missing, N.
    pub default_force_limit_n: f64,
    /// Gains of single joints by URDF joint name, before the defaults above (see
    /// [`read_gains_file`]); naming a joint without a servo is an error.
    pub joint_gains: JointGains,
    /// Bandwidth of derived servos at the joint's heaviest load, rad/s: `ω` of the rule in
    /// [`gains`], before the timestep bound.
    pub servo_bandwidth_rad_s: f64,
    /// `ω_cap·dt` of derived servos (dimensionless; `dt` is the scene's physics step): no
    /// derived servo is stiffer than `I_min·ω_cap²` (see [`gains`]).
    pub max_servo_omega_dt: f64,
    /// Damping ratio `ζ` of derived servo damping at the joint's heaviest load (1 =
    /// critically damped).
    pub servo_damping_ratio: f64,
    /// Rotor inertia for every revolute joint (URDF has none), kg·m².
    pub armature_kg_m2: f64,
    /// Reflected drive inertia for every prismatic joint (URDF has none), kg.
    pub prismatic_armature_kg: f64,
    /// Friction of every collision geom.
    pub friction: f64,
    /// Mass given to massless links so every engine accepts them, kg.
    ///
    /// Rule for a link whose mass is below this or whose inertia tensor is all zero (a missing
    /// `<inertial>` reads as both): mass `max(mass, min_link_mass_kg)`, inertia of its collision
    /// geometry at that mass as a uniform solid (a solid sphere of radius 1 cm when it has no
    /// geometry), centre of mass at the geometry's centroid. Links on a moving joint get a
    /// warning naming them; massless helper links welded to their parent are repaired quietly.
    pub min_link_mass_kg: f64,
    /// Stiffness of the elastic coupling used for revolute `<mimic>` joints, N·m/rad.
    pub mimic_stiffness_nm_per_rad: f64,
    /// Its damping, N·m·s/rad.
    pub mimic_damping_nm_s_per_rad: f64,
    /// Stiffness of the coupling of prismatic `<mimic>` joints (the follower is prismatic),
    /// N/m.
    pub mimic_stiffness_n_per_m: f64,
    /// Its damping, N·s/m.
    pub mimic_damping_n_s_per_m: f64,
    /// Directory that relative mesh file names are resolved against (the URDF's directory when
    /// read by [`scene_from_urdf_file`]).
    pub mesh_root: Option<PathBuf>,
    /// Directories searched for `package://PKG/…` URIs (each may hold `PKG/`, or be `PKG`
    /// itself) and, after `mesh_root`, for relative mesh paths. See [`resolve_mesh`].
    pub package_paths: Vec<PathBuf>,
    /// Keep parent and child links apart: no contacts between a link and its parent link,
    /// links welded by fixed joints counting as one, a base welded to the world included (the
    /// convention of URDF simulators; see [`Scene::exclude_parent_child_contacts`]). Adjacent links'
    /// collision meshes usually overlap at the joint; colliding them pushes the joint apart.
    /// Other link pairs collide.
    pub filter_parent: bool,
}

impl Default for UrdfImportOptions {
    fn default() -> Self {
        Self {
            base_pose: Pose::IDENTITY,
            floating_base: false,
            default_kp_nm_per_rad: None,
            default_kd_nm_s_per_rad: None,
            default_force_limit_nm: 1.0,
            default_prismatic_kp_n_per_m: Some(200.0),
            default_prismatic_kd_n_s_per_m: Some(2.0),
            default_force_limit_n: 10.0,
            joint_gains: JointGains::new(),
            servo_bandwidth_rad_s: DEFAULT_SERVO_BANDWIDTH_RAD_S,
            max_servo_omega_dt: DEFAULT_MAX_SERVO_OMEGA_DT,
            servo_damping_ratio: 1.0,
            armature_kg_m2: 0.001,
            prismatic_armature_kg: 0.01,
            friction: 1.0,
            min_link_mass_kg: 1e-3,
            mimic_stiffness_nm_per_rad: 10.0,
            mimic_damping_nm_s_per_rad: 0.05,
            mimic_stiffness_n_per_m: 200.0,
            mimic_damping_n_s_per_m: 1.0,
            mesh_root: None,
            package_paths: Vec::new(),
            filter_parent: true,
        }
    }
}

/// Reads a URDF file; relative mesh paths resolve against the file's directory.
pub fn scene_from_urdf_file(
    path: &Path,
    options: &UrdfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<Scene, UrdfError> {
    let text = std::fs::read_to_string(path).map_err(|source| UrdfError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut options = options.clone();
    if options.mesh_root.is_none() {
        options.mesh_root = path.parent().map(Path::to_path_buf);
    }
    scene_from_urdf(&text, &options, mesh_loader).map_err(|e| match e {
        UrdfError::UnnamedRobot => UrdfError::Parse(format!("{}: {e}", path.display())),
        e => e,
    })
}

/// URDF `rpy` (fixed-axis roll about x, pitch about y, yaw about z) as a quaternion.
pub fn quat_from_rpy(rpy: [f64; 3]) -> DQuat {
    (DQuat::from_rotation_z(rpy[2])
        * DQuat::from_rotation_y(rpy[1])
        * DQuat::from_rotation_x(rpy[0]))
    .normalize()
}

/// Inverse of [`quat_from_rpy`].
pub fn rpy_from_quat(q: DQuat) -> [f64; 3] {
    let (yaw, pitch, roll) = q.to_euler(glam::EulerRot::ZYX);
    [roll, pitch, yaw]
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    Pose::new(DVec3::from_array(p.xyz.0), quat_from_rpy(p.rpy.0))
}

/// Parses URDF text into a scene (validated).
pub fn scene_from_urdf(
    text: &str,
    options: &UrdfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<Scene, UrdfError> {
    if let Some(depth) = xml_depth_exceeds(text, MAX_XML_DEPTH) {
        return Err(UrdfError::Parse(format!(
            "elements nested {depth} deep (at most {MAX_XML_DEPTH}; a URDF needs about 6)"
        )));
    }
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))?;
    if robot.name.trim().is_empty() {
        return Err(UrdfError::UnnamedRobot);
    }
    let mut link_index: HashMap<&str, usize> = HashMap::with_capacity(robot.links.len());
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(UrdfError::DuplicateLink {
                link: l.name.clone(),
            });
        }
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, joint) in robot.joints.iter().enumerate() {
        let find = |link: &str| {
            link_index
                .get(link)
                .copied()
                .ok_or_else(|| UrdfError::UnknownLink {
                    joint: joint.name.clone(),
                    link: link.to_string(),
                })
        };
        let (parent, child) = (find(&joint.parent.link)?, find(&joint.child.link)?);
        if parent_joint[child].replace(ji).is_some() {
            return Err(UrdfError::MultipleParents {
                link: joint.child.link.clone(),
            });
        }
        children[parent].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    if roots.len() != 1 {
        return Err(UrdfError::RootCount {
            count: roots.len(),
            names: roots.iter().map(|&i| robot.links[i].name.clone()).collect(),
        });
    }
    let root = roots[0];
    let world_root = robot.links[root].name == WORLD_LINK;
    let body_names = body_names(&robot.links, world_root.then_some(root));

    let mut scene = Scene::new(robot.name.clone());
    let mut body_of_link: HashMap<usize, usize> = HashMap::new();
    let child_link = |ji: usize| link_index[robot.joints[ji].child.link.as_str()];
    // Depth-first in file order, so joints keep the order a URDF author expects.
    let mut stack: Vec<usize> = if world_root {
        import_world_link(&robot.links[root], &mut scene, options, mesh_loader)?;
        children[root]
            .iter()
            .rev()
            .map(|&ji| child_link(ji))
            .collect()
    } else {
        vec![root]
    };
    while let Some(link_i) = stack.pop() {
        let link = &robot.links[link_i];
        let name = &body_names[link_i];
        let free = |pose_in_parent: Pose| {
            (
                None,
                pose_in_parent,
                Joint::Free(FreeJoint {
                    name: format!("{name}_free"),
                    damping: 0.0,
                }),
            )
        };
        let (parent, pose_in_parent, joint) = match parent_joint[link_i] {
            None if options.floating_base => free(options.base_pose),
            None => (None, options.base_pose, Joint::Fixed),
            Some(ji) => {
                let j = &robot.joints[ji];
                let parent_link = link_index[j.parent.link.as_str()];
                let joint = import_joint(j, options)?;
                if world_root && parent_link == root {
                    // Hung from the world: the world link's frame is `base_pose`.
                    let pose = options.base_pose.compose(&pose_of(&j.origin));
                    match joint {
                        Joint::Fixed if options.floating_base => free(pose),
                        joint => (None, pose, joint),
                    }
                } else {
                    (Some(body_of_link[&parent_link]), pose_of(&j.origin), joint)
                }
            }
        };
        let geoms = import_collisions(link, name, options, mesh_loader)?;
        let moving = !matches!(joint, Joint::Fixed);
        let inertial = import_inertial(link, &geoms, options, moving)?;
        let body = scene.add_body(Body {
            name: name.clone(),
            parent,
            pose_in_parent,
            joint,
            geoms,
            inertial,
            sites: Vec::new(),
        });
        body_of_link.insert(link_i, body);
        for &ji in children[link_i].iter().rev() {
            stack.push(child_link(ji));
        }
    }
    add_actuators_and_couplings(&mut scene, &robot.joints, options)?;
    gains::assign_gains(&mut scene, options)?;
    if options.filter_parent {
        scene.exclude_parent_child_contacts(true);
    }
    scene.validate()?;
    Ok(scene)
}

/// The body name of every link: its own, except that reserved names are replaced by the first
/// free `NAME_link`, `NAME_link2`, … (with a warning). `world_root` keeps its name: it becomes
/// the world, not a body.
fn body_names(links: &[urdf_rs::Link], world_root: Option<usize>) -> Vec<String> {
    let taken: std::collections::HashSet<&str> = links.iter().map(|l| l.name.as_str()).collect();
    let mut assigned: std::collections::HashSet<String> = Default::default();
    links
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if Some(i) == world_root || !RESERVED_BODY_NAMES.contains(&l.name.as_str()) {
                return l.name.clone();
            }
            let name = (1..)
                .map(|k| match k {
                    1 => format!("{}_link", l.name),
                    k => format!("{}_link{k}", l.name),
                })
                .find(|n| !taken.contains(n.as_str()) && !assigned.contains(n))
                .unwrap_or_else(|| format!("{}_link", l.name));
            log::warn!(
                "link `{}` has a reserved name (the world body's): imported as body `{name}`",
                l.name
            );
            assigned.insert(name.clone());
            name
        })
        .collect()
}

/// The root link `world` is the world: its collision geometry becomes static geoms (placed by
/// `base_pose`), its mass properties are ignored (with a warning when it has mass).
fn import_world_link(
    link: &urdf_rs::Link,
    scene: &mut Scene,
    options: &UrdfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<(), UrdfError> {
    let mass = link.inertial.mass.value;
    if mass != 0.0 {
        log::warn!(
            "root link `{}` is the world: its mass ({mass:?} kg) and inertia are ignored",
            link.name
        );
    }
    for mut geom in import_collisions(link, &link.name, options, mesh_loader)? {
        geom.pose = options.base_pose.compose(&geom.pose);
        scene.static_geoms.push(geom);
    }
    Ok(())
}

mod checks;
mod export;
pub mod gains;
mod joints;
mod links;
mod meshes;
pub use checks::MAX_XML_DEPTH;
use checks::{check_mimic_cycles, limits_of, non_negative, xml_depth_exceeds};
pub use export::{scene_to_urdf, UrdfExport, UNLIMITED_PRISMATIC_RANGE_M};
pub use gains::{
    gains_from_json, joint_inertia_ranges, joint_inertias, read_gains_file, JointGains, ServoGains,
};
use joints::{add_actuators_and_couplings, import_joint};
pub use links::{balance_inertia, cylinder_hull};
use links::{import_collisions, import_inertial};
pub use meshes::{load_mesh_hulls, resolve_mesh};

#[cfg(test)]
mod robot_tests;
#[cfg(test)]
mod tests;
