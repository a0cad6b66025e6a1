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

/// One hinge (about z) carrying a 0.1 kg point-like link 0.1 m out, under a servo with
/// `kd·dt/I ≈ 7.4` at dt = 1/120 s (I = 0.1·0.1² + 1e-5 + armature 0 = 1.01e-3 kg·m²).
fn heavily_damped_hinge() -> Scene {
    use inhand_core::scene::{Actuator, RevoluteJoint};
    let mut scene = Scene::new("hinge");
    scene.options.gravity_m_s2 = DVec3::ZERO;
    scene.options.substeps = 1;
    scene.add_body(Body {
        name: "arm".into(),
        parent: None,
        pose_in_parent: Pose::IDENTITY,
        joint: Joint::Revolute(RevoluteJoint {
            name: "hinge".into(),
            axis: DVec3::Z,
            range_rad: None,
            damping_nm_s_per_rad: 0.0,
            armature_kg_m2: 0.0,
            friction_loss_nm: 0.0,
        }),
        geoms: Vec::new(),
        inertial: Inertial {
            mass_kg: 0.1,
            com_m: DVec3::new(0.1, 0.0, 0.0),
            principal_inertia_kg_m2: DVec3::splat(1e-5),
            principal_axes: DQuat::IDENTITY,
        },
        sites: Vec::new(),
    });
    scene.actuators.push(Actuator {
        name: "servo".into(),
        joint: "hinge".into(),
        kp_nm_per_rad: 0.5,
        kd_nm_s_per_rad: 0.9,
        force_limit_nm: 1e6,
        target_range_rad: [-1.0, 1.0],
        tendon: Vec::new(),
    });
    scene
}

#[test]
fn servo_damping_is_implicit_and_an_explicit_one_diverges() {
    let scene = heavily_damped_hinge();
    let run = |tuning: &RapierTuning| -> Result<f64, SimError> {
        let mut sim = RapierSimulator::with_tuning(&scene, tuning)?;
        sim.set_actuator_targets(&[0.5])?;
        let (mut q, mut qd, mut torque) = ([0.0], [0.0], [0.0]);
        for _ in 0..240 {
            sim.joint_positions(&mut q);
            sim.joint_velocities(&mut qd);
            sim.step()?;
            // The reported torque is the whole servo law at the step's start, damping included.
            sim.actuator_torques(&mut torque);
            let law = (0.5 * (0.5 - q[0]) - 0.9 * qd[0]).clamp(-1e6, 1e6);
            assert!((torque[0] - law).abs() < 1e-9, "{torque:?} vs {law}");
        }
        sim.joint_positions(&mut q);
        Ok(q[0])
    };
    // Overdamped (ζ = 0.9 / (2·√(0.5·1e-3)) ≈ 20): after 2 s it creeps toward 0.5 rad as
    // 0.5·(1 − exp(−t·kp/kd)) ≈ 0.33 rad.
    let q = run(&RapierTuning::default()).expect("implicit damping is stable");
    assert!(
        (q - 0.5 * (1.0 - (-2.0f64 * 0.5 / 0.9).exp())).abs() < 0.02,
        "{q}"
    );
    let explicit = RapierTuning {
        implicit_servo_damping: false,
        ..RapierTuning::default()
    };
    assert!(matches!(run(&explicit), Err(SimError::Unstable { .. })));
}

/// Actuator targets of a sine sweep through each range, phase-shifted per actuator.
fn sweep_targets(ranges: &[[f64; 2]], phase: f64) -> Vec<f64> {
    ranges
        .iter()
        .enumerate()
        .map(|(a, [lo, hi])| lo + (hi - lo) * 0.5 * (1.0 + (phase + a as f64).sin()))
        .collect()
}

