//! MJCF as people write it (issue 40): several joints in one body (the planar root of a
//! hopper), joint `armature` and `damping` from default classes, `<flag>`s that switch parts
//! of the physics off, a free body whose limb capsules overlap the torso and each other at the
//! joints, joint springs and fluid forces (MuJoCo only); constraints are in
//! `tests/mjcf_constraints.rs`. The fixtures `mjcf_hopper.xml` and `mjcf_ant.xml` in `assets/tests/fixtures/`
//! are this project's own, written in the style of the usual locomotion models.
//!
//! Measured (release, this machine, `compare`'s sweep for 10 s): hopper joints agree to
//! 4.6e-6 rad; ant joints 0.73 rad apart in the first seconds (its ankles start outside their
//! ranges, 30–70°, as the usual ant does, and the engines resolve the violated limit
//! differently), 0.021 rad after 5 s.

mod common;

use std::path::{Path, PathBuf};

use common::{backends, build, joint_gap, max_of, record_sweep, SweepSample as Sample};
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
            let gap = max_of(&joint_gap(a, b, from_s));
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
      <joint name="hinge" type="hinge" axis="0 1 0" range="-0.5 0.5" limited="true"
             damping="0.3" frictionloss="0.1" stiffness="2"/>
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
fn physics_flags_map_onto_the_scene() {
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
    let equality = r#"<equality><joint joint1="hinge" polycoef="0.1"/></equality>"#;
    let skipped = flagged("equality", equality).expect("skipped when disabled");
    assert!(skipped.equalities.is_empty());
    let kept = flagged("gravity", equality).expect("an equality");
    assert_eq!(kept.equalities.len(), 1);
    let hinge = |s: &Scene| match &s.bodies[0].joint {
        Joint::Revolute(j) => (
            j.range_rad.is_some(),
            j.damping_nm_s_per_rad,
            j.friction_loss_nm,
        ),
        other => panic!("{other:?}"),
    };
    let s = flagged("gravity", equality).expect("nothing disabled");
    assert_eq!(hinge(&s), (true, 0.3, 0.1));
    assert_eq!(s.joint_springs.len(), 1);
    // `passive`: no damping, springs or fluid; limits and friction loss stay.
    let s = flagged("passive", equality).expect("passive");
    assert_eq!(hinge(&s), (true, 0.0, 0.1));
    assert!(s.joint_springs.is_empty() && s.equalities.len() == 1);
    // `constraint`: no contacts, limits, equalities or friction loss; damping stays.
    let s = flagged("constraint", equality).expect("constraint");
    assert_eq!(hinge(&s), (false, 0.3, 0.0));
    assert!(s.equalities.is_empty());
    assert!(s.bodies[0].geoms.iter().all(|g| g.collision_mask == 0));
}

/// Joint `stiffness` and `springref` (degrees under `angle="degree"`): a damped spring hinge
/// in zero gravity settles at its reference on both engines, swings at √(k/I) on the way, and
/// the spring survives an export and re-import.
#[test]
fn joint_springs_pull_to_their_reference_on_both_engines() {
    let text = r#"<mujoco model="spring">
      <compiler angle="degree"/>
      <option timestep="0.002"><flag gravity="disable"/></option>
      <worldbody>
        <body name="arm">
          <joint name="hinge" type="hinge" axis="0 0 1" stiffness="2" springref="30" damping="0.05"/>
          <geom type="box" size="0.2 0.02 0.02" pos="0.2 0 0" mass="1"/>
        </body>
      </worldbody>
    </mujoco>"#;
    let scene = scene_from_mjcf(text, &MjcfImportOptions::default(), None).expect("spring");
    assert_eq!(scene.joint_springs.len(), 1);
    let spring = &scene.joint_springs[0];
    assert!(
        (spring.reference_rad - 30f64.to_radians()).abs() < 1e-12
            && spring.stiffness_nm_per_rad == 2.0
    );
    let exported = inhand::assets::mjcf::scene_to_mjcf(&scene).expect("export");
    let back = scene_from_mjcf(&exported, &MjcfImportOptions::default(), None).expect("re-import");
    assert_eq!(back.joint_springs.len(), 1);
    assert!((back.joint_springs[0].reference_rad - spring.reference_rad).abs() < 1e-12);
    let mut finals = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let mut q = [0.0];
        let mut peak: f64 = 0.0;
        for step in 0..(20.0 / scene.options.control_period_s()) as usize {
            sim.step().unwrap_or_else(|e| panic!("{backend}: {e}"));
            sim.joint_positions(&mut q);
            if step < 200 {
                peak = peak.max(q[0]);
            }
        }
        println!(
            "{backend}: first swing peaks at {peak:.4} rad, after 20 s at {:.5} rad",
            q[0]
        );
        // Released from 0 with its reference at 30°, it overshoots to nearly 60° first.
        assert!(
            peak > 0.9 && peak < 2.0 * spring.reference_rad + 1e-3,
            "{backend}: {peak}"
        );
        assert!(
            (q[0] - spring.reference_rad).abs() < 5e-3,
            "{backend}: {}",
            q[0]
        );
        finals.push(q[0]);
    }
    if let [a, b] = finals[..] {
        assert!((a - b).abs() < 5e-3, "{a} vs {b}");
    }
}

