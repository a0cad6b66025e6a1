//! MJCF import: our own exports read back as the same scene (every built-in scene, plus an
//! object with a convex hull), the hand-written fixtures `mjcf_classes.xml` and `mjcf_arm.xml`
//! imported as their text says, and malformed input as errors that name the line.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DQuat, DVec3};
use inhand_assets::mjcf::scene_to_mjcf;
use inhand_assets::scenes::{hand_scene, HandSceneConfig, ObjectSpec};
use inhand_assets::urdf::{cylinder_hull, load_mesh_hulls};
use inhand_assets::{
    scene_from_mjcf, scene_from_mjcf_file, HandMount, MjcfError, MjcfImportOptions,
};
use inhand_core::math::Pose;
use inhand_core::scene::{ConvexMesh, Geom, Joint, Scene, Shape};

const TOL: f64 = 1e-9;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn import_text(text: &str) -> Result<Scene, MjcfError> {
    scene_from_mjcf(text, &MjcfImportOptions::default(), None)
}

fn import_fixture(name: &str) -> Scene {
    scene_from_mjcf_file(
        &fixture(name),
        &MjcfImportOptions::default(),
        Some(&load_mesh_hulls),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The built-in scenes of `inhand --scene` (up, down-table, down-air, hand) and a scene with
/// a convex-hull object.
fn builtin_scenes() -> Vec<(&'static str, Scene)> {
    let up = HandSceneConfig::palm_up_with_cube();
    let mut hand = up.clone();
    hand.object = None;
    let down = |table: bool| {
        let mut c = HandSceneConfig::palm_up_with_cube();
        c.hand.mount = HandMount::PalmDown;
        c.table = table;
        c.object = Some(ObjectSpec::cube(
            0.05,
            0.1,
            Pose::from_position(DVec3::new(0.075, 0.0, -0.06)),
        ));
        c
    };
    let mut hull = HandSceneConfig::palm_up_with_cube();
    if let Some(o) = hull.object.as_mut() {
        o.shapes = vec![(
            Shape::ConvexHull(Arc::new(cylinder_hull(0.025, 0.06, 12))),
            Pose::new(DVec3::new(0.0, 0.0, 0.01), DQuat::from_rotation_x(0.3)),
        )];
    }
    vec![
        ("up", hand_scene(&up)),
        ("down-table", hand_scene(&down(true))),
        ("down-air", hand_scene(&down(false))),
        ("hand", hand_scene(&hand)),
        ("hull-object", hand_scene(&hull)),
    ]
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TOL * (1.0 + a.abs().max(b.abs()))
}

fn close_vec(a: DVec3, b: DVec3) -> bool {
    (0..3).all(|i| close(a[i], b[i]))
}

fn close_pose(a: &Pose, b: &Pose) -> bool {
    close_vec(a.position_m, b.position_m) && a.rotation.dot(b.rotation).abs() > 1.0 - TOL
}

fn same_hull(a: &ConvexMesh, b: &ConvexMesh) -> bool {
    // Same vertex set (the reader may reorder and re-triangulate).
    a.vertices_m.len() == b.vertices_m.len()
        && a.vertices_m
            .iter()
            .all(|v| b.vertices_m.iter().any(|w| close_vec(*v, *w)))
}

fn same_geom(a: &Geom, b: &Geom) -> Result<(), String> {
    let shape = match (&a.shape, &b.shape) {
        (Shape::Sphere { radius_m: x }, Shape::Sphere { radius_m: y }) => close(*x, *y),
        (
            Shape::Capsule {
                radius_m: r1,
                half_length_m: h1,
            },
            Shape::Capsule {
                radius_m: r2,
                half_length_m: h2,
            },
        ) => close(*r1, *r2) && close(*h1, *h2),
        (Shape::Box { half_extents_m: x }, Shape::Box { half_extents_m: y }) => close_vec(*x, *y),
        (Shape::ConvexHull(x), Shape::ConvexHull(y)) => same_hull(x, y),
        (Shape::Plane, Shape::Plane) => true,
        _ => false,
    };
    let ok = a.name == b.name
        && shape
        && close_pose(&a.pose, &b.pose)
        && close(a.friction, b.friction)
        && a.collision_group == b.collision_group
        && a.collision_mask == b.collision_mask;
    ok.then_some(())
        .ok_or_else(|| format!("geom {a:?}\n  vs {b:?}"))
}

/// Everything the scene holds, within [`TOL`] (colours are not exported, so not compared).
fn assert_same_scene(a: &Scene, b: &Scene) {
    assert_eq!(a.name, b.name);
    let (o, p) = (&a.options, &b.options);
    assert!(close(o.timestep_s, p.timestep_s) && close_vec(o.gravity_m_s2, p.gravity_m_s2));
    assert_eq!(
        (o.substeps, o.solver_iterations),
        (p.substeps, p.solver_iterations)
    );
    assert_eq!(a.bodies.len(), b.bodies.len());
    for (x, y) in a.bodies.iter().zip(&b.bodies) {
        let what = &x.name;
        assert_eq!((&x.name, x.parent), (&y.name, y.parent));
        assert!(close_pose(&x.pose_in_parent, &y.pose_in_parent), "{what}");
        match (&x.joint, &y.joint) {
            (Joint::Fixed, Joint::Fixed) => {}
            (Joint::Free(f), Joint::Free(g)) => {
                assert!(f.name == g.name && close(f.damping, g.damping), "{what}")
            }
            (Joint::Ball(f), Joint::Ball(g)) => {
                assert_eq!(f.name, g.name, "{what}");
                match (f.max_angle_rad, g.max_angle_rad) {
                    (None, None) => {}
                    (Some(a), Some(b)) => assert!(close(a, b), "{what}"),
                    other => panic!("{what}: ball limits {other:?}"),
                }
                assert!(
                    close(f.damping_nm_s_per_rad, g.damping_nm_s_per_rad),
                    "{what}"
                );
                assert!(close(f.armature_kg_m2, g.armature_kg_m2), "{what}");
                assert!(close(f.friction_loss_nm, g.friction_loss_nm), "{what}");
            }
            (j, k) => {
                let (j, k) = (j.as_scalar().unwrap(), k.as_scalar().unwrap());
                assert_eq!((j.name(), j.kind()), (k.name(), k.kind()), "{what}");
                assert!(close_vec(j.axis(), k.axis()), "{what}");
                match (j.range(), k.range()) {
                    (None, None) => {}
                    (Some(r), Some(s)) => assert!(close(r[0], s[0]) && close(r[1], s[1])),
                    other => panic!("{what}: ranges {other:?}"),
                }
                assert!(close(j.damping(), k.damping()), "{what}");
                assert!(close(j.armature(), k.armature()), "{what}");
                assert!(close(j.friction_loss(), k.friction_loss()), "{what}");
            }
        }
        let (i, k) = (&x.inertial, &y.inertial);
        assert!(close(i.mass_kg, k.mass_kg), "{what}: {i:?} vs {k:?}");
        assert!(close_vec(i.com_m, k.com_m), "{what}");
        let tensor = |i: &inhand_core::scene::Inertial| {
            inhand_core::inertia::inertia_tensor(i).to_cols_array()
        };
        let (t, u) = (tensor(i), tensor(k));
        assert!((0..9).all(|n| close(t[n], u[n])), "{what}: {t:?} vs {u:?}");
        assert_eq!(x.geoms.len(), y.geoms.len(), "{what}");
        for (g, h) in x.geoms.iter().zip(&y.geoms) {
            same_geom(g, h).unwrap();
        }
        assert_eq!(x.sites.len(), y.sites.len(), "{what}");
        for (s, t) in x.sites.iter().zip(&y.sites) {
            assert!(s.name == t.name && close_pose(&s.pose, &t.pose), "{what}");
        }
    }
    assert_eq!(a.static_geoms.len(), b.static_geoms.len());
    for (g, h) in a.static_geoms.iter().zip(&b.static_geoms) {
        same_geom(g, h).unwrap();
    }
    assert_eq!(a.actuators.len(), b.actuators.len());
    for (x, y) in a.actuators.iter().zip(&b.actuators) {
        assert!(
            x.name == y.name
                && x.joint == y.joint
                && close(x.kp_nm_per_rad, y.kp_nm_per_rad)
                && close(x.kd_nm_s_per_rad, y.kd_nm_s_per_rad)
                && close(x.force_limit_nm, y.force_limit_nm)
                && close(x.target_range_rad[0], y.target_range_rad[0])
                && close(x.target_range_rad[1], y.target_range_rad[1]),
            "{x:?} vs {y:?}"
        );
    }
    assert_eq!(a.couplings.len(), b.couplings.len());
    for (x, y) in a.couplings.iter().zip(&b.couplings) {
        assert!(
            x.name == y.name
                && x.follower == y.follower
                && x.leader == y.leader
                && close(x.ratio, y.ratio)
                && close(x.stiffness_nm_per_rad, y.stiffness_nm_per_rad)
                && close(x.damping_nm_s_per_rad, y.damping_nm_s_per_rad),
            "{x:?} vs {y:?}"
        );
    }
}

#[test]
fn every_builtin_scene_round_trips_through_our_mjcf() {
    for (name, scene) in builtin_scenes() {
        // MJCF has no control period: the substeps are the importer's choice.
        let options = MjcfImportOptions {
            substeps: scene.options.substeps,
            ..MjcfImportOptions::default()
        };
        let import = |text: &str| scene_from_mjcf(text, &options, None);
        let text = scene_to_mjcf(&scene).unwrap();
        let back = import(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_same_scene(&scene, &back);
        // And once more: export → import is a fixed point.
        let again = import(&scene_to_mjcf(&back).unwrap()).unwrap();
        assert_same_scene(&back, &again);
        println!(
            "{name}: {} bodies, {} actuators, {} couplings round-trip",
            back.bodies.len(),
            back.actuators.len(),
            back.couplings.len()
        );
    }
}

/// Ball joints: a default class gives damping and armature, `range` is in the compiler's
/// angle unit (degrees by default), the joint's `pos` becomes the body origin; export →
/// import keeps them, and an unlimited one by default.
#[test]
fn ball_joints_import_with_classes_limits_and_anchors() {
    let text = r#"<mujoco model="balls">
<default><default class="shoulder"><joint type="ball" damping="0.4" armature="0.02" frictionloss="0.01"/></default></default>
<worldbody>
<body name="torso" pos="0 0 1"><geom type="box" size="0.1 0.1 0.2" mass="10"/>
<body name="arm" pos="0 0.2 0.1" childclass="shoulder"><joint name="shoulder" pos="0 0 0.05" range="0 90"/>
<geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.04" mass="2"/>
<body name="hand" pos="0 0 -0.3"><joint name="wrist" type="ball" damping="0.1"/><geom size="0.05" mass="0.5"/></body>
</body></body></worldbody></mujoco>"#;
    let scene = import_text(text).unwrap();
    let balls: Vec<_> = scene.ball_joints().map(|(b, j)| (b, j.clone())).collect();
    assert_eq!(balls.len(), 2);
    let (arm, shoulder) = &balls[0];
    assert_eq!(shoulder.name, "shoulder");
    assert!(close(
        shoulder.max_angle_rad.unwrap(),
        std::f64::consts::FRAC_PI_2
    ));
    assert!(close(shoulder.damping_nm_s_per_rad, 0.4) && close(shoulder.armature_kg_m2, 0.02));
    assert!(close(shoulder.friction_loss_nm, 0.01));
    // The anchor is the arm's origin now: 5 cm above where the body was.
    assert!(close_vec(
        scene.bodies[*arm].pose_in_parent.position_m,
        DVec3::new(0.0, 0.2, 0.15)
    ));
    let (_, wrist) = &balls[1];
    assert!(wrist.max_angle_rad.is_none() && close(wrist.damping_nm_s_per_rad, 0.1));
    assert!(scene.actuators.is_empty() && scene.scalar_joints().count() == 0);
    let back = import_text(&scene_to_mjcf(&scene).unwrap()).unwrap();
    assert_same_scene(&scene, &back);
}

#[test]
fn classes_fixture_imports_as_written() {
    let s = import_fixture("mjcf_classes.xml");
    assert_eq!(s.name, "classes");
    assert!(close(s.options.timestep_s, 0.002) && s.options.solver_iterations == 8);
    let names: Vec<&str> = s.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["base", "pan", "palm", "left", "right"]);
    assert_eq!(s.static_geoms.len(), 1);
    assert!(matches!(s.static_geoms[0].shape, Shape::Plane));
    // childclass="arm": a hinge about z, range ±90° in rad, damping and armature from main.
    let Joint::Revolute(pan) = &s.bodies[1].joint else {
        panic!("{:?}", s.bodies[1].joint)
    };
    assert!(close(
        pan.range_rad.unwrap()[1],
        std::f64::consts::FRAC_PI_2
    ));
    assert!(close(pan.damping_nm_s_per_rad, 0.5) && close(pan.armature_kg_m2, 0.01));
    // childclass="finger" (inherits arm, main): a slide along x, damping overridden.
    for b in [3, 4] {
        let Joint::Prismatic(j) = &s.bodies[b].joint else {
            panic!("{:?}", s.bodies[b].joint)
        };
        assert_eq!(j.axis, DVec3::X);
        assert_eq!(j.range_m, Some([0.0, 0.03]));
        assert!(close(j.damping_n_s_per_m, 2.0) && close(j.armature_kg, 0.01));
        let jaw = &s.bodies[b].geoms[0];
        assert!(matches!(jaw.shape, Shape::Box { .. }) && close(jaw.friction, 1.2));
        assert!(close(s.bodies[b].inertial.mass_kg, 0.05));
    }
    // euler="0 0 90" in degrees about z; the right jaw turned by 180°.
    let palm = &s.bodies[2].pose_in_parent;
    assert!(close_pose(
        palm,
        &Pose::new(
            DVec3::new(0.0, 0.0, 0.18),
            DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2)
        )
    ));
    let right = s.bodies[4].pose_in_parent.rotation;
    assert!((right * DVec3::X + DVec3::X).length() < 1e-9);
    // fromto capsule: radius from class arm, half-length 0.05, centred at 0.05.
    let link = &s.bodies[1].geoms[0];
    assert!(
        matches!(link.shape, Shape::Capsule { radius_m, half_length_m }
        if close(radius_m, 0.02) && close(half_length_m, 0.05))
    );
    assert!(close_vec(link.pose.position_m, DVec3::new(0.0, 0.0, 0.05)));
    assert!(close(link.friction, 0.8));
    // The visual geom adds no collision shape and (density 0) no mass.
    assert_eq!(s.bodies[1].geoms.len(), 1);
    assert!(close(s.bodies[1].inertial.mass_kg, 0.3));
    // Sites, actuators from main and from class finger, the tendon as a coupling.
    assert_eq!(s.bodies[1].sites[0].name, "wrist");
    assert_eq!(s.bodies[4].sites[0].name, "right_tip");
    let (pan_servo, grip) = (&s.actuators[0], &s.actuators[1]);
    assert_eq!(pan_servo.joint, "pan_joint");
    assert!(close(pan_servo.kp_nm_per_rad, 20.0) && close(pan_servo.kd_nm_s_per_rad, 1.0));
    assert!(close(pan_servo.force_limit_nm, 5.0));
    assert_eq!(pan_servo.target_range_rad, [-1.5, 1.5]);
    assert!(close(grip.kp_nm_per_rad, 200.0) && close(grip.force_limit_nm, 20.0));
    assert_eq!(grip.target_range_rad, [0.0, 0.03]);
    let c = &s.couplings[0];
    assert_eq!(
        (c.follower.as_str(), c.leader.as_str()),
        ("right_slide", "left_slide")
    );
    assert!(close(c.ratio, 1.0) && close(c.stiffness_nm_per_rad, 400.0));
    // Parent filter: the palm is welded to the pan, the jaws hang from the palm; siblings and
    // the world-welded base still collide with everything.
    let may = |a: usize, b: usize| s.bodies_may_collide(Some(a), Some(b));
    assert!(!may(1, 2), "welded");
    for jaw in [3, 4] {
        assert!(
            !may(2, jaw) && !may(1, jaw),
            "jaw {jaw} and its parent group"
        );
        assert!(may(0, jaw));
    }
    assert!(may(3, 4) && may(0, 1));
}

#[test]
fn arm_fixture_has_its_masses_and_anchors() {
    let s = import_fixture("mjcf_arm.xml");
    let masses: Vec<f64> = s.bodies.iter().map(|b| b.inertial.mass_kg).collect();
    // The forearm's mass comes from its capsule: r 0.035, 0.23 m long, 1030 kg/m³.
    let r: f64 = 0.035;
    let v = std::f64::consts::PI * r * r * 0.23 + 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    for (m, want) in masses.iter().zip([4.0, 3.0, 2.2, 1030.0 * v, 0.6]) {
        assert!((m - want).abs() < 1e-9, "{masses:?}");
    }
    assert_eq!(s.scalar_joints().count(), 4);
    // The elbow's anchor (pos="0 0 -0.02") is the forearm's origin now.
    let forearm = &s.bodies[3];
    assert!(close_vec(
        forearm.pose_in_parent.position_m,
        DVec3::new(0.0, 0.0, 0.33)
    ));
    assert!(close_vec(
        forearm.geoms[0].pose.position_m,
        DVec3::new(0.0, 0.0, 0.155)
    ));
    assert!(close_vec(
        s.bodies[4].pose_in_parent.position_m,
        DVec3::new(0.0, 0.0, 0.32)
    ));
    // Cylinder base as a hull; the motor became a servo with derived gains.
    assert!(matches!(s.bodies[0].geoms[0].shape, Shape::ConvexHull(_)));
    let wrist = &s.actuators[3];
    assert!(wrist.kp_nm_per_rad > 0.0 && wrist.kd_nm_s_per_rad > 0.0);
    assert!(close(wrist.force_limit_nm, 10.0));
    assert!(
        close(s.actuators[0].kd_nm_s_per_rad, 20.0) && close(s.actuators[2].kd_nm_s_per_rad, 12.0)
    );
    assert!(close(s.actuators[1].force_limit_nm, 80.0));
}

/// The error text of a document.
fn error_of(text: &str) -> String {
    match import_text(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_references_and_unsupported_features_name_the_thing_and_the_line() {
    let doc = |body: &str| format!("<mujoco>\n<worldbody>\n{body}\n</worldbody>\n</mujoco>");
    let cases = [
        (
            doc("<body>\n<geom class=\"nope\" size=\"0.1\"/>\n</body>"),
            vec!["unknown default class `nope`", "line 4"],
        ),
        (
            doc("<body childclass=\"gone\"><geom size=\"0.1\"/></body>"),
            vec!["`gone`", "line 3"],
        ),
        (
            doc("<body><joint name=\"b\" type=\"ball\"/><geom size=\"0.1\"/></body>\n</worldbody>\n<actuator><position joint=\"b\"/></actuator><worldbody>"),
            vec!["unknown hinge or slide joint `b`", "line 5"],
        ),
        (
            doc("<body><joint type=\"ball\" range=\"-10 30\"/><geom size=\"0.1\"/></body>"),
            vec!["range", "0 MAX", "line 3"],
        ),
        (
            doc("<body><geom type=\"mesh\" mesh=\"missing\"/></body>"),
            vec!["unknown mesh `missing`", "line 3"],
        ),
        (
            doc("<body><joint/><freejoint/><geom size=\"0.1\"/></body>"),
            vec!["free joint among 2 joints", "line 3"],
        ),
        (
            doc("<body><geom size=\"0.1\" solimp=\"0.9\" bogus=\"1\"/></body>"),
            vec!["`bogus`", "line 3"],
        ),
        (
            doc("<body><geom size=\"abc\"/></body>"),
            vec!["`abc` is not a finite number", "line 3"],
        ),
        (
            doc("<body>\n<composite/>\n</body>"),
            vec!["<composite> at line 4"],
        ),
        (
            "<mujoco>\n<equality>\n<tendon/></equality>\n</mujoco>".to_string(),
            vec!["<tendon> at line 3", "joint, connect and weld"],
        ),
        (
            "<mujoco>\n<include file=\"x.xml\"/>\n</mujoco>".to_string(),
            vec!["line 2", "x.xml", "model's directory"],
        ),
        (
            doc("<body name=\"a\"><geom size=\"0.1\"/></body>\n</worldbody>\n<contact><exclude body1=\"a\" body2=\"b\"/></contact><worldbody>"),
            vec!["unknown body `b`", "line 5"],
        ),
        (
            doc("<body><joint name=\"j\"/><geom size=\"0.1\"/></body>\n</worldbody>\n<actuator><position joint=\"k\"/></actuator><worldbody>"),
            vec!["unknown hinge or slide joint `k`", "line 5"],
        ),
        (
            "<mujoco><worldbody><body><geom size=\"0.1\"/>".to_string(),
            vec!["malformed MJCF", "not closed"],
        ),
        ("<robot/>".to_string(), vec!["not <mujoco>"]),
    ];
    for (text, needles) in cases {
        let err = error_of(&text);
        for n in needles {
            assert!(err.contains(n), "`{n}` not in: {err}\n{text}");
        }
    }
}

#[test]
fn a_missing_mesh_file_is_named_with_its_line_and_the_directories_searched() {
    let dir = std::env::temp_dir().join(format!("inhand-mjcf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("robot.xml");
    std::fs::write(
        &file,
        "<mujoco>\n<compiler meshdir=\"meshes\"/>\n<asset>\n<mesh name=\"hand\" file=\"hand.stl\"/>\n</asset>\n<worldbody><body><geom type=\"mesh\" mesh=\"hand\"/></body></worldbody>\n</mujoco>",
    )
    .unwrap();
    let err = scene_from_mjcf_file(&file, &MjcfImportOptions::default(), Some(&load_mesh_hulls))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`hand.stl` not found") && err.contains("line 4") && err.contains("meshes"),
        "{err}"
    );
    // With the file there (an OBJ tetrahedron), it loads.
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(
        dir.join("meshes/hand.obj"),
        "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("hand.stl", "hand.obj");
    std::fs::write(&file, text).unwrap();
    let scene = scene_from_mjcf_file(&file, &MjcfImportOptions::default(), Some(&load_mesh_hulls))
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(
        scene.bodies[0].geoms[0].shape,
        Shape::ConvexHull(_)
    ));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every prefix of the fixtures and of an export (cut at many byte offsets, on char
/// boundaries) is an error or a scene, never a panic; so are a few mangled copies. Every
/// error has a message at every level of its chain (an empty "Caused by:" tells a user
/// nothing).
#[test]
fn truncated_and_mangled_input_never_panics() {
    let import_text = |text: &str| {
        let result = import_text(text);
        if let Err(e) = &result {
            let mut level: Option<&dyn std::error::Error> = Some(e);
            while let Some(err) = level {
                assert!(!err.to_string().trim().is_empty(), "empty message: {e:?}");
                level = err.source();
            }
        }
        result
    };
    let mut docs = vec![
        std::fs::read_to_string(fixture("mjcf_classes.xml")).unwrap(),
        std::fs::read_to_string(fixture("mjcf_arm.xml")).unwrap(),
        std::fs::read_to_string(fixture("mjcf_hopper.xml")).unwrap(),
        std::fs::read_to_string(fixture("mjcf_ant.xml")).unwrap(),
    ];
    docs.push(scene_to_mjcf(&builtin_scenes()[0].1).unwrap());
    let mut tried = 0;
    for doc in &docs {
        let step = (doc.len() / 400).max(1);
        for cut in (0..doc.len()).step_by(step) {
            if !doc.is_char_boundary(cut) {
                continue;
            }
            let _ = import_text(&doc[..cut]);
            tried += 1;
        }
        for (from, to) in [("\"", ""), ("0", "-"), (" ", ""), ("<", "</"), ("1", "nan")] {
            let _ = import_text(&doc.replacen(from, to, 7));
        }
    }
    let deep = "<body>".repeat(10_000);
    let err = error_of(&format!("<mujoco><worldbody>{deep}"));
    assert!(err.contains("nested"), "{err}");
    println!("{tried} truncations, no panic");
}

/// A two-link arm written as one file, and the same split over `<include>`s (one nested in a
/// body, one included from an included file).
#[test]
fn includes_are_pasted_in_place_and_their_errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("inhand-mjcf-include-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("parts")).unwrap();
    let link2 = r#"<body name="link2" pos="0 0 0.3"><joint name="j2" axis="0 1 0"/>
        <geom type="capsule" size="0.03" fromto="0 0 0 0 0 0.25"/></body>"#;
    let actuators =
        r#"<actuator><position joint="j1" kp="50"/><position joint="j2" kp="20"/></actuator>"#;
    let single = format!(
        r#"<mujoco model="arm"><option timestep="0.002"/><worldbody>
        <body name="link1" pos="0 0 0.1"><joint name="j1" axis="0 0 1"/>
        <geom type="capsule" size="0.04" fromto="0 0 0 0 0 0.3"/>{link2}</body>
        </worldbody>{actuators}</mujoco>"#
    );
    std::fs::write(
        dir.join("parts/link2.xml"),
        format!("<mujoco>{link2}</mujoco>"),
    )
    .unwrap();
    std::fs::write(
        dir.join("parts/actuators.xml"),
        format!("<mujoco>{actuators}</mujoco>"),
    )
    .unwrap();
    // Paths are relative to the main model's directory, also inside included files.
    std::fs::write(
        dir.join("parts/tail.xml"),
        r#"<mujoco><include file="parts/actuators.xml"/></mujoco>"#,
    )
    .unwrap();
    let split = r#"<mujoco model="arm"><option timestep="0.002"/><worldbody>
        <body name="link1" pos="0 0 0.1"><joint name="j1" axis="0 0 1"/>
        <geom type="capsule" size="0.04" fromto="0 0 0 0 0 0.3"/>
        <include file="parts/link2.xml"/></body>
        </worldbody><include file="parts/tail.xml"/></mujoco>"#;
    std::fs::write(dir.join("arm.xml"), split).unwrap();
    let options = MjcfImportOptions::default();
    let from_files = scene_from_mjcf_file(&dir.join("arm.xml"), &options, None).unwrap();
    assert_eq!(from_files.bodies.len(), 2);
    assert_eq!(from_files.actuators.len(), 2);
    assert_same_scene(&from_files, &import_text(&single).unwrap());

    let error = |text: &str| {
        std::fs::write(dir.join("bad.xml"), text).unwrap();
        scene_from_mjcf_file(&dir.join("bad.xml"), &options, None)
            .unwrap_err()
            .to_string()
    };
    let twice = error(
        r#"<mujoco><include file="parts/actuators.xml"/><include file="parts/actuators.xml"/></mujoco>"#,
    );
    assert!(twice.contains("more than once"), "{twice}");
    let missing = error(r#"<mujoco><include file="parts/none.xml"/></mujoco>"#);
    assert!(missing.contains("none.xml"), "{missing}");
    std::fs::write(
        dir.join("parts/broken.xml"),
        "<mujoco>\n<worldbody>\n<body>\n</worldbody></mujoco>",
    )
    .unwrap();
    let inside = error(r#"<mujoco><include file="parts/broken.xml"/></mujoco>"#);
    assert!(
        inside.contains("broken.xml") && inside.contains("line 4"),
        "{inside}"
    );
    // Later errors about included elements give the line in their own file.
    std::fs::write(
        dir.join("parts/bad_value.xml"),
        "<mujoco>\n<worldbody>\n<geom size=\"x\"/>\n</worldbody></mujoco>",
    )
    .unwrap();
    let value = error(r#"<mujoco><include file="parts/bad_value.xml"/></mujoco>"#);
    assert!(value.contains("line 3") && value.contains("`x`"), "{value}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `<exclude>` removes exactly the named pair from contact, on top of the parent filter or
/// without it; the geoms keep their bits.
#[test]
fn contact_excludes_remove_the_named_body_pair() {
    let text = |flag: &str, excludes: &str| {
        format!(
            r#"<mujoco><option>{flag}</option><worldbody>
            <body name="base"><geom size="0.05"/>
            <body name="a"><joint axis="0 0 1"/><geom size="0.05"/>
              <body name="b" pos="0 0 0.2"><joint axis="0 1 0"/><geom size="0.05"/>
                <body name="c" pos="0 0 0.2"><joint axis="0 1 0"/><geom size="0.05"/></body>
              </body>
            </body></body></worldbody><contact>{excludes}</contact></mujoco>"#
        )
    };
    let collide = |scene: &Scene, x: usize, y: usize| scene.bodies_may_collide(Some(x), Some(y));
    let plain = import_text(&text("", "")).unwrap();
    assert!(
        !collide(&plain, 1, 2) && !collide(&plain, 2, 3),
        "parent filter"
    );
    assert!(collide(&plain, 1, 3));
    assert!(
        collide(&plain, 0, 1),
        "the world-welded base is nobody's parent"
    );
    assert!(plain
        .bodies
        .iter()
        .all(|b| b.geoms[0].collision_group == 1 && b.geoms[0].collision_mask == 1));
    let excluded = import_text(&text(
        "",
        r#"<exclude body1="a" body2="c"/><pair geom1="x" geom2="y"/>"#,
    ))
    .unwrap();
    assert!(!collide(&excluded, 1, 3), "excluded pair");
    assert!(!collide(&excluded, 1, 2) && !collide(&excluded, 2, 3));
    let unfiltered = import_text(&text(
        r#"<flag filterparent="disable"/>"#,
        r#"<exclude body1="a" body2="c"/>"#,
    ))
    .unwrap();
    assert!(collide(&unfiltered, 1, 2) && !collide(&unfiltered, 1, 3));
    // The world: the bodies welded to it.
    let world = import_text(&text("", r#"<exclude body1="world" body2="c"/>"#)).unwrap();
    assert!(!collide(&world, 0, 3) && collide(&world, 0, 2));
}
