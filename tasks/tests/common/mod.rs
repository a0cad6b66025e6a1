//! Helpers shared by the integration tests: backend factories and small objects.

#![allow(dead_code)]

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use glam::DVec3;
use inhand_assets::scenes::ObjectSpec;
use inhand_core::math::Pose;
use inhand_core::scene::Shape;
use inhand_core::{Scene, SimError, Simulator};
use inhand_tasks::SimulatorFactory;

pub fn rapier() -> SimulatorFactory {
    Arc::new(|scene: &Scene| {
        Ok(Box::new(inhand_rapier::RapierSimulator::new(scene)?) as Box<dyn Simulator>)
    })
}

#[cfg(feature = "mujoco")]
pub fn mujoco() -> SimulatorFactory {
    Arc::new(|scene: &Scene| {
        Ok(Box::new(inhand_mujoco::MujocoSimulator::new(scene)?) as Box<dyn Simulator>)
    })
}

/// Every backend compiled into this test binary, with its name.
pub fn backends() -> Vec<(&'static str, SimulatorFactory)> {
    #[allow(unused_mut)]
    let mut v = vec![("rapier", rapier())];
    #[cfg(feature = "mujoco")]
    v.push(("mujoco", mujoco()));
    v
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

/// Wraps a real simulator and makes its `fail_at`-th step report a divergence (as MuJoCo's
/// automatic reset warning does) — used to test that one blown-up instance is reset and
/// counted while the others go on.
pub struct DivergingAt {
    pub inner: Box<dyn Simulator>,
    pub steps: usize,
    pub fail_at: usize,
}

impl Simulator for DivergingAt {
    fn backend_name(&self) -> &'static str {
        self.inner.backend_name()
    }
    fn scene(&self) -> &Scene {
        self.inner.scene()
    }
    fn layout(&self) -> &inhand_core::ModelLayout {
        self.inner.layout()
    }
    fn time_s(&self) -> f64 {
        self.inner.time_s()
    }
    fn state(&self) -> inhand_core::SimState {
        self.inner.state()
    }
    fn set_state(&mut self, state: &inhand_core::SimState) -> Result<(), SimError> {
        self.inner.set_state(state)
    }
    fn set_actuator_targets(&mut self, targets_rad: &[f64]) -> Result<(), SimError> {
        self.inner.set_actuator_targets(targets_rad)
    }
    fn step(&mut self) -> Result<inhand_core::StepReport, SimError> {
        self.steps += 1;
        let report = self.inner.step()?;
        if self.steps == self.fail_at {
            return Err(SimError::Unstable {
                time_s: self.inner.time_s(),
                reason: "injected divergence".into(),
            });
        }
        Ok(report)
    }
    fn joint_positions(&self, out: &mut [f64]) {
        self.inner.joint_positions(out)
    }
    fn joint_velocities(&self, out: &mut [f64]) {
        self.inner.joint_velocities(out)
    }
    fn actuator_torques(&self, out: &mut [f64]) {
        self.inner.actuator_torques(out)
    }
    fn body_pose(&self, body: usize) -> Pose {
        self.inner.body_pose(body)
    }
    fn body_twist(&self, body: usize) -> inhand_core::Twist {
        self.inner.body_twist(body)
    }
    fn site_pose(&self, site: usize) -> Pose {
        self.inner.site_pose(site)
    }
    fn site_twist(&self, site: usize) -> inhand_core::Twist {
        self.inner.site_twist(site)
    }
    fn set_gravity(&mut self, g: DVec3) -> Result<(), SimError> {
        self.inner.set_gravity(g)
    }
    fn gravity(&self) -> DVec3 {
        self.inner.gravity()
    }
    fn set_dynamics(&mut self, p: &inhand_core::DynamicsParams) -> Result<(), SimError> {
        self.inner.set_dynamics(p)
    }
    fn dynamics(&self) -> inhand_core::DynamicsParams {
        self.inner.dynamics()
    }
    fn contacts(&self, out: &mut Vec<inhand_core::Contact>) {
        self.inner.contacts(out)
    }
}

/// A factory whose `victim`-th simulator (in creation order) diverges on its `fail_at`-th step.
pub fn diverging(base: SimulatorFactory, victim: usize, fail_at: usize) -> SimulatorFactory {
    let created = Arc::new(AtomicUsize::new(0));
    Arc::new(move |scene: &Scene| {
        let inner = base(scene)?;
        if created.fetch_add(1, Ordering::SeqCst) == victim {
            Ok(Box::new(DivergingAt {
                inner,
                steps: 0,
                fail_at,
            }) as Box<dyn Simulator>)
        } else {
            Ok(inner)
        }
    })
}
