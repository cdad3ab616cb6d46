//! Maze goal lists: SiMPL's (`simpl/env/maze/asset/*.csv`, embedded in the crate) and custom
//! CSV files. Every list, bundled or not, goes through one parser that checks each goal
//! against the SiMPL maze, so a goal no episode could reach is an error before any training.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::layout::Layout;
use super::task::SIMPL_START;

/// A goal list of the SiMPL maze: one of the paper's, or a CSV file (`x,y` header, one goal
/// per line, qpos coordinates). Written in presets and on the command line as the bundled
/// name (`train20`) or as a path (`goals/mine.csv`; relative paths are relative to the
/// working directory).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum GoalSet {
    /// The 40 meta-training goals.
    Train40,
    /// 20 meta-training goals (its first 10 are `Train10`).
    Train20,
    /// 10 meta-training goals (the first 10 of `Train20`).
    Train10,
    /// The 10 target (test) goals.
    Target,
    /// The narrow distribution's 10 training goals (top edge).
    NarrowTrain,
    /// The narrow distribution's 10 target goals along the top edge.
    NarrowTopTarget,
    /// The narrow distribution's 10 target goals along the bottom edge, away from the training
    /// ones.
    NarrowBottomTarget,
    /// The meta-RL ablation's short-range, small-variance training goals (20; see
    /// [`super::ablation_goals`]).
    TrainEasy,
    /// The meta-RL ablation's short-range, larger-variance training goals (20).
    TrainMedium,
    /// The image maze's 40 meta-training goals (in its unseen maze; `image_tasks.rs`).
    ImageTrain,
    /// The image maze's 10 target goals.
    ImageTarget,
    /// The ant maze's 40 meta-training goals (in cells of its layout; `ant_tasks.rs`).
    AntTrain,
    /// The ant maze's 10 target goals.
    AntTarget,
    /// A custom CSV file.
    File(PathBuf),
}

/// The bundled lists' names, as presets and the command line spell them.
pub const GOAL_SET_NAMES: [&str; 13] = [
    "train40",
    "train20",
    "train10",
    "target",
    "narrow-train",
    "narrow-top-target",
    "narrow-bottom-target",
    "train-easy",
    "train-medium",
    "image-train",
    "image-target",
    "ant-train",
    "ant-target",
];

/// Why a goal cannot be one of the SiMPL maze's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GoalProblem {
    /// The goal's cell is a wall.
    Wall,
    /// The goal's cell lies outside the grid.
    OutsideMaze {
        /// Rows of the maze.
        rows: usize,
        /// Columns of the maze.
        cols: usize,
    },
    /// A free cell with no path from the start cell.
    Unreachable {
        /// The start cell every SiMPL task starts in, (row, col).
        start: (i64, i64),
    },
}

impl fmt::Display for GoalProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GoalProblem::Wall => write!(f, "a wall"),
            GoalProblem::OutsideMaze { rows, cols } => {
                write!(f, "outside the {rows} × {cols} maze")
            }
            GoalProblem::Unreachable { start } => write!(
                f,
                "a free cell that the start cell ({}, {}) has no path to",
                start.0, start.1
            ),
        }
    }
}

/// Why a goal list could not be named, read or used.
#[derive(Debug, thiserror::Error)]
pub enum GoalsError {
    #[error(
        "unknown goal list {0:?}: expected one of {known} or a path to a `.csv` file",
        known = GOAL_SET_NAMES.join(", ")
    )]
    /// A name is neither a bundled list nor shaped like a path to a CSV file.
    UnknownName(String),
    /// A goals file could not be read.
    #[error("cannot read goals file {file}: {source}")]
    Io {
        /// The file, as given.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The first non-blank line is not the header `x,y`.
    #[error("{file} line {line}: expected the header `x,y`, found {found:?}")]
    Header {
        /// The file (or bundled list) the line is in.
        file: String,
        /// Its line number, from 1.
        line: usize,
        /// The line that was there instead.
        found: String,
    },
    /// A goal line is not two finite comma-separated numbers.
    #[error("{file} line {line}: expected `x,y` (two finite numbers), found {text:?}")]
    Malformed {
        /// The file (or bundled list) the line is in.
        file: String,
        /// Its line number, from 1.
        line: usize,
        /// The line's text.
        text: String,
    },
    #[error(
        "{file} line {line} (goal {index}): ({x}, {y}) lies in cell ({}, {}), {problem}",
        cell.0, cell.1
    )]
    /// A goal lies in a wall, outside the maze, or in a cell the start cannot reach.
    Unusable {
        /// The file (or bundled list) the goal is in.
        file: String,
        /// Its line number, from 1.
        line: usize,
        /// The goal's index in the list (its target-task number).
        index: usize,
        /// The goal's x, in qpos coordinates.
        x: f64,
        /// The goal's y, in qpos coordinates.
        y: f64,
        /// The cell it rounds to, (row, col).
        cell: (i64, i64),
        /// What is wrong with that cell.
        problem: GoalProblem,
    },
    /// The list has a header but no goals, or is empty.
    #[error("{file}: holds no goals (a header `x,y`, then one goal per line)")]
    Empty {
        /// The file (or bundled list) that is empty.
        file: String,
    },
}

