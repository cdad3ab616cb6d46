//! The expert stage: the waypoint expert rolled out in the MuJoCo point maze on a goal list,
//! in parallel, one episode per (goal, repeat), each seeded from (seed, goal, repeat).

use std::sync::Arc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use super::preset::ExpertStage;
use crate::env::maze::{
    Layout, MazeEnv, MazeTask, PointMassPhysics, PointMazeEnv, point_maze_model_with,
};
use crate::env::{Env, EnvError};
use crate::planner::waypoint::WaypointExpert;

/// One expert episode.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct ExpertEpisode {
    /// Index of the goal in the stage's goal list.
    pub goal_index: usize,
    /// The goal's x coordinate.
    pub goal_x: f64,
    /// The goal's y coordinate.
    pub goal_y: f64,
    /// Which repeat of this goal the episode is, from 0.
    pub repeat: usize,
    /// Whether the episode reached the goal.
    pub success: bool,
    /// Environment steps until termination or the horizon.
    pub steps: usize,
    /// Distance to the goal at the last step (NaN if the task reports none).
    pub final_distance: f64,
    /// Steps at which the point mass touched a wall.
    pub wall_contact_steps: usize,
}

/// All episodes of the stage plus throughput.
#[derive(Debug, Clone, Serialize)]
pub struct ExpertReport {
    /// Every episode, in (goal, repeat) order.
    pub episodes: Vec<ExpertEpisode>,
    /// Environment steps over all episodes.
    pub total_steps: usize,
    /// Wall-clock seconds of the rollouts.
    pub seconds: f64,
    /// `total_steps` per wall-clock second.
    pub steps_per_second: f64,
    /// Threads the episodes ran on.
    pub threads: usize,
}

impl ExpertReport {
    /// The report of `episodes` that took `seconds` on `threads` workers.
    pub fn timed(episodes: Vec<ExpertEpisode>, seconds: f64, threads: usize) -> Self {
        let total_steps = episodes.iter().map(|e| e.steps).sum();
        ExpertReport {
            steps_per_second: total_steps as f64 / seconds.max(1e-9),
            total_steps,
            seconds,
            threads,
            episodes,
        }
    }

    /// Share of the episodes that reached their goal (0 without episodes).
    pub fn success_rate(&self) -> f64 {
        let n = self.episodes.len().max(1) as f64;
        self.episodes.iter().filter(|e| e.success).count() as f64 / n
    }
}

/// Seed of episode (goal, repeat) of a run seeded with `seed`.
fn episode_seed(seed: u64, goal: usize, repeat: usize) -> u64 {
    seed.wrapping_mul(1_000_003)
        .wrapping_add((goal as u64) << 20)
        .wrapping_add(repeat as u64)
}

/// Runs one expert episode to termination or the horizon, on either physics.
pub fn expert_episode<P: PointMassPhysics>(
    env: &mut MazeEnv<P>,
    expert: &mut WaypointExpert,
    seed: u64,
) -> Result<(bool, usize, f64, usize), EnvError> {
    expert.reset();
    let goal = env.task().goal;
    let (mut obs, _) = env.reset(Some(seed))?;
    let mut steps = 0;
    let mut wall_steps = 0;
    let info = loop {
        let (action, _) = expert.act(&obs, goal);
        let step = env.step(&action)?;
        steps += 1;
        wall_steps += usize::from(env.scene().touches_wall());
        if step.done() {
            break step.info;
        }
        obs = step.obs;
    };
    Ok((
        info.success,
        steps,
        info.goal_distance.unwrap_or(f64::NAN),
        wall_steps,
    ))
}

/// Why the expert stage failed.
#[derive(Debug, thiserror::Error)]
pub enum ExpertError {
    /// The maze, its goals or an episode failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The rollout threads could not start.
    #[error("cannot start the expert's rollout threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
}

/// Runs the expert stage: `episodes_per_goal` MuJoCo episodes of the waypoint expert per goal
/// of the stage's list, in parallel.
pub fn run_expert_stage(stage: &ExpertStage, seed: u64) -> Result<ExpertReport, ExpertError> {
    let layout = Arc::new(Layout::named(&stage.layout).map_err(EnvError::from)?);
    let model = point_maze_model_with(&layout, stage.walls).map_err(EnvError::from)?;
    let goals = stage.goals.goals().map_err(EnvError::from)?;
    let jobs: Vec<(usize, usize)> = (0..goals.len())
        .flat_map(|g| (0..stage.episodes_per_goal).map(move |r| (g, r)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(stage.threads)
        .build()?;
    let bar = ProgressBar::new(jobs.len() as u64).with_style(
        ProgressStyle::with_template("expert {bar:30} {pos}/{len} episodes {elapsed}")
            .expect("static template"),
    );
    let start = Instant::now();
    let episodes: Result<Vec<ExpertEpisode>, EnvError> = pool.install(|| {
        jobs.par_iter()
            .map(|&(g, r)| {
                let task = MazeTask::simpl(goals[g]);
                let mut env = PointMazeEnv::with_model(model.clone(), layout.clone(), task)?;
                let s = episode_seed(seed, g, r);
                let mut expert = WaypointExpert::new((*layout).clone(), stage.waypoint.clone(), s);
                let (success, steps, final_distance, wall_contact_steps) =
                    expert_episode(&mut env, &mut expert, s)?;
                bar.inc(1);
                Ok(ExpertEpisode {
                    goal_index: g,
                    goal_x: goals[g][0],
                    goal_y: goals[g][1],
                    repeat: r,
                    success,
                    steps,
                    final_distance,
                    wall_contact_steps,
                })
            })
            .collect()
    });
    bar.finish_and_clear();
    let episodes = episodes?;
    Ok(ExpertReport::timed(
        episodes,
        start.elapsed().as_secs_f64(),
        pool.current_num_threads(),
    ))
}
