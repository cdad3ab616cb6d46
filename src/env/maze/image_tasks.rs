//! The image maze's tasks (the paper's appendix "Investigating Offline Data vs. Target Domain
//! Shift"): skills are learnt on random 20 × 20 mazes, the tasks are in one unseen random
//! 40 × 40 maze, from one start, with target goals of the SPiRL paper's length (the appendix:
//! ≈ 710 steps per task on average).
//!
//! The reference's test maze is D4RL's `randMaze0S40` with start (10, 24); ours is drawn by
//! our sampler (`random40-s0`), so its start is the free cell nearest (10, 24), and goals are
//! chosen by one rule on 4-connected BFS distance from it: cells sorted by (distance, row,
//! column), `n` taken at evenly spaced ranks. Target goals lie 24–33 cells away, where the
//! waypoint expert needs 621–851 steps, 738 on average (`tests/image_maze_tasks.rs`);
//! meta-training goals 10–40 cells away, on other cells than the targets.

use super::ablation::goals_by_distance;
use super::layout::Layout;
use super::task::MazeSite;

/// The unseen maze of the image-maze tasks.
pub const IMAGE_MAZE_LAYOUT: &str = "random40-s0";
/// SPiRL's start in its 40 × 40 test maze (`ACRandMaze0S40Env`).
pub const SPIRL_START: [f64; 2] = [10.0, 24.0];
/// BFS distances (cells) of the target goals from the start.
pub const TARGET_DISTANCES: (u32, u32) = (24, 33);
/// BFS distances (cells) of the meta-training goals from the start.
pub const TRAIN_DISTANCES: (u32, u32) = (10, 40);

/// The image maze's layout.
pub fn image_maze_layout() -> Layout {
    Layout::named(IMAGE_MAZE_LAYOUT).expect("the sampler draws every 40-cell maze")
}

/// The site of the image-maze tasks: the unseen maze, started at its free cell nearest
/// SPiRL's start (ties by row, then column).
pub fn image_maze_site() -> MazeSite {
    let layout = image_maze_layout();
    let d2 = |&(r, c): &(usize, usize)| {
        (r as f64 - SPIRL_START[0]).powi(2) + (c as f64 - SPIRL_START[1]).powi(2)
    };
    let start = layout
        .free_cells()
        .into_iter()
        .min_by(|a, b| d2(a).total_cmp(&d2(b)).then(a.cmp(b)))
        .expect("a random maze has free cells");
    MazeSite {
        layout: IMAGE_MAZE_LAYOUT.into(),
        start: [start.0 as f64, start.1 as f64],
        ..MazeSite::default()
    }
}

/// `n` goals at BFS distance `min..=max` from the site's start, at evenly spaced ranks of
/// (distance, row, column), leaving out `except` (the ablation lists' rule).
pub fn goals_at_distance(
    site: &MazeSite,
    distances: (u32, u32),
    n: usize,
    except: &[[f64; 2]],
) -> Vec<[f64; 2]> {
    let layout = Layout::named(&site.layout).expect("a site names a layout");
    let start = (site.start[0] as usize, site.start[1] as usize);
    goals_by_distance(&layout, start, distances, n, except)
}

/// The 10 target goals and the 40 meta-training goals of the image maze.
pub fn image_maze_goals() -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let site = image_maze_site();
    let target = goals_at_distance(&site, TARGET_DISTANCES, 10, &[]);
    let train = goals_at_distance(&site, TRAIN_DISTANCES, 40, &target);
    (target, train)
}
