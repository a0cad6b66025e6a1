//! URDF import and export tests.

use super::*;
use crate::scenes::{hand_scene, HandSceneConfig};
use inhand_core::layout::ModelLayout;

#[test]
fn rpy_round_trip() {
    let q = quat_from_rpy([0.3, -0.4, 1.2]);
    let back = quat_from_rpy(rpy_from_quat(q));
    assert!(inhand_core::math::rotation_distance_rad(q, back) < 1e-7);
    // Yaw 90°: x maps to y.
    let yaw = quat_from_rpy([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
    assert!((yaw * DVec3::X - DVec3::Y).length() < 1e-12);
}

#[test]
fn hand_round_trips_through_urdf() {
    let mut config = HandSceneConfig::palm_up_with_cube();
    config.object = None;
    let scene = hand_scene(&config);
    let export = scene_to_urdf(&scene).unwrap();
    assert!(export.meshes.is_empty());
    let imported = scene_from_urdf(&export.urdf, &UrdfImportOptions::default(), None).unwrap();
    let (a, b) = (ModelLayout::new(&scene), ModelLayout::new(&imported));
    assert_eq!(a.joint_names, b.joint_names);
    for (ra, rb) in a.joint_ranges_rad.iter().zip(&b.joint_ranges_rad) {
        assert!((ra[0] - rb[0]).abs() < 1e-12 && (ra[1] - rb[1]).abs() < 1e-12);
    }
    // The exported `world` link is the world again, not a body: the bodies are the scene's,
    // the roots hang from the world, and the MJCF (MuJoCo reserves `world`) can be written.
    assert_eq!(imported.bodies.len(), scene.bodies.len());
    assert!(imported.body_id("world").is_none());
    assert_eq!(imported.bodies[0].parent, None);
    assert!(matches!(imported.bodies[0].joint, Joint::Fixed));
    crate::mjcf::scene_to_mjcf(&imported).unwrap();
    assert_eq!(imported.couplings.len(), 4);
    // Rest poses agree body by body.
    let (pa, pb) = (scene.rest_poses(), imported.rest_poses());
    for (i, body) in scene.bodies.iter().enumerate() {
        let j = imported.body_id(&body.name).unwrap();
        assert!(
            (pa[i].position_m - pb[j].position_m).length() < 1e-9,
            "{}",
            body.name
        );
        assert!(inhand_core::math::rotation_distance_rad(pa[i].rotation, pb[j].rotation) < 1e-6);
        assert!((body.inertial.mass_kg - imported.bodies[j].inertial.mass_kg).abs() < 1e-12);
    }
}

#[test]
fn malformed_urdf_gives_typed_errors() {
    assert!(matches!(
        scene_from_urdf("<robot", &UrdfImportOptions::default(), None),
        Err(UrdfError::Parse(_))
    ));
    let two_roots = r#"<robot name="r"><link name="a"/><link name="b"/></robot>"#;
    assert!(matches!(
        scene_from_urdf(two_roots, &UrdfImportOptions::default(), None),
        Err(UrdfError::RootCount { count: 2, .. })
    ));
    let planar = r#"<robot name="r"><link name="a"/><link name="b"/>
        <joint name="plane" type="planar"><parent link="a"/><child link="b"/>
        <axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    match scene_from_urdf(planar, &UrdfImportOptions::default(), None) {
        Err(UrdfError::UnsupportedJoint { joint, kind }) => {
            assert_eq!((joint.as_str(), kind.as_str()), ("plane", "planar"))
        }
        other => panic!("expected UnsupportedJoint, got {other:?}"),
    }
    let unknown = r#"<robot name="r"><link name="a"/>
        <joint name="j" type="fixed"><parent link="a"/><child link="zz"/></joint></robot>"#;
    assert!(matches!(
        scene_from_urdf(unknown, &UrdfImportOptions::default(), None),
        Err(UrdfError::UnknownLink { .. })
    ));
    let missing = scene_from_urdf_file(
        Path::new("/nonexistent/robot.urdf"),
        &UrdfImportOptions::default(),
        None,
    );
    assert!(matches!(missing, Err(UrdfError::Io { .. })));
}

const LINK_B: &str = r#"<link name="b"><inertial><mass value="0.1"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>"#;

/// A two-link robot `a` → `b` whose only joint `j` has the given type and inner XML.
fn one_joint(kind: &str, inner: &str) -> String {
    format!(
        r#"<robot name="r"><link name="a"/>{LINK_B}
        <joint name="j" type="{kind}"><parent link="a"/><child link="b"/>
        <axis xyz="0 0 1"/>{inner}</joint></robot>"#
    )
}

fn import(text: &str) -> Result<Scene, UrdfError> {
    scene_from_urdf(text, &UrdfImportOptions::default(), None)
}

#[test]
fn good_revolute_joint_imports_with_its_values() {
    let scene = import(&one_joint(
        "revolute",
        r#"<limit lower="-1" upper="1.5" effort="2" velocity="3"/><dynamics damping="0.1" friction="0.2"/>"#,
    ))
    .unwrap();
    let (_, j) = scene.revolute_joints().next().unwrap();
    assert_eq!(j.range_rad, Some([-1.0, 1.5]));
    assert_eq!(j.damping_nm_s_per_rad, 0.1);
    assert_eq!(j.friction_loss_nm, 0.2);
    assert_eq!(scene.actuators[0].force_limit_nm, 2.0);
    // Continuous joints need no limit; a missing effort means the default force limit.
    let scene = import(&one_joint("continuous", "")).unwrap();
    let (_, j) = scene.revolute_joints().next().unwrap();
    assert_eq!(j.range_rad, None);
    assert_eq!(scene.actuators[0].force_limit_nm, 1.0);
}

#[test]
fn bad_revolute_limits_are_errors_naming_the_joint() {
    let cases = [
        ("", "no `<limit>` element"),
        (
            r#"<limit lower="1" upper="-1" effort="1" velocity="1"/>"#,
            "lower limit 1 is above upper limit -1",
        ),
        (
            r#"<limit lower="0.5" upper="0.5" effort="1" velocity="1"/>"#,
            "empty range: lower = upper = 0.5",
        ),
        (
            r#"<limit lower="NaN" upper="1" effort="1" velocity="1"/>"#,
            "non-finite limit lower = NaN, upper = 1",
        ),
        (
            r#"<limit lower="-inf" upper="inf" effort="1" velocity="1"/>"#,
            "non-finite limit lower = -inf, upper = inf",
        ),
    ];
    for (inner, want) in cases {
        match import(&one_joint("revolute", inner)) {
            Err(e @ UrdfError::JointLimit { .. }) => {
                let text = e.to_string();
                assert!(text.starts_with("joint `j` (revolute): "), "{text}");
                assert!(text.contains(want), "{inner}: {text}");
            }
            other => panic!("{inner}: expected JointLimit, got {other:?}"),
        }
    }
    // URDF 1.2 reads an omitted limit as ±inf: still an error for a revolute joint.
    let v12 = one_joint("revolute", r#"<limit effort="1" velocity="1"/>"#)
        .replace(r#"<robot name="r">"#, r#"<robot name="r" version="1.2">"#);
    assert!(matches!(import(&v12), Err(UrdfError::JointLimit { .. })));
}

#[test]
fn huge_limits_read_as_unlimited_and_export_without_them() {
    for (kind, inner) in [
        (
            "revolute",
            r#"<limit lower="-1e30" upper="1e30" effort="1" velocity="1"/>"#,
        ),
        (
            "prismatic",
            r#"<limit lower="-1e16" upper="1e16" effort="1" velocity="1"/>"#,
        ),
    ] {
        let scene = import(&one_joint(kind, inner)).unwrap();
        let (_, j) = scene.scalar_joints().next().unwrap();
        assert_eq!(j.range(), None, "{kind}");
        let urdf = crate::urdf::scene_to_urdf(&scene).unwrap().urdf;
        assert!(!urdf.contains("e30") && !urdf.contains("e16"), "{urdf}");
    }
    // Large but physical limits stay.
    let inner = r#"<limit lower="-1e3" upper="1e3" effort="1" velocity="1"/>"#;
    let scene = import(&one_joint("prismatic", inner)).unwrap();
    assert_eq!(
        scene.scalar_joints().next().unwrap().1.range(),
        Some([-1e3, 1e3])
    );
}

#[test]
fn a_robot_without_a_name_is_an_error() {
    for head in [r#"<robot name="">"#, "<robot>"] {
        let text = one_joint("continuous", "").replace(r#"<robot name="r">"#, head);
        assert!(
            matches!(import(&text), Err(UrdfError::UnnamedRobot)),
            "{head}"
        );
    }
    let dir = std::env::temp_dir().join(format!("inhand-unnamed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("robot.urdf");
    std::fs::write(
        &path,
        one_joint("continuous", "").replace(r#" name="r""#, ""),
    )
    .unwrap();
    let e = crate::urdf::scene_from_urdf_file(&path, &UrdfImportOptions::default(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("robot.urdf") && e.contains("no name"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn negative_or_nan_effort_damping_friction_are_errors() {
    let limit =
        |effort: &str| format!(r#"<limit lower="-1" upper="1" effort="{effort}" velocity="1"/>"#);
    let cases = [
        (limit("-5"), "effort", -5.0),
        (limit("NaN"), "effort", f64::NAN),
        (
            format!(r#"{}<dynamics damping="-0.5"/>"#, limit("1")),
            "damping",
            -0.5,
        ),
        (
            format!(r#"{}<dynamics friction="-2"/>"#, limit("1")),
            "friction",
            -2.0,
        ),
        (
            format!(r#"{}<dynamics damping="inf"/>"#, limit("1")),
            "damping",
            f64::INFINITY,
        ),
    ];
    for (inner, want_what, want_value) in cases {
        match import(&one_joint("revolute", &inner)) {
            Err(e @ UrdfError::InvalidJointValue { .. }) => {
                let UrdfError::InvalidJointValue {
                    ref joint,
                    what,
                    value,
                    ..
                } = e
                else {
                    unreachable!()
                };
                assert_eq!((joint.as_str(), what), ("j", want_what), "{e}");
                assert!(
                    value == want_value || (value.is_nan() && want_value.is_nan()),
                    "{e}"
                );
                assert!(
                    e.to_string().starts_with("joint `j` has an invalid "),
                    "{e}"
                );
                if want_what == "damping" && want_value == -0.5 {
                    assert_eq!(
                        e.to_string(),
                        "joint `j` has an invalid damping: -0.5 (must be finite and ≥ 0)"
                    );
                }
            }
            other => panic!("{inner}: expected InvalidJointValue, got {other:?}"),
        }
    }
}

#[test]
fn mimic_cycle_is_an_error_naming_its_joints() {
    let text = format!(
        r#"<robot name="r"><link name="a"/>{LINK_B}{}
        <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
          <mimic joint="j2"/></joint>
        <joint name="j2" type="continuous"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
          <mimic joint="j1"/></joint></robot>"#,
        LINK_B.replace("name=\"b\"", "name=\"c\"")
    );
    match import(&text) {
        Err(e @ UrdfError::MimicCycle { .. }) => {
            let UrdfError::MimicCycle { joints } = &e else {
                unreachable!()
            };
            assert_eq!(joints, &["j1", "j2", "j1"]);
            assert!(e.to_string().contains("j1 -> j2 -> j1"), "{e}");
        }
        other => panic!("expected MimicCycle, got {other:?}"),
    }
    // A joint following itself is the shortest cycle.
    let own = one_joint("continuous", r#"<mimic joint="j"/>"#);
    assert!(matches!(import(&own), Err(UrdfError::MimicCycle { joints }) if joints == ["j", "j"]));
}

fn with_inertial(mass: &str, inertia: &str) -> String {
    format!(
        r#"<robot name="r"><link name="a"/><link name="heavy"><inertial><mass value="{mass}"/>
        <inertia {inertia}/></inertial></link>
        <joint name="j" type="continuous"><parent link="a"/><child link="heavy"/>
        <axis xyz="0 0 1"/></joint></robot>"#
    )
}

const UNIT_INERTIA: &str = r#"ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4""#;

#[test]
fn absurd_or_non_finite_masses_are_errors_naming_the_link() {
    for mass in ["1e300", "1e6", "-1", "NaN", "inf"] {
        match import(&with_inertial(mass, UNIT_INERTIA)) {
            Err(e @ UrdfError::InvalidValue { .. }) => {
                let text = e.to_string();
                assert!(
                    text.starts_with("link `heavy` has an invalid mass"),
                    "{text}"
                );
                assert!(text.contains("<= 1e5 kg"), "{text}");
            }
            other => panic!("mass {mass}: expected InvalidValue, got {other:?}"),
        }
    }
    let e = import(&with_inertial("1e300", UNIT_INERTIA)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "link `heavy` has an invalid mass (must be finite, >= 0 and <= 1e5 kg): 1e300 kg"
    );
    // The bound itself is accepted.
    let scene = import(&with_inertial("1e5", UNIT_INERTIA)).unwrap();
    assert_eq!(scene.bodies[1].inertial.mass_kg, MAX_LINK_MASS_KG);
}

/// Every permutation of the principal moments satisfies `a + b ≥ c`.
fn satisfies_triangle(p: DVec3) -> bool {
    let [a, b, c] = p.to_array();
    a + b >= c && b + c >= a && c + a >= b
}

#[test]
fn inertia_violating_the_triangle_inequality_is_balanced() {
    // 1 + 1 < 5: no rigid body has these moments.
    let bad = r#"ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="5e-4""#;
    let scene = import(&with_inertial("0.1", bad)).unwrap();
    let p = scene.bodies[1].inertial.principal_inertia_kg_m2;
    assert!(satisfies_triangle(p), "{p:?}");
    // MuJoCo's balanceinertia rule: the mean of the three, trace kept.
    assert!(
        (p - DVec3::splat(7e-4 / 3.0)).abs().max_element() < 1e-12,
        "{p:?}"
    );
    assert_eq!(
        balance_inertia(DVec3::new(1.0, 2.0, 10.0)),
        Some(DVec3::splat(13.0 / 3.0))
    );
    // Valid (and exactly flat: a disc has Ixx + Iyy = Izz) moments are left alone.
    assert_eq!(balance_inertia(DVec3::new(1.0, 1.0, 2.0)), None);
    assert_eq!(balance_inertia(DVec3::new(1.0, 2.0, 3.0 + 1e-12)), None);
    let good = r#"ixx="1e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="2.5e-4""#;
    let scene = import(&with_inertial("0.1", good)).unwrap();
    let p = scene.bodies[1].inertial.principal_inertia_kg_m2;
    let mut sorted = p.to_array();
    sorted.sort_by(f64::total_cmp);
    assert!((sorted[0] - 1e-4).abs() < 1e-15 && (sorted[2] - 2.5e-4).abs() < 1e-15);
}

#[test]
fn missing_or_zero_inertial_on_a_moving_link_is_repaired() {
    let zero = r#"ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0""#;
    for text in [
        with_inertial("0", zero),
        with_inertial("0.2", zero),
        // No <inertial> at all.
        one_joint("continuous", "").replace(LINK_B, r#"<link name="b"/>"#),
    ] {
        let scene = import(&text).unwrap();
        let inertial = &scene.bodies[1].inertial;
        assert!(inertial.mass_kg >= UrdfImportOptions::default().min_link_mass_kg);
        let p = inertial.principal_inertia_kg_m2;
        assert!(p.min_element() > 0.0 && p.is_finite(), "{p:?}");
        assert!(satisfies_triangle(p), "{p:?}");
    }
}

#[test]
fn cylinder_hull_volume_is_close_to_cylinder() {
    let hull = cylinder_hull(0.02, 0.1, 64);
    let props =
        inhand_core::inertia::shape_mass_properties(&Shape::ConvexHull(Arc::new(hull))).unwrap();
    let exact = std::f64::consts::PI * 0.02f64.powi(2) * 0.1;
    assert!(
        (props.volume_m3 - exact).abs() / exact < 0.01,
        "{} vs {exact}",
        props.volume_m3
    );
}

#[test]
fn deeply_nested_xml_and_degenerate_mesh_scales_are_errors_not_aborts() {
    // 100 000 nested elements overflowed the XML reader's stack (an abort, found by fuzzing).
    let depth = 100_000;
    let deep = format!(
        r#"<robot name="r">{}{}<link name="a"/></robot>"#,
        "<a>".repeat(depth),
        "</a>".repeat(depth)
    );
    match import(&deep) {
        Err(UrdfError::Parse(m)) => assert!(m.contains("nested"), "{m}"),
        other => panic!("{other:?}"),
    }
    // Comments, declarations, quoted `>` and self-closing tags do not count as nesting.
    let ok = one_joint("continuous", r#"<!-- <a><a><a> --><?pi <b> ?>"#).replace(
        r#"<robot name="r">"#,
        r#"<!DOCTYPE robot><robot name="r>">"#,
    );
    assert!(import(&ok).is_ok(), "{:?}", import(&ok).err());
    let loader: &MeshLoader = &|_p, _s| Ok(vec![cylinder_hull(0.01, 0.02, 8)]);
    for scale in ["nan 1 1", "0 1 1", "1 inf 1", "1e300 1 1"] {
        let text = one_joint("continuous", "").replace(
            "<inertial>",
            &format!(
                r#"<collision><geometry><mesh filename="m.obj" scale="{scale}"/></geometry></collision><inertial>"#
            ),
        );
        match scene_from_urdf(&text, &UrdfImportOptions::default(), Some(loader)) {
            Err(UrdfError::InvalidValue { what, .. }) => assert_eq!(what, "mesh scale"),
            other => panic!("{scale}: {other:?}"),
        }
    }
}
