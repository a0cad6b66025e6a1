//! The small scenes the checks run on, built from core's own `Scene` types.

use super::*;

// ---------------------------------------------------------------------------------------------
// Scenes
// ---------------------------------------------------------------------------------------------

pub(super) fn options() -> PhysicsOptions {
    PhysicsOptions {
        timestep_s: 1.0 / 240.0,
        substeps: 4,
        gravity_m_s2: DVec3::new(0.0, 0.0, -9.81),
        solver_iterations: 8,
        fluid_density_kg_m3: 0.0,
        fluid_viscosity_pa_s: 0.0,
    }
}

pub(super) fn inertial(mass_kg: f64, inertia_kg_m2: f64) -> Inertial {
    Inertial {
        mass_kg,
        com_m: DVec3::ZERO,
        principal_inertia_kg_m2: DVec3::splat(inertia_kg_m2),
        principal_axes: DQuat::IDENTITY,
    }
}

/// A solid box's inertia about its centre: m·(b² + c²)/3 per axis with half extents a, b, c.
pub(super) fn box_inertial(mass_kg: f64, half: DVec3) -> Inertial {
    let (x2, y2, z2) = (half.x * half.x, half.y * half.y, half.z * half.z);
    Inertial {
        mass_kg,
        com_m: DVec3::ZERO,
        principal_inertia_kg_m2: DVec3::new(y2 + z2, x2 + z2, x2 + y2) * (mass_kg / 3.0),
        principal_axes: DQuat::IDENTITY,
    }
}

pub(super) fn free_body(name: &str, shape: Shape, inertial: Inertial, position_m: DVec3) -> Body {
    Body {
        name: name.into(),
        parent: None,
        pose_in_parent: Pose::from_position(position_m),
        joint: Joint::Free(FreeJoint {
            name: format!("{name}_free"),
            damping: 0.0,
        }),
        geoms: vec![Geom::new(
            format!("{name}_geom"),
            shape,
            Pose::IDENTITY,
            1.0,
        )],
        inertial,
        sites: Vec::new(),
    }
}

pub(super) fn ground() -> Geom {
    Geom::new("ground", Shape::Plane, Pose::IDENTITY, 1.0)
}

pub(super) fn fixed_base(name: &str, position_m: DVec3) -> Body {
    Body {
        name: name.into(),
        parent: None,
        pose_in_parent: Pose::from_position(position_m),
        joint: Joint::Fixed,
        geoms: Vec::new(),
        inertial: inertial(1.0, 1e-3),
        sites: Vec::new(),
    }
}

pub(super) fn hinge(name: &str, axis: DVec3, range_rad: Option<[f64; 2]>, damping: f64) -> Joint {
    Joint::Revolute(RevoluteJoint {
        name: name.into(),
        axis,
        range_rad,
        damping_nm_s_per_rad: damping,
        armature_kg_m2: 0.0,
        friction_loss_nm: 0.0,
    })
}

pub(super) fn servo(
    name: &str,
    joint: &str,
    kp: f64,
    kd: f64,
    force_limit: f64,
    range: [f64; 2],
) -> Actuator {
    Actuator {
        name: name.into(),
        joint: joint.into(),
        kp_nm_per_rad: kp,
        kd_nm_s_per_rad: kd,
        force_limit_nm: force_limit,
        target_range_rad: range,
        tendon: Vec::new(),
    }
}

/// A sphere of radius 0.03 m, 0.1 kg, 1 m above nothing.
pub fn falling_ball_scene() -> Scene {
    let mut scene = Scene::new("conformance_falling_ball");
    scene.options = options();
    scene.add_body(free_body(
        "ball",
        Shape::Sphere { radius_m: 0.03 },
        inertial(0.1, 0.4 * 0.1 * 0.03 * 0.03),
        DVec3::new(0.0, 0.0, 1.0),
    ));
    scene
}

/// Half the edge of the box of [`box_on_plane_scene`], m.
pub const BOX_HALF_M: f64 = 0.05;
/// Mass of the box of [`box_on_plane_scene`], kg.
pub const BOX_MASS_KG: f64 = 0.5;

/// A 0.1 m cube of 0.5 kg just above a ground plane.
pub fn box_on_plane_scene() -> Scene {
    let mut scene = Scene::new("conformance_box_on_plane");
    scene.options = options();
    scene.static_geoms.push(ground());
    let half = DVec3::splat(BOX_HALF_M);
    scene.add_body(free_body(
        "box",
        Shape::Box {
            half_extents_m: half,
        },
        box_inertial(BOX_MASS_KG, half),
        DVec3::new(0.0, 0.0, BOX_HALF_M + 0.005),
    ));
    scene
}

