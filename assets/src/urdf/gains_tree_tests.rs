//! The subtree-moment form of `diagonal_inertias` against the definition (every body below a
//! joint, summed one by one) on a branching tree with offsets, tilted axes and a slide.

use super::*;
use crate::urdf::scene_from_urdf;

/// The definition, quadratic or worse in the depth: what the fast pass replaced.
fn by_definition(scene: &Scene, q: &[f64]) -> Vec<f64> {
    let poses = poses_at(scene, q);
    let below = |joint_body: usize, b: usize| {
        let mut at = Some(b);
        while let Some(i) = at {
            if i == joint_body {
                return true;
            }
            at = scene.bodies[i].parent;
        }
        false
    };
    scene
        .scalar_joints()
        .map(|(jb, joint)| {
            let axis = poses[jb].rotation * joint.axis();
            let origin = poses[jb].position_m;
            let moved: f64 = (0..scene.bodies.len())
                .filter(|&b| below(jb, b))
                .map(|b| {
                    let i = &scene.bodies[b].inertial;
                    let r = DMat3::from_quat(poses[b].rotation * i.principal_axes);
                    let tensor =
                        r * DMat3::from_diagonal(i.principal_inertia_kg_m2) * r.transpose();
                    let com = poses[b].transform_point(i.com_m);
                    match joint.kind() {
                        JointKind::Revolute => {
                            i.mass_kg * axis.cross(com - origin).length_squared()
                                + axis.dot(tensor * axis)
                        }
                        JointKind::Prismatic => i.mass_kg,
                    }
                })
                .sum();
            moved + joint.armature()
        })
        .collect()
}

/// A trunk with two branches, one through a slide, links offset and turned.
fn tree() -> String {
    let mut s = String::from(r#"<robot name="tree"><link name="l0"/>"#);
    let parents = [0, 1, 2, 1, 4, 5, 3, 7];
    for (i, &p) in parents.iter().enumerate() {
        let i = i + 1;
        let kind = if i == 5 { "prismatic" } else { "revolute" };
        s += &format!(
            r#"<link name="l{i}"><inertial><origin xyz="0.01 {y} 0.03" rpy="0.3 0.1 {i}"/>
               <mass value="0.{i}"/><inertia ixx="1e-4" iyy="2e-4" izz="3e-4" ixy="1e-5" ixz="0" iyz="0"/>
               </inertial></link>
               <joint name="j{i}" type="{kind}"><parent link="l{p}"/><child link="l{i}"/>
               <origin xyz="0.02 0.01 0.05" rpy="0.2 -0.4 0.{i}"/><axis xyz="0.{i} 1 0.5"/>
               <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
            y = 0.002 * i as f64
        );
    }
    s + "</robot>"
}

#[test]
fn subtree_moments_give_the_inertia_of_everything_below_each_joint() {
    let scene = scene_from_urdf(&tree(), &UrdfImportOptions::default(), None).unwrap();
    let n = scene.scalar_joints().count();
    assert_eq!(n, 8);
    for k in 0..5 {
        let q: Vec<f64> = (0..n)
            .map(|j| 0.9 * halton(k + 1, PRIMES[j]) - 0.4)
            .collect();
        let fast = diagonal_inertias(&scene, &q);
        let slow = by_definition(&scene, &q);
        for (j, (a, b)) in fast.iter().zip(&slow).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs(),
                "joint {j} at {q:?}: {a} vs {b}"
            );
        }
    }
}
