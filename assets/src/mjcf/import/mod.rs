//! MJCF (MuJoCo XML) import into a [`Scene`]: the subset that common hand and arm models use.
//!
//! # Why not `mjcf-rs`
//!
//! `mjcf-rs` 0.36.1 (crates.io, from the rapier authors) was evaluated: it resolves
//! `<include>`, `<default>` inheritance, angle units and `eulerseq`, but its typed model keeps
//! no source positions (no error or element can name its line), it skips every element and
//! attribute it does not know without a word (`_ => {}` throughout its loader, so an
//! unsupported `<equality>` or joint `stiffness` would silently change the robot), and its
//! `<tendon><fixed>` drops `stiffness`, `damping` and `springlength`, which is how couplings
//! (and `inhand export`'s own files) are written. So the importer reads the XML with
//! quick-xml (the reader urdf-rs uses), into an element tree that keeps lines, and applies the
//! MJCF rules itself.
//!
//! # What is read
//!
//! | MJCF | scene |
//! |---|---|
//! | `<compiler angle meshdir assetdir eulerseq autolimits inertiafromgeom boundmass boundinertia>` | angles to rad, mesh search, frames, limits, mass rules |
//! | `<option timestep gravity iterations density viscosity>`, `<flag filterparent gravity contact limit equality frictionloss passive constraint>` | [`PhysicsOptions`] (substeps from [`MjcfImportOptions::substeps`]), parent filter, parts switched off |
//! | `<default>` classes, nested, `class` / `childclass` | values per element kind ([`defaults`]) |
//! | `<body pos quat/axisangle/euler/xyaxes/zaxis childclass>` | [`Body`]; no joint = welded |
//! | `<joint type="hinge">` / `type="slide"` | [`RevoluteJoint`] / [`PrismaticJoint`] (`range`, `limited`, `damping`, `armature`, `frictionloss`) |
//! | `<joint type="ball">` | passive [`BallJoint`] (`range="0 MAX"` when limited, `damping`, `armature`, `frictionloss`); no actuator may drive it |
//! | `<freejoint>`, `type="free"` | [`Joint::Free`] (bodies directly in `<worldbody>` only) |
//! | `<geom>` sphere, capsule, box, cylinder, ellipsoid, mesh, plane and hfield (world only) | [`Shape`]s; cylinders and ellipsoids as convex hulls, meshes as convex pieces |
//! | `<asset><hfield size>` with `nrow ncol elevation` inline, or a PNG or binary `file` | [`inhand_core::scene::Shape::HeightField`] (`hfield` module: normalization and row order as MuJoCo's) |
//! | `<inertial>` or the geoms' mass properties | [`Inertial`] (see *Mass* below) |
//! | `<site>` | [`Site`] |
//! | `<actuator><position>` (`kp`, `kv`, `ctrlrange`, `forcerange`, `gear`) on a joint or a fixed `tendon` | [`Actuator`] |
//! | `<actuator><motor>` | a position servo with derived gains (with a warning, see below) |
//! | `<tendon><fixed>` of two joints with `stiffness` | [`JointCoupling`] |
//! | `<tendon><fixed>` with a `range` (limited) | `Scene::tendon_limits` |
//! | joint `stiffness`, `springref` on hinges and slides | `Scene::joint_springs` |
//! | `<equality>` `joint`, `connect`, `weld` | `Scene::equalities` |
//!
//! Frames: a hinge's or ball joint's `pos` (its anchor) becomes the body's origin (the body frame is moved
//! there and everything in it shifted back), since a scene hinge turns about the body origin.
//! A slide's `pos` does not matter. Several joints in one body act in order, each in the frame
//! the ones before it moved (MuJoCo's rule): all but the last become massless helper bodies
//! named `BODY/JOINT`, so joint space keeps MuJoCo's joint order.
//!
//! Units: hinge `range` and the angles of `axisangle`/`euler` follow `<compiler angle>`
//! (MuJoCo's default is degrees); `ctrlrange` is taken as written (rad on hinges, m on
//! slides), as MuJoCo does.
//!
//! Collision: `contype` → `collision_group`, `conaffinity` → `collision_mask` (the bit
//! patterns). Under MuJoCo's own rule parent and child bodies never collide unless `<flag
//! filterparent="disable">`: those pairs, and every `<contact><exclude body1 body2>`, become
//! `Scene::collision_excludes` ([`filter`]), which every backend honours. Geoms with `contype =
//! conaffinity = 0` are visual: they add mass, not collision shapes. `<pair>` is skipped with a
//! warning.
//!
//! `<include file>` pastes the included `<mujoco>` file's children in place, at any depth,
//! relative to the model's directory ([`include`]); errors inside name the file.
//!
//! # Mass
//!
//! A body with an `<inertial>` uses it (unless `inertiafromgeom="true"`). Otherwise (unless
//! `inertiafromgeom="false"`) its mass properties are the sum of its geoms' (visual ones
//! included, as MuJoCo does): each geom's `mass`, else `density` (default 1000 kg/m³) × its
//! volume, as a uniform solid. A body that ends up lighter than
//! [`MjcfImportOptions::min_body_mass_kg`] gets that mass with the inertia of its collision
//! geometry (the URDF importer's repair; a warning when it moves), and principal moments
//! violating the triangle inequality are balanced ([`balance_inertia`]) with a warning.
//! `boundmass` and `boundinertia` are applied as lower bounds.
//!
//! # Actuators
//!
//! Position servos: `kp` (default 1) and `kv` (default 0) as written; with `gear g` the
//! servo on the joint is `kp·g²`, `kv·g²`, targets `ctrlrange / g`, force limit
//! `g·forcerange`. The force limit is `forcerange` (symmetric), else the joint's
//! `actuatorfrcrange`, else [`MjcfImportOptions::unlimited_force`]. Targets are `ctrlrange`
//! when limited, else the joint range, else ±2π rad (±1 m).
//!
//! A `<motor>` is a torque source, which scene actuators are not: it becomes a position servo
//! with the URDF importer's derived gains ([`crate::urdf::gains`], from the joint's inertia at
//! the scene's timestep) and the force limit `|gear|·max|ctrlrange|` (or its `forcerange`).
//! Other actuator kinds, and actuators on tendons or sites, are errors.
//!
//! # Skipped (documented) and rejected
//!
//! Skipped: `<size>`, `<statistic>`, `<visual>`, `<sensor>`, `<keyframe>`, `<custom>`,
//! `<extension>`, `<contact><pair>`; textures, materials and other non-mesh assets; `camera` and
//! `light`; visual and solver-tuning attributes (`rgba`, `material`, `group`, `solref`,
//! `solimp`, `margin`, `condim`, …; see `xml::IGNORED_EVERYWHERE`). Everything else —
//! spatial tendons, tendon friction, actuators on ball joints, motors on tendons,
//! `<composite>`, unknown attributes — is an [`MjcfError`] naming the element and its line.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use inhand_core::scene::{Joint, PhysicsOptions, Scene};
use thiserror::Error;