impl GoalSet {
    fn bundled_csv(&self) -> Option<&'static str> {
        Some(match self {
            GoalSet::Train40 => include_str!("data/maze_flat_40t_train_goals.csv"),
            GoalSet::Train20 => include_str!("data/maze_flat_20t_train_goals.csv"),
            GoalSet::Train10 => include_str!("data/maze_flat_10t_train_goals.csv"),
            GoalSet::Target => include_str!("data/maze_flat_target_goals.csv"),
            GoalSet::NarrowTrain => include_str!("data/maze_narrow_train_goals.csv"),
            GoalSet::NarrowTopTarget => include_str!("data/maze_narrow_top_target_goals.csv"),
            GoalSet::NarrowBottomTarget => {
                include_str!("data/maze_narrow_bottom_target_goals.csv")
            }
            GoalSet::TrainEasy => include_str!("data/maze_easy_train_goals.csv"),
            GoalSet::TrainMedium => include_str!("data/maze_medium_train_goals.csv"),
            GoalSet::ImageTrain
            | GoalSet::ImageTarget
            | GoalSet::AntTrain
            | GoalSet::AntTarget
            | GoalSet::File(_) => return None,
        })
    }

    /// The bundled list of this name (see `GOAL_SET_NAMES`).
    pub fn bundled(name: &str) -> Option<Self> {
        Some(match name {
            "train40" => GoalSet::Train40,
            "train20" => GoalSet::Train20,
            "train10" => GoalSet::Train10,
            "target" => GoalSet::Target,
            "narrow-train" => GoalSet::NarrowTrain,
            "narrow-top-target" => GoalSet::NarrowTopTarget,
            "narrow-bottom-target" => GoalSet::NarrowBottomTarget,
            "train-easy" => GoalSet::TrainEasy,
            "train-medium" => GoalSet::TrainMedium,
            "image-train" => GoalSet::ImageTrain,
            "image-target" => GoalSet::ImageTarget,
            "ant-train" => GoalSet::AntTrain,
            "ant-target" => GoalSet::AntTarget,
            _ => return None,
        })
    }

    /// The goals in list order, as (x, y) in qpos/grid coordinates, each checked against the
    /// SiMPL maze (`parse_goals`), or the image maze's for its lists. A file is read on every
    /// call: callers keep the result.
    pub fn goals(&self) -> Result<Vec<[f64; 2]>, GoalsError> {
        match self {
            GoalSet::ImageTrain | GoalSet::ImageTarget => {
                let site = super::image_tasks::image_maze_site();
                self.goals_in(&super::image_tasks::image_maze_layout(), site.start)
            }
            GoalSet::AntTrain | GoalSet::AntTarget => {
                let layout =
                    Layout::named(super::ant_tasks::ANT_MAZE_LAYOUT).expect("a bundled layout");
                let site = super::ant_tasks::ant_maze_site(&layout);
                self.goals_in(&layout, site.start)
            }
            _ => self.goals_in(&Layout::simpl(), SIMPL_START),
        }
    }

    /// The goals, each checked against `layout` and reachable from `start` (a file's goals in
    /// another maze than SiMPL's; the bundled lists are SiMPL's maze's).
    pub fn goals_in(&self, layout: &Layout, start: [f64; 2]) -> Result<Vec<[f64; 2]>, GoalsError> {
        match self {
            GoalSet::File(path) => {
                let file = path.display().to_string();
                let text = std::fs::read_to_string(path).map_err(|source| GoalsError::Io {
                    file: file.clone(),
                    source,
                })?;
                parse_goals_in(&file, &text, layout, start)
            }
            GoalSet::ImageTrain | GoalSet::ImageTarget | GoalSet::AntTrain | GoalSet::AntTarget => {
                let (target, train) = if matches!(self, GoalSet::AntTrain | GoalSet::AntTarget) {
                    super::ant_tasks::ant_maze_goals(layout, start)
                } else {
                    super::image_tasks::image_maze_goals()
                };
                let goals = if matches!(self, GoalSet::ImageTrain | GoalSet::AntTrain) {
                    train
                } else {
                    target
                };
                let csv: String = std::iter::once("x,y".to_string())
                    .chain(goals.iter().map(|[x, y]| format!("{x},{y}")))
                    .collect::<Vec<_>>()
                    .join("\n");
                parse_goals_in(&format!("goal list {self}"), &csv, layout, start)
            }
            bundled => {
                let csv = bundled
                    .bundled_csv()
                    .expect("every list but a file is bundled");
                parse_goals_in(&format!("bundled goal list {bundled}"), csv, layout, start)
            }
        }
    }
}

