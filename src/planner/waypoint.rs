//! D4RL's maze2d waypoint expert (`d4rl/pointmaze/waypoint_controller.py`), the data
//! generator of maze2d and of our maze datasets.
//!
//! It plans a shortest cell path on the grid, jitters every intermediate waypoint toward the
//! true free-cell centre, and tracks the waypoints with a PD law. Its "velocity" check uses
//! the position difference between calls, exactly as D4RL does, which keeps the controller
//! non-Markovian in the same way as the original datasets.

use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::config::InvalidField;
use crate::env::maze::Layout;
use crate::rng::{self, Rng};

/// Gains and thresholds of the controller; defaults are D4RL's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WaypointConfig {
    /// Proportional gain on the position error to the current waypoint.
    pub p_gain: f64,
    /// Multiplies the velocity (D4RL's d_gain is −1).
    pub d_gain: f64,
    /// A waypoint is reached closer than this.
    pub waypoint_radius: f64,
    /// ... and when the position changed less than this since the previous call.
    pub velocity_threshold: f64,
    /// Intermediate waypoints are the cell minus U(0, 1)² × jitter.
    pub jitter: f64,
    /// Longest cell path the planner follows (D4RL: 100).
    pub max_path: usize,
}

impl Default for WaypointConfig {
    fn default() -> Self {
        WaypointConfig {
            p_gain: 10.0,
            d_gain: -1.0,
            waypoint_radius: 0.1,
            velocity_threshold: 0.1,
            jitter: 0.2,
            max_path: 100,
        }
    }
}

impl WaypointConfig {
    /// Checks that every gain and threshold is finite and the waypoint radius positive; an
    /// error names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (field, v) in [
            ("p_gain", self.p_gain),
            ("d_gain", self.d_gain),
            ("waypoint_radius", self.waypoint_radius),
            ("velocity_threshold", self.velocity_threshold),
            ("jitter", self.jitter),
        ] {
            if !v.is_finite() {
                return Err(InvalidField::new(field, format!("must be finite, got {v}")));
            }
        }
        if self.waypoint_radius <= 0.0 {
            return Err(InvalidField::new(
                "waypoint_radius",
                format!("must be positive, got {}", self.waypoint_radius),
            ));
        }
        Ok(())
    }
}

/// The expert for one layout. Call `act` once per env step with the current observation.
pub struct WaypointExpert {
    layout: Layout,
    config: WaypointConfig,
    rng: Rng,
    target: Option<[f64; 2]>,
    waypoints: Vec<[f64; 2]>,
    index: usize,
    prev_pos: [f64; 2],
}

/// Rounds a qpos position to its grid cell (D4RL's `gridify_state`).
pub fn cell_of(pos: [f64; 2]) -> (i64, i64) {
    (pos[0].round() as i64, pos[1].round() as i64)
}

impl WaypointExpert {
    /// The expert for `layout`, with its waypoint jitter seeded by `seed`.
    pub fn new(layout: Layout, config: WaypointConfig, seed: u64) -> Self {
        WaypointExpert {
            layout,
            config,
            rng: rng::stream(seed, "waypoint-jitter", 0),
            target: None,
            waypoints: Vec::new(),
            index: 0,
            prev_pos: [0.0, 0.0],
        }
    }

    /// Forgets the current plan (next `act` replans), e.g. at an episode reset.
    pub fn reset(&mut self) {
        self.target = None;
        self.prev_pos = [0.0, 0.0];
    }

    /// The current plan's waypoints (x, y in qpos coordinates), the goal last.
    pub fn waypoints(&self) -> &[[f64; 2]] {
        &self.waypoints
    }

    /// Shortest 4-connected cell path from `start` to `goal` (excluding `start`), breaking
    /// ties in the layout's neighbour order; empty if unreachable or already there.
    pub fn plan_cells(&self, start: (i64, i64), goal: (i64, i64)) -> Vec<(usize, usize)> {
        if !self.layout.is_free(start.0, start.1) || !self.layout.is_free(goal.0, goal.1) {
            return Vec::new();
        }
        let cols = self.layout.cols();
        let dist = self
            .layout
            .bfs_distances((goal.0 as usize, goal.1 as usize));
        let mut cell = (start.0 as usize, start.1 as usize);
        let mut path = Vec::new();
        while let Some(d) = dist[cell.0 * cols + cell.1] {
            if d == 0 || path.len() >= self.config.max_path {
                break;
            }
            let next = self
                .layout
                .neighbours(cell.0, cell.1)
                .find(|n| dist[n.0 * cols + n.1] == Some(d - 1))
                .expect("a cell at BFS distance d has a neighbour at d - 1");
            path.push(next);
            cell = next;
        }
        path
    }

