//! The recording scene against itself: what share of a recording's subtasks survives a
//! perturbation far smaller than any difference between two simulators.
//!
//! Each trajectory is replayed again in the scene it was recorded in, with every robot DOF's
//! observed state at the first step offset by ±ε (signs from the stream (seed,
//! "kitchen-self-agreement", trajectory)): one servo-target error of ε, nothing else changed.
//! Unperturbed, the replay is the recording bit for bit, so the share of its credited subtasks
//! the perturbed replay credits too is the ceiling the other scene's share is read against. Closed
//! loop the recorded actions never correct an error, so a tiny ε already decides which later
//! contacts happen; open loop the servo targets are absolute and the error stays bounded.

use rand::Rng as _;
use serde::{Deserialize, Serialize};

use super::replay::{Loop, Replay, replay_offset};
use crate::data::Episode;
use crate::env::EnvError;
use crate::env::kitchen::{KitchenScene, KitchenTask, QPOS_DIM, ROBOT_DOFS};

/// The replays of one (ε, loop) pair, pooled over trajectories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SelfAgreement {
    /// The first step's offset on each robot DOF (rad, or m for the fingers).
    pub epsilon: f64,
    /// Open or closed loop.
    #[serde(rename = "loop")]
    pub mode: Loop,
    /// Subtasks the unperturbed replay (the recording) credits.
    pub credited: usize,
    /// Of those, the ones the perturbed replay credits too.
    pub kept: usize,
    /// Per step, the mean over trajectories (those still running) of the largest arm-joint
    /// difference from the recording (rad).
    pub arm_divergence: Vec<f64>,
}

/// The offset of trajectory `index`: ±`epsilon` on each robot DOF.
pub fn offset(seed: u64, index: u64, epsilon: f64) -> [f64; ROBOT_DOFS] {
    let mut rng = crate::rng::stream(seed, "kitchen-self-agreement", index);
    std::array::from_fn(|_| {
        if rng.random::<bool>() {
            epsilon
        } else {
            -epsilon
        }
    })
}

/// One trajectory perturbed by `epsilon`: the subtasks it credits and, per step, its largest
/// arm-joint difference from the recording.
pub fn perturbed(
    scene: &mut KitchenScene,
    episode: &Episode,
    task: &KitchenTask,
    mode: Loop,
    hold: usize,
    (seed, epsilon): (u64, f64),
) -> Result<(Vec<&'static str>, Vec<f64>), EnvError> {
    let r: Replay = replay_offset(
        scene,
        episode,
        task,
        mode,
        hold,
        &offset(seed, episode.meta.index, epsilon),
    )?;
    // The replay's qpos[t] follows step t, the recording's qpos[t + 1].
    let divergence = r
        .qpos
        .iter()
        .zip(episode.qpos.chunks(QPOS_DIM).skip(1))
        .map(|(p, q)| (0..7).map(|j| (p[j] - q[j]).abs()).fold(0.0, f64::max))
        .collect();
    Ok((r.completed.iter().map(|(n, _)| *n).collect(), divergence))
}

/// Pools per-trajectory results of one (ε, loop): each is the recording's credited subtasks,
/// the perturbed replay's, and the perturbed replay's arm divergence per step.
pub fn pool(
    epsilon: f64,
    mode: Loop,
    runs: &[(Vec<&'static str>, Vec<&'static str>, Vec<f64>)],
) -> SelfAgreement {
    let (mut credited, mut kept) = (0, 0);
    let mut sums: Vec<(f64, usize)> = Vec::new();
    for (recorded, perturbed, divergence) in runs {
        credited += recorded.len();
        kept += recorded.iter().filter(|s| perturbed.contains(s)).count();
        if sums.len() < divergence.len() {
            sums.resize(divergence.len(), (0.0, 0));
        }
        for (s, d) in sums.iter_mut().zip(divergence) {
            s.0 += d;
            s.1 += 1;
        }
    }
    SelfAgreement {
        epsilon,
        mode,
        credited,
        kept,
        arm_divergence: sums.into_iter().map(|(s, n)| s / n as f64).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_are_plus_or_minus_epsilon_and_differ_between_trajectories() {
        let a = offset(0, 3, 1e-3);
        assert!(a.iter().all(|v| v.abs() == 1e-3), "{a:?}");
        assert_eq!(a, offset(0, 3, 1e-3));
        assert_ne!(a, offset(0, 4, 1e-3));
        assert_ne!(a, offset(1, 3, 1e-3));
    }

    #[test]
    fn pooling_counts_the_recordings_subtasks_kept_and_averages_over_running_trajectories() {
        let runs = vec![
            (
                vec!["microwave", "kettle"],
                vec!["microwave"],
                vec![0.0, 0.2],
            ),
            (vec!["kettle"], vec!["kettle", "light switch"], vec![0.4]),
        ];
        let p = pool(1e-6, Loop::Closed, &runs);
        assert_eq!((p.credited, p.kept), (3, 2));
        assert_eq!(p.arm_divergence, vec![0.2, 0.2]);
    }
}
