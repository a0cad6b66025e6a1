//! Lifting an object from the table with the palm facing down (reward Eq. 2): the task's
//! settings. Its successes fill the in-air task's state bank (`inhand bank harvest`).

use crate::config::{TaskConfig, TaskKind};
use crate::down_table::table_task;

/// The paper's settings, with the table tasks' fall distance.
pub fn default_config() -> TaskConfig {
    table_task(TaskKind::Lift)
}

/// The `default` preset: the shared recipe's action penalty ([`TaskConfig::recommended`]);
/// lifting has no goals to stage.
pub fn recommended() -> TaskConfig {
    TaskConfig::recipe_base(TaskKind::Lift, 0)
}
