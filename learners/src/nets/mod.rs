//! Actor-critic networks: plain structs with `forward`, parameters from a `VarBuilder`.

pub mod actor_critic;
pub mod gru;
pub mod gru_bptt;
pub mod init;
pub mod mlp;
pub mod sparse_impala;

pub use actor_critic::{ActorCritic, Hidden, NetSpec, PolicyOut, StdKind, TrainPass};
