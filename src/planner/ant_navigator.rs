//! D4RL antmaze's navigation (`maze_env.create_navigation_policy`): at every step the ant's
//! next waypoint is the next cell of a shortest 4-connected path to the target's cell, at that
//! cell's centre plus D4RL's positive-only noise U(0, 1)² (drawn afresh each step), or the
//! exact target once the ant is in the target's cell. The goal-reaching controller then walks
//! toward the waypoint.
//!
//! One deviation: D4RL looks the ant's cell up as (⌊1 + y/4⌋, ⌊1 + x/4⌋), which puts cell
//! boundaries through cell centres; we round to the nearest centre ([`AntMazeFrame::cell_of`]),
//! so the ant is in the cell it stands in and no waypoint lies behind a wall corner.

use rand::Rng as _;

use crate::env::maze::{AntMazeFrame, Layout};
use crate::rng::{self, Rng};

/// Waypoints through an ant maze toward one target.
#[derive(Debug, Clone)]
pub struct AntNavigator {
    layout: Layout,
    frame: AntMazeFrame,
    noise: f64,
    rng: Rng,
    /// Recomputed when the target cell changes.
    plan: Option<Plan>,
}

/// The target cell and every cell's BFS distance to it.
#[derive(Debug, Clone)]
struct Plan {
    goal: (usize, usize),
    distances: Vec<Option<u32>>,
}

impl AntNavigator {
    /// A navigator over `layout` with waypoint noise U(0, `noise`)² per axis (D4RL: 1 m),
    /// drawing from the stream (seed, "ant-waypoint", 0).
    pub fn new(layout: Layout, noise: f64, seed: u64) -> Self {
        AntNavigator {
            frame: AntMazeFrame::of(&layout),
            layout,
            noise,
            rng: rng::stream(seed, "ant-waypoint", 0),
            plan: None,
        }
    }

    /// The maze's cell-to-world frame.
    pub fn frame(&self) -> AntMazeFrame {
        self.frame
    }

    /// The cell holding world point `xy`, if it is a free cell of the maze.
    pub fn free_cell(&self, xy: [f64; 2]) -> Option<(usize, usize)> {
        let (r, c) = self.frame.cell_of(xy);
        self.layout
            .is_free(r, c)
            .then_some((r as usize, c as usize))
    }

    /// The waypoint for an ant at `xy` heading to `target`: the exact target in its cell, the
    /// next path cell's noisy centre elsewhere; `None` when either point is outside the free
    /// cells or the target's cell cannot be reached.
    pub fn waypoint(&mut self, xy: [f64; 2], target: [f64; 2]) -> Option<[f64; 2]> {
        let here = self.free_cell(xy)?;
        let goal = self.free_cell(target)?;
        if here == goal {
            return Some(target);
        }
        if self.plan.as_ref().is_none_or(|p| p.goal != goal) {
            self.plan = Some(Plan {
                goal,
                distances: self.layout.bfs_distances(goal),
            });
        }
        let dist = &self.plan.as_ref().expect("planned above").distances;
        let cols = self.layout.cols();
        let d = dist[here.0 * cols + here.1]?;
        let next = self
            .layout
            .neighbours(here.0, here.1)
            .find(|n| dist[n.0 * cols + n.1] == Some(d - 1))
            .expect("a cell at BFS distance d has a neighbour at d - 1");
        let [x, y] = self.frame.cell_centre(next.0, next.1);
        let mut jitter = || {
            if self.noise > 0.0 {
                self.rng.random_range(0.0..self.noise)
            } else {
                0.0
            }
        };
        Some([x + jitter(), y + jitter()])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waypoints_follow_the_u_maze_corridor() {
        // ant-umaze: start (1, 1) at the origin, goal (3, 1); the path runs right along row 1,
        // down column 3 and back left along row 3.
        let layout = Layout::named("ant-umaze").unwrap();
        let mut nav = AntNavigator::new(layout, 0.0, 0);
        let target = nav.frame().cell_centre(3, 1);
        assert_eq!(nav.waypoint([0.0, 0.0], target), Some([4.0, 0.0]));
        assert_eq!(nav.waypoint([4.0, 0.0], target), Some([8.0, 0.0]));
        assert_eq!(nav.waypoint([8.0, 0.0], target), Some([8.0, 4.0]));
        assert_eq!(nav.waypoint([8.0, 8.0], target), Some([4.0, 8.0]));
        // In the target's cell the waypoint is the target itself.
        assert_eq!(nav.waypoint([0.8, 7.5], target), Some(target));
        // Inside a wall there is no waypoint.
        assert_eq!(nav.waypoint([4.0, 4.0], target), None);
    }

    #[test]
    fn noise_is_positive_and_bounded() {
        let layout = Layout::named("ant-umaze").unwrap();
        let mut nav = AntNavigator::new(layout, 1.0, 3);
        let target = nav.frame().cell_centre(3, 1);
        for _ in 0..100 {
            let [x, y] = nav.waypoint([0.0, 0.0], target).unwrap();
            assert!(
                (4.0..5.0).contains(&x) && (0.0..1.0).contains(&y),
                "({x}, {y})"
            );
        }
    }
}
