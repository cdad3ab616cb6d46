//! Mazes: layouts, goal lists, tasks, the MuJoCo point maze and the ant maze.

mod ablation;
mod agent_view;
mod ant;
mod ant_reach;
mod ant_tasks;
mod env;
mod goals;
mod image_tasks;
mod layout;
mod point;
mod random_layout;
mod task;
mod walls;

pub use ablation::{ablation_goals, goals_by_distance};
pub use agent_view::{AGENT_RADIUS, AGENT_RGB, AgentView, FLOOR_RGB, Shade, WALL_RGB, maze_paint};
pub use ant::{
    ANT_ACTION_DIM, ANT_CELL_SIZE, ANT_FRAME_SKIP, ANT_OBS_DIM, ANT_TEMPLATE, ANT_TORQUE, AntGoal,
    AntMazeEnv, AntMazeFrame, AntMazeTask, ant_is_healthy, ant_maze_model, ant_maze_model_with,
    ant_maze_xml, ant_maze_xml_with,
};
pub use ant_reach::{
    ANT_STEP_SECONDS, AntReachEnv, AntReachTask, CONTROLLER_INPUT_DIM, TARGET_DIRECTION_NORM,
    ant_open_model, controller_input,
};
pub use ant_tasks::{ANT_MAZE_LAYOUT, TARGET_MIN_CELLS, ant_maze_goals, ant_maze_site};
pub use env::{MazeEnv, PointMassPhysics, VELOCITY_LIMIT};
pub use goals::{GOAL_SET_NAMES, GoalProblem, GoalSet, GoalsError, parse_goals, parse_goals_in};
pub use image_tasks::{
    IMAGE_MAZE_LAYOUT, SPIRL_START, TARGET_DISTANCES, TRAIN_DISTANCES, goals_at_distance,
    image_maze_goals, image_maze_layout, image_maze_site,
};
pub use layout::{Cell, LAYOUT_NAMES, Layout, LayoutError};
pub use point::{
    PARTICLE_OFFSET, PointMazeEnv, PointMazeScene, TEMPLATE, WALL_HALF_SIZE, point_maze_model,
    point_maze_model_with, point_maze_xml, point_maze_xml_with,
};
pub use random_layout::{RandomLayout, RandomLayoutError};
pub use task::{MazePhysics, MazeSite, MazeTask, Reward, SIMPL_START, Start};
pub use walls::{WallGeometry, WallRect, wall_rectangles};
