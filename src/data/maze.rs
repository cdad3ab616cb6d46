//! The maze dataset, generated like D4RL's maze2d: the waypoint expert drives the MuJoCo
//! point maze (or, with `physics = "light"`, the lightweight one) from a random reachable start
//! to a random reachable goal.
//!
//! Episodes are task-agnostic: nothing about the goal is in the observation, and rewards are
//! stored as 0 (the goal is recorded in the episode metadata only).
//!
//! With `layout = "random<size>"` every episode runs in its own random maze (SPiRL's image-maze
//! data, D4RL's `generate_randMaze2d_datasets.py`: a fresh 20 × 20 layout per trajectory,
//! start and goal random free cells): the episode's layout is named in its metadata
//! (`extra.layout`, `random<size>-s<seed>`), from which `Layout::named` draws it again.

use std::sync::Arc;

use rand::Rng as _;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::episode::{Episode, EpisodeMeta, StepLayout};
use super::generate::EpisodeSource;
use crate::config::InvalidField;
use crate::env::light::{LightMazeEnv, LightParams};
use crate::env::maze::LayoutError;
use crate::env::maze::{
    Layout, MazeEnv, MazePhysics, MazeTask, PointMassPhysics, PointMazeEnv, SIMPL_START, Start,
    WallGeometry, point_maze_model_with,
};
use crate::env::{Env, EnvError};
use crate::mujoco::{Model, MujocoError};
use crate::planner::waypoint::{WaypointConfig, WaypointExpert};
use crate::rng;

/// Settings of the maze dataset generator; the defaults make 1M transitions in SiMPL's maze.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MazeDataConfig {
    /// The maze layout by name (`Layout::named`; SiMPL's `simpl-seed0`), or `random<size>` for
    /// a random layout of that size per episode.
    pub layout: String,
    /// Dataset seed: with the episode index, it fixes each episode's random stream.
    pub seed: u64,
    /// Transitions to generate (D4RL maze2d-style default: 1M).
    pub transitions: usize,
    /// Longest episode; a goal not reached by then ends in a timeout.
    pub max_steps: usize,
    /// Episodes of this many steps or fewer are dropped.
    pub drop_at_most: usize,
    /// Standard deviation of Gaussian action noise (D4RL's noisy variant: 0.5).
    pub action_noise: f64,
    /// The waypoint expert's gains and thresholds.
    pub waypoint: WaypointConfig,
    /// The simulator the episodes are recorded in.
    #[serde(skip_serializing_if = "MazePhysics::is_mujoco")]
    pub physics: MazePhysics,
    /// How MuJoCo builds the walls (`merged` is MuJoCo's only: the light simulator's walls
    /// are squares).
    #[serde(skip_serializing_if = "WallGeometry::is_cells")]
    pub walls: WallGeometry,
}

impl MazeDataConfig {
    /// Checks the layout and the noise without building the maze model.
    pub fn validate(&self) -> Result<(), MazeDataError> {
        if self.transitions == 0 {
            return Err(InvalidField::new("transitions", "must be at least 1").into());
        }
        if !self.physics.is_mujoco() && !self.walls.is_cells() {
            return Err(InvalidField::new(
                "walls",
                format!(
                    "\"{}\" applies to MuJoCo's maze only; physics \"{}\" has the layout's wall squares",
                    self.walls, self.physics
                ),
            )
            .into());
        }
        if self.drop_at_most >= self.max_steps {
            return Err(InvalidField::new(
                "drop_at_most",
                format!(
                    "({}) must be below max_steps ({}): every episode would be dropped",
                    self.drop_at_most, self.max_steps
                ),
            )
            .into());
        }
        self.checked_layout().map(|_| ())
    }

    /// The size of the per-episode random layouts, if `layout` asks for them.
    pub fn random_size(&self) -> Option<usize> {
        let size = self.layout.strip_prefix("random")?;
        (!size.is_empty() && size.bytes().all(|b| b.is_ascii_digit()))
            .then(|| size.parse().ok())
            .flatten()
    }

