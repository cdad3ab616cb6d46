//! The Franka kitchen on MuJoCo: our own MJCF of D4RL's kitchen, D4RL's control law and
//! observation, and SiMPL's task semantics.

mod env;
mod scene;
mod task_file;
mod tasks;

pub use env::{
    ACTION_SCALE, CONTROL_DT, FRAME_SKIP, GoalVector, KitchenConfig, KitchenEnv, OBS_DIM,
    POS_BOUND, noise_amplitude, servo_targets,
};
pub use scene::{
    D4RL_INIT_QPOS, KitchenIds, KitchenScene, KitchenSceneKind, MESH_PACKAGE, MESH_XML_VAR,
    MeshSearch, OBJECT_JOINTS, QPOS_DIM, ROBOT_DOFS, ROBOT_JOINTS, SceneError,
    kitchen_mesh_xml_path, kitchen_model, kitchen_scene_model, kitchen_urdf_path, kitchen_xml_path,
};
pub use task_file::{KitchenTaskSet, SUBTASKS_PER_TASK, TaskFileError, parse_tasks};
pub use tasks::{BONUS_THRESH, Crediting, KitchenTask, Progress, Subtask, TaskList};
