use std::collections::HashMap;

use glam::DVec3;
use inhand_core::layout::ModelLayout;
use inhand_core::scene::{Body, FreeJoint, Inertial, Joint, Shape};

use super::*;
use crate::scenes::{hand_scene, HandSceneConfig};

/// One parsed element: name, attributes and the name of its parent element.
struct Element {
    name: String,
    attrs: HashMap<String, String>,
    parent: String,
}

/// Parses with a real XML parser (checks well-formedness and matching end tags).
fn parse(xml: &str) -> Vec<Element> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut stack: Vec<String> = Vec::new();
    let mut out = Vec::new();
    loop {
        let event = reader.read_event().expect("well-formed XML");
        let (start, is_empty) = match &event {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            Event::End(_) => {
                stack.pop();
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        if let Some(e) = start {
            let name = String::from_utf8(e.name().as_ref().to_vec()).unwrap();
            let attrs = e
                .attributes()
                .map(|a| {
                    let a = a.expect("valid attribute");
                    (
                        String::from_utf8(a.key.as_ref().to_vec()).unwrap(),
                        a.unescape_value().expect("valid escape").into_owned(),
                    )
                })
                .collect();
            out.push(Element {
                name: name.clone(),
                attrs,
                parent: stack.last().cloned().unwrap_or_default(),
            });
            if !is_empty {
                stack.push(name);
            }
        }
    }
    assert!(stack.is_empty(), "unclosed elements: {stack:?}");
    out
}

fn count<'a>(elems: &'a [Element], name: &str) -> Vec<&'a Element> {
    elems.iter().filter(|e| e.name == name).collect()
}

fn floats(s: &str) -> Vec<f64> {
    s.split_whitespace().map(|v| v.parse().unwrap()).collect()
}

#[test]
fn hand_scene_mjcf_parses_and_has_every_part() {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    let layout = ModelLayout::new(&scene);
    let xml = scene_to_mjcf(&scene).expect("valid scene");
    let elems = parse(&xml);

    let compiler = &count(&elems, "compiler")[0];
    assert_eq!(compiler.attrs["angle"], "radian");
    assert_eq!(compiler.attrs["inertiafromgeom"], "false");
    let option = &count(&elems, "option")[0];
    assert_eq!(option.attrs["integrator"], "implicitfast");
    assert_eq!(
        floats(&option.attrs["timestep"]),
        vec![scene.options.timestep_s]
    );
    assert_eq!(floats(&option.attrs["gravity"]), vec![0.0, 0.0, -9.81]);
    assert_eq!(
        option.attrs["iterations"],
        scene.options.solver_iterations.to_string()
    );

    let bodies = count(&elems, "body");
    assert_eq!(bodies.len(), scene.bodies.len());
    // Every body has exactly one explicit inertial, with the scene's numbers bit for bit.
    let inertials = count(&elems, "inertial");
    assert_eq!(inertials.len(), scene.bodies.len());
    for (elem, body) in inertials.iter().zip(bodies.iter()) {
        let scene_body = &scene.bodies[scene.body_id(&body.attrs["name"]).unwrap()];
        assert_eq!(elem.parent, "body");
        assert_eq!(
            floats(&elem.attrs["mass"]),
            vec![scene_body.inertial.mass_kg]
        );
        assert_eq!(
            floats(&elem.attrs["diaginertia"]),
            scene_body
                .inertial
                .principal_inertia_kg_m2
                .to_array()
                .to_vec()
        );
    }

    let joints: Vec<_> = count(&elems, "joint")
        .into_iter()
        .filter(|e| e.parent == "body")
        .collect();
    let hinges: Vec<_> = joints
        .iter()
        .filter(|j| j.attrs["type"] == "hinge")
        .collect();
    assert_eq!(hinges.len(), 24);
    assert_eq!(
        joints.iter().filter(|j| j.attrs["type"] == "free").count(),
        1
    );
    for h in &hinges {
        let j = layout.joint(&h.attrs["name"]).unwrap();
        assert_eq!(h.attrs["limited"], "true");
        assert_eq!(
            floats(&h.attrs["range"]),
            layout.joint_ranges_rad[j].to_vec()
        );
        assert!(h.attrs.contains_key("armature") && h.attrs.contains_key("damping"));
    }

    let geoms = count(&elems, "geom");
    assert_eq!(geoms.len(), layout.geom_names.len());
    for g in &geoms {
        assert!(layout.geom(&g.attrs["name"]).is_ok());
        assert!(g.attrs.contains_key("contype") && g.attrs.contains_key("conaffinity"));
        if g.attrs["type"] == "capsule" {
            assert_eq!(floats(&g.attrs["size"]).len(), 2);
        }
    }
    assert_eq!(count(&elems, "site").len(), layout.site_names.len());

    let positions = count(&elems, "position");
    assert_eq!(positions.len(), 20);
    for p in &positions {
        let a = &scene.actuators[layout.actuator(&p.attrs["name"]).unwrap()];
        assert_eq!(p.attrs["joint"], a.joint);
        assert_eq!(floats(&p.attrs["kp"]), vec![a.kp_nm_per_rad]);
        assert_eq!(p.attrs["forcelimited"], "true");
        assert_eq!(
            floats(&p.attrs["forcerange"]),
            vec![-a.force_limit_nm, a.force_limit_nm]
        );
        assert_eq!(floats(&p.attrs["ctrlrange"]), a.target_range_rad.to_vec());
    }

    let tendons = count(&elems, "fixed");
    assert_eq!(tendons.len(), 4);
    for t in &tendons {
        assert_eq!(floats(&t.attrs["springlength"]), vec![0.0, 0.0]);
        let c = scene
            .couplings
            .iter()
            .find(|c| c.name == t.attrs["name"])
            .unwrap();
        assert_eq!(floats(&t.attrs["stiffness"]), vec![c.stiffness_nm_per_rad]);
    }
    let tendon_joints: Vec<_> = count(&elems, "joint")
        .into_iter()
        .filter(|e| e.parent == "fixed")
        .collect();
    assert_eq!(tendon_joints.len(), 8);
    // The hand's masks already agree under both rules: no exclusions needed.
    assert!(count(&elems, "exclude").is_empty());
}

