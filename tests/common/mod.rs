//! Scenes and helpers shared by the integration tests.
#![allow(dead_code)]

use inhand::backends::{compiled_backends, factory};
use inhand::core::glam::{DQuat, DVec3};
use inhand::core::inertia::inertial_from_geoms;
use inhand::core::math::Pose;
use inhand::core::scene::{Body, FreeJoint, Geom, Inertial, Joint, PhysicsOptions, Scene, Shape};
use inhand::core::Simulator;

pub fn build(backend: &str, scene: &Scene) -> Box<dyn Simulator> {
    match factory(backend) {
        Ok(make) => match make(scene) {
            Ok(sim) => sim,
            Err(e) => panic!("{backend} cannot build `{}`: {e}", scene.name),
        },
        Err(e) => panic!("{e}"),
    }
}

/// Every compiled backend.
pub fn backends() -> Vec<&'static str> {
    compiled_backends()
}

pub fn physics(timestep_s: f64, substeps: u32) -> PhysicsOptions {
    PhysicsOptions {
        timestep_s,
        substeps,
        gravity_m_s2: DVec3::new(0.0, 0.0, -9.81),
        solver_iterations: 8,
        fluid_density_kg_m3: 0.0,
        fluid_viscosity_pa_s: 0.0,
    }
}

/// A loose body with one shape and explicit mass.
pub fn free_body(name: &str, shape: Shape, mass_kg: f64, pose: Pose) -> Body {
    let geom = Geom::new(format!("{name}_geom"), shape, Pose::IDENTITY, 1.0);
    let inertial = inertial_from_geoms(std::slice::from_ref(&geom), mass_kg, 0.01);
    Body {
        name: name.to_string(),
        parent: None,
        pose_in_parent: pose,
        joint: Joint::Free(FreeJoint {
            name: format!("{name}_free"),
            damping: 0.0,
        }),
        geoms: vec![geom],
        inertial,
        sites: Vec::new(),
    }
}

pub fn ground_plane() -> Geom {
    Geom::new("ground", Shape::Plane, Pose::IDENTITY, 1.0)
}

/// Explicit inertial helper.
pub fn point_like_inertial(mass_kg: f64, inertia_kg_m2: f64) -> Inertial {
    Inertial {
        mass_kg,
        com_m: DVec3::ZERO,
        principal_inertia_kg_m2: DVec3::splat(inertia_kg_m2),
        principal_axes: DQuat::IDENTITY,
    }
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// One control step of `compare`'s scripted sweep (open/close, period 2 s, closure 0.6), read
/// after the step.
pub struct SweepSample {
    pub time_s: f64,
    pub q: Vec<f64>,
    pub balls: Vec<inhand::core::BallJointState>,
    pub poses: Vec<Pose>,
    /// Contacts with positive depth or force (Rapier also lists speculative ones).
    pub touching: usize,
}

/// Runs `seconds` of `compare`'s sweep, recording every control step; the first error ends
/// the run.
pub fn record_sweep(
    sim: &mut dyn Simulator,
    seconds: f64,
) -> Result<Vec<SweepSample>, inhand::core::SimError> {
    let layout = sim.layout().clone();
    let period_s = sim.scene().options.control_period_s();
    let steps = (seconds / period_s).round() as usize;
    let mut samples = Vec::with_capacity(steps);
    let mut contacts = Vec::new();
    for step in 0..steps {
        let targets =
            inhand::core::trajectory::open_close_targets(&layout, step as f64 * period_s, 2.0, 0.6);
        sim.set_actuator_targets(&targets)?;
        sim.step()?;
        let mut q = vec![0.0; layout.num_joints()];
        sim.joint_positions(&mut q);
        sim.contacts(&mut contacts);
        samples.push(SweepSample {
            time_s: sim.time_s(),
            q,
            balls: {
                let mut balls = Vec::new();
                sim.ball_joints(&mut balls);
                balls
            },
            poses: (0..layout.body_names.len())
                .map(|b| sim.body_pose(b))
                .collect(),
            touching: contacts
                .iter()
                .filter(|c| c.depth_m > 0.0 || c.normal_force_n > 0.0)
                .count(),
        });
    }
    Ok(samples)
}

/// Largest difference of each joint between two sweeps over the samples after `from_s`.
pub fn joint_gap(a: &[SweepSample], b: &[SweepSample], from_s: f64) -> Vec<f64> {
    let mut gap = vec![0.0f64; a[0].q.len()];
    for (x, y) in a.iter().zip(b).filter(|(x, _)| x.time_s > from_s) {
        for (g, (p, q)) in gap.iter_mut().zip(x.q.iter().zip(&y.q)) {
            *g = g.max((p - q).abs());
        }
    }
    gap
}

/// The largest value (0 for none).
pub fn max_of(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}
