//! The ant maze's expert: the trained goal-reaching controller driven along the waypoint
//! planner's path on D4RL's evaluation task of a layout (start at its `R` cell, goal at one of
//! its `G` cells plus D4RL's positive noise), episodes in parallel, each seeded from
//! (seed, episode).

use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rand::RngCore as _;
use rayon::prelude::*;

use super::expert::{ExpertEpisode, ExpertError, ExpertReport};
use crate::data::ant::{AntGait, drive};
use crate::env::maze::{AntMazeEnv, AntMazeTask, Layout, ant_maze_model};
use crate::env::{Env, EnvError};
use crate::planner::ant_navigator::AntNavigator;
use crate::rng;

/// Runs `episodes` episodes of `gait` on `layout`'s D4RL task (horizon 700 in the U-maze,
/// else 1000) on `threads` workers (0: every core), with D4RL's waypoint noise (1 m) and no
/// action noise. Episodes are reported in order; `goal_index` is the goal cell's index among
/// the layout's `G` cells.
pub fn run_ant_expert(
    layout: &str,
    gait: &dyn AntGait,
    episodes: usize,
    seed: u64,
    threads: usize,
) -> Result<ExpertReport, ExpertError> {
    let layout = Layout::named(layout).map_err(EnvError::from)?;
    let task = AntMazeTask::d4rl(&layout)?;
    let goal_cells = layout.goal_cells();
    let model = ant_maze_model(&layout).map_err(EnvError::from)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let bar = ProgressBar::new(episodes as u64).with_style(
        ProgressStyle::with_template("ant expert {bar:30} {pos}/{len} episodes {elapsed}")
            .expect("static template"),
    );
    let start = Instant::now();
    let rows: Result<Vec<ExpertEpisode>, EnvError> = pool.install(|| {
        (0..episodes)
            .into_par_iter()
            .map(|i| {
                let mut env = AntMazeEnv::with_model(model.clone(), &layout, task.clone())?;
                let mut seeds = rng::stream(seed, "ant-expert", i as u64);
                let (obs, _) = env.reset(Some(seeds.next_u64()))?;
                let goal = env.goal();
                let mut navigator = AntNavigator::new(layout.clone(), 1.0, seeds.next_u64());
                let mut steps = 0;
                let last = drive(
                    &mut env,
                    &mut navigator,
                    gait,
                    obs,
                    goal,
                    None,
                    |_, _, _, _| steps += 1,
                )?;
                let cell = env.frame().cell_of(goal);
                bar.inc(1);
                Ok(ExpertEpisode {
                    goal_index: goal_cells
                        .iter()
                        .position(|&(r, c)| (r as i64, c as i64) == cell)
                        .unwrap_or(0),
                    goal_x: goal[0],
                    goal_y: goal[1],
                    repeat: i,
                    success: last.info.success,
                    steps,
                    final_distance: last.info.goal_distance.unwrap_or(f64::NAN),
                    wall_contact_steps: 0,
                })
            })
            .collect()
    });
    bar.finish_and_clear();
    let episodes = rows?;
    Ok(ExpertReport::timed(
        episodes,
        start.elapsed().as_secs_f64(),
        pool.current_num_threads(),
    ))
}