/// The patched rapier3d (patches/rapier3d-0.36.1) solves with the multibody mass matrix through a
/// tree-sparse `LᵀDL` factorization; it must agree with a dense LU of the same matrix
/// (`inv_augmented_mass()`, built on demand), on the 24-DoF hand while its fingers sweep and
/// touch the cube, and refuse a right-hand side of the wrong size. The dense inverse built with
/// that factorization (constraint rows take `M⁻¹·J` from it) must agree too, and so must the
/// tree elimination of the (non-symmetric) Coriolis-augmented matrix of the free accelerations
/// (built with `implicit_coriolis`, Rapier's own integrator; off by default).
#[test]
#[cfg(inhand_rapier_patched)]
fn the_tree_mass_solve_agrees_with_the_dense_lu_on_the_hand() {
    use inhand_assets::scenes::{hand_scene, HandSceneConfig};
    use rapier3d::na::DVector;
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    let tuning = RapierTuning {
        implicit_coriolis: true,
        ..RapierTuning::default()
    };
    let mut sim = RapierSimulator::with_tuning(&scene, &tuning).expect("hand builds");
    let ranges = sim.layout().actuator_target_ranges_rad.clone();
    let mut random = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = move || {
        random ^= random << 13;
        random ^= random >> 7;
        random ^= random << 17;
        (random >> 11) as f32 / (1u64 << 53) as f32 * 2.0 - 1.0
    };
    let mut worst = 0.0f32;
    let mut worst_inverse = 0.0f32;
    let mut worst_coriolis = 0.0f32;
    let mut checked = 0;
    for step in 0..60 {
        sim.set_actuator_targets(&sweep_targets(&ranges, step as f64 * 0.1))
            .expect("targets");
        sim.step().expect("stable");
        if step % 10 != 9 {
            continue;
        }
        for multibody in sim.world.multibody_joints.multibodies() {
            let n = multibody.ndofs();
            if n == 0 {
                continue;
            }
            for _ in 0..4 {
                let mut wrong_size = DVector::<f32>::zeros(n + 1);
                assert!(!multibody.solve_augmented_mass_mut(&mut wrong_size));
                let b = DVector::<f32>::from_fn(n, |_, _| next());
                let mut tree = b.clone();
                assert!(multibody.solve_augmented_mass_mut(&mut tree), "solvable");
                let dense = multibody
                    .inv_augmented_mass()
                    .solve(&b)
                    .expect("invertible");
                let scale = dense.amax().max(1e-6);
                worst = worst.max((tree - &dense).amax() / scale);
                let inverse = multibody
                    .augmented_mass_inverse()
                    .expect("the hand's mass matrix factorizes along its tree");
                worst_inverse = worst_inverse.max((inverse * &b - &dense).amax() / scale);

                let coriolis = multibody.coriolis_augmented_mass().into_owned();
                assert!(coriolis.nrows() == n, "factorized");
                let mut tree = b.clone();
                assert!(multibody.solve_coriolis_augmented_mass_mut(&mut tree));
                let dense = coriolis.lu().solve(&b).expect("invertible");
                let scale = dense.amax().max(1e-6);
                worst_coriolis = worst_coriolis.max((tree - &dense).amax() / scale);
                checked += 1;
            }
        }
    }
    println!(
        "{checked} solves, worst relative difference {worst:.2e} (tree), {worst_inverse:.2e} \
         (inverse), {worst_coriolis:.2e} (Coriolis-augmented)"
    );
    assert!(checked >= 24, "the hand has a multibody with DoFs");
    assert!(worst < 1e-3, "tree solve and LU differ by {worst:.2e}");
    assert!(
        worst_inverse < 1e-3,
        "dense inverse and LU differ by {worst_inverse:.2e}"
    );
    assert!(
        worst_coriolis < 1e-3,
        "Coriolis-augmented tree solve and LU differ by {worst_coriolis:.2e}"
    );
}

/// The patches rewrite how the multibody mass matrix is assembled (on each link's DoF support,
/// one triangle, block-diagonal inertia products): its off-diagonal entries must still be
/// `Σ_links Jᵀ·diag(m, I)·J` from the public body Jacobians and world inertias, computed here
/// in f64 (the diagonal also holds armature and implicit damping, so it may only be larger).
#[test]
fn the_mass_matrix_is_the_sum_of_the_links_jacobian_quadratic_forms() {
    use inhand_assets::scenes::{hand_scene, HandSceneConfig};
    let mut scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    // One physics step per `step()`: the matrix read after it is the one of the state before.
    scene.options.substeps = 1;
    let mut sim = RapierSimulator::new(&scene).expect("hand builds");
    let ranges = sim.layout().actuator_target_ranges_rad.clone();
    let (mut checked, mut worst, mut worst_diagonal) = (0, 0.0f64, 0.0f64);
    for step in 0..80 {
        sim.set_actuator_targets(&sweep_targets(&ranges, step as f64 * 0.05))
            .expect("targets");
        let references = if step % 20 == 19 {
            mass_matrix_references(&sim.world)
        } else {
            Vec::new()
        };
        sim.step().expect("stable");
        for (multibody, reference) in sim.world.multibody_joints.multibodies().zip(&references) {
            let lu = multibody.inv_augmented_mass();
            let mut matrix = (lu.l() * lu.u()).map(f64::from);
            lu.p().inv_permute_rows(&mut matrix);
            let scale = reference.amax();
            for r in 0..reference.nrows() {
                for c in 0..reference.ncols() {
                    let difference = (matrix[(r, c)] - reference[(r, c)]) / scale;
                    if r == c {
                        worst_diagonal = worst_diagonal.min(difference);
                    } else {
                        worst = worst.max(difference.abs());
                    }
                }
            }
            checked += 1;
        }
    }
    println!(
        "{checked} mass matrices, worst off-diagonal difference {worst:.2e} of the largest entry"
    );
    assert!(checked >= 4, "the hand has a multibody with DoFs");
    assert!(
        worst < 1e-4,
        "off-diagonal entries differ from Σ JᵀMJ by {worst:.2e}"
    );
    assert!(
        worst_diagonal > -1e-4,
        "a diagonal entry is below Σ JᵀMJ by {:.2e}",
        -worst_diagonal
    );
}

