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
