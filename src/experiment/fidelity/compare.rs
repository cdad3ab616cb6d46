//! Running MuJoCo and the lightweight simulator side by side, and the error statistics.

use serde::Serialize;

use crate::env::maze::{MazeEnv, PointMassPhysics};
use crate::env::{Env, EnvError};
use crate::planner::waypoint::WaypointExpert;

/// How the actions of a case are chosen.
#[derive(Debug, Clone)]
pub enum Drive {
    /// The same open-loop action sequence for both simulators.
    OpenLoop(Vec<[f64; 2]>),
    /// Each simulator runs its own copy of the waypoint expert toward the task goal.
    Expert {
        /// Seed of both copies of the expert.
        expert_seed: u64,
    },
}

/// One simulator's run of a case.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Position (x, y) after the reset and after each step.
    pub positions: Vec<[f64; 2]>,
    /// Whether the point mass touched a wall, at the same instants as `positions`.
    pub contact: Vec<bool>,
    /// Whether the run reached the task's goal at any step.
    pub success: bool,
}

/// Runs `env` from `start` (zero velocity) under `drive` until the episode ends.
pub fn trace<P: PointMassPhysics>(
    env: &mut MazeEnv<P>,
    expert: Option<&mut WaypointExpert>,
    start: [f64; 2],
    drive: &Drive,
) -> Result<Trace, EnvError> {
    let (mut obs, info) = env.reset_to(start, [0.0, 0.0])?;
    let mut out = Trace {
        positions: vec![[obs[0], obs[1]]],
        contact: vec![env.scene().touches_wall()],
        success: info.success,
    };
    let goal = env.task().goal;
    let mut expert = expert;
    let mut t = 0;
    loop {
        let action = match drive {
            Drive::OpenLoop(actions) => match actions.get(t) {
                Some(a) => *a,
                None => break,
            },
            Drive::Expert { .. } => {
                let e = expert.as_deref_mut().expect("expert drive needs an expert");
                e.act(&obs, goal).0
            }
        };
        let step = env.step(&action)?;
        t += 1;
        out.positions.push([step.obs[0], step.obs[1]]);
        out.contact.push(env.scene().touches_wall());
        out.success |= step.info.success;
        if step.done() {
            break;
        }
        obs = step.obs;
    }
    Ok(out)
}

/// Position error between two traces, step by step; the shorter trace is held at its last
/// position (an episode that ended at the goal stays there).
pub fn position_errors(a: &Trace, b: &Trace) -> Vec<f64> {
    let n = a.positions.len().max(b.positions.len());
    let at = |t: &Trace, i: usize| t.positions[i.min(t.positions.len() - 1)];
    (0..n)
        .map(|i| {
            let (p, q) = (at(a, i), at(b, i));
            (p[0] - q[0]).hypot(p[1] - q[1])
        })
        .collect()
}

/// Summary of an error series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Mean error over the steps.
    pub mean: f64,
    /// 95th percentile of the error (nearest rank).
    pub p95: f64,
    /// Largest error.
    pub max: f64,
    /// First step at which the error exceeds 0.1 (None: never).
    pub first_above_0_1: Option<usize>,
    /// First step at which the error exceeds 0.5 (None: never).
    pub first_above_0_5: Option<usize>,
}

impl ErrorStats {
    /// The statistics of `errors`, one position error per step (all 0 when it is empty).
    pub fn of(errors: &[f64]) -> Self {
        let mut sorted = errors.to_vec();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let n = sorted.len().max(1);
        let pick = |q: f64| {
            sorted
                .get(((q * (n - 1) as f64).round()) as usize)
                .copied()
                .unwrap_or(0.0)
        };
        ErrorStats {
            mean: errors.iter().sum::<f64>() / n as f64,
            p95: pick(0.95),
            max: sorted.last().copied().unwrap_or(0.0),
            first_above_0_1: errors.iter().position(|&e| e > 0.1),
            first_above_0_5: errors.iter().position(|&e| e > 0.5),
        }
    }
}

/// Steps in contact and the number of separate contact events (onsets).
pub fn contact_counts(contact: &[bool]) -> (usize, usize) {
    let steps = contact.iter().filter(|&&c| c).count();
    let onsets = contact
        .iter()
        .enumerate()
        .filter(|&(i, &c)| c && (i == 0 || !contact[i - 1]))
        .count();
    (steps, onsets)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_and_contacts() {
        let e = [0.0, 0.05, 0.2, 0.6, 0.1];
        let s = ErrorStats::of(&e);
        assert!((s.mean - 0.19).abs() < 1e-12);
        assert_eq!(s.max, 0.6);
        assert_eq!((s.first_above_0_1, s.first_above_0_5), (Some(2), Some(3)));
        assert_eq!(contact_counts(&[false, true, true, false, true]), (3, 2));
        let a = Trace {
            positions: vec![[0.0, 0.0], [1.0, 0.0]],
            ..Trace::default()
        };
        let b = Trace {
            positions: vec![[0.0, 0.0]],
            ..Trace::default()
        };
        assert_eq!(position_errors(&a, &b), vec![0.0, 1.0]);
    }
}
