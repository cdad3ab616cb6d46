//! Kitchen task lists: SiMPL's two bundled lists or a CSV file of the same shape (a header
//! line, then one task per row: four distinct subtask indices 0–6, in the order to complete).

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::tasks::{KitchenTask, Subtask, TaskList};

/// Subtasks per task, as in SiMPL's kitchen tasks.
pub const SUBTASKS_PER_TASK: usize = 4;

/// A kitchen task list, written in presets and on the command line as `train` (SiMPL's 23
/// meta-training tasks), `target` (its 10 target tasks) or a path to a CSV file (relative paths
/// are relative to the working directory).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum KitchenTaskSet {
    /// One of SiMPL's lists.
    Bundled(TaskList),
    /// A CSV file of tasks.
    File(PathBuf),
}

/// Why a kitchen task list could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TaskFileError {
    /// The file could not be read.
    #[error("cannot read kitchen task file {file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A row is not four distinct subtask indices 0–6.
    #[error(
        "{file} row {row} (line {line}): {problem}; a task is {SUBTASKS_PER_TASK} distinct subtask indices 0-6, e.g. `5,6,0,2`"
    )]
    Row {
        /// The file (or bundled list).
        file: String,
        /// The task's row number, from 0 (its task index).
        row: usize,
        /// Its line number, from 1.
        line: usize,
        /// What is wrong with it.
        problem: String,
    },
    /// The file has no task rows.
    #[error("{file}: holds no tasks (a header line, then one task per line)")]
    Empty {
        /// The file.
        file: String,
    },
    /// Neither a bundled list's name nor a CSV path.
    #[error("unknown kitchen task list {0:?}: use `train`, `target` or a path to a .csv file")]
    UnknownName(String),
}

impl KitchenTaskSet {
    /// SiMPL's 23 meta-training tasks.
    pub const TRAIN: KitchenTaskSet = KitchenTaskSet::Bundled(TaskList::Train);
    /// SiMPL's 10 target tasks.
    pub const TARGET: KitchenTaskSet = KitchenTaskSet::Bundled(TaskList::Target);

    /// The list's tasks, in row order.
    pub fn tasks(&self) -> Result<Vec<KitchenTask>, TaskFileError> {
        match self {
            KitchenTaskSet::Bundled(list) => Ok(list.tasks()),
            KitchenTaskSet::File(path) => {
                let file = path.display().to_string();
                let text = std::fs::read_to_string(path).map_err(|source| TaskFileError::Io {
                    file: file.clone(),
                    source,
                })?;
                parse_tasks(&file, &text)
            }
        }
    }
}

/// Parses a task CSV (`file` names it in errors): a header line, then one task per non-blank
/// line.
pub fn parse_tasks(file: &str, text: &str) -> Result<Vec<KitchenTask>, TaskFileError> {
    let mut tasks = Vec::new();
    let rows = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .skip(1);
    for (row, (i, line)) in rows.enumerate() {
        let bad = |problem: String| TaskFileError::Row {
            file: file.into(),
            row,
            line: i + 1,
            problem,
        };
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != SUBTASKS_PER_TASK {
            return Err(bad(format!(
                "{} values ({line:?}), expected {SUBTASKS_PER_TASK}",
                cells.len()
            )));
        }
        let mut task = Vec::with_capacity(SUBTASKS_PER_TASK);
        for cell in cells {
            let index: usize = cell
                .parse()
                .map_err(|_| bad(format!("{cell:?} is not a subtask index")))?;
            let subtask = Subtask::from_index(index)
                .ok_or_else(|| bad(format!("subtask index {index} is out of range")))?;
            if task.contains(&subtask) {
                return Err(bad(format!(
                    "subtask {index} ({}) appears twice",
                    subtask.name()
                )));
            }
            task.push(subtask);
        }
        tasks.push(KitchenTask(task));
    }
    if tasks.is_empty() {
        return Err(TaskFileError::Empty { file: file.into() });
    }
    Ok(tasks)
}

