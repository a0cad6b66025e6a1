//! Subcommands of the `inhand` binary (`src/main.rs` parses and dispatches them).

pub mod bench_table;
pub mod cluster;
pub mod distill;
pub mod envs;
pub mod eval;
pub mod eval_vision;
pub mod harvest;
pub mod learn;
pub mod marked_block;
pub mod objects;
pub mod plot;
pub mod policies_table;
pub mod render;
pub mod render_policy;
pub mod resume;
pub mod signals;
pub mod sim;
pub mod task_keys;
pub mod tasks;
