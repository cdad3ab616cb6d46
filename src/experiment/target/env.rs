//! The one environment a target-task run learns on: a SiMPL maze target goal (or the run's
//! own goal) or a kitchen target task, with the run's horizon.

use super::{TargetConfig, TargetError};
use crate::env::EnvKind;
use crate::env::any::{AnyEnv, TaskSpec, build_envs};
use crate::env::kitchen::KitchenTaskSet;
use crate::env::maze::GoalSet;

pub(super) fn make_env(config: &TargetConfig) -> Result<AnyEnv, TargetError> {
    let task = match (config.env, config.goal, &config.kitchen_task) {
        (EnvKind::Maze, Some(goal), _) => TaskSpec::Maze(goal, config.maze.clone()),
        (EnvKind::Maze, None, _) => {
            let goals = TaskSpec::maze_goals_in(&GoalSet::Target, &config.maze)?;
            let n = goals.len();
            goals.into_iter().nth(config.task).ok_or_else(|| {
                TargetError::Config(format!("maze target task {} of {n}", config.task))
            })?
        }
        (EnvKind::Ant, Some(goal), _) => TaskSpec::Ant(goal, config.maze.clone()),
        (EnvKind::Ant, None, _) => {
            let goals = TaskSpec::ant_goals_in(&GoalSet::AntTarget, &config.maze)?;
            let n = goals.len();
            goals.into_iter().nth(config.task).ok_or_else(|| {
                TargetError::Config(format!("ant target task {} of {n}", config.task))
            })?
        }
        (EnvKind::Kitchen, _, Some(task)) => TaskSpec::Kitchen(task.clone()),
        (EnvKind::Kitchen, _, None) => {
            let tasks = TaskSpec::kitchen_tasks(&KitchenTaskSet::TARGET)?;
            let n = tasks.len();
            tasks.into_iter().nth(config.task).ok_or_else(|| {
                TargetError::Config(format!("kitchen target task {} of {n}", config.task))
            })?
        }
    };
    let mut envs = build_envs(&[task], config.horizon, config.kitchen_scene)?;
    Ok(envs.remove(0))
}
