//! Helpers shared by the integration tests: backend factories and small objects.

#![allow(dead_code)]

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use glam::DVec3;
use inhand_assets::scenes::ObjectSpec;
use inhand_core::conformance::{Fault, FaultySimulator};
use inhand_core::math::Pose;
use inhand_core::scene::Shape;
use inhand_core::{Scene, Simulator};
use inhand_tasks::SimulatorFactory;

pub fn rapier() -> SimulatorFactory {
    Arc::new(|scene: &Scene| {
        Ok(Box::new(inhand_rapier::RapierSimulator::new(scene)?) as Box<dyn Simulator>)
    })
}

pub fn mujoco() -> SimulatorFactory {
    Arc::new(|scene: &Scene| {
        Ok(Box::new(inhand_mujoco::MujocoSimulator::new(scene)?) as Box<dyn Simulator>)
    })
}

/// Both backends, with their names.
pub fn backends() -> Vec<(&'static str, SimulatorFactory)> {
    vec![("rapier", rapier()), ("mujoco", mujoco())]
}

pub fn cube() -> ObjectSpec {
    let mut c = ObjectSpec::cube(0.05, 0.1, Pose::IDENTITY);
    c.name = "cube".into();
    c
}

pub fn ball() -> ObjectSpec {
    ObjectSpec {
        name: "ball".into(),
        shapes: vec![(Shape::Sphere { radius_m: 0.03 }, Pose::IDENTITY)],
        mass_kg: 0.08,
        friction: 1.0,
        initial_pose: Pose::from_position(DVec3::new(0.0, 0.0, 0.1)),
    }
}

/// A factory whose `victim`-th simulator (in creation order) diverges on its `fail_at`-th step.
pub fn diverging(base: SimulatorFactory, victim: usize, fail_at: usize) -> SimulatorFactory {
    let created = Arc::new(AtomicUsize::new(0));
    Arc::new(move |scene: &Scene| {
        let inner = base(scene)?;
        if created.fetch_add(1, Ordering::SeqCst) == victim {
            Ok(
                Box::new(FaultySimulator::new(inner, Fault::Unstable { at: fail_at }))
                    as Box<dyn Simulator>,
            )
        } else {
            Ok(inner)
        }
    })
}