    /// The layout and the cells reachable from SiMPL's start, where starts and goals are drawn
    /// (for random layouts: the first episode's kind of layout, checked the same way).
    fn checked_layout(&self) -> Result<(Layout, Vec<(usize, usize)>), MazeDataError> {
        let layout = match self.random_size() {
            Some(size) => random_layout(size, 0)?,
            None => Layout::named(&self.layout)?,
        };
        let cells = if self.random_size().is_some() {
            layout.free_cells()
        } else {
            let origin = layout
                .start_cell()
                .filter(|_| self.layout != "simpl-seed0")
                .unwrap_or((SIMPL_START[0] as usize, SIMPL_START[1] as usize));
            layout.reachable_from(origin)
        };
        if cells.len() < 2 {
            return Err(MazeDataError::Unreachable(layout.name().to_string()));
        }
        if !(self.action_noise.is_finite() && self.action_noise >= 0.0) {
            return Err(InvalidField::new(
                "action_noise",
                format!("must be finite and non-negative, got {}", self.action_noise),
            )
            .into());
        }
        Ok((layout, cells))
    }
}

impl Default for MazeDataConfig {
    fn default() -> Self {
        MazeDataConfig {
            layout: "simpl-seed0".into(),
            seed: 0,
            transitions: 1_000_000,
            max_steps: 2000,
            drop_at_most: 20,
            action_noise: 0.0,
            waypoint: WaypointConfig::default(),
            physics: MazePhysics::Mujoco,
            walls: WallGeometry::Cells,
        }
    }
}