/// One link (1e-3 kg·m² about every axis, 0.1 kg) on a vertical hinge, so gravity has no
/// moment, optionally with a servo. No collisions.
pub fn spinner_scene(servo_force_limit_nm: Option<f64>) -> Scene {
    let mut scene = Scene::new("conformance_spinner");
    scene.options = options();
    scene.add_body(fixed_base("base", DVec3::new(0.0, 0.0, 0.5)));
    let mut geom = Geom::new(
        "spinner_geom",
        Shape::Capsule {
            radius_m: 0.01,
            half_length_m: 0.05,
        },
        Pose::new(
            DVec3::new(0.05, 0.0, 0.0),
            DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2),
        ),
        1.0,
    );
    geom.collision_mask = 0;
    scene.add_body(Body {
        name: "spinner".into(),
        parent: Some(0),
        pose_in_parent: Pose::IDENTITY,
        joint: hinge("spin", DVec3::Z, None, 0.0),
        geoms: vec![geom],
        inertial: inertial(0.1, 1e-3),
        sites: Vec::new(),
    });
    if let Some(limit) = servo_force_limit_nm {
        scene.actuators.push(servo(
            "spin_servo",
            "spin",
            100.0,
            0.0,
            limit,
            [-10.0, 10.0],
        ));
    }
    scene
}

/// A small arm (vertical hinge, then two horizontal hinges, the last one coupled to the one
/// before) with two servos above a plane on which a box rests: joints, actuators, a coupling,
/// free-body contacts and solver warm starts in one scene.
pub fn mechanism_scene() -> Scene {
    let mut scene = Scene::new("conformance_mechanism");
    scene.options = options();
    scene.static_geoms.push(ground());
    let link_geom = |name: &str| {
        let mut g = Geom::new(
            name,
            Shape::Capsule {
                radius_m: 0.01,
                half_length_m: 0.04,
            },
            Pose::new(
                DVec3::new(0.05, 0.0, 0.0),
                DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2),
            ),
            1.0,
        );
        // Links collide with the world and the box, never with each other.
        g.collision_group = 2;
        g.collision_mask = 1;
        g
    };
    let base = scene.add_body(fixed_base("arm_base", DVec3::new(0.0, 0.0, 0.4)));
    let yaw = scene.add_body(Body {
        name: "arm_yaw".into(),
        parent: Some(base),
        pose_in_parent: Pose::IDENTITY,
        joint: hinge("yaw", DVec3::Z, Some([-1.5, 1.5]), 0.01),
        geoms: vec![link_geom("arm_yaw_geom")],
        inertial: inertial(0.1, 1e-4),
        sites: Vec::new(),
    });
    let pitch = scene.add_body(Body {
        name: "arm_pitch".into(),
        parent: Some(yaw),
        pose_in_parent: Pose::from_position(DVec3::new(0.1, 0.0, 0.0)),
        joint: hinge("pitch", DVec3::Y, Some([-1.0, 1.0]), 0.01),
        geoms: vec![link_geom("arm_pitch_geom")],
        inertial: inertial(0.05, 5e-5),
        sites: Vec::new(),
    });
    scene.add_body(Body {
        name: "arm_tip".into(),
        parent: Some(pitch),
        pose_in_parent: Pose::from_position(DVec3::new(0.1, 0.0, 0.0)),
        joint: hinge("tip", DVec3::Y, Some([-1.0, 1.0]), 0.005),
        geoms: vec![link_geom("arm_tip_geom")],
        inertial: inertial(0.02, 2e-5),
        sites: vec![crate::scene::Site {
            name: "arm_tip_site".into(),
            pose: Pose::from_position(DVec3::new(0.1, 0.0, 0.0)),
        }],
    });
    scene.actuators = vec![
        servo("yaw_servo", "yaw", 2.0, 0.05, 1.0, [-1.0, 1.0]),
        servo("pitch_servo", "pitch", 2.0, 0.05, 1.0, [-0.8, 0.8]),
    ];
    scene.couplings.push(JointCoupling {
        name: "tip_coupling".into(),
        follower: "tip".into(),
        leader: "pitch".into(),
        ratio: 0.5,
        stiffness_nm_per_rad: 0.5,
        damping_nm_s_per_rad: 0.01,
    });
    let half = DVec3::new(0.03, 0.02, 0.025);
    let mut block = free_body(
        "block",
        Shape::Box {
            half_extents_m: half,
        },
        box_inertial(0.1, half),
        DVec3::new(0.15, 0.05, half.z + 0.002),
    );
    block.pose_in_parent.rotation = DQuat::from_rotation_z(0.3);
    scene.add_body(block);
    scene
}

/// Targets that move every control step (a deterministic function of the step index).
pub(super) fn wiggle_targets(layout: &ModelLayout, k: usize) -> Vec<f64> {
    layout
        .actuator_target_ranges_rad
        .iter()
        .enumerate()
        .map(|(a, &[lo, hi])| {
            let s = ((k as f64) * 0.21 + a as f64 * 1.3).sin();
            let mid = 0.5 * (lo + hi);
            mid + 0.45 * (hi - lo) * s
        })
        .collect()
}

