//! Neural-network layers for inhand, and the numerical kernels under them. No RL lives here:
//! the learners (`inhand-learners`) build their actor-critics and students from these parts.
//!
//! - [`nets`]: plain layer structs in the style of candle-nn, one per file: [`nets::linear`],
//!   [`nets::mlp`], [`nets::gru`] (with its hand-written backward, [`nets::gru_bptt`]), the
//!   actor-critic that joins them ([`nets::actor_critic`]) and Sparse3D-IMPALA-Net
//!   ([`nets::sparse_impala`]).
//! - [`sparse`]: a sparse 3D convolution engine (coordinates, kernel maps, convolution and
//!   pooling as candle ops), measured against spconv in `docs/vision.md`.
//! - [`kernels`]: fused multithreaded CPU kernels (GEMM, GRU cell, bias + activation, SIMD).
//! - [`threads`]: the process settings those kernels assume (thread count, allocator,
//!   subnormal flushing).
//!
//! # Example
//!
//! A two-layer MLP of ELUs on a batch of 4:
//!
//! ```
//! use candle_core::{DType, Device, Tensor};
//! use candle_nn::{VarBuilder, VarMap};
//! use inhand_nn::nets::mlp::Mlp;
//!
//! let vars = VarMap::new();
//! let vb = VarBuilder::from_varmap(&vars, DType::F32, &Device::Cpu);
//! let mlp = Mlp::new(8, &[16, 16], vb.pp("trunk"))?;
//! let x = Tensor::zeros((4, 8), DType::F32, &Device::Cpu)?;
//! assert_eq!(mlp.forward(&x)?.dims(), &[4, 16]);
//! # Ok::<(), candle_core::Error>(())
//! ```

#![warn(missing_docs)]

pub mod kernels;
pub mod nets;
pub mod sparse;
pub mod threads;

pub use nets::sparse_impala::{SparseImpalaConfig, SparseImpalaError, SparseImpalaNet};
pub use nets::{ActorCritic, NetSpec, NetworkKind};
pub use sparse::{Coords, KernelMap, SparseError};