#[test]
fn names_are_escaped_and_hulls_are_inline_meshes() {
    let mut scene = Scene::new("odd \"names\" & <brackets>");
    let tetra = inhand_core::scene::ConvexMesh {
        vertices_m: vec![DVec3::ZERO, DVec3::X * 0.1, DVec3::Y * 0.1, DVec3::Z * 0.1],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    };
    let geom = Geom::new(
        "hull <1> & 'x'",
        Shape::ConvexHull(std::sync::Arc::new(tetra)),
        Pose::IDENTITY,
        0.7,
    );
    scene.add_body(Body {
        name: "a&b".into(),
        parent: None,
        pose_in_parent: Pose::from_position(DVec3::new(0.0, 0.0, 0.5)),
        joint: Joint::Free(FreeJoint {
            name: "free\"j\"".into(),
            damping: 0.0,
        }),
        geoms: vec![geom],
        inertial: Inertial {
            mass_kg: 0.1,
            com_m: DVec3::splat(0.025),
            principal_inertia_kg_m2: DVec3::splat(1e-5),
            principal_axes: glam::DQuat::IDENTITY,
        },
        sites: Vec::new(),
    });
    scene
        .static_geoms
        .push(Geom::new("floor", Shape::Plane, Pose::IDENTITY, 1.0));
    let xml = scene_to_mjcf(&scene).unwrap();
    let elems = parse(&xml);
    assert_eq!(count(&elems, "mujoco")[0].attrs["model"], scene.name);
    assert_eq!(count(&elems, "body")[0].attrs["name"], "a&b");
    let mesh = &count(&elems, "mesh")[0];
    assert_eq!(mesh.attrs["name"], "hull <1> & 'x'");
    assert_eq!(floats(&mesh.attrs["vertex"]).len(), 12);
    let geoms = count(&elems, "geom");
    assert_eq!(geoms[0].attrs["type"], "plane");
    assert_eq!(geoms[0].parent, "worldbody");
    assert_eq!(geoms[1].attrs["mesh"], "hull <1> & 'x'");
}

#[test]
fn mismatched_filters_become_exclusions_and_pairs() {
    let mut scene = Scene::new("filters");
    let body = |name: &str, geoms: Vec<Geom>| Body {
        name: name.into(),
        parent: None,
        pose_in_parent: Pose::from_position(DVec3::Z),
        joint: Joint::Free(FreeJoint {
            name: format!("{name}_free"),
            damping: 0.0,
        }),
        geoms,
        inertial: Inertial {
            mass_kg: 1.0,
            com_m: DVec3::ZERO,
            principal_inertia_kg_m2: DVec3::splat(0.01),
            principal_axes: glam::DQuat::IDENTITY,
        },
        sites: Vec::new(),
    };
    let ball = |name: &str, group: u32, mask: u32| {
        let mut g = Geom::new(name, Shape::Sphere { radius_m: 0.1 }, Pose::IDENTITY, 0.3);
        g.collision_group = group;
        g.collision_mask = mask;
        g
    };
    scene.add_body(body("a", vec![ball("a0", 1, 1), ball("a1", 4, 4)]));
    scene.add_body(body("b", vec![ball("b0", 2, 1), ball("b1", 4, 4)]));
    // A floor that the one-way geom `a0` would hit under MuJoCo's OR rule only.
    scene.static_geoms.push(ball("floor_ball", 1, 4 | 2));
    let elems = parse(&scene_to_mjcf(&scene).unwrap());
    let excludes: Vec<(String, String)> = count(&elems, "exclude")
        .iter()
        .map(|e| (e.attrs["body1"].clone(), e.attrs["body2"].clone()))
        .collect();
    assert!(excludes.contains(&("a".into(), "b".into())), "{excludes:?}");
    let pairs = count(&elems, "pair");
    assert!(pairs
        .iter()
        .any(|p| p.attrs["geom1"] == "a1" && p.attrs["geom2"] == "b1"));
    // Masks are written as C ints: u32::MAX becomes -1.
    scene.bodies[0].geoms.push(ball("all", 1, u32::MAX));
    let elems = parse(&scene_to_mjcf(&scene).unwrap());
    let g = count(&elems, "geom")
        .into_iter()
        .find(|g| g.attrs["name"] == "all")
        .map(|g| g.attrs["conaffinity"].clone());
    assert_eq!(g.as_deref(), Some("-1"));
}

#[test]
fn invalid_scenes_are_typed_errors() {
    let mut scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    scene.options.timestep_s = f64::NAN;
    assert!(matches!(
        scene_to_mjcf(&scene),
        Err(SceneError::InvalidValue { .. })
    ));
    let mut scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    scene.bodies[0].name = WORLD_BODY.into();
    assert!(matches!(
        scene_to_mjcf(&scene),
        Err(SceneError::Unsupported { .. })
    ));
}