    fn replan(&mut self, pos: [f64; 2], target: [f64; 2]) {
        let cells = self.plan_cells(cell_of(pos), cell_of(target));
        let jitter = self.config.jitter;
        let mut waypoints: Vec<[f64; 2]> = cells
            .iter()
            .map(|&(r, c)| {
                let (u, v): (f64, f64) = (self.rng.random(), self.rng.random());
                [r as f64 - u * jitter, c as f64 - v * jitter]
            })
            .collect();
        // The last waypoint is the exact target, not its jittered cell.
        waypoints.pop();
        waypoints.push(target);
        self.waypoints = waypoints;
        self.index = 0;
        self.target = Some(target);
    }

    /// The action toward `target` from observation [x, y, vx, vy], and whether the
    /// controller considers the target solved.
    pub fn act(&mut self, obs: &[f64], target: [f64; 2]) -> ([f64; 2], bool) {
        let pos = [obs[0], obs[1]];
        let vel = [obs[2], obs[3]];
        let new_target = self
            .target
            .is_none_or(|t| (t[0] - target[0]).hypot(t[1] - target[1]) > 1e-3);
        if new_target {
            self.replan(pos, target);
        }
        let cfg = &self.config;
        let moved = (self.prev_pos[0] - pos[0]).hypot(self.prev_pos[1] - pos[1]);
        let to_target = (pos[0] - target[0]).hypot(pos[1] - target[1]);
        let solved = to_target < cfg.waypoint_radius && moved < cfg.velocity_threshold;
        let waypoint = if solved {
            target
        } else {
            self.waypoints[self.index]
        };
        let mut action = [0.0; 2];
        for i in 0..2 {
            action[i] =
                (cfg.p_gain * (waypoint[i] - pos[i]) + cfg.d_gain * vel[i]).clamp(-1.0, 1.0);
        }
        let to_waypoint = (pos[0] - waypoint[0]).hypot(pos[1] - waypoint[1]);
        if !solved
            && to_waypoint < cfg.waypoint_radius
            && moved < cfg.velocity_threshold
            && self.index + 1 < self.waypoints.len()
        {
            self.index += 1;
        }
        self.prev_pos = pos;
        (action, solved)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_follows_shortest_path() {
        let layout = Layout::simpl();
        let expert = WaypointExpert::new(layout.clone(), WaypointConfig::default(), 0);
        for goal in [(12, 7), (15, 19), (1, 19)] {
            let path = expert.plan_cells((10, 10), goal);
            let d = layout.distance((10, 10), (goal.0 as usize, goal.1 as usize));
            assert_eq!(Some(path.len() as u32), d);
            assert_eq!(*path.last().unwrap(), (goal.0 as usize, goal.1 as usize));
            let mut prev = (10usize, 10usize);
            for cell in path {
                let step = prev.0.abs_diff(cell.0) + prev.1.abs_diff(cell.1);
                assert_eq!(step, 1);
                assert!(layout.is_free(cell.0 as i64, cell.1 as i64));
                prev = cell;
            }
        }
        assert!(
            expert.plan_cells((10, 10), (13, 16)).is_empty(),
            "unreachable cell"
        );
    }

    #[test]
    fn waypoints_are_jittered_toward_the_cell_centre_and_end_at_target() {
        let mut expert = WaypointExpert::new(Layout::simpl(), WaypointConfig::default(), 3);
        let target = [12.05, 7.02];
        expert.act(&[10.0, 10.0, 0.0, 0.0], target);
        let wps = expert.waypoints().to_vec();
        assert_eq!(*wps.last().unwrap(), target);
        let cells = expert.plan_cells((10, 10), (12, 7));
        for (wp, cell) in wps.iter().zip(&cells).take(wps.len() - 1) {
            for k in 0..2 {
                let c = if k == 0 { cell.0 } else { cell.1 } as f64;
                assert!(wp[k] <= c && wp[k] >= c - 0.2, "{wp:?} vs {cell:?}");
            }
        }
    }
}
