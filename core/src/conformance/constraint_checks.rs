//! Checks of the constraints beyond joint ranges: fixed-tendon length limits and joint
//! equalities.

use super::*;
use crate::scene::{Equality, TendonLimit, TendonTerm};

/// Three 0.5 kg arms (centre of mass 0.15 m out, 1e-3 kg·m² about it) on a fixed base 1 m up:
/// `drop` on a hinge about y, which gravity swings down until the tendon limit `stop`
/// (`2·q ∈ [−1, 0.6]`) holds it; `lead` on a hinge about z with a servo to 0.5 rad; `follow` on
/// a hinge about z held to `q = 0.1 − q_lead` by the joint equality `mirror`. Nothing collides.
pub fn constraint_scene() -> Scene {
    let mut scene = Scene::new("conformance_constraints");
    scene.options = options();
    scene.add_body(fixed_base("constraint_base", DVec3::new(0.0, 0.0, 1.0)));
    for (name, joint_name, axis, y) in [
        ("drop", "drop_hinge", DVec3::Y, 0.0),
        ("lead", "lead_hinge", DVec3::Z, 0.5),
        ("follow", "follow_hinge", DVec3::Z, -0.5),
    ] {
        let mut arm = inertial(0.5, 1e-3);
        arm.com_m = DVec3::new(0.15, 0.0, 0.0);
        scene.add_body(Body {
            name: name.into(),
            parent: Some(0),
            pose_in_parent: Pose::from_position(DVec3::new(0.0, y, 0.0)),
            joint: hinge(joint_name, axis, None, 0.05),
            geoms: Vec::new(),
            inertial: arm,
            sites: Vec::new(),
        });
    }
    scene.actuators.push(servo(
        "lead_servo",
        "lead_hinge",
        5.0,
        0.3,
        10.0,
        [-1.0, 1.0],
    ));
    scene.tendon_limits.push(TendonLimit {
        name: "stop".into(),
        terms: vec![TendonTerm {
            joint: "drop_hinge".into(),
            coef: 2.0,
        }],
        range: [-1.0, 0.6],
    });
    scene.equalities.push(Equality::Joint {
        name: "mirror".into(),
        joint1: "follow_hinge".into(),
        joint2: Some("lead_hinge".into()),
        polycoef: [0.1, -1.0, 0.0, 0.0, 0.0],
    });
    scene
}

/// After 2 s of [`constraint_scene`] the dropped arm rests where its tendon limit stops it
/// (`q = 0.3` rad, within 10 mrad), the servoed arm is at its target, and its follower at
/// `0.1 − q_lead` (within 10 mrad); a tendon limit on an unknown joint is refused.
pub fn constraints_hold(factory: Factory) {
    let scene = constraint_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    sim.set_actuator_targets(&[0.5]).expect("target");
    let steps = (2.0 / scene.options.control_period_s()).round() as usize;
    for _ in 0..steps {
        sim.step()
            .unwrap_or_else(|e| panic!("{name}: constraint scene: {e}"));
    }
    let mut q = [0.0; 3];
    sim.joint_positions(&mut q);
    let [dropped, lead, follow] = q;
    assert!((dropped - 0.3).abs() < 0.01, "{name}: stopped at {dropped}");
    assert!((lead - 0.5).abs() < 0.02, "{name}: lead at {lead}");
    assert!(
        (follow - (0.1 - lead)).abs() < 0.01,
        "{name}: follower at {follow}, lead at {lead}"
    );
    let mut bad = scene;
    bad.tendon_limits[0].terms[0].joint = "nowhere".into();
    match factory(&bad) {
        Ok(_) => panic!("{name}: a tendon limit on an unknown joint was accepted"),
        Err(e) => assert!(e.to_string().contains("nowhere"), "{name}: {e}"),
    }
}
