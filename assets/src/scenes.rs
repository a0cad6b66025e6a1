//! Scene builders shared by tasks, tests, benchmarks and the CLI: hand + object (+ table).

use glam::DVec3;
use inhand_core::inertia::inertial_from_geoms;
use inhand_core::math::Pose;
use inhand_core::scene::{Body, BodyId, FreeJoint, Geom, Joint, Scene, Shape};

use crate::shadow_hand::{add_shadow_hand, collision, default_physics, HandMount, HandOptions};

/// Distance from the hand base down to the table top in the palm-down tasks, m (paper: 0.12).
pub const TABLE_BELOW_BASE_M: f64 = 0.12;

/// Name of the loose object body in built-in scenes.
pub const OBJECT_BODY: &str = "object";
/// Name of the table geom.
pub const TABLE_GEOM: &str = "table";

/// A loose object: its collision shapes (object frame), mass and starting pose.
#[derive(Clone, Debug)]
pub struct ObjectSpec {
    /// Body name (geoms are named `{name}_geom{i}`, the free joint `{name}_free`).
    pub name: String,
    /// Collision shapes with their poses in the object frame.
    pub shapes: Vec<(Shape, Pose)>,
    /// Total mass, kg.
    pub mass_kg: f64,
    /// Friction coefficient of every geom.
    pub friction: f64,
    /// World pose at rest (the body's `pose_in_parent`).
    pub initial_pose: Pose,
}

impl ObjectSpec {
    /// A cube with side `side_m` (the paper's "block").
    pub fn cube(side_m: f64, mass_kg: f64, initial_pose: Pose) -> Self {
        Self {
            name: OBJECT_BODY.to_string(),
            shapes: vec![(
                Shape::Box {
                    half_extents_m: DVec3::splat(side_m / 2.0),
                },
                Pose::IDENTITY,
            )],
            mass_kg,
            friction: 1.0,
            initial_pose,
        }
    }
}

/// Appends a free-floating object and returns its body id.
pub fn add_object(scene: &mut Scene, object: &ObjectSpec) -> BodyId {
    let geoms: Vec<Geom> = object
        .shapes
        .iter()
        .enumerate()
        .map(|(i, (shape, pose))| {
            let mut g = Geom::new(
                format!("{}_geom{i}", object.name),
                shape.clone(),
                *pose,
                object.friction,
            );
            g.collision_group = collision::OBJECT;
            g.collision_mask = collision::OBJECT_MASK;
            g
        })
        .collect();
    let inertial = inertial_from_geoms(&geoms, object.mass_kg, 0.02);
    scene.add_body(Body {
        name: object.name.clone(),
        parent: None,
        pose_in_parent: object.initial_pose,
        joint: Joint::Free(FreeJoint {
            name: format!("{}_free", object.name),
            damping: 0.0,
        }),
        geoms,
        inertial,
        sites: Vec::new(),
    })
}

/// Adds a static table whose top is `below_base_m` under the hand base (world z = 0).
pub fn add_table(scene: &mut Scene, below_base_m: f64) {
    let half = DVec3::new(0.3, 0.3, 0.02);
    let mut g = Geom::new(
        TABLE_GEOM,
        Shape::Box {
            half_extents_m: half,
        },
        Pose::from_position(DVec3::new(0.05, 0.0, -below_base_m - half.z)),
        1.0,
    );
    g.collision_group = collision::STATIC;
    g.collision_mask = collision::STATIC_MASK;
    scene.static_geoms.push(g);
}

/// What to put in a hand scene.
#[derive(Clone, Debug)]
pub struct HandSceneConfig {
    /// Hand model options (mount, friction, couplings).
    pub hand: HandOptions,
    /// The loose object, if any.
    pub object: Option<ObjectSpec>,
    /// Whether to add the table [`TABLE_BELOW_BASE_M`] below the hand base.
    pub table: bool,
}

impl HandSceneConfig {
    /// Palm up, a 5 cm 0.1 kg cube resting 13 cm above the hand base, no table.
    pub fn palm_up_with_cube() -> Self {
        Self {
            hand: HandOptions::default(),
            object: Some(ObjectSpec::cube(
                0.05,
                0.1,
                Pose::from_position(DVec3::new(0.075, 0.0, 0.13)),
            )),
            table: false,
        }
    }
}

/// The hand (and optionally an object and a table) as one scene with the default physics.
pub fn hand_scene(config: &HandSceneConfig) -> Scene {
    let mut scene = Scene::new(match (config.hand.mount, config.table) {
        (HandMount::PalmUp, _) => "hand_up",
        (HandMount::PalmDown, true) => "hand_down_table",
        (HandMount::PalmDown, false) => "hand_down_air",
    });
    scene.options = default_physics();
    add_shadow_hand(&mut scene, &config.hand);
    if let Some(object) = &config.object {
        add_object(&mut scene, object);
    }
    if config.table {
        add_table(&mut scene, TABLE_BELOW_BASE_M);
    }
    scene
}
