//! The 24-DoF Shadow Dexterous Hand, built in code from the published figures.
//!
//! Joint naming follows the figures: for the four fingers J3 (abduction), J2 (proximal
//! flexion), J1 (middle flexion) and J0 (distal flexion); LFJ4 is the little-finger
//! metacarpal; the thumb has THJ4…THJ0; the wrist WRJ1 (deviation) and WRJ0 (flexion).
//! 20 actuators: each finger's J0 has none and follows J1 through a [`JointCoupling`]
//! (ratio 0.00805/0.00705 from the figures' fixed tendons), modelled as a stiff
//! spring-damper tendon with reaction, identically on every backend.
//!
//! Frames: the palm body's frame is the *hand base*. Fingers extend along its +z and curl
//! towards −y, so −y is the palm normal. [`HandMount`] places the hand base at the world
//! origin with the palm facing up or down and the fingers pointing along world +x.

use glam::{DMat3, DQuat, DVec3};
use inhand_core::inertia::inertial_from_geoms;
use inhand_core::math::{quat_from_wxyz, Pose};
use inhand_core::scene::{
    Actuator, Body, BodyId, Geom, Joint, JointCoupling, RevoluteJoint, Scene, Shape, Site,
};

use crate::shadow_hand_figures::{PrimitiveFigures, ACTUATORS, COUPLINGS, LINKS};

/// Collision group bits used by the built-in scenes.
pub mod collision {
    /// Hand links: collide with objects and the table, not with each other.
    pub const HAND: u32 = 1 << 0;
    /// Loose objects: collide with the hand, other objects and the table.
    pub const OBJECT: u32 = 1 << 1;
    /// Static geometry (table, floor): collides with the hand and objects.
    pub const STATIC: u32 = 1 << 2;
    /// Mask of hand geoms: objects and static geometry.
    pub const HAND_MASK: u32 = OBJECT | STATIC;
    /// Mask of object geoms: everything.
    pub const OBJECT_MASK: u32 = HAND | OBJECT | STATIC;
    /// Mask of static geoms: the hand and objects.
    pub const STATIC_MASK: u32 = HAND | OBJECT;
}

/// Which way the palm faces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HandMount {
    /// Palm normal along world +z (the paper's "hand facing up" task).
    PalmUp,
    /// Palm normal along world −z (the "hand facing down" tasks).
    PalmDown,
}

impl HandMount {
    /// World orientation of the hand base (palm frame).
    pub fn base_rotation(self) -> DQuat {
        // Columns: where the palm frame's x, y, z axes point in the world.
        let m = match self {
            HandMount::PalmUp => DMat3::from_cols(
                DVec3::new(0.0, -1.0, 0.0),
                DVec3::new(0.0, 0.0, -1.0),
                DVec3::X,
            ),
            HandMount::PalmDown => DMat3::from_cols(DVec3::Y, DVec3::Z, DVec3::X),
        };
        DQuat::from_mat3(&m).normalize()
    }
}

/// Tunable modelling choices that the figures do not fix.
#[derive(Clone, Debug)]
pub struct HandOptions {
    /// Which way the palm faces.
    pub mount: HandMount,
    /// Friction of every hand geom.
    pub friction: f64,
    /// Coupling spring stiffness, N·m/rad.
    pub coupling_stiffness_nm_per_rad: f64,
    /// Coupling damping, N·m·s/rad.
    pub coupling_damping_nm_s_per_rad: f64,
}

impl Default for HandOptions {
    fn default() -> Self {
        Self {
            mount: HandMount::PalmUp,
            friction: 1.0,
            coupling_stiffness_nm_per_rad: 10.0,
            coupling_damping_nm_s_per_rad: 0.05,
        }
    }
}

/// Names of the five fingertip sites, thumb last.
pub const FINGERTIP_SITES: [&str; 5] = ["fftip", "mftip", "rftip", "lftip", "thtip"];
/// Name of the palm-centre site.
pub const PALM_SITE: &str = "palm_centre";
/// Name of the hand-base body (the palm).
pub const HAND_BASE_BODY: &str = "palm";

/// Physics settings used by the built-in scenes: 240 Hz physics, 4 substeps → 60 Hz control.
pub fn default_physics() -> inhand_core::scene::PhysicsOptions {
    inhand_core::scene::PhysicsOptions {
        timestep_s: 1.0 / 240.0,
        substeps: 4,
        gravity_m_s2: DVec3::new(0.0, 0.0, -9.81),
        solver_iterations: 4,
        fluid_density_kg_m3: 0.0,
        fluid_viscosity_pa_s: 0.0,
    }
}

/// A scene holding only the hand, mounted as asked.
pub fn shadow_hand_scene(options: &HandOptions) -> Scene {
    let mut scene = Scene::new(match options.mount {
        HandMount::PalmUp => "shadow_hand_palm_up",
        HandMount::PalmDown => "shadow_hand_palm_down",
    });
    scene.options = default_physics();
    add_shadow_hand(&mut scene, options);
    scene
}

