//! Subcommands of the `inhand` binary.

pub mod objects;
pub mod sim;
