//! Actor-critic networks: plain structs with `forward`, parameters from a `VarBuilder`.

pub mod actor_critic;
pub mod gru;
pub mod gru_bptt;
pub mod init;
pub mod linear;
pub mod mlp;
pub mod sparse_impala;

pub use actor_critic::{ActorCritic, Hidden, NetSpec, PolicyOut, StdKind, TrainPass};

use serde::{Deserialize, Serialize};

/// Which actor-critic architecture to build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NetworkKind {
    /// Feed-forward MLP.
    Mlp,
    /// MLP, then a GRU and a post-GRU MLP.
    Gru,
}