/// `Σ_links Jᵀ·diag(m, I)·J` of every multibody of `world` in f64, from the public body
/// Jacobians and world-frame inertias.
fn mass_matrix_references(world: &PhysicsWorld) -> Vec<rapier3d::na::DMatrix<f64>> {
    use rapier3d::na::{DMatrix, Matrix6};
    world
        .multibody_joints
        .multibodies()
        .map(|multibody| {
            let n = multibody.ndofs();
            let mut reference = DMatrix::<f64>::zeros(n, n);
            for (id, link) in multibody.links().enumerate() {
                let props = world.bodies[link.rigid_body_handle()].mass_properties();
                let (mass, inertia) = (props.effective_mass(), props.effective_angular_inertia());
                let mut spatial = Matrix6::<f64>::zeros();
                for (k, m) in [mass.x, mass.y, mass.z].into_iter().enumerate() {
                    spatial[(k, k)] = f64::from(m);
                }
                let rows = [
                    [inertia.m11, inertia.m12, inertia.m13],
                    [inertia.m12, inertia.m22, inertia.m23],
                    [inertia.m13, inertia.m23, inertia.m33],
                ];
                for (r, row) in rows.iter().enumerate() {
                    for (c, value) in row.iter().enumerate() {
                        spatial[(3 + r, 3 + c)] = f64::from(*value);
                    }
                }
                let jacobian = multibody.body_jacobian(id).map(f64::from);
                reference += jacobian.transpose() * spatial * &jacobian;
            }
            reference
        })
        .collect()
}

/// By default the velocity-product forces are explicit (MuJoCo's `implicitfast`): the matrix of
/// the free accelerations is the mass matrix itself. On the hand alone sweeping every finger
/// through its range for 6 s, Rapier's linearized (implicit) treatment of those forces and the
/// explicit one keep every joint within a fraction of a mrad: at finger speeds these forces are
/// small against the servos, which is why dropping their derivative is safe here. (With an
/// object in the hand the two part like any two engines do: contact-rich motion is chaotic.)
#[test]
#[cfg(inhand_rapier_patched)]
fn explicit_velocity_product_forces_match_rapiers_linearized_ones_on_the_hand() {
    use inhand_assets::scenes::{hand_scene, HandSceneConfig};
    let scene = hand_scene(&HandSceneConfig {
        object: None,
        ..HandSceneConfig::palm_up_with_cube()
    });
    let implicit = RapierTuning {
        implicit_coriolis: true,
        ..RapierTuning::default()
    };
    let mut explicit_sim = RapierSimulator::new(&scene).expect("hand builds");
    let mut implicit_sim = RapierSimulator::with_tuning(&scene, &implicit).expect("hand builds");
    let ranges = explicit_sim.layout().actuator_target_ranges_rad.clone();
    let mut worst = 0.0f64;
    for step in 0..60 {
        let targets = sweep_targets(&ranges, step as f64 * 0.1);
        for sim in [&mut explicit_sim, &mut implicit_sim] {
            sim.set_actuator_targets(&targets).expect("targets");
            sim.step().expect("stable");
        }
        let (a, b) = (explicit_sim.state(), implicit_sim.state());
        for (qa, qb) in a.joint_positions_rad.iter().zip(&b.joint_positions_rad) {
            worst = worst.max((qa - qb).abs());
        }
    }
    for multibody in explicit_sim.world.multibody_joints.multibodies() {
        assert!(!multibody.implicit_coriolis(), "explicit by default");
        let n = multibody.ndofs();
        if n > 0 {
            // The free accelerations' solve is the mass matrix's, bit for bit.
            let b = rapier3d::na::DVector::<f32>::from_fn(n, |i, _| (i as f32 * 0.37).sin());
            let (mut with_coriolis, mut with_mass) = (b.clone(), b);
            assert!(multibody.solve_coriolis_augmented_mass_mut(&mut with_coriolis));
            assert!(multibody.solve_augmented_mass_mut(&mut with_mass));
            assert_eq!(with_coriolis, with_mass);
        }
    }
    println!(
        "explicit vs linearized velocity-product forces: joints apart by at most {worst:.2e} rad"
    );
    assert!(worst > 0.0, "the two integrators must differ at all");
    assert!(worst < 1e-3, "joints apart by {worst:.2e} rad");
}
