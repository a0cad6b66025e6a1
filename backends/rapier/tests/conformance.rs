//! The backend contract (`inhand_core::conformance`), run against Rapier.

use inhand_core::{Scene, SimError, Simulator};
use inhand_rapier::RapierSimulator;

fn factory(scene: &Scene) -> Result<Box<dyn Simulator>, SimError> {
    Ok(Box::new(RapierSimulator::new(scene)?))
}

inhand_core::conformance_tests!(factory);

#[test]
fn rapier_simulator_is_send() {
    inhand_core::conformance::assert_send::<RapierSimulator>();
}
