//! Small scenes for the backend tests.
#![allow(dead_code)]

use glam::{DQuat, DVec3};
use inhand_core::math::Pose;
use inhand_core::scene::{Body, FreeJoint, Geom, Inertial, Joint, Scene, Shape};

/// A loose box (half extents 2 cm, `mass_kg`) at height `z0_m`, optionally above a floor plane.
pub fn box_scene(mass_kg: f64, z0_m: f64, floor: bool) -> Scene {
    let mut scene = Scene::new("loose_box");
    scene.options.timestep_s = 1.0 / 500.0;
    scene.options.substeps = 5;
    scene.options.solver_iterations = 10;
    let h = 0.02;
    let i = mass_kg * (2.0 * h) * (2.0 * h) / 6.0;
    scene.add_body(Body {
        name: "box".into(),
        parent: None,
        pose_in_parent: Pose::from_position(DVec3::new(0.0, 0.0, z0_m)),
        joint: Joint::Free(FreeJoint {
            name: "box_free".into(),
            damping: 0.0,
        }),
        geoms: vec![Geom::new(
            "box_geom",
            Shape::Box {
                half_extents_m: DVec3::splat(h),
            },
            Pose::IDENTITY,
            0.8,
        )],
        inertial: Inertial {
            mass_kg,
            com_m: DVec3::ZERO,
            principal_inertia_kg_m2: DVec3::splat(i),
            principal_axes: DQuat::IDENTITY,
        },
        sites: Vec::new(),
    });
    if floor {
        scene
            .static_geoms
            .push(Geom::new("floor", Shape::Plane, Pose::IDENTITY, 0.8));
    }
    scene
}

/// A free sphere body with the given collision bits.
pub fn ball(name: &str, x_m: f64, group: u32, mask: u32) -> Body {
    let mut geom = Geom::new(
        format!("{name}_geom"),
        Shape::Sphere { radius_m: 0.05 },
        Pose::IDENTITY,
        0.5,
    );
    geom.collision_group = group;
    geom.collision_mask = mask;
    Body {
        name: name.into(),
        parent: None,
        pose_in_parent: Pose::from_position(DVec3::new(x_m, 0.0, 0.1)),
        joint: Joint::Free(FreeJoint {
            name: format!("{name}_free"),
            damping: 0.0,
        }),
        geoms: vec![geom],
        inertial: Inertial {
            mass_kg: 0.5,
            com_m: DVec3::ZERO,
            principal_inertia_kg_m2: DVec3::splat(0.0005),
            principal_axes: DQuat::IDENTITY,
        },
        sites: Vec::new(),
    }
}
