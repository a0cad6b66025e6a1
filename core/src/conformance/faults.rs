//! A simulator that misbehaves on purpose, for the fault-injection tests of environments and
//! trainers: it wraps a real one and injects one [`Fault`] at a chosen control step.

use std::sync::{Arc, Mutex};

use glam::DVec3;

use crate::error::SimError;
use crate::layout::ModelLayout;
use crate::math::{Pose, Twist};
use crate::scene::Scene;
use crate::simulator::{Contact, DynamicsParams, Simulator, StepReport};
use crate::state::SimState;

/// What a [`FaultySimulator`] does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// Its `at`-th step (one control step) returns `SimError::Unstable`, as MuJoCo's automatic
    /// reset warning does.
    Unstable {
        /// Number of the failing step, counted from 1 since construction.
        at: usize,
    },
    /// From its `at`-th step on (until the next `set_state`), joint positions read NaN: a
    /// backend that does not notice its own blow-up.
    SilentNan {
        /// Number of the first NaN step, counted from 1 since construction.
        at: usize,
    },
}

/// Wraps a real simulator and injects one fault; every injection is logged by name.
pub struct FaultySimulator {
    inner: Box<dyn Simulator>,
    fault: Fault,
    steps: usize,
    nan: bool,
    injected: Arc<Mutex<Vec<&'static str>>>,
}

impl FaultySimulator {
    /// Wraps `inner`, injecting `fault`.
    pub fn new(inner: Box<dyn Simulator>, fault: Fault) -> Self {
        Self::with_log(inner, fault, Arc::default())
    }

    /// Also records `"unstable"` / `"nan"` in `injected` when the fault fires.
    pub fn with_log(
        inner: Box<dyn Simulator>,
        fault: Fault,
        injected: Arc<Mutex<Vec<&'static str>>>,
    ) -> Self {
        Self {
            inner,
            fault,
            steps: 0,
            nan: false,
            injected,
        }
    }

    fn log(&self, what: &'static str) {
        if let Ok(mut log) = self.injected.lock() {
            log.push(what);
        }
    }
}

impl Simulator for FaultySimulator {
    fn backend_name(&self) -> &'static str {
        self.inner.backend_name()
    }
    fn scene(&self) -> &Scene {
        self.inner.scene()
    }
    fn layout(&self) -> &ModelLayout {
        self.inner.layout()
    }
    fn time_s(&self) -> f64 {
        self.inner.time_s()
    }
    fn state(&self) -> SimState {
        self.inner.state()
    }
    fn set_state(&mut self, state: &SimState) -> Result<(), SimError> {
        self.nan = false;
        self.inner.set_state(state)
    }
    fn set_actuator_targets(&mut self, targets_rad: &[f64]) -> Result<(), SimError> {
        self.inner.set_actuator_targets(targets_rad)
    }
    fn step(&mut self) -> Result<StepReport, SimError> {
        self.steps += 1;
        let report = self.inner.step()?;
        match self.fault {
            Fault::Unstable { at } if self.steps == at => {
                self.log("unstable");
                return Err(SimError::Unstable {
                    time_s: self.inner.time_s(),
                    reason: "injected divergence".into(),
                });
            }
            Fault::SilentNan { at } if self.steps == at => {
                self.log("nan");
                self.nan = true;
            }
            _ => {}
        }
        Ok(report)
    }
    fn joint_positions(&self, out: &mut [f64]) {
        self.inner.joint_positions(out);
        if self.nan {
            out.fill(f64::NAN);
        }
    }
    fn joint_velocities(&self, out: &mut [f64]) {
        self.inner.joint_velocities(out)
    }
    fn actuator_torques(&self, out: &mut [f64]) {
        self.inner.actuator_torques(out)
    }
    fn ball_joints(&self, out: &mut Vec<crate::state::BallJointState>) {
        self.inner.ball_joints(out)
    }
    fn body_pose(&self, body: usize) -> Pose {
        self.inner.body_pose(body)
    }
    fn body_twist(&self, body: usize) -> Twist {
        self.inner.body_twist(body)
    }
    fn site_pose(&self, site: usize) -> Pose {
        self.inner.site_pose(site)
    }
    fn site_twist(&self, site: usize) -> Twist {
        self.inner.site_twist(site)
    }
    fn set_gravity(&mut self, g: DVec3) -> Result<(), SimError> {
        self.inner.set_gravity(g)
    }
    fn gravity(&self) -> DVec3 {
        self.inner.gravity()
    }
    fn set_dynamics(&mut self, p: &DynamicsParams) -> Result<(), SimError> {
        self.inner.set_dynamics(p)
    }
    fn dynamics(&self) -> DynamicsParams {
        self.inner.dynamics()
    }
    fn contacts(&self, out: &mut Vec<Contact>) {
        self.inner.contacts(out)
    }
}