impl fmt::Display for GoalSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GoalSet::File(path) => write!(f, "{}", path.display()),
            bundled => {
                let name = GOAL_SET_NAMES
                    .iter()
                    .find(|n| GoalSet::bundled(n).as_ref() == Some(bundled))
                    .expect("every bundled list has a name");
                f.write_str(name)
            }
        }
    }
}

impl FromStr for GoalSet {
    type Err = GoalsError;

    /// A bundled name, else a path. A path must look like one (a `.csv` name or a directory
    /// part), so that a misspelt bundled name is an error here rather than a missing file.
    fn from_str(s: &str) -> Result<Self, GoalsError> {
        if let Some(set) = GoalSet::bundled(s) {
            return Ok(set);
        }
        if crate::env::names_a_file(s) {
            Ok(GoalSet::File(PathBuf::from(s)))
        } else {
            Err(GoalsError::UnknownName(s.into()))
        }
    }
}

impl TryFrom<String> for GoalSet {
    type Error = GoalsError;
    fn try_from(s: String) -> Result<Self, GoalsError> {
        s.parse()
    }
}

impl From<GoalSet> for String {
    fn from(set: GoalSet) -> String {
        set.to_string()
    }
}

/// Parses a goals CSV (`file` names it in errors): the header `x,y`, then one `x,y` per line
/// (blank lines are skipped). Each goal's cell is its coordinates rounded (qpos ≈ grid
/// index); it must be a free cell of the SiMPL maze that a path connects to the start cell
/// (10, 10), since SiMPL's tasks all start there.
pub fn parse_goals(file: &str, text: &str) -> Result<Vec<[f64; 2]>, GoalsError> {
    parse_goals_in(file, text, &Layout::simpl(), SIMPL_START)
}

/// [`parse_goals`] in `layout`, the goals reachable from `start`.
pub fn parse_goals_in(
    file: &str,
    text: &str,
    layout: &Layout,
    start: [f64; 2],
) -> Result<Vec<[f64; 2]>, GoalsError> {
    let start = (
        start[0].round().max(0.0) as usize,
        start[1].round().max(0.0) as usize,
    );
    let dist = layout.bfs_distances(start);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    match lines.next() {
        Some((_, header)) if header.replace(' ', "").eq_ignore_ascii_case("x,y") => {}
        Some((line, found)) => {
            return Err(GoalsError::Header {
                file: file.into(),
                line,
                found: found.into(),
            });
        }
        None => return Err(GoalsError::Empty { file: file.into() }),
    }
    let mut goals = Vec::new();
    for (line, text) in lines {
        let malformed = || GoalsError::Malformed {
            file: file.into(),
            line,
            text: text.into(),
        };
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        let [x, y] = fields[..] else {
            return Err(malformed());
        };
        let (Ok(x), Ok(y)) = (x.parse::<f64>(), y.parse::<f64>()) else {
            return Err(malformed());
        };
        if !(x.is_finite() && y.is_finite()) {
            return Err(malformed());
        }
        let cell = (x.round() as i64, y.round() as i64);
        let (rows, cols) = (layout.rows(), layout.cols());
        let inside = (0..rows as i64).contains(&cell.0) && (0..cols as i64).contains(&cell.1);
        let problem = if !inside {
            Some(GoalProblem::OutsideMaze { rows, cols })
        } else if !layout.is_free(cell.0, cell.1) {
            Some(GoalProblem::Wall)
        } else if dist[cell.0 as usize * cols + cell.1 as usize].is_none() {
            Some(GoalProblem::Unreachable {
                start: (start.0 as i64, start.1 as i64),
            })
        } else {
            None
        };
        if let Some(problem) = problem {
            return Err(GoalsError::Unusable {
                file: file.into(),
                line,
                index: goals.len(),
                x,
                y,
                cell,
                problem,
            });
        }
        goals.push([x, y]);
    }
    if goals.is_empty() {
        return Err(GoalsError::Empty { file: file.into() });
    }
    Ok(goals)
}

#[cfg(test)]
#[path = "goals_tests.rs"]
mod tests;
