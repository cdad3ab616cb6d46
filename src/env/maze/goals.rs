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
    /// A custom CSV file.
    File(PathBuf),
}

/// The bundled lists' names, as presets and the command line spell them.
pub const GOAL_SET_NAMES: [&str; 9] = [
    "train40",
    "train20",
    "train10",
    "target",
    "narrow-train",
    "narrow-top-target",
    "narrow-bottom-target",
    "train-easy",
    "train-medium",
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
            GoalSet::File(_) => return None,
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
            _ => return None,
        })
    }

    /// The goals in list order, as (x, y) in qpos/grid coordinates, each checked against the
    /// SiMPL maze (`parse_goals`). A file is read on every call: callers keep the result.
    pub fn goals(&self) -> Result<Vec<[f64; 2]>, GoalsError> {
        match self {
            GoalSet::File(path) => {
                let file = path.display().to_string();
                let text = std::fs::read_to_string(path).map_err(|source| GoalsError::Io {
                    file: file.clone(),
                    source,
                })?;
                parse_goals(&file, &text)
            }
            bundled => {
                let csv = bundled
                    .bundled_csv()
                    .expect("every list but a file is bundled");
                parse_goals(&format!("bundled goal list {bundled}"), csv)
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
    let layout = Layout::simpl();
    let start = (SIMPL_START[0] as usize, SIMPL_START[1] as usize);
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
mod tests {

    use super::*;

    fn bundled(set: GoalSet) -> Vec<[f64; 2]> {
        set.goals().unwrap()
    }

    #[test]
    fn goal_lists_match_reference() {
        assert_eq!(bundled(GoalSet::Train40).len(), 40);
        assert_eq!(
            bundled(GoalSet::Train20)[..10],
            bundled(GoalSet::Train10)[..]
        );
        let target = bundled(GoalSet::Target);
        assert_eq!(target.len(), 10);
        assert_eq!(target[0], [12.0, 7.0]);
        assert_eq!(target[9], [20.0, 16.0]);
        assert_eq!(bundled(GoalSet::NarrowBottomTarget)[5], [1.0, 1.0]);
    }

    #[test]
    fn names_round_trip_and_paths_are_files() {
        for name in GOAL_SET_NAMES {
            let set: GoalSet = name.parse().unwrap();
            assert_eq!(set.to_string(), name);
            assert!(set.goals().is_ok(), "{name}");
        }
        assert_eq!(
            "my goals.csv".parse::<GoalSet>().unwrap(),
            GoalSet::File("my goals.csv".into())
        );
        assert_eq!(
            "dir/goals".parse::<GoalSet>().unwrap(),
            GoalSet::File("dir/goals".into())
        );
        let typo = "train30".parse::<GoalSet>().unwrap_err();
        assert!(typo.to_string().contains("train40"), "{typo}");
        // Through serde as presets spell them.
        #[derive(Deserialize, Serialize)]
        struct T {
            goals: GoalSet,
        }
        let t: T = toml::from_str("goals = \"narrow-train\"").unwrap();
        assert_eq!(t.goals, GoalSet::NarrowTrain);
        let t: T = toml::from_str("goals = \"goals/a.csv\"").unwrap();
        assert_eq!(t.goals, GoalSet::File("goals/a.csv".into()));
        assert_eq!(
            toml::to_string(&t).unwrap().trim(),
            "goals = \"goals/a.csv\""
        );
        assert!(toml::from_str::<T>("goals = \"trian20\"").is_err());
    }

    #[test]
    fn a_goals_file_parses() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("goals.csv");
        std::fs::write(&path, "x,y\r\n12,7\n\n 1.5 , 19 \n20,16\n").unwrap();
        let goals = GoalSet::File(path).goals().unwrap();
        assert_eq!(goals, vec![[12.0, 7.0], [1.5, 19.0], [20.0, 16.0]]);
        let missing = GoalSet::File(dir.path().join("none.csv"))
            .goals()
            .unwrap_err();
        assert!(matches!(missing, GoalsError::Io { .. }), "{missing}");
        assert!(missing.to_string().contains("none.csv"), "{missing}");
    }

    /// The message of parsing `body` after the header, as file `g.csv`.
    fn error(body: &str) -> (GoalsError, String) {
        let e = parse_goals("g.csv", &format!("x,y\n12,7\n{body}\n")).unwrap_err();
        let msg = e.to_string();
        (e, msg)
    }

    #[test]
    fn unreachable_goals_are_errors_naming_line_and_cell() {
        // (13, 16) is free but walled off from the start (layout test: unreachable cells).
        let (e, msg) = error("13,16");
        assert!(matches!(
            e,
            GoalsError::Unusable {
                line: 3,
                index: 1,
                cell: (13, 16),
                problem: GoalProblem::Unreachable { .. },
                ..
            }
        ));
        assert!(msg.starts_with("g.csv line 3 (goal 1)"), "{msg}");
        assert!(msg.contains("cell (13, 16)"), "{msg}");
        assert!(msg.contains("no path"), "{msg}");
        // Rounding puts (15.2, 16.8) in the unreachable cell (15, 17).
        let (_, msg) = error("15.2,16.8");
        assert!(msg.contains("cell (15, 17)"), "{msg}");
    }

    #[test]
    fn wall_and_outside_goals_are_errors_naming_line_and_cell() {
        let (e, msg) = error("0,5");
        assert!(
            matches!(
                e,
                GoalsError::Unusable {
                    problem: GoalProblem::Wall,
                    ..
                }
            ),
            "{msg}"
        );
        assert!(
            msg.contains("line 3") && msg.contains("cell (0, 5), a wall"),
            "{msg}"
        );
        let (e, msg) = error("30,-2");
        assert!(
            matches!(
                e,
                GoalsError::Unusable {
                    problem: GoalProblem::OutsideMaze { .. },
                    ..
                }
            ),
            "{msg}"
        );
        assert!(
            msg.contains("line 3") && msg.contains("cell (30, -2)"),
            "{msg}"
        );
        assert!(msg.contains("outside the 22 × 22 maze"), "{msg}");
    }

    #[test]
    fn malformed_lines_are_errors_naming_line_and_text() {
        for bad in ["3;4", "3", "3,4,5", "x,4", "nan,4", "inf,2"] {
            let (e, msg) = error(bad);
            assert!(matches!(e, GoalsError::Malformed { line: 3, .. }), "{msg}");
            assert!(
                msg.starts_with("g.csv line 3") && msg.contains(bad),
                "{msg}"
            );
        }
        let header = parse_goals("g.csv", "\n12,7\n").unwrap_err();
        assert!(
            header
                .to_string()
                .starts_with("g.csv line 2: expected the header"),
            "{header}"
        );
        assert!(matches!(
            parse_goals("g.csv", "x,y\n\n"),
            Err(GoalsError::Empty { .. })
        ));
    }
}
