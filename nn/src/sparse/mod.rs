//! Sparse 3D convolution on candle (Minkowski-style), for voxelized point clouds.
//!
//! No Rust crate offers sparse convolutions, so this module is a small engine of its own:
//!
//! * [`coords`]: batched voxel coordinates `(sample, x, y, z)` (integers, in voxels) with a row
//!   index (dense per-sample boxes, or a hash for spread-out batches), and voxelization of
//!   point clouds (metres → voxels).
//! * [`kernel_map`]: for every kernel offset, the (input row, output row) pairs of a
//!   submanifold convolution (outputs = inputs, odd kernel) or of a 2×2×2 stride-2
//!   downsampling (with its output coordinates).
//! * [`conv`]: gather → GEMM → scatter forward and backward as a candle custom op, so candle's
//!   autograd differentiates through the features and the weights.
//! * [`pool`]: sparse 2×2×2 max-pooling and global max/avg pooling per sample.
//!
//! All kernels are CPU f32, multithreaded with rayon over fixed-size row tiles; every output
//! row is reduced in a fixed order, so results do not depend on the thread count.

pub mod conv;
pub mod coords;
mod gemm;
pub mod kernel_map;
pub mod pool;

pub use conv::{sparse_conv, SparseConv3d};
pub use coords::Coords;
pub use kernel_map::KernelMap;
pub use pool::{global_avg_pool, global_max_pool, sparse_max_pool};

use thiserror::Error;

/// Errors of the sparse engine: bad user input (shapes, coordinates) or a candle failure.
#[derive(Debug, Error)]
pub enum SparseError {
    /// Two inputs that must have the same length do not.
    #[error("{what}: expected {expected}, got {got}")]
    Length {
        /// Which input.
        what: &'static str,
        /// Length required.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A coordinate outside the representable range (see [`coords::COORD_MIN`]).
    #[error(
        "voxel {index}: coordinate {coord:?} out of range (sample 0..=65535, x/y/z −32768..=32767)"
    )]
    OutOfRange {
        /// Index of the voxel.
        index: usize,
        /// Its `[sample, x, y, z]` coordinate.
        coord: [i64; 4],
    },
    /// The same voxel appears twice.
    #[error("voxel {index}: duplicate coordinate {coord:?}")]
    Duplicate {
        /// Index of the second occurrence.
        index: usize,
        /// The repeated `[sample, x, y, z]` coordinate.
        coord: [i32; 4],
    },
    /// A kernel size or tensor shape the engine does not support.
    #[error("invalid input: {0}")]
    Invalid(String),
    /// A tensor operation failed.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// Result of the sparse engine.
pub type Result<T> = std::result::Result<T, SparseError>;
