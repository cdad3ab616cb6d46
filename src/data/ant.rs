//! The ant maze dataset, generated as D4RL's antmaze "diverse" data was: the waypoint planner
//! (`planner::ant_navigator`) steers a goal-reaching locomotion controller from a random free
//! cell to a random other free cell, with N(0, 0.2²) noise on every action.
//!
//! The controller is given as an [`AntGait`] (the data layer knows no networks: the experiment
//! passes the trained controller's host copy). Episodes are task-agnostic, as the point maze's:
//! the stored observation is the ant's 29-d one without the goal, rewards are 0, and the goal is
//! in the episode's metadata. An episode ends when the torso is within `success_radius` of the
//! goal; one that has not by `max_steps`, or in which the ant falls (it is then cut at once),
//! is dropped, so every kept episode reaches its goal.

use std::sync::Arc;

use rand::Rng as _;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::episode::{Episode, EpisodeMeta, StepLayout};
use super::generate::{EpisodeSource, Target};
use crate::config::InvalidField;
use crate::env::maze::{
    ANT_ACTION_DIM, ANT_OBS_DIM, AntGoal, AntMazeEnv, AntMazeFrame, AntMazeTask, Layout,
    LayoutError, Reward, ant_maze_model,
};
use crate::env::{Env, EnvError, Step};
use crate::mujoco::{Model, MujocoError};
use crate::planner::ant_navigator::AntNavigator;
use crate::rng;

/// A goal-reaching ant controller: the action (8 torques in [−1, 1]) that walks an ant with
/// observation `obs` (29-d, x and y first) toward the world point `waypoint`.
pub trait AntGait: Sync {
    /// The action toward `waypoint`.
    fn act(&self, obs: &[f64], waypoint: [f64; 2]) -> Vec<f64>;

    /// What identifies this controller's behaviour (a digest of its weights): recorded with
    /// the dataset's physics, so a dataset is never resumed or reused under another controller.
    fn identity(&self) -> String;
}

/// Where the published controller lives.
pub const DEFAULT_CONTROLLER: &str = "reports/ant-controller/controller.safetensors";

/// Settings of the ant dataset generator; the defaults are D4RL's antmaze-medium-diverse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AntDataConfig {
    /// The maze layout by name (`ant-umaze`, `ant-big`, `ant-hardest`, ...).
    pub layout: String,
    /// The goal-reaching controller's file (`simpl ant-controller train`), which the caller
    /// loads into the [`AntGait`] it passes.
    pub controller: String,
    /// Dataset seed: with the episode index, it fixes each episode's random stream.
    pub seed: u64,
    /// Transitions to generate (D4RL: 1M).
    pub transitions: usize,
    /// Longest episode (D4RL: 1000 steps); an episode that has not reached its goal by then
    /// is dropped.
    pub max_steps: usize,
    /// Episodes of this many steps or fewer are dropped.
    pub drop_at_most: usize,
    /// Standard deviation of the Gaussian noise on every action (D4RL: 0.2).
    pub action_noise: f64,
    /// Waypoint noise U(0, w)² per axis on each next cell's centre (D4RL: 1 m).
    pub waypoint_noise: f64,
    /// Start and goal points are a free cell's centre plus U(0, s)² per axis (D4RL: 1 m).
    pub cell_noise: f64,
    /// Torso-to-goal distance that ends an episode as reached (D4RL: 0.5 m).
    pub success_radius: f64,
}

impl Default for AntDataConfig {
    fn default() -> Self {
        AntDataConfig {
            layout: "ant-big".into(),
            controller: DEFAULT_CONTROLLER.into(),
            seed: 0,
            transitions: 1_000_000,
            max_steps: 1000,
            drop_at_most: 10,
            action_noise: 0.2,
            waypoint_noise: 1.0,
            cell_noise: 1.0,
            success_radius: 0.5,
        }
    }
}