/// Half extents of the slider block of [`slider_scene`], m.
const SLIDER_HALF_M: f64 = 0.01;

/// A carousel on a free vertical hinge carrying a block on a prismatic joint along x, offset
/// 5 cm from the hinge axis, with a position servo on the slide (kp 100 N/m, kd 2 N·s/m,
/// 20 N, targets and limits [-0.05, 0.1] m). No collisions, no gravity.
pub fn slider_scene() -> Scene {
    let mut scene = Scene::new("conformance_slider");
    scene.options = options();
    scene.options.gravity_m_s2 = DVec3::ZERO;
    scene.add_body(fixed_base("slider_base", DVec3::new(0.0, 0.0, 0.5)));
    scene.add_body(Body {
        name: "carousel".into(),
        parent: Some(0),
        pose_in_parent: Pose::IDENTITY,
        joint: hinge("carousel_hinge", DVec3::Z, None, 0.0),
        geoms: Vec::new(),
        inertial: inertial(0.2, 1e-3),
        sites: Vec::new(),
    });
    let half = DVec3::splat(SLIDER_HALF_M);
    let mut geom = Geom::new(
        "slider_geom",
        Shape::Box {
            half_extents_m: half,
        },
        Pose::IDENTITY,
        1.0,
    );
    geom.collision_mask = 0;
    scene.add_body(Body {
        name: "slider".into(),
        parent: Some(1),
        pose_in_parent: Pose::new(DVec3::new(0.02, 0.05, 0.0), DQuat::from_rotation_z(0.3)),
        joint: Joint::Prismatic(crate::scene::PrismaticJoint {
            name: "slide".into(),
            axis: DVec3::X,
            range_m: Some([-0.05, 0.1]),
            damping_n_s_per_m: 0.0,
            armature_kg: 0.0,
            friction_loss_n: 0.0,
        }),
        geoms: vec![geom],
        inertial: box_inertial(0.1, half),
        sites: Vec::new(),
    });
    scene.actuators.push(servo(
        "slide_servo",
        "slide",
        100.0,
        2.0,
        20.0,
        [-0.05, 0.1],
    ));
    scene
}

/// Distance of the pendulum bob's centre of mass below its ball joint, m.
pub const BALL_PENDULUM_ARM_M: f64 = 0.2;

/// A spherical pendulum: a 0.5 kg bob (inertia 2e-4 kg·m² about its centre) whose centre of
/// mass hangs [`BALL_PENDULUM_ARM_M`] below a ball joint on a fixed base 1 m up, its rest
/// frame turned by 0.3 rad about z (so the joint's frames are not the world's); under it a
/// 0.1 kg paddle on a hinge about the bob's x axis with a servo (kp 0.2 N·m/rad, kd 0.01), so
/// that ball and scalar coordinates share one multibody. No collisions; the ball has
/// `damping_nm_s_per_rad` and the rotation-angle limit `max_angle_rad`.
pub fn ball_pendulum_scene(damping_nm_s_per_rad: f64, max_angle_rad: Option<f64>) -> Scene {
    let mut scene = Scene::new("conformance_ball_pendulum");
    scene.options = options();
    scene.add_body(fixed_base("pendulum_base", DVec3::new(0.0, 0.0, 1.0)));
    let mut bob_inertial = inertial(0.5, 2e-4);
    bob_inertial.com_m = DVec3::new(0.0, 0.0, -BALL_PENDULUM_ARM_M);
    scene.add_body(Body {
        name: "bob".into(),
        parent: Some(0),
        pose_in_parent: Pose::new(DVec3::ZERO, DQuat::from_rotation_z(0.3)),
        joint: Joint::Ball(crate::scene::BallJoint {
            name: "pivot".into(),
            max_angle_rad,
            damping_nm_s_per_rad,
            armature_kg_m2: 0.0,
            friction_loss_nm: 0.0,
        }),
        geoms: Vec::new(),
        inertial: bob_inertial,
        sites: Vec::new(),
    });
    let mut paddle_inertial = inertial(0.1, 1e-5);
    paddle_inertial.com_m = DVec3::new(0.0, 0.0, -0.02);
    scene.add_body(Body {
        name: "paddle".into(),
        parent: Some(1),
        pose_in_parent: Pose::from_position(DVec3::new(0.0, 0.0, -BALL_PENDULUM_ARM_M)),
        joint: hinge("paddle_hinge", DVec3::X, Some([-1.0, 1.0]), 0.0),
        geoms: Vec::new(),
        inertial: paddle_inertial,
        sites: Vec::new(),
    });
    scene.actuators.push(servo(
        "paddle_servo",
        "paddle_hinge",
        0.2,
        0.01,
        5.0,
        [-1.0, 1.0],
    ));
    scene
}
