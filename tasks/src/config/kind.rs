//! Which of the four task settings: [`TaskKind`], its command-line names and what the
//! settings have in common (palm down, a table, a reorientation reward).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::TaskError;

/// The four task settings of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// Reorientation with the palm facing up (paper Fig. 2a).
    Up,
    /// Reorientation with the palm facing down over a table 0.12 m below the hand base (Fig. 2c).
    DownTable,
    /// Reorientation with the palm facing down, no table, reset from a bank of grasps (Fig. 2d).
    DownAir,
    /// Lifting an object from the table with the palm facing down (reward Eq. 2).
    Lift,
}

impl TaskKind {
    /// Every task with its command-line name.
    pub const ALL: [(TaskKind, &'static str); 4] = [
        (TaskKind::Up, "up"),
        (TaskKind::DownTable, "down-table"),
        (TaskKind::DownAir, "down-air"),
        (TaskKind::Lift, "lift"),
    ];

    /// The command-line name (`"up"`, `"down-table"`, `"down-air"`, `"lift"`).
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Up => "up",
            TaskKind::DownTable => "down-table",
            TaskKind::DownAir => "down-air",
            TaskKind::Lift => "lift",
        }
    }

    /// Whether the hand faces down (every task but `Up`).
    pub fn palm_down(self) -> bool {
        !matches!(self, TaskKind::Up)
    }

    /// Whether the scene has a table (`DownTable` and `Lift`).
    pub fn has_table(self) -> bool {
        matches!(self, TaskKind::DownTable | TaskKind::Lift)
    }

    /// Whether the task rewards reorientation (Eq. 1) rather than lifting (Eq. 2).
    pub fn is_reorientation(self) -> bool {
        !matches!(self, TaskKind::Lift)
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TaskKind {
    type Err = TaskError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        TaskKind::ALL
            .iter()
            .find(|(_, name)| *name == s)
            .map(|(kind, _)| *kind)
            .ok_or_else(|| TaskError::UnknownTask {
                name: s.to_string(),
                known: TaskKind::ALL.iter().map(|(_, n)| *n).collect(),
            })
    }
}
