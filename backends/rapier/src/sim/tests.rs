//! Unit tests of the simulator's own checks.

use super::*;
use inhand_core::glam::DQuat;
use inhand_core::scene::{Body, FreeJoint, Geom, Inertial, Joint, Shape};

fn ball_scene() -> Scene {
    let mut scene = Scene::new("ball");
    scene.add_body(Body {
        name: "ball".into(),
        parent: None,
        pose_in_parent: Pose::IDENTITY,
        joint: Joint::Free(FreeJoint {
            name: "ball_free".into(),
            damping: 0.0,
        }),
        geoms: vec![Geom::new(
            "ball_geom",
            Shape::Sphere { radius_m: 0.05 },
            Pose::IDENTITY,
            1.0,
        )],
        inertial: Inertial {
            mass_kg: 0.1,
            com_m: DVec3::ZERO,
            principal_inertia_kg_m2: DVec3::splat(1e-4),
            principal_axes: DQuat::IDENTITY,
        },
        sites: Vec::new(),
    });
    scene
}

#[test]
fn a_finite_blow_up_of_a_free_body_is_caught() {
    let mut sim = RapierSimulator::new(&ball_scene()).expect("builds");
    sim.step().expect("stable");
    let handle = sim.map.bodies[0].handle;
    // What a solver blow-up leaves behind: finite, but far faster than anything could
    // have made it (gravity had 1/60 s).
    let rb = sim.world.bodies.get_mut(handle).expect("body");
    rb.set_linvel(Vector::new(150.0, 0.0, 0.0), true);
    let err = sim.check_finite().expect_err("a blow-up");
    assert!(err.contains("diverged"), "{err}");
    // Non-finite values keep their own message.
    let rb = sim.world.bodies.get_mut(handle).expect("body");
    rb.set_linvel(Vector::new(f32::NAN, 0.0, 0.0), true);
    let err = sim.check_finite().expect_err("NaN");
    assert!(err.contains("not finite"), "{err}");
}