impl fmt::Display for KitchenTaskSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KitchenTaskSet::Bundled(TaskList::Train) => f.write_str("train"),
            KitchenTaskSet::Bundled(TaskList::Target) => f.write_str("target"),
            KitchenTaskSet::File(path) => write!(f, "{}", path.display()),
        }
    }
}

impl FromStr for KitchenTaskSet {
    type Err = TaskFileError;

    /// `train`, `target`, else a path that looks like one (a `.csv` name or a directory part),
    /// so that a misspelt name is an error here rather than a missing file.
    fn from_str(s: &str) -> Result<Self, TaskFileError> {
        match s {
            "train" => return Ok(Self::TRAIN),
            "target" => return Ok(Self::TARGET),
            _ => {}
        }
        if crate::env::names_a_file(s) {
            Ok(KitchenTaskSet::File(PathBuf::from(s)))
        } else {
            Err(TaskFileError::UnknownName(s.into()))
        }
    }
}

impl TryFrom<String> for KitchenTaskSet {
    type Error = TaskFileError;
    fn try_from(s: String) -> Result<Self, TaskFileError> {
        s.parse()
    }
}

impl From<KitchenTaskSet> for String {
    fn from(set: KitchenTaskSet) -> String {
        set.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_lists_parse_through_the_file_parser() {
        assert_eq!(KitchenTaskSet::TRAIN.tasks().unwrap().len(), 23);
        assert_eq!(KitchenTaskSet::TARGET.tasks().unwrap().len(), 10);
        // SiMPL's first target task: microwave, bottom burner, light switch, top burner.
        let first = &TaskList::Target.tasks()[0];
        assert_eq!(
            first.0,
            [
                Subtask::Microwave,
                Subtask::BottomBurner,
                Subtask::LightSwitch,
                Subtask::TopBurner
            ]
        );
    }

    #[test]
    fn a_bad_row_is_an_error_naming_the_row() {
        let head = "subtask1,subtask2,subtask3,subtask4\n5,6,0,2\n";
        for (row, problem) in [
            ("5,6,0\n", "3 values"),
            ("5,6,0,2,1\n", "5 values"),
            ("5,6,0,7\n", "subtask index 7 is out of range"),
            ("5,6,5,2\n", "subtask 5 (microwave) appears twice"),
            ("5,x,0,2\n", "\"x\" is not a subtask index"),
            ("5,-1,0,2\n", "\"-1\" is not a subtask index"),
        ] {
            let e = parse_tasks("mine.csv", &format!("{head}\n{row}"))
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("mine.csv row 1 (line 4): ") && e.contains(problem),
                "{row:?}: {e}"
            );
        }
        let e = parse_tasks("mine.csv", "subtask1,subtask2,subtask3,subtask4\n\n").unwrap_err();
        assert!(matches!(e, TaskFileError::Empty { .. }), "{e}");
    }

    #[test]
    fn names_and_paths_round_trip_and_a_misspelt_name_is_refused() {
        for s in ["train", "target", "tasks/mine.csv", "mine.CSV"] {
            let set: KitchenTaskSet = s.parse().unwrap();
            assert_eq!(set.to_string(), s);
        }
        assert!(matches!(
            "trian".parse::<KitchenTaskSet>(),
            Err(TaskFileError::UnknownName(_))
        ));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("two.csv");
        std::fs::write(&path, "a,b,c,d\n0,1,2,3\n6,5,4,3\n").unwrap();
        let set = KitchenTaskSet::File(path);
        let tasks = set.tasks().unwrap();
        assert_eq!(tasks.len(), 2);
        assert_eq!(tasks[1].0[0], Subtask::Kettle);
        let missing = KitchenTaskSet::File(dir.path().join("none.csv"));
        assert!(matches!(missing.tasks(), Err(TaskFileError::Io { .. })));
    }
}
