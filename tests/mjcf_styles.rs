//! MJCF as people write it (issue 40): several joints in one body (the planar root of a
//! hopper), joint `armature` and `damping` from default classes, `<flag>`s that switch parts
//! of the physics off, and a free body whose limb capsules overlap the torso and each other at
//! the joints. The fixtures `mjcf_hopper.xml` and `mjcf_ant.xml` in `assets/tests/fixtures/`
//! are this project's own, written in the style of the usual locomotion models.
//!
//! Measured (release, this machine, `compare`'s sweep for 10 s): hopper joints agree to
//! 4.6e-6 rad; ant joints 0.73 rad apart in the first seconds (its ankles start outside their
//! ranges, 30–70°, as the usual ant does, and the engines resolve the violated limit
//! differently), 0.021 rad after 5 s.

mod common;

use std::path::{Path, PathBuf};

use common::{backends, build, record_sweep, SweepSample as Sample};
use inhand::assets::mjcf::import::{scene_from_mjcf, scene_from_mjcf_file, MjcfImportOptions};
use inhand::assets::urdf::load_mesh_hulls;
use inhand::core::scene::Joint;
use inhand::core::Scene;

fn fixture(file: &str) -> Scene {
    let path: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/tests/fixtures")
        .join(file);
    scene_from_mjcf_file(&path, &MjcfImportOptions::default(), Some(&load_mesh_hulls))
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

fn sweep_everywhere(scene: &Scene, seconds: f64) -> Vec<Vec<Sample>> {
    backends()
        .into_iter()
        .map(|backend| {
            let mut sim = build(backend, scene);
            let samples = record_sweep(sim.as_mut(), seconds)
                .unwrap_or_else(|e| panic!("`{}` on {backend}: {e}", scene.name));
            assert!(
                samples.iter().all(|s| s.touching == 0),
                "`{}` on {backend}: contact",
                scene.name
            );
            samples
        })
        .collect()
}

fn max_joint_gap(a: &[Sample], b: &[Sample], from_s: f64) -> f64 {
    a.iter()
        .zip(b)
        .filter(|(x, _)| x.time_s > from_s)
        .flat_map(|(x, y)| x.q.iter().zip(&y.q).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max)
}

/// Three joints in the torso become two massless helper bodies and the torso, in MuJoCo's
/// joint order; armature and damping come from the default class unless a joint sets them.
#[test]
fn a_multi_joint_root_is_a_chain_and_keeps_joint_order() {
    let scene = fixture("mjcf_hopper.xml");
    let names: Vec<&str> = scene.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(
        names[..3],
        ["torso/rootx", "torso/rootz", "torso"],
        "{names:?}"
    );
    let joints: Vec<&str> = scene.scalar_joints().map(|(_, j)| j.name()).collect();
    assert_eq!(
        joints,
        [
            "rootx",
            "rootz",
            "rooty",
            "thigh_joint",
            "leg_joint",
            "foot_joint"
        ]
    );
    assert!(scene.bodies[0].inertial.mass_kg <= 1e-6 && scene.bodies[0].geoms.is_empty());
    let armature = |name: &str| {
        scene
            .scalar_joints()
            .find(|(_, j)| j.name() == name)
            .map(|(_, j)| (j.armature(), j.damping()))
    };
    assert_eq!(armature("rootx"), Some((0.0, 0.0)));
    assert_eq!(armature("thigh_joint"), Some((0.01, 0.5)));
    assert_eq!(scene.options.gravity_m_s2.length(), 0.0, "gravity disabled");
}

#[test]
fn the_hopper_and_the_ant_run_ten_seconds_and_the_engines_agree() {
    for (file, from_s, bound_rad) in [("mjcf_hopper.xml", 0.0, 1e-3), ("mjcf_ant.xml", 5.0, 0.05)] {
        let scene = fixture(file);
        let runs = sweep_everywhere(&scene, 10.0);
        if let [a, b] = &runs[..] {
            let gap = max_joint_gap(a, b, from_s);
            println!("{file}: joints max {gap:.2e} rad after {from_s} s");
            assert!(gap < bound_rad, "{file}: {gap}");
        }
    }
}

const FLAGGED: &str = r#"<mujoco model="flags">
  <option><flag FLAG="disable"/></option>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="a" pos="0 0 0.5">
      <joint name="hinge" type="hinge" axis="0 1 0" range="-0.5 0.5" limited="true"/>
      <geom name="ga" type="sphere" size="0.1" mass="1"/>
    </body>
  </worldbody>
  EXTRA
</mujoco>"#;

fn flagged(flag: &str, extra: &str) -> Result<Scene, String> {
    let text = FLAGGED.replace("FLAG", flag).replace("EXTRA", extra);
    scene_from_mjcf(&text, &MjcfImportOptions::default(), None).map_err(|e| e.to_string())
}

#[test]
fn physics_flags_map_onto_the_scene_or_are_refused_by_name() {
    let s = flagged("contact", "").expect("contact");
    assert!(s
        .bodies
        .iter()
        .flat_map(|b| &b.geoms)
        .chain(&s.static_geoms)
        .all(|g| g.collision_group == 0 && g.collision_mask == 0));
    let s = flagged("limit", "").expect("limit");
    assert!(matches!(&s.bodies[0].joint, Joint::Revolute(j) if j.range_rad.is_none()));
    let s = flagged("gravity", "").expect("gravity");
    assert_eq!(s.options.gravity_m_s2.length(), 0.0);
    let equality = r#"<equality><joint joint1="hinge" joint2="hinge"/></equality>"#;
    assert!(
        flagged("equality", equality).is_ok(),
        "skipped when disabled"
    );
    let err = flagged("gravity", equality).expect_err("equality is not supported");
    assert!(err.contains("equality"), "{err}");
    for refused in ["passive", "constraint"] {
        let err = flagged(refused, "").expect_err(refused);
        assert!(err.contains(refused) && err.contains("line 2"), "{err}");
    }
}
