//! The backend contract (`inhand_core::conformance`), run against MuJoCo.

use inhand_core::{Scene, SimError, Simulator};
use inhand_mujoco::MujocoSimulator;

fn factory(scene: &Scene) -> Result<Box<dyn Simulator>, SimError> {
    Ok(Box::new(MujocoSimulator::new(scene)?))
}

inhand_core::conformance_tests!(factory);

#[test]
fn mujoco_simulator_is_send() {
    inhand_core::conformance::assert_send::<MujocoSimulator>();
}
