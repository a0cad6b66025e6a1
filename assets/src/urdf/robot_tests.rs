//! Users' own robots: prismatic joints, URDFs rooted at `world`, reserved link names and
//! `package://` meshes (the fixtures are in `assets/tests/fixtures/`).

use super::*;
use inhand_core::layout::ModelLayout;

const GRIPPER: &str = include_str!("../../tests/fixtures/parallel_gripper.urdf");
const WORLD_SLIDER: &str = include_str!("../../tests/fixtures/world_slider.urdf");

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn import(text: &str) -> Result<Scene, UrdfError> {
    scene_from_urdf(text, &UrdfImportOptions::default(), None)
}

fn prismatic<'a>(scene: &'a Scene, name: &str) -> &'a PrismaticJoint {
    scene
        .bodies
        .iter()
        .find_map(|b| match &b.joint {
            Joint::Prismatic(j) if j.name == name => Some(j),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no prismatic joint `{name}`"))
}

#[test]
fn gripper_imports_prismatic_fingers_with_a_mimic_coupling() {
    let scene = import(GRIPPER).unwrap();
    let layout = ModelLayout::new(&scene);
    assert_eq!(
        layout.joint_names,
        ["left_finger_joint", "right_finger_joint"]
    );
    assert_eq!(layout.joint_kinds, [JointKind::Prismatic; 2]);
    assert_eq!(layout.joint_ranges_rad, [[-0.02, 0.02]; 2]);
    let left = prismatic(&scene, "left_finger_joint");
    assert_eq!(left.axis, DVec3::X);
    assert_eq!(left.range_m, Some([-0.02, 0.02]));
    assert_eq!(
        (
            left.damping_n_s_per_m,
            left.friction_loss_n,
            left.armature_kg
        ),
        (0.5, 0.05, 0.01)
    );
    assert_eq!(prismatic(&scene, "right_finger_joint").axis, -DVec3::X);
    // One servo (the mimic finger follows through the coupling), in N/m, N·s/m and N.
    let defaults = UrdfImportOptions::default();
    assert_eq!(scene.actuators.len(), 1);
    let a = &scene.actuators[0];
    assert_eq!(a.joint, "left_finger_joint");
    assert_eq!(Some(a.kp_nm_per_rad), defaults.default_prismatic_kp_n_per_m);
    assert_eq!(
        Some(a.kd_nm_s_per_rad),
        defaults.default_prismatic_kd_n_s_per_m
    );
    assert_eq!(a.force_limit_nm, 20.0);
    assert_eq!(a.target_range_rad, [-0.02, 0.02]);
    assert_eq!(scene.couplings.len(), 1);
    let c = &scene.couplings[0];
    assert_eq!(
        (c.follower.as_str(), c.leader.as_str(), c.ratio),
        ("right_finger_joint", "left_finger_joint", 1.0)
    );
    assert_eq!(c.stiffness_nm_per_rad, defaults.mimic_stiffness_n_per_m);
    // Realistic masses, and the fingers hang 20 mm below the palm centre, 30 mm out.
    let mass = |n: &str| scene.bodies[scene.body_id(n).unwrap()].inertial.mass_kg;
    assert_eq!((mass("palm"), mass("left_finger")), (0.5, 0.05));
    let rest = scene.rest_poses();
    let p = rest[scene.body_id("right_finger").unwrap()].position_m;
    assert!(
        (p - DVec3::new(-0.03, 0.0, -0.02)).length() < 1e-12,
        "{p:?}"
    );
    // MuJoCo gets slide joints with the same numbers.
    let mjcf = crate::mjcf::scene_to_mjcf(&scene).unwrap();
    assert!(
        mjcf.contains(r#"name="left_finger_joint" type="slide""#),
        "{mjcf}"
    );
    assert!(mjcf.contains(r#"range="-0.02 0.02""#), "{mjcf}");
    assert!(mjcf.contains(r#"frictionloss="0.05""#), "{mjcf}");
}

#[test]
fn prismatic_joints_survive_export_and_import() {
    let scene = import(GRIPPER).unwrap();
    let export = scene_to_urdf(&scene).unwrap();
    assert!(
        export.urdf.contains(r#"type="prismatic""#),
        "{}",
        export.urdf
    );
    let back = import(&export.urdf).unwrap();
    assert_eq!(back.bodies.len(), scene.bodies.len());
    for name in ["left_finger_joint", "right_finger_joint"] {
        let (a, b) = (prismatic(&scene, name), prismatic(&back, name));
        assert_eq!(a.axis, b.axis, "{name}");
        assert_eq!(a.range_m, b.range_m, "{name}");
        assert_eq!(a.damping_n_s_per_m, b.damping_n_s_per_m, "{name}");
        assert_eq!(a.friction_loss_n, b.friction_loss_n, "{name}");
    }
    assert_eq!(back.actuators[0].force_limit_nm, 20.0);
    assert_eq!(back.couplings[0].follower, "right_finger_joint");
    assert_eq!(back.couplings[0].ratio, 1.0);
    let (pa, pb) = (scene.rest_poses(), back.rest_poses());
    for (i, body) in scene.bodies.iter().enumerate() {
        let j = back.body_id(&body.name).unwrap();
        assert!((pa[i].position_m - pb[j].position_m).length() < 1e-12);
        assert_eq!(body.inertial.mass_kg, back.bodies[j].inertial.mass_kg);
    }
    // An unlimited slide (the scene allows one, URDF does not) is written with ±1e6 m.
    let mut unlimited = scene.clone();
    let body = unlimited.body_id("left_finger").unwrap();
    if let Joint::Prismatic(j) = &mut unlimited.bodies[body].joint {
        j.range_m = None;
    }
    let text = scene_to_urdf(&unlimited).unwrap().urdf;
    let back = import(&text).unwrap();
    let r = prismatic(&back, "left_finger_joint").range_m;
    assert_eq!(
        r,
        Some([-UNLIMITED_PRISMATIC_RANGE_M, UNLIMITED_PRISMATIC_RANGE_M])
    );
}

/// A two-link robot `a` → `b` whose only joint `s` is prismatic along `axis`, with `inner`.
fn slide(axis: &str, inner: &str) -> String {
    format!(
        r#"<robot name="r"><link name="a"/><link name="b"><inertial><mass value="0.05"/>
        <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
        <joint name="s" type="prismatic"><parent link="a"/><child link="b"/>
        <axis xyz="{axis}"/>{inner}</joint></robot>"#
    )
}

#[test]
fn malformed_prismatic_joints_are_typed_errors() {
    let limit = |lo: &str, hi: &str| {
        format!(r#"<limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/>"#)
    };
    for (inner, want) in [
        (String::new(), "no `<limit>` element"),
        (
            limit("0.1", "-0.1"),
            "lower limit 0.1 is above upper limit -0.1",
        ),
        (limit("0.02", "0.02"), "empty range"),
        (limit("NaN", "0.1"), "non-finite limit"),
        (limit("0", "inf"), "non-finite limit"),
    ] {
        match import(&slide("1 0 0", &inner)) {
            Err(e @ UrdfError::JointLimit { .. }) => {
                let text = e.to_string();
                assert!(text.starts_with("joint `s` (prismatic): "), "{text}");
                assert!(text.contains(want), "{inner}: {text}");
            }
            other => panic!("{inner}: expected JointLimit, got {other:?}"),
        }
    }
    let good = limit("-0.1", "0.1");
    for (inner, what) in [
        (
            r#"<limit lower="0" upper="1" effort="NaN" velocity="1"/>"#.to_string(),
            "effort",
        ),
        (
            r#"<limit lower="0" upper="1" effort="1" velocity="-2"/>"#.to_string(),
            "velocity",
        ),
        (
            r#"<limit lower="0" upper="1" effort="1" velocity="NaN"/>"#.to_string(),
            "velocity",
        ),
        (format!(r#"{good}<dynamics damping="NaN"/>"#), "damping"),
        (format!(r#"{good}<dynamics friction="-1"/>"#), "friction"),
        (
            format!(r#"{good}<mimic joint="s" multiplier="NaN"/>"#),
            "mimic",
        ),
    ] {
        match import(&slide("1 0 0", &inner)) {
            Err(UrdfError::InvalidJointValue { joint, what: w, .. }) => {
                assert_eq!((joint.as_str(), w), ("s", what), "{inner}")
            }
            // A joint following itself is caught first as the shortest mimic cycle.
            Err(UrdfError::MimicCycle { .. }) if what == "mimic" => {}
            other => panic!("{inner}: expected InvalidJointValue({what}), got {other:?}"),
        }
    }
    for axis in ["0 0 0", "NaN 0 1", "inf 0 0"] {
        assert!(
            matches!(
                import(&slide(axis, &good)),
                Err(UrdfError::InvalidValue {
                    what: "joint axis",
                    ..
                })
            ),
            "axis {axis}"
        );
    }
    // And a good one imports, with a default force limit when the effort is missing.
    let scene = import(&slide(
        "0 2 0",
        r#"<limit lower="-0.1" upper="0.1" velocity="1"/>"#,
    ))
    .unwrap();
    assert_eq!(prismatic(&scene, "s").axis, DVec3::Y);
    assert_eq!(scene.actuators[0].force_limit_nm, 10.0);
}

#[test]
fn mimic_couplings_take_the_followers_units() {
    // A slide following a hinge: the spring acts on the slide, in N/m.
    let text = r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
        <joint name="hinge" type="revolute"><parent link="a"/><child link="b"/>
          <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        <joint name="slide" type="prismatic"><parent link="b"/><child link="c"/>
          <axis xyz="1 0 0"/><limit lower="-0.1" upper="0.1" effort="5" velocity="1"/>
          <mimic joint="hinge" multiplier="0.05"/></joint></robot>"#;
    let scene = import(text).unwrap();
    let options = UrdfImportOptions::default();
    assert_eq!(scene.actuators.len(), 1);
    // The hinge's servo is derived from its inertia (the URDF gives no gains).
    let omega = options.servo_bandwidth_rad_s;
    let omega_cap = options.max_servo_omega_dt / scene.options.timestep_s;
    let [lightest, heaviest] = super::joint_inertia_ranges(&scene)[0];
    assert_eq!(
        scene.actuators[0].kp_nm_per_rad,
        (heaviest * omega * omega).min(lightest * omega_cap * omega_cap)
    );
    let c = &scene.couplings[0];
    assert_eq!(
        (c.ratio, c.stiffness_nm_per_rad),
        (0.05, options.mimic_stiffness_n_per_m)
    );
    assert_eq!(c.damping_nm_s_per_rad, options.mimic_damping_n_s_per_m);
}

#[test]
fn a_world_root_is_the_world() {
    let options = UrdfImportOptions {
        mesh_root: Some(fixtures()),
        package_paths: vec![fixtures().join("packages")],
        ..UrdfImportOptions::default()
    };
    let scene = scene_from_urdf(WORLD_SLIDER, &options, Some(&load_mesh_hulls)).unwrap();
    let names: Vec<&str> = scene.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["base_link", "turret", "carriage"]);
    let base = &scene.bodies[0];
    assert_eq!(base.parent, None);
    assert!(matches!(base.joint, Joint::Fixed));
    assert_eq!(base.pose_in_parent.position_m, DVec3::new(0.0, 0.0, 0.3));
    assert!(matches!(base.geoms[0].shape, Shape::ConvexHull(_)));
    let layout = ModelLayout::new(&scene);
    assert_eq!(layout.joint_names, ["turn", "lift"]);
    assert_eq!(
        layout.joint_kinds,
        [JointKind::Revolute, JointKind::Prismatic]
    );
    // MuJoCo, which reserves the name `world`, takes it.
    crate::mjcf::scene_to_mjcf(&scene).unwrap();

    // Inline: geometry on the world link is static; a joint from `world` moves a root body;
    // `floating_base` frees what was welded to `world`.
    let text = r#"<robot name="w">
        <link name="world"><collision name="floor"><geometry><box size="1 1 0.1"/></geometry>
          </collision></link>
        <link name="post"/><link name="arm"/>
        <joint name="weld" type="fixed"><parent link="world"/><child link="post"/>
          <origin xyz="0 0 1"/></joint>
        <joint name="swing" type="continuous"><parent link="world"/><child link="arm"/>
          <origin xyz="1 0 0"/><axis xyz="0 0 1"/></joint></robot>"#;
    let mut options = UrdfImportOptions {
        base_pose: Pose::from_position(DVec3::new(0.0, 0.0, 0.5)),
        ..UrdfImportOptions::default()
    };
    let scene = scene_from_urdf(text, &options, None).unwrap();
    assert_eq!(scene.static_geoms.len(), 1);
    assert_eq!(scene.static_geoms[0].name, "floor");
    assert_eq!(scene.static_geoms[0].pose.position_m.z, 0.5);
    let arm = &scene.bodies[scene.body_id("arm").unwrap()];
    assert_eq!(arm.parent, None);
    assert!(matches!(arm.joint, Joint::Revolute(_)));
    assert_eq!(arm.pose_in_parent.position_m, DVec3::new(1.0, 0.0, 0.5));
    crate::mjcf::scene_to_mjcf(&scene).unwrap();
    options.floating_base = true;
    let scene = scene_from_urdf(text, &options, None).unwrap();
    let post = &scene.bodies[scene.body_id("post").unwrap()];
    assert!(matches!(&post.joint, Joint::Free(f) if f.name == "post_free"));
    assert_eq!(post.pose_in_parent.position_m.z, 1.5);
    assert!(matches!(
        scene.bodies[scene.body_id("arm").unwrap()].joint,
        Joint::Revolute(_)
    ));
}

#[test]
fn reserved_and_duplicate_link_names() {
    // A `world` link that is not the root is a body: renamed past any name already taken.
    let text = r#"<robot name="r"><link name="base"/><link name="world"/><link name="world_link"/>
        <joint name="j" type="continuous"><parent link="base"/><child link="world"/>
          <axis xyz="0 0 1"/></joint>
        <joint name="k" type="fixed"><parent link="world"/><child link="world_link"/></joint>
        </robot>"#;
    let scene = import(text).unwrap();
    let names: Vec<&str> = scene.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["base", "world_link2", "world_link"]);
    assert_eq!(scene.bodies[2].parent, Some(1));
    crate::mjcf::scene_to_mjcf(&scene).unwrap();
    let twice = r#"<robot name="r"><link name="a"/><link name="a"/></robot>"#;
    assert!(matches!(import(twice), Err(UrdfError::DuplicateLink { link }) if link == "a"));
}

/// A fresh directory tree `ROOT/{pkgs/inhand_pkg/meshes/m.obj, urdf/, local/l.obj}`.
fn mesh_tree(tag: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("inhand-urdf-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    for dir in ["pkgs/inhand_pkg/meshes", "urdf", "local"] {
        std::fs::create_dir_all(root.join(dir)).unwrap();
    }
    std::fs::write(root.join("pkgs/inhand_pkg/meshes/m.obj"), "").unwrap();
    std::fs::write(root.join("local/l.obj"), "").unwrap();
    root
}

#[test]
fn mesh_uris_resolve_against_the_search_path() {
    let root = mesh_tree("resolve");
    let urdf_dir = root.join("urdf");
    let pkgs = root.join("pkgs");
    let want = pkgs.join("inhand_pkg/meshes/m.obj");
    let uri = "package://inhand_pkg/meshes/m.obj";
    // A directory holding the package, or the package directory itself.
    assert_eq!(
        resolve_mesh(uri, Some(&urdf_dir), std::slice::from_ref(&pkgs)),
        Ok(want.clone())
    );
    assert_eq!(
        resolve_mesh(uri, None, &[pkgs.join("inhand_pkg")]),
        Ok(pkgs.join("inhand_pkg").join("meshes/m.obj"))
    );
    // The URDF directory's ancestors are searched too (`PKG/urdf/robot.urdf`).
    assert_eq!(
        resolve_mesh(uri, Some(&pkgs.join("inhand_pkg/urdf")), &[]),
        Ok(want.clone())
    );
    // Not found: every directory searched is named, package paths first.
    let err = resolve_mesh(uri, Some(&urdf_dir), &[root.join("local")]).unwrap_err();
    assert_eq!(err[0], root.join("local"));
    assert!(err.contains(&urdf_dir) && err.contains(&root), "{err:?}");
    assert!(resolve_mesh("package://inhand_pkg", Some(&urdf_dir), &[]).is_err());
    // Relative paths: the URDF's directory first, then the package paths.
    assert_eq!(
        resolve_mesh("l.obj", Some(&urdf_dir), &[root.join("local")]),
        Ok(root.join("local/l.obj"))
    );
    assert_eq!(
        resolve_mesh("file://../local/l.obj", Some(&urdf_dir), &[]),
        Ok(urdf_dir.join("../local/l.obj"))
    );
    assert_eq!(
        resolve_mesh(&want.display().to_string(), None, &[]),
        Ok(want.clone())
    );
    assert_eq!(
        resolve_mesh("/nonexistent/inhand/m.obj", Some(&urdf_dir), &[]),
        Err(Vec::new())
    );
    // Nothing to search (text without a root): handed on as written.
    assert_eq!(
        resolve_mesh("a/b.obj", None, &[]),
        Ok(PathBuf::from("a/b.obj"))
    );

    // Through the importer: a typed error naming the URI and the directories.
    let text = r#"<robot name="r"><link name="a"><collision><geometry>
        <mesh filename="package://nowhere_pkg/m.stl"/></geometry></collision></link></robot>"#;
    let options = UrdfImportOptions {
        mesh_root: Some(urdf_dir.clone()),
        package_paths: vec![pkgs.clone()],
        ..UrdfImportOptions::default()
    };
    let loader: &MeshLoader = &|_p, _s| Ok(vec![cylinder_hull(0.01, 0.02, 8)]);
    match scene_from_urdf(text, &options, Some(loader)) {
        Err(e @ UrdfError::MeshNotFound { .. }) => {
            let text = e.to_string();
            assert!(text.contains("package://nowhere_pkg/m.stl"), "{text}");
            assert!(text.contains(&pkgs.display().to_string()), "{text}");
            assert!(text.contains(&urdf_dir.display().to_string()), "{text}");
        }
        other => panic!("expected MeshNotFound, got {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&root);
}
