//! Maze tasks: where an episode starts, where the goal is, and how it is rewarded.
//!
//! Two kinds are provided: SiMPL's (fixed start, success radius 1.0, terminate on success,
//! horizon 2000) and D4RL maze2d's (random free-cell start, radius 0.5, never terminates,
//! the dataset's horizons).

use serde::{Deserialize, Serialize};

use super::layout::Layout;
use super::walls::WallGeometry;

/// Where an episode starts, before the reset noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// A fixed point in qpos coordinates.
    Point([f64; 2]),
    /// A uniformly chosen free cell of the layout (D4RL's reset).
    AnyFreeCell,
}

/// How a maze task rewards a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reward {
    /// 1 within the success radius, else 0.
    Sparse,
    /// exp(−distance) in the point maze; −distance (in metres) in the ant maze.
    Dense,
}

/// A maze task. Coordinates are qpos coordinates (≈ grid indices).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MazeTask {
    /// Where episodes start, before `start_noise`.
    pub start: Start,
    /// Half-width of the uniform noise added to the start position.
    pub start_noise: f64,
    /// Standard deviation of the Gaussian initial velocity.
    pub velocity_noise: f64,
    /// The goal (x, y), in qpos coordinates.
    pub goal: [f64; 2],
    /// Distance to the goal within which the task counts as solved, in qpos units (≈ cells).
    pub success_radius: f64,
    /// End the episode when the goal is reached (SiMPL: yes; D4RL maze2d: no).
    pub terminate_on_success: bool,
    /// Low-level steps before truncation.
    pub horizon: usize,
    /// Sparse or dense.
    pub reward: Reward,
}

/// SiMPL's start for every maze task.
pub const SIMPL_START: [f64; 2] = [10.0, 10.0];

/// Which simulator steps the point mass: MuJoCo (the high-fidelity one every preset uses) or
/// the pure-Rust lightweight one (`env::light`: the same integrator in open space, hard wall
/// projection instead of soft contact), for sim-to-sim studies.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum MazePhysics {
    /// MuJoCo over the maze's MJCF.
    #[default]
    Mujoco,
    /// The lightweight simulator with its default parameters (MuJoCo's mass, time step and
    /// radius).
    Light,
}

impl MazePhysics {
    /// MuJoCo (the default); lets configs leave the field out when it holds.
    pub fn is_mujoco(&self) -> bool {
        *self == MazePhysics::Mujoco
    }

    /// Lower-case name, as the CLI and configs spell it.
    pub fn name(self) -> &'static str {
        match self {
            MazePhysics::Mujoco => "mujoco",
            MazePhysics::Light => "light",
        }
    }
}

impl std::fmt::Display for MazePhysics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a family of SiMPL-style maze tasks lives: the layout (by name, `Layout::named`), the
/// start they share and the simulator. SiMPL's maze and start in MuJoCo by default; the image
/// maze's unseen random maze, or the lightweight simulator, otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MazeSite {
    /// The layout's name.
    pub layout: String,
    /// The start of every task, in qpos coordinates.
    pub start: [f64; 2],
    /// The simulator the tasks run in.
    #[serde(skip_serializing_if = "MazePhysics::is_mujoco")]
    pub physics: MazePhysics,
    /// How MuJoCo builds the walls (the light simulator has wall squares either way).
    #[serde(skip_serializing_if = "WallGeometry::is_cells")]
    pub walls: WallGeometry,
}

impl Default for MazeSite {
    fn default() -> Self {
        MazeSite {
            layout: "simpl-seed0".into(),
            start: SIMPL_START,
            physics: MazePhysics::Mujoco,
            walls: WallGeometry::Cells,
        }
    }
}

impl MazeSite {
    /// Whether it is SiMPL's maze and start in MuJoCo (configs leave it out then).
    pub fn is_simpl(&self) -> bool {
        *self == MazeSite::default()
    }

    /// SiMPL's task with this site's start.
    pub fn task(&self, goal: [f64; 2]) -> MazeTask {
        MazeTask {
            start: Start::Point(self.start),
            ..MazeTask::simpl(goal)
        }
    }
}

impl MazeTask {
    /// SiMPL's task (`simpl/env/maze`): start (10, 10), sparse reward within 1.0, terminate.
    pub fn simpl(goal: [f64; 2]) -> Self {
        MazeTask {
            start: Start::Point(SIMPL_START),
            start_noise: 0.1,
            velocity_noise: 0.1,
            goal,
            success_radius: 1.0,
            terminate_on_success: true,
            horizon: 2000,
            reward: Reward::Sparse,
        }
    }

    /// D4RL maze2d's v1 task on a named layout: the `G` cell as goal, random free-cell starts,
    /// radius 0.5, no termination, the layout's v1 horizon.
    pub fn d4rl(layout: &Layout) -> Option<Self> {
        let (r, c) = layout.goal_cell()?;
        let horizon = match layout.name() {
            "umaze" | "umaze-eval" => 300,
            "medium" | "medium-eval" => 600,
            "large" | "large-eval" => 800,
            "open" => 150,
            _ => 1000,
        };
        Some(MazeTask {
            start: Start::AnyFreeCell,
            start_noise: 0.1,
            velocity_noise: 0.1,
            goal: [r as f64, c as f64],
            success_radius: 0.5,
            terminate_on_success: false,
            horizon,
            reward: Reward::Sparse,
        })
    }

    /// Euclidean distance from `pos` (x, y) to the goal, in qpos units.
    pub fn distance(&self, pos: &[f64]) -> f64 {
        (pos[0] - self.goal[0]).hypot(pos[1] - self.goal[1])
    }

    /// The reward for a step ending `distance` from the goal.
    pub fn reward(&self, distance: f64) -> f64 {
        match self.reward {
            Reward::Sparse => f64::from(u8::from(distance <= self.success_radius)),
            Reward::Dense => (-distance).exp(),
        }
    }
}