/// Why a maze source cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum MazeDataError {
    /// The layout name is unknown or its text does not parse.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// The layout has fewer than two cells reachable from the start; the name is the layout's.
    #[error("layout {0} has fewer than two reachable cells")]
    Unreachable(String),
    /// A config value is out of range.
    #[error("maze data config: {0}")]
    Invalid(#[from] InvalidField),
    /// The point-maze model of the layout does not compile.
    #[error("the maze model does not compile: {0}")]
    Model(#[from] MujocoError),
}

/// The random layout `random<size>-s<seed>`.
fn random_layout(size: usize, seed: u64) -> Result<Layout, LayoutError> {
    Layout::named(&format!("random{size}-s{seed}"))
}

/// A layout with its compiled point maze (none in the lightweight simulator) and the cells
/// starts and goals are drawn from.
struct Maze {
    layout: Arc<Layout>,
    model: Option<Arc<Model>>,
    cells: Vec<(usize, usize)>,
}

impl Maze {
    fn new(
        layout: Layout,
        cells: Vec<(usize, usize)>,
        physics: MazePhysics,
        walls: WallGeometry,
    ) -> Result<Self, MujocoError> {
        let model = match physics {
            MazePhysics::Mujoco => Some(point_maze_model_with(&layout, walls)?),
            MazePhysics::Light => None,
        };
        Ok(Maze {
            layout: Arc::new(layout),
            model,
            cells,
        })
    }
}

/// Produces maze episodes by index.
pub struct MazeSource {
    config: MazeDataConfig,
    /// The one maze of a fixed layout; for random layouts, the seed-0 one (whose physics
    /// digest stands for all: only the walls differ).
    maze: Maze,
}

impl MazeSource {
    /// A source for `config`, compiling the layout's point maze; an unknown layout, too few
    /// reachable cells or a negative or non-finite action noise is an error.
    pub fn new(config: MazeDataConfig) -> Result<Self, MazeDataError> {
        config.validate()?;
        let (layout, cells) = config.checked_layout()?;
        let maze = Maze::new(layout, cells, config.physics, config.walls)?;
        Ok(MazeSource { config, maze })
    }

    /// The maze episode `index` runs in, and the seed of its layout if random.
    fn maze_of(&self, index: u64) -> Result<(Option<Maze>, Option<u64>), EnvError> {
        let Some(size) = self.config.random_size() else {
            return Ok((None, None));
        };
        let seed =
            u64::from(rng::stream(self.config.seed, "maze-data-layout", index).random::<u32>());
        let layout = random_layout(size, seed).map_err(|e| EnvError::Config(e.to_string()))?;
        // Random layouts are connected: every free cell is reachable.
        let cells = layout.free_cells();
        let maze = Maze::new(layout, cells, self.config.physics, self.config.walls)
            .map_err(EnvError::from)?;
        Ok((Some(maze), Some(seed)))
    }
}

fn jitter(rng: &mut rng::Rng, cell: (usize, usize)) -> [f64; 2] {
    [
        cell.0 as f64 + rng.random_range(-0.1..0.1),
        cell.1 as f64 + rng.random_range(-0.1..0.1),
    ]
}

impl EpisodeSource for MazeSource {
    type Config = MazeDataConfig;
    type Error = EnvError;

    fn env_name(&self) -> &str {
        "maze"
    }
    fn generator_name(&self) -> &str {
        "waypoint-expert"
    }
    fn config(&self) -> &MazeDataConfig {
        &self.config
    }
    fn layout(&self) -> StepLayout {
        StepLayout {
            obs_dim: 4,
            action_dim: 2,
            nq: 2,
            nv: 2,
        }
    }

    fn episode(&self, index: u64) -> Result<Option<Episode>, EnvError> {
        let cfg = &self.config;
        let (own, layout_seed) = self.maze_of(index)?;
        let maze = own.as_ref().unwrap_or(&self.maze);
        let mut rng = rng::stream(cfg.seed, "maze-data", index);
        let start_cell = maze.cells[rng.random_range(0..maze.cells.len())];
        let goal_cell = loop {
            let c = maze.cells[rng.random_range(0..maze.cells.len())];
            if c != start_cell {
                break c;
            }
        };
        let (start, goal) = (jitter(&mut rng, start_cell), jitter(&mut rng, goal_cell));
        let task = MazeTask {
            start: Start::Point(start),
            start_noise: 0.0,
            velocity_noise: 0.1,
            goal,
            success_radius: cfg.waypoint.waypoint_radius,
            terminate_on_success: false,
            horizon: cfg.max_steps,
            reward: crate::env::maze::Reward::Sparse,
        };
        let mut expert = WaypointExpert::new(
            (*maze.layout).clone(),
            cfg.waypoint.clone(),
            rng::stream(cfg.seed, "maze-data-expert", index).random(),
        );
        let meta = EpisodeMeta {
            index,
            env: "maze".into(),
            task: format!(
                "{} start ({:.3}, {:.3}) goal ({:.3}, {:.3})",
                maze.layout.name(),
                start[0],
                start[1],
                goal[0],
                goal[1]
            ),
            seed: cfg.seed,
            generator: self.generator_name().into(),
            steps: 0,
            subtask_completions: Vec::new(),
            extra: [
                ("goal_x".to_string(), goal[0].to_string()),
                ("goal_y".to_string(), goal[1].to_string()),
            ]
            .into_iter()
            .chain(layout_seed.map(|_| ("layout".to_string(), maze.layout.name().to_string())))
            .collect(),
            final_obs: Vec::new(),
        };
        let episode = Episode::new(meta, self.layout());
        let layout = maze.layout.clone();
        let episode = match &maze.model {
            Some(model) => drive(
                PointMazeEnv::with_model(model.clone(), layout, task)?,
                episode,
                &mut expert,
                cfg,
                &mut rng,
            )?,
            None => drive(
                LightMazeEnv::light(layout, task, LightParams::default())?,
                episode,
                &mut expert,
                cfg,
                &mut rng,
            )?,
        };
        Ok((episode.len() > cfg.drop_at_most).then_some(episode))
    }
    fn physics(&self) -> Option<String> {
        Some(match &self.maze.model {
            Some(model) => crate::env::physics_digest(model),
            None => LightParams::default().digest(),
        })
    }
}

/// Runs the expert's episode in `env` (either simulator) to its goal or its step limit,
/// recording every step into `episode`.
fn drive<P: PointMassPhysics>(
    mut env: MazeEnv<P>,
    mut episode: Episode,
    expert: &mut WaypointExpert,
    cfg: &MazeDataConfig,
    rng: &mut rng::Rng,
) -> Result<Episode, EnvError> {
    let goal = env.task().goal;
    let noise =
        (cfg.action_noise > 0.0).then(|| Normal::new(0.0, cfg.action_noise).expect("validated"));
    let (mut obs, _) = env.reset(Some(rng.random()))?;
    loop {
        let (mut action, solved) = expert.act(&obs, goal);
        if let Some(n) = &noise {
            for a in &mut action {
                *a = (*a + n.sample(rng)).clamp(-1.0, 1.0);
            }
        }
        let t = episode.len();
        let timeout = !solved && t + 1 >= cfg.max_steps;
        let (qpos, qvel) = (env.scene().position(), env.scene().velocity());
        episode.push(&obs, &action, 0.0, solved, timeout, &qpos, &qvel);
        obs = env.step(&action)?.obs;
        if solved || timeout {
            // The last action is recorded and stepped: `obs` is the final observation.
            episode.meta.final_obs = obs;
            return Ok(episode);
        }
    }
}
