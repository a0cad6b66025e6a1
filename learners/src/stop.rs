//! The process-wide stop request of [`inhand_core::stop`], read by [`crate::runner::run`]
//! after every update, which then writes its final checkpoint, metrics and curve as at the
//! end of a run and returns.

pub use inhand_core::stop::{request_stop, stop_requested};
