//! Subcommands of the `inhand` binary.

pub mod sim;