/// Why an ant source cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum AntDataError {
    /// The layout name is unknown.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// A setting is out of range.
    #[error("ant data config: {0}")]
    Invalid(#[from] InvalidField),
    /// The ant maze of the layout does not compile.
    #[error("the ant maze model does not compile: {0}")]
    Model(#[from] MujocoError),
    /// The layout has fewer than two free cells reachable from its start.
    #[error("layout {0} has fewer than two reachable cells")]
    Unreachable(String),
}

impl AntDataConfig {
    /// Checks every setting and the layout; returns the layout and its cells reachable from
    /// the start cell.
    pub fn checked_layout(&self) -> Result<(Layout, Vec<(usize, usize)>), AntDataError> {
        if self.transitions == 0 {
            return Err(InvalidField::new("transitions", "must be at least 1").into());
        }
        if self.drop_at_most >= self.max_steps {
            return Err(InvalidField::new(
                "drop_at_most",
                format!(
                    "({}) must be below max_steps ({})",
                    self.drop_at_most, self.max_steps
                ),
            )
            .into());
        }
        for (field, v) in [
            ("action_noise", self.action_noise),
            ("waypoint_noise", self.waypoint_noise),
            ("cell_noise", self.cell_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InvalidField::new(
                    field,
                    format!("{v} is not a finite, non-negative number"),
                )
                .into());
            }
        }
        if !(self.success_radius.is_finite() && self.success_radius > 0.0) {
            return Err(InvalidField::new(
                "success_radius",
                format!("{} is not positive", self.success_radius),
            )
            .into());
        }
        let layout = Layout::named(&self.layout)?;
        let cells = layout.reachable_from(AntMazeFrame::of(&layout).start);
        if cells.len() < 2 {
            return Err(AntDataError::Unreachable(self.layout.clone()));
        }
        Ok((layout, cells))
    }
}

impl AntDataConfig {
    /// What the generator aims for: `transitions`, in shards of 64 episode indices; a
    /// controller that never arrives gives up after as many tries as transitions.
    pub fn target(&self) -> Target {
        Target {
            transitions: Some(self.transitions),
            episodes: None,
            shard_size: 64,
            max_indices: self.transitions as u64,
        }
    }
}

/// Produces ant-maze episodes by index, driving `gait` along the planner's waypoints.
pub struct AntSource<'g> {
    config: AntDataConfig,
    layout: Arc<Layout>,
    cells: Vec<(usize, usize)>,
    model: Arc<Model>,
    gait: &'g dyn AntGait,
}

impl<'g> AntSource<'g> {
    /// A source for `config` driving `gait` (loaded from `config.controller`, which each
    /// episode's metadata names); bad settings or an unknown layout are errors naming them.
    pub fn new(config: AntDataConfig, gait: &'g dyn AntGait) -> Result<Self, AntDataError> {
        let (layout, cells) = config.checked_layout()?;
        let model = ant_maze_model(&layout)?;
        Ok(AntSource {
            config,
            layout: Arc::new(layout),
            cells,
            model,
            gait,
        })
    }
}

impl EpisodeSource for AntSource<'_> {
    type Config = AntDataConfig;
    type Error = EnvError;

    fn env_name(&self) -> &str {
        "ant"
    }
    fn generator_name(&self) -> &str {
        "ant-waypoint-controller"
    }
    fn config(&self) -> &AntDataConfig {
        &self.config
    }
    fn layout(&self) -> StepLayout {
        StepLayout {
            obs_dim: ANT_OBS_DIM,
            action_dim: ANT_ACTION_DIM,
            nq: 15,
            nv: 14,
        }
    }

    fn episode(&self, index: u64) -> Result<Option<Episode>, EnvError> {
        let cfg = &self.config;
        let mut rng = rng::stream(cfg.seed, "ant-data", index);
        let start_cell = self.cells[rng.random_range(0..self.cells.len())];
        let goal_cell = loop {
            let c = self.cells[rng.random_range(0..self.cells.len())];
            if c != start_cell {
                break c;
            }
        };
        let frame = AntMazeFrame::of(&self.layout);
        // One stream per purpose: a setting that draws nothing shifts no other draw.
        let mut point_rng = rng::stream(cfg.seed, "ant-data-points", index);
        let mut point = |cell: (usize, usize)| {
            let [x, y] = frame.cell_centre(cell.0, cell.1);
            let mut u = || {
                if cfg.cell_noise > 0.0 {
                    point_rng.random_range(0.0..cfg.cell_noise)
                } else {
                    0.0
                }
            };
            [x + u(), y + u()]
        };
        let (start, goal) = (point(start_cell), point(goal_cell));
        let task = AntMazeTask {
            goal: AntGoal::Point(goal),
            start,
            start_noise: 0.1,
            velocity_noise: 0.1,
            success_radius: cfg.success_radius,
            terminate_on_success: true,
            horizon: cfg.max_steps,
            reward: Reward::Sparse,
        };
        let mut env = AntMazeEnv::with_model(self.model.clone(), &self.layout, task)?;
        let mut navigator = AntNavigator::new(
            (*self.layout).clone(),
            cfg.waypoint_noise,
            rng::stream(cfg.seed, "ant-data-waypoint", index).random(),
        );
        let noise = (cfg.action_noise > 0.0)
            .then(|| Normal::new(0.0, cfg.action_noise).expect("validated"));
        let (obs, _) = env.reset(Some(
            rng::stream(cfg.seed, "ant-data-reset", index).random(),
        ))?;
        let meta = EpisodeMeta {
            index,
            env: "ant".into(),
            task: format!(
                "{} start ({:.3}, {:.3}) goal ({:.3}, {:.3})",
                self.layout.name(),
                start[0],
                start[1],
                goal[0],
                goal[1]
            ),
            seed: cfg.seed,
            generator: format!("{} ({})", self.generator_name(), cfg.controller),
            steps: 0,
            subtask_completions: Vec::new(),
            extra: [
                ("goal_x".to_string(), goal[0].to_string()),
                ("goal_y".to_string(), goal[1].to_string()),
                ("layout".to_string(), self.layout.name().to_string()),
            ]
            .into_iter()
            .collect(),
            final_obs: Vec::new(),
        };
        let mut episode = Episode::new(meta, self.layout());
        let mut action_rng = rng::stream(cfg.seed, "ant-data-action", index);
        let noise = noise.map(|n| (n, &mut action_rng));
        let last = drive(
            &mut env,
            &mut navigator,
            self.gait,
            obs,
            goal,
            noise,
            |obs, action, [qpos, qvel], s| {
                let reached = s.terminated && s.info.success;
                episode.push(obs, action, 0.0, reached, s.truncated, qpos, qvel);
            },
        )?;
        let keep = last.terminated
            && last.info.success
            && env.healthy()
            && episode.len() > cfg.drop_at_most;
        episode.meta.final_obs = last.obs;
        Ok(keep.then_some(episode))
    }

    fn physics(&self) -> Option<String> {
        Some(format!(
            "{}; controller {}",
            crate::env::physics_digest(&self.model),
            self.gait.identity()
        ))
    }
}