#[cfg(doc)]
use crate::urdf::balance_inertia;
#[cfg(doc)]
use inhand_core::scene::{
    Actuator, BallJoint, Body, Inertial, JointCoupling, PrismaticJoint, RevoluteJoint, Shape, Site,
};

mod actuators;
mod bodies;
pub mod defaults;
mod equality;
pub mod filter;
mod frames;
mod geoms;
mod hfield;
mod include;
mod xml;

pub use crate::urdf::MeshLoader;
pub use xml::MAX_MJCF_DEPTH;

/// Errors importing MJCF. Every error about the document names the line.
#[derive(Debug, Error)]
pub enum MjcfError {
    /// The MJCF file cannot be read.
    #[error("cannot read MJCF file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The XML is malformed.
    #[error("malformed MJCF at line {line}: {message}")]
    Xml {
        /// Line of the error.
        line: usize,
        /// The parser's message.
        message: String,
    },
    /// An element the importer does not handle.
    #[error("unsupported element <{element}> at line {line}{hint}")]
    UnsupportedElement {
        /// Element name.
        element: String,
        /// Its line.
        line: usize,
        /// Empty, or `": why"`.
        hint: String,
    },
    /// An attribute the importer does not handle.
    #[error("unsupported attribute `{attribute}` on <{element}> at line {line}")]
    UnsupportedAttribute {
        /// Element name.
        element: String,
        /// Attribute name.
        attribute: String,
        /// Its line.
        line: usize,
    },
    /// An attribute value that cannot be parsed or is out of its domain.
    #[error("<{element} {attribute}=\"{value}\"> at line {line}: {reason}")]
    InvalidValue {
        /// Element name.
        element: String,
        /// Attribute name.
        attribute: String,
        /// The value as written.
        value: String,
        /// Its line.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// An element uses a default class that is not defined.
    #[error("<{element}> at line {line} uses unknown default class `{class}`")]
    UnknownClass {
        /// The class name.
        class: String,
        /// Element name.
        element: String,
        /// Its line.
        line: usize,
    },
    /// An element names a body, joint, mesh … that does not exist.
    #[error("<{element}> at line {line} refers to unknown {kind} `{name}`")]
    UnknownReference {
        /// Element name.
        element: String,
        /// Kind of the item referred to.
        kind: &'static str,
        /// The unknown name.
        name: String,
        /// Its line.
        line: usize,
    },
    /// A mesh file found in none of the searched directories.
    #[error("mesh `{mesh}` (line {line}): file `{file}` not found (searched: {})", searched.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "))]
    MeshNotFound {
        /// The mesh asset's name.
        mesh: String,
        /// The file as written.
        file: String,
        /// Line of the `<mesh>`.
        line: usize,
        /// Directories searched.
        searched: Vec<PathBuf>,
    },
    /// A mesh file that cannot be loaded or used.
    #[error("mesh `{mesh}` (line {line}): {reason}")]
    Mesh {
        /// The mesh asset's name.
        mesh: String,
        /// Line of the `<mesh>`.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// The document's structure is wrong (misplaced or missing elements).
    #[error("MJCF at line {line}: {message}")]
    Structure {
        /// Line of the error.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// An error inside a file read by `<include>` (its lines are that file's).
    #[error("in included file {file}: {source}")]
    Included {
        /// The included file.
        file: PathBuf,
        /// The error inside it.
        source: Box<MjcfError>,
    },
    /// An import option outside its domain.
    #[error("import option {what} = {value} must be finite and > 0")]
    InvalidOption {
        /// The option.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The imported scene failed validation.
    #[error(transparent)]
    Scene(#[from] inhand_core::SceneError),
}

/// Choices MJCF does not encode.
#[derive(Clone, Debug)]
pub struct MjcfImportOptions {
    /// Physics steps per control step.
    pub substeps: u32,
    /// Solver iterations; `None` takes `<option iterations>` or the scene default (4).
    pub solver_iterations: Option<u32>,
    /// Force limit of servos MJCF leaves unlimited, N·m on hinges and N on slides.
    pub unlimited_force: f64,
    /// Bandwidth of the servo a `<motor>` becomes, rad/s (see [`crate::urdf::gains`]).
    pub servo_bandwidth_rad_s: f64,
    /// `ω_cap·dt` bound of those servos.
    pub max_servo_omega_dt: f64,
    /// Their damping ratio.
    pub servo_damping_ratio: f64,
    /// Lightest body accepted, kg (see *Mass* in the module docs).
    pub min_body_mass_kg: f64,
    /// Directory of the MJCF file: `meshdir` and mesh files are relative to it.
    pub model_dir: Option<PathBuf>,
    /// Further directories searched for mesh files (after the mesh directory).
    pub package_paths: Vec<PathBuf>,
}

impl Default for MjcfImportOptions {
    fn default() -> Self {
        Self {
            substeps: 2,
            solver_iterations: None,
            unlimited_force: 1e4,
            servo_bandwidth_rad_s: crate::urdf::DEFAULT_SERVO_BANDWIDTH_RAD_S,
            max_servo_omega_dt: crate::urdf::DEFAULT_MAX_SERVO_OMEGA_DT,
            servo_damping_ratio: 1.0,
            min_body_mass_kg: 1e-3,
            model_dir: None,
            package_paths: Vec::new(),
        }
    }
}

/// Reads an MJCF file; mesh files resolve against its directory.
pub fn scene_from_mjcf_file(
    path: &Path,
    options: &MjcfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<Scene, MjcfError> {
    let text = std::fs::read_to_string(path).map_err(|source| MjcfError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut options = options.clone();
    if options.model_dir.is_none() {
        options.model_dir = path.parent().map(Path::to_path_buf);
    }
    scene_from_mjcf(&text, &options, mesh_loader)
}

/// Everything the element readers share.
struct Ctx<'a> {
    pub compiler: frames::Compiler,
    pub defaults: defaults::Defaults,
    pub meshes: geoms::MeshAssets,
    pub options: &'a MjcfImportOptions,
    pub mesh_loader: Option<&'a MeshLoader>,
    /// `actuatorfrcrange` of joints that have one: joint name → limit.
    pub joint_force_limits: std::cell::RefCell<HashMap<String, f64>>,
    /// How far each body's frame moved from its MJCF frame (to its hinge's anchor), m: points
    /// given in a body's MJCF frame shift back by it.
    pub body_frame_shift_m: std::cell::RefCell<HashMap<String, glam::DVec3>>,
    /// Joint `stiffness`/`springref` of hinges and slides, in joint order.
    pub joint_springs: std::cell::RefCell<Vec<inhand_core::scene::JointSpring>>,
    /// Every named fixed tendon's terms, for the actuators that drive one.
    pub fixed_tendons: std::cell::RefCell<HashMap<String, Vec<inhand_core::scene::TendonTerm>>>,
}

/// Top-level elements skipped without a word (nothing in them is physics the scene holds).
const SKIPPED_SECTIONS: &[&str] = &[
    "size",
    "statistic",
    "visual",
    "sensor",
    "keyframe",
    "custom",
    "extension",
];

/// Parses MJCF text into a scene (validated).
pub fn scene_from_mjcf(
    text: &str,
    options: &MjcfImportOptions,
    mesh_loader: Option<&MeshLoader>,
) -> Result<Scene, MjcfError> {
    let mut root = xml::parse(text)?;
    if root.name != "mujoco" {
        return Err(MjcfError::Structure {
            line: root.line,
            message: format!("the root element is <{}>, not <mujoco>", root.name),
        });
    }
    include::expand(&mut root, options.model_dir.as_deref())?;
    let top = xml::Attrs::new(&root, None);
    let name = top.str("model").unwrap_or("mjcf").to_string();
    top.finish(&[])?;
    let sections = |tag: &str| -> Vec<&xml::Element> {
        root.children.iter().filter(|c| c.name == tag).collect()
    };
    let mut compiler = frames::Compiler::default();
    for c in sections("compiler") {
        compiler.apply(c)?;
    }
    let defaults = defaults::Defaults::read(&sections("default"))?;
    let mut scene = Scene::new(name);
    scene.options = PhysicsOptions {
        timestep_s: 0.002,
        substeps: options.substeps,
        ..PhysicsOptions::default()
    };
    let mut filter_parent = true;
    let mut disabled = DisabledPhysics::default();
    for o in sections("option") {
        read_option(o, &mut scene.options, &mut filter_parent, &mut disabled)?;
    }
    if let Some(n) = options.solver_iterations {
        scene.options.solver_iterations = n;
    }
    let model_dir = options.model_dir.clone();
    let meshes = geoms::MeshAssets::read(&sections("asset"), &compiler, model_dir.as_deref())?;
    let ctx = Ctx {
        compiler,
        defaults,
        meshes,
        options,
        mesh_loader,
        joint_force_limits: Default::default(),
        joint_springs: Default::default(),
        body_frame_shift_m: Default::default(),
        fixed_tendons: Default::default(),
    };
    let mut motors = Vec::new();
    let mut contact_sections = Vec::new();
    for child in &root.children {
        match child.name.as_str() {
            "compiler" | "default" | "option" | "asset" => {}
            "worldbody" => bodies::read_worldbody(&ctx, child, &mut scene)?,
            "tendon" => actuators::read_tendons(&ctx, child, &mut scene)?,
            "actuator" => motors.extend(actuators::read_actuators(&ctx, child, &mut scene)?),
            "contact" => contact_sections.push(child),
            "equality" if disabled.equality => {}
            "equality" => equality::read_equalities(&ctx, child, &mut scene)?,
            s if SKIPPED_SECTIONS.contains(&s) => {}
            other => {
                return Err(MjcfError::UnsupportedElement {
                    element: other.to_string(),
                    line: child.line,
                    hint: String::new(),
                })
            }
        }
    }
    let excludes = filter::read_excludes(&contact_sections, &scene)?;
    scene.joint_springs = ctx.joint_springs.take();
    filter::apply_contact_filters(&mut scene, filter_parent, &excludes);
    disabled.apply(&mut scene);
    actuators::derive_motor_gains(&mut scene, &motors, options)?;
    scene.validate()?;
    Ok(scene)
}

/// The parts of the physics an `<option><flag …="disable">` turns off that the importer can
/// express exactly in the scene.
#[derive(Debug, Default)]
struct DisabledPhysics {
    /// No gravity: the scene's gravity is zero.
    gravity: bool,
    /// No contacts: every geom's collision bits are zero.
    contact: bool,
    /// No joint limits: every joint range is removed.
    limit: bool,
    /// No equality constraints: `<equality>` sections are skipped.
    equality: bool,
    /// No friction loss: every joint's is zero.
    frictionloss: bool,
    /// No passive forces: no joint damping, joint springs, tendon springs (couplings) or
    /// fluid forces.
    passive: bool,
}

impl DisabledPhysics {
    fn set(&mut self, key: &str, disabled: bool) {
        match key {
            "gravity" => self.gravity = disabled,
            "contact" => self.contact = disabled,
            "limit" => self.limit = disabled,
            "equality" => self.equality = disabled,
            "frictionloss" => self.frictionloss = disabled,
            "passive" => self.passive = disabled,
            // MuJoCo's `constraint` switches the whole constraint solver off: contacts,
            // limits, equalities and friction loss.
            _ => {
                for key in ["contact", "limit", "equality", "frictionloss"] {
                    self.set(key, disabled);
                }
            }
        }
    }

    fn apply(&self, scene: &mut Scene) {
        if self.gravity {
            scene.options.gravity_m_s2 = glam::DVec3::ZERO;
        }
        if self.contact {
            let geoms = scene.bodies.iter_mut().flat_map(|b| b.geoms.iter_mut());
            for g in geoms.chain(scene.static_geoms.iter_mut()) {
                g.collision_group = 0;
                g.collision_mask = 0;
            }
        }
        if self.limit {
            scene.tendon_limits.clear();
        }
        if self.passive {
            scene.joint_springs.clear();
            scene.couplings.clear();
            scene.options.fluid_density_kg_m3 = 0.0;
            scene.options.fluid_viscosity_pa_s = 0.0;
        }
        for body in &mut scene.bodies {
            match &mut body.joint {
                Joint::Revolute(j) => {
                    if self.limit {
                        j.range_rad = None;
                    }
                    if self.passive {
                        j.damping_nm_s_per_rad = 0.0;
                    }
                    if self.frictionloss {
                        j.friction_loss_nm = 0.0;
                    }
                }
                Joint::Prismatic(j) => {
                    if self.limit {
                        j.range_m = None;
                    }
                    if self.passive {
                        j.damping_n_s_per_m = 0.0;
                    }
                    if self.frictionloss {
                        j.friction_loss_n = 0.0;
                    }
                }
                Joint::Ball(j) => {
                    if self.limit {
                        j.max_angle_rad = None;
                    }
                    if self.passive {
                        j.damping_nm_s_per_rad = 0.0;
                    }
                    if self.frictionloss {
                        j.friction_loss_nm = 0.0;
                    }
                }
                Joint::Free(j) => {
                    if self.passive {
                        j.damping = 0.0;
                    }
                }
                Joint::Fixed => {}
            }
        }
    }
}

/// `<option>` and its `<flag>`.
fn read_option(
    el: &xml::Element,
    options: &mut PhysicsOptions,
    filter_parent: &mut bool,
    disabled: &mut DisabledPhysics,
) -> Result<(), MjcfError> {
    let a = xml::Attrs::new(el, None);
    if let Some(dt) = a.float("timestep")? {
        if dt <= 0.0 {
            return Err(a.invalid("timestep", "must be > 0"));
        }
        options.timestep_s = dt;
    }
    if let Some(g) = a.array::<3>("gravity")? {
        options.gravity_m_s2 = glam::DVec3::from_array(g);
    }
    if let Some(n) = a.int("iterations")? {
        options.solver_iterations = u32::try_from(n)
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| a.invalid("iterations", "must be a positive integer"))?;
    }
    options.fluid_density_kg_m3 = a.non_negative("density", 0.0)?;
    options.fluid_viscosity_pa_s = a.non_negative("viscosity", 0.0)?;
    if a.floats("wind")?
        .is_some_and(|v| v.iter().any(|&x| x != 0.0))
    {
        return Err(a.invalid("wind", "wind is not supported (density and viscosity are)"));
    }
    a.finish(&[
        "integrator",
        "cone",
        "impratio",
        "tolerance",
        "ls_tolerance",
        "noslip_tolerance",
        "ccd_tolerance",
        "mpr_tolerance",
        "solver",
        "jacobian",
        "ls_iterations",
        "noslip_iterations",
        "ccd_iterations",
        "mpr_iterations",
        "sdf_iterations",
        "sdf_initpoints",
        "magnetic",
        "o_margin",
        "o_solref",
        "o_solimp",
        "o_friction",
        "collision",
        "apirate",
        "actuatorgroupdisable",
        "sleep_tolerance",
    ])?;
    for child in &el.children {
        if child.name != "flag" {
            return Err(MjcfError::UnsupportedElement {
                element: child.name.clone(),
                line: child.line,
                hint: String::new(),
            });
        }
        let f = xml::Attrs::new(child, None);
        if let Some(v) = f.keyword("filterparent", &["enable", "disable"])? {
            *filter_parent = v == "enable";
        }
        for key in [
            "gravity",
            "contact",
            "limit",
            "equality",
            "frictionloss",
            "passive",
            "constraint",
        ] {
            if let Some(v) = f.keyword(key, &["enable", "disable"])? {
                disabled.set(key, v == "disable");
            }
        }
        // The remaining flags tune MuJoCo's solver or its bookkeeping.
        let read: Vec<&str> = child.attrs.iter().map(|(k, _)| k.as_str()).collect();
        f.finish(&read)?;
    }
    Ok(())
}
