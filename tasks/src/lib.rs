//! Vectorized environments written once against `inhand_core::Simulator` and `VecEnv`.
//! Nothing here names a physics engine: a `SimulatorFactory` passed in by the caller builds
//! the simulators.

pub mod pendulum;
