//! Custom kitchen task lists on the target side: `[target] tasks` as indices into SiMPL's target
//! list or as a task CSV file whose every row is run, and the run config that carries a custom
//! task itself (so its checkpoint fingerprint names the subtasks, not an index).

use std::fmt;

use serde::{Deserialize, Serialize};

use super::target::{EnvKind, TargetConfig, TargetError};
use crate::env::EnvError;
use crate::env::kitchen::KitchenTaskSet;

/// `[target] tasks`: a list of task indices (into the maze's goal list or SiMPL's kitchen target
/// tasks), or a kitchen task list (`"tasks/mine.csv"`, `"train"`) whose every task is run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "a list of task indices, or a kitchen task list (`train`, `target` or a .csv path)"
)]
pub enum TargetTasks {
    /// Indices into the stage's list.
    Indices(Vec<usize>),
    /// Every task of a kitchen task list, in its order.
    Every(KitchenTaskSet),
}

impl TargetTasks {
    /// The kitchen list the indices point into (SiMPL's target tasks unless a list is given).
    pub fn kitchen_list(&self) -> KitchenTaskSet {
        match self {
            TargetTasks::Indices(_) => KitchenTaskSet::TARGET,
            TargetTasks::Every(list) => list.clone(),
        }
    }

    /// The task indices run: the listed ones, or every row of the list.
    pub fn indices(&self) -> Result<Vec<usize>, EnvError> {
        match self {
            TargetTasks::Indices(v) => Ok(v.clone()),
            TargetTasks::Every(list) => Ok((0..list.tasks()?.len()).collect()),
        }
    }
}

impl fmt::Display for TargetTasks {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TargetTasks::Indices(v) => write!(f, "{v:?}"),
            TargetTasks::Every(list) => write!(f, "every task of {list}"),
        }
    }
}

/// `config` set to learn task `config.task` of the kitchen list `list`.
///
/// SiMPL's own target list keeps the config as it was (earlier checkpoints still fit); another
/// list puts the task's subtasks into the config, and so into its checkpoint fingerprint.
pub fn with_kitchen_tasks(
    config: TargetConfig,
    list: &KitchenTaskSet,
) -> Result<TargetConfig, TargetError> {
    if *list == KitchenTaskSet::TARGET {
        return Ok(config);
    }
    if config.env != EnvKind::Kitchen {
        return Err(TargetError::Config(format!(
            "kitchen task list {list} applies to the kitchen, not the maze (the maze's tasks are its goals)"
        )));
    }
    let tasks = list.tasks().map_err(EnvError::from)?;
    let Some(task) = tasks.get(config.task) else {
        return Err(TargetError::Config(format!(
            "task {} does not exist: {list} has {} tasks",
            config.task,
            tasks.len()
        )));
    };
    Ok(TargetConfig {
        kitchen_task: Some(task.clone()),
        ..config
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::target::Method;
    use crate::resumable::RunConfig;

    #[test]
    fn a_custom_task_list_puts_the_task_into_the_config() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("mine.csv");
        std::fs::write(&file, "a,b,c,d\n0,1,2,3\n6,5,4,3\n").unwrap();
        let base = TargetConfig {
            task: 1,
            ..TargetConfig::paper(Method::Spirl, EnvKind::Kitchen)
        };
        let same = with_kitchen_tasks(base.clone(), &KitchenTaskSet::TARGET).unwrap();
        assert_eq!(same.fingerprint(), base.fingerprint());
        let list = KitchenTaskSet::File(file);
        let custom = with_kitchen_tasks(base.clone(), &list).unwrap();
        let task = custom.kitchen_task.clone().unwrap();
        assert_eq!(
            task.label(),
            "kettle → microwave → hinge cabinet → slide cabinet"
        );
        assert_ne!(custom.fingerprint(), base.fingerprint());
        let past = TargetConfig { task: 2, ..base };
        let e = with_kitchen_tasks(past, &list).unwrap_err().to_string();
        assert!(
            e.contains("task 2 does not exist") && e.contains("has 2 tasks"),
            "{e}"
        );
        let maze = TargetConfig::paper(Method::Spirl, EnvKind::Maze);
        assert!(with_kitchen_tasks(maze, &list).is_err());
    }

    #[test]
    fn target_tasks_read_as_indices_or_a_list() {
        #[derive(Deserialize)]
        struct T {
            tasks: TargetTasks,
        }
        let t: T = toml::from_str("tasks = [0, 3]").unwrap();
        assert_eq!(t.tasks, TargetTasks::Indices(vec![0, 3]));
        let t: T = toml::from_str("tasks = \"tasks/mine.csv\"").unwrap();
        assert_eq!(t.tasks.kitchen_list().to_string(), "tasks/mine.csv");
        let e = toml::from_str::<T>("tasks = 3").err().unwrap().to_string();
        assert!(
            e.contains("a list of task indices, or a kitchen task list"),
            "{e}"
        );
        let t: T = toml::from_str("tasks = \"train\"").unwrap();
        assert_eq!(t.tasks.indices().unwrap().len(), 23);
    }
}
