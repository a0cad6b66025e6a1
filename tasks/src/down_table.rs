//! Reorientation with the palm facing down over a table 0.12 m below the hand base (paper
//! Fig. 2c): the task's settings.

use crate::config::{TaskConfig, TaskKind};

/// The paper's settings, with a fall distance for an object that may rest on the table.
pub fn default_config() -> TaskConfig {
    table_task(TaskKind::DownTable)
}

/// The `default` preset: the shared recipe ([`TaskConfig::recommended`]) with goals drawn after
/// the object settles for 20 control steps, at the paper's 60 Hz.
pub fn recommended() -> TaskConfig {
    TaskConfig::recipe_base(TaskKind::DownTable, 20)
}

/// The paper's settings of a task with a table (this one and [`crate::lift`]): an object on
/// the table lies farther from the palm centre than one in hand, so the fall rule allows
/// 0.25 m instead of 0.2.
pub(crate) fn table_task(kind: TaskKind) -> TaskConfig {
    let mut c = TaskConfig::paper_base(kind);
    c.termination.fall_distance_m = 0.25;
    c
}
