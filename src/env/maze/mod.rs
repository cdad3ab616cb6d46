//! Mazes: layouts, goal lists, tasks and the MuJoCo point maze.

mod goals;
mod layout;
mod point;
mod task;

pub use goals::GoalSet;
pub use layout::{Cell, LAYOUT_NAMES, Layout, LayoutError};
pub use point::{
    PARTICLE_OFFSET, PointMazeEnv, PointMazeScene, TEMPLATE, VELOCITY_LIMIT, WALL_HALF_SIZE,
    point_maze_model, point_maze_xml,
};
pub use task::{MazeTask, Reward, SIMPL_START, Start};
