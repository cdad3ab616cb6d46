//! The one environment a target-task run learns on: a SiMPL maze target goal or a kitchen
//! target task, with the run's horizon.

use std::sync::Arc;

use super::{TargetConfig, TargetError};
use crate::env::kitchen::{KitchenConfig, KitchenEnv, TaskList, kitchen_model};
use crate::env::maze::{GoalSet, Layout, MazeTask, PointMazeEnv, point_maze_model};
use crate::env::{EnvError, EnvKind};

pub(super) enum AnyEnv {
    Maze(Box<PointMazeEnv>),
    Kitchen(Box<KitchenEnv>),
}

pub(super) fn make_env(config: &TargetConfig) -> Result<AnyEnv, TargetError> {
    match config.env {
        EnvKind::Maze => {
            let goal = match config.goal {
                Some(g) => g,
                None => {
                    let goals = GoalSet::Target.goals()?;
                    *goals.get(config.task).ok_or_else(|| {
                        TargetError::Config(format!(
                            "maze target task {} of {}",
                            config.task,
                            goals.len()
                        ))
                    })?
                }
            };
            let layout = Arc::new(Layout::simpl());
            let mut task = MazeTask::simpl(goal);
            if config.horizon > 0 {
                task.horizon = config.horizon;
            }
            Ok(AnyEnv::Maze(Box::new(PointMazeEnv::with_model(
                point_maze_model(&layout).map_err(EnvError::from)?,
                layout,
                task,
            )?)))
        }
        EnvKind::Kitchen => {
            let tasks = TaskList::Target.tasks();
            let task = tasks.get(config.task).cloned().ok_or_else(|| {
                TargetError::Config(format!(
                    "kitchen target task {} of {}",
                    config.task,
                    tasks.len()
                ))
            })?;
            let mut kc = KitchenConfig::default();
            if config.horizon > 0 {
                kc.horizon = config.horizon;
            }
            Ok(AnyEnv::Kitchen(Box::new(KitchenEnv::with_model(
                kitchen_model().map_err(EnvError::from)?,
                task,
                kc,
            )?)))
        }
    }
}