/// Appends the hand's bodies, actuators and couplings to a scene.
pub fn add_shadow_hand(scene: &mut Scene, options: &HandOptions) {
    // The mount and forearm carry no joints: they are merged into one body welded to the world
    // and placed so that the palm frame (hand base) sits at the origin with joints at zero.
    let rest_offset_base_in_forearm = {
        let wrist = LINKS.iter().find(|l| l.name == "wrist").map(|l| l.pos_m);
        let palm = LINKS.iter().find(|l| l.name == "palm").map(|l| l.pos_m);
        let (w, p) = (wrist.unwrap_or_default(), palm.unwrap_or_default());
        DVec3::new(w[0] + p[0], w[1] + p[1], w[2] + p[2])
    };
    let base_rotation = options.mount.base_rotation();
    let forearm_pose = Pose::new(
        -(base_rotation * rest_offset_base_in_forearm),
        base_rotation,
    );

    let mut ids: Vec<(&str, BodyId)> = Vec::new();
    for link in LINKS {
        if link.name == "hand_mount" {
            continue;
        }
        let (parent, pose_in_parent) = if link.name == "forearm" {
            (None, forearm_pose)
        } else {
            let parent = ids
                .iter()
                .find(|(n, _)| *n == link.parent)
                .map(|(_, id)| *id);
            (
                parent,
                Pose::new(
                    DVec3::from_array(link.pos_m),
                    quat_from_wxyz(link.quat_wxyz),
                ),
            )
        };
        let geoms: Vec<Geom> = link
            .geoms
            .iter()
            .map(|g| {
                let shape = match g.primitive {
                    PrimitiveFigures::Capsule {
                        radius_m,
                        half_length_m,
                    } => Shape::Capsule {
                        radius_m,
                        half_length_m,
                    },
                    PrimitiveFigures::Box { half_extents_m } => Shape::Box {
                        half_extents_m: DVec3::from_array(half_extents_m),
                    },
                };
                let mut geom = Geom::new(
                    g.name,
                    shape,
                    Pose::new(DVec3::from_array(g.pos_m), quat_from_wxyz(g.quat_wxyz)),
                    options.friction,
                );
                geom.collision_group = collision::HAND;
                geom.collision_mask = collision::HAND_MASK;
                geom
            })
            .collect();
        let joint = match &link.joint {
            Some(j) => Joint::Revolute(RevoluteJoint {
                name: j.name.to_string(),
                axis: DVec3::from_array(j.axis).normalize(),
                range_rad: Some(j.range_rad),
                damping_nm_s_per_rad: j.damping_nm_s_per_rad,
                armature_kg_m2: j.armature_kg_m2,
                friction_loss_nm: 0.0,
            }),
            None => Joint::Fixed,
        };
        let inertial = inertial_from_geoms(&geoms, link.mass_kg, 0.01);
        let body = Body {
            name: link.name.to_string(),
            parent,
            pose_in_parent,
            joint,
            geoms,
            inertial,
            sites: sites_of(link.name),
        };
        ids.push((link.name, scene.add_body(body)));
    }

    for a in ACTUATORS {
        scene.actuators.push(Actuator {
            name: a.name.to_string(),
            joint: a.joint.to_string(),
            kp_nm_per_rad: a.kp_nm_per_rad,
            kd_nm_s_per_rad: 0.0,
            force_limit_nm: a.force_limit_nm,
            target_range_rad: a.target_range_rad,
            tendon: Vec::new(),
        });
    }
    for c in COUPLINGS {
        // Tendon length 0 ⇔ follower_coef·q_f + leader_coef·q_l = 0 ⇔ q_f = ratio·q_l.
        scene.couplings.push(JointCoupling {
            name: c.name.to_string(),
            follower: c.follower.to_string(),
            leader: c.leader.to_string(),
            ratio: -c.leader_coef / c.follower_coef,
            stiffness_nm_per_rad: options.coupling_stiffness_nm_per_rad,
            damping_nm_s_per_rad: options.coupling_damping_nm_s_per_rad,
        });
    }
}

fn sites_of(link: &str) -> Vec<Site> {
    let site = |name: &str, pos: [f64; 3]| Site {
        name: name.to_string(),
        pose: Pose::from_position(DVec3::from_array(pos)),
    };
    match link {
        "ffdistal" => vec![site("fftip", [0.0, 0.0, 0.026])],
        "mfdistal" => vec![site("mftip", [0.0, 0.0, 0.026])],
        "rfdistal" => vec![site("rftip", [0.0, 0.0, 0.026])],
        "lfdistal" => vec![site("lftip", [0.0, 0.0, 0.026])],
        "thdistal" => vec![site("thtip", [0.0, 0.0, 0.0275])],
        // Centre of the palm surface (the −y face of the main palm box).
        "palm" => vec![site(PALM_SITE, [0.011, -0.0111, 0.038])],
        _ => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_core::layout::ModelLayout;

    #[test]
    fn hand_has_24_joints_20_actuators_4_couplings() {
        for mount in [HandMount::PalmUp, HandMount::PalmDown] {
            let scene = shadow_hand_scene(&HandOptions {
                mount,
                ..Default::default()
            });
            scene.validate().expect("valid hand");
            let layout = ModelLayout::new(&scene);
            assert_eq!(layout.num_joints(), 24);
            assert_eq!(layout.num_actuators(), 20);
            assert_eq!(scene.couplings.len(), 4);
            assert_eq!(layout.site_names.len(), 6);
            for c in &scene.couplings {
                assert!((c.ratio - 0.00805 / 0.00705).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn mount_puts_palm_normal_where_asked() {
        for (mount, want) in [
            (HandMount::PalmUp, DVec3::Z),
            (HandMount::PalmDown, -DVec3::Z),
        ] {
            let scene = shadow_hand_scene(&HandOptions {
                mount,
                ..Default::default()
            });
            let poses = scene.rest_poses();
            let palm = scene.body_id(HAND_BASE_BODY).unwrap();
            assert!(
                poses[palm].position_m.length() < 1e-9,
                "hand base at the origin"
            );
            let normal = poses[palm].rotation * -DVec3::Y;
            assert!((normal - want).length() < 1e-6, "{mount:?}: {normal:?}");
            let fingers = poses[palm].rotation * DVec3::Z;
            assert!((fingers - DVec3::X).length() < 1e-6);
        }
    }
}