/// Fluid `density` and `viscosity` run on MuJoCo (a box falling through water reaches a
/// terminal speed far below free fall's) and are refused by Rapier with a message that says
/// so.
#[test]
fn fluid_forces_run_on_mujoco_and_rapier_refuses_them() {
    let text = r#"<mujoco model="sinking">
      <option timestep="0.002" density="1000" viscosity="0.001"/>
      <worldbody>
        <body name="box" pos="0 0 0"><freejoint/>
          <geom type="box" size="0.05 0.05 0.05" mass="2"/>
        </body>
      </worldbody>
    </mujoco>"#;
    let scene = scene_from_mjcf(text, &MjcfImportOptions::default(), None).expect("fluid");
    assert_eq!(scene.options.fluid_density_kg_m3, 1000.0);
    for backend in backends() {
        match backend {
            "rapier" => {
                let make = inhand::backends::factory(backend).expect("rapier");
                let err = make(&scene)
                    .err()
                    .expect("rapier refuses fluids")
                    .to_string();
                assert!(err.contains("fluid") && err.contains("MuJoCo"), "{err}");
            }
            _ => {
                let mut sim = build(backend, &scene);
                for _ in 0..(2.0 / scene.options.control_period_s()) as usize {
                    sim.step().expect("stable");
                }
                let v = sim.state().free_bodies[0].twist.linear_m_s.z;
                println!("{backend}: after 2 s in water {v:.3} m/s (free fall: -19.6)");
                assert!(v < -0.5 && v > -10.0, "{v}");
            }
        }
    }
}

/// Two links that are not adjacent touch inside one multibody: the folding arm's servos swing
/// its last link back onto its first (a passive joint), ramping to (1.6, 2.2) rad over 2 s and
/// holding for 2 s. Both engines keep the contact, stay stable and end within 10 mrad of each
/// other. Measured: 4 mrad apart; the contact 2.7 mm deep on Rapier and 0.5 mm on MuJoCo (the
/// servos press on; Rapier's contacts are softer).
#[test]
fn a_chain_folded_onto_itself_keeps_its_self_contact_on_both_engines() {
    let scene = fixture("mjcf_folding_arm.xml");
    let period_s = scene.options.control_period_s();
    let mut finals = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let mut contacts = Vec::new();
        let mut q = vec![0.0; 3];
        for step in 0..(4.0 / period_s).round() as usize {
            let ramp = (step as f64 * period_s / 2.0).min(1.0);
            sim.set_actuator_targets(&[1.6 * ramp, 2.2 * ramp])
                .expect("targets");
            sim.step()
                .unwrap_or_else(|e| panic!("{backend}: step {step}: {e}"));
        }
        sim.joint_positions(&mut q);
        sim.contacts(&mut contacts);
        let depth = contacts.iter().map(|c| c.depth_m).fold(0.0, f64::max);
        println!(
            "{backend}: q = {q:.4?}, self-contact {:.2} mm deep",
            depth * 1e3
        );
        assert!(depth > 0.0 && depth < 5e-3, "{backend}: depth {depth}");
        finals.push(q);
    }
    if let [a, b] = &finals[..] {
        let gap = common::max_abs_diff(a, b);
        assert!(gap < 0.01, "{a:?} vs {b:?}");
    }
}