/// Drives the ant from observation `obs` toward `goal` along the navigator's waypoints until
/// the episode ends or the ant falls (`AntMazeEnv::healthy`), with N(0, σ²) noise on each action when `noise` is given; `record` sees
/// each step's observation, action, the ant's qpos[:15] and qvel[:14] before the step, and the
/// step. Returns the last step. Off the free cells (a torso pressed into a wall's margin) it
/// heads for the goal itself.
pub fn drive(
    env: &mut AntMazeEnv,
    navigator: &mut AntNavigator,
    gait: &dyn AntGait,
    mut obs: Vec<f64>,
    goal: [f64; 2],
    mut noise: Option<(Normal<f64>, &mut rng::Rng)>,
    mut record: impl FnMut(&[f64], &[f64], [&[f64]; 2], &Step),
) -> Result<Step, EnvError> {
    loop {
        let waypoint = navigator.waypoint([obs[0], obs[1]], goal).unwrap_or(goal);
        let mut action = gait.act(&obs, waypoint);
        if let Some((n, rng)) = &mut noise {
            for a in &mut action {
                *a = (*a + n.sample(*rng)).clamp(-1.0, 1.0);
            }
        }
        let (qpos, qvel) = (
            env.data().qpos()[..15].to_vec(),
            env.data().qvel()[..14].to_vec(),
        );
        let s = env.step(&action)?;
        record(&obs, &action, [&qpos, &qvel], &s);
        if s.done() || !env.healthy() {
            return Ok(s);
        }
        obs = s.obs.clone();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stand-in gait that walks nowhere: every episode times out and is dropped.
    struct Still;
    impl AntGait for Still {
        fn act(&self, _obs: &[f64], _waypoint: [f64; 2]) -> Vec<f64> {
            vec![0.0; ANT_ACTION_DIM]
        }
        fn identity(&self) -> String {
            "still".into()
        }
    }

    #[test]
    fn episodes_that_miss_their_goal_are_dropped() {
        let config = AntDataConfig {
            layout: "ant-umaze".into(),
            max_steps: 30,
            transitions: 100,
            ..AntDataConfig::default()
        };
        let source = AntSource::new(config, &Still).unwrap();
        for i in 0..3 {
            assert!(source.episode(i).unwrap().is_none());
        }
    }

    #[test]
    fn bad_settings_name_their_field() {
        let config = AntDataConfig {
            action_noise: -1.0,
            ..AntDataConfig::default()
        };
        let err = AntSource::new(config, &Still).err().unwrap().to_string();
        assert!(err.contains("action_noise"), "{err}");
        let config = AntDataConfig {
            layout: "nowhere".into(),
            ..AntDataConfig::default()
        };
        let err = AntSource::new(config, &Still).err().unwrap().to_string();
        assert!(err.contains("nowhere"), "{err}");
    }
}
